// The task controller's composition with ConstraintPD (vddo.control.constraint,
// vddo.control.task_controller): τ from τ_x and τ_n, and the task logs. ClosedLoop members,
// included by controllers.hpp only.
#pragma once

#include "loop.hpp"

namespace vddo_core {

// TaskController's τ = Jᵀτ_x + Nᵀτ_n (G11) with ConstraintPD's τ_x = Γ_xn ν + J^{+M,T} g −
// D_x ẋ − K_x x (G20); false (τ kept) where it is not finite
inline bool ClosedLoop::compose(const Snapshot &ts, double tau_n, VectorXd &tau) {
  const int n = n_, m = m_;
  auto x = ts.vec(B_X, m), xd = ts.vec(B_XD, m), N = ts.vec(B_N, n), Gxn = ts.vec(B_GXN, m);
  auto J = ts.mat(B_J, m, n), Jp = ts.mat(B_JPM, n, m);
  tau_x_.noalias() = Gxn * ts.nu + Jp.transpose() * ts.data().g;
  tau_x_.noalias() -= Dx_ * xd + Kx_ * x;
  out_.noalias() = J.transpose() * tau_x_;
  out_.noalias() += N * tau_n;
  if (!out_.allFinite()) return false;
  tau = out_;
  tau_prev_ = out_;
  have_tau_prev_ = true;
  return true;
}

// the TaskController's and ConstraintPD's logs of tick k: x, ẋ, ν, V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x
inline void ClosedLoop::log_task(const Snapshot &lt, double **L, int k) const {
  const int m = m_;
  auto xm = lt.vec(B_X, m), xdm = lt.vec(B_XD, m);
  const auto Lxm = lt.mat(B_LX, m, m);
  Eigen::Map<VectorXd>(L[0] + static_cast<size_t>(k) * m, m) = xm;
  Eigen::Map<VectorXd>(L[1] + static_cast<size_t>(k) * m, m) = xdm;
  L[2][k] = lt.nu;
  L[3][k] = 0.5 * xdm.dot(Lxm * xdm) + 0.5 * xm.dot(Kx_ * xm);
}

}  // namespace vddo_core
