// The energy law (vddo.control.nullspace.EnergyLaw, G24 + G29) with a joint or task-coordinate
// potential (vddo.control.potentials). ClosedLoop members, included by controllers.hpp only.
#pragma once

#include "loop.hpp"

namespace vddo_core {

// U, ∂U/∂q of the energy law's potential at a snapshot's state (JointPotential: ½k|q ⊖ q_d|²,
// TaskCoordinatePotential: ½k e², e the one-row term); false where the term is undefined
template <class Q, class V>
bool ClosedLoop::potential(Snapshot &ts, const Term &term, const Q &q, const V &v, double &U) {
  if (task_potential_) {
    double e;
    Eigen::Map<Eigen::RowVectorXd> r(prow_.data(), n_), rd(prowd_.data(), n_);
    if (!ts.fill(term, q, v, e, r, rd)) return false;
    U = 0.5 * k_n_ * e * e;
    dU_ = k_n_ * e * prow_;
  } else {
    pin::difference(cm_, q_d_, q, dU_);
    U = 0.5 * k_n_ * dU_.squaredNorm();
    dU_ *= k_n_;
  }
  return true;
}

// EnergyLaw.tau_n: τ_n = Z g − d_n H̃ ν − Z ∂U/∂qᵀ [− Γ_xnᵀẋ], H = ½Λ_nν² + U; logs x, ẋ, ν,
// V_x, H, H̃ at the measured state
template <class QM, class VM>
int ClosedLoop::energy_law(Snapshot &ts, const QM &q_meas, const VM &v_meas, const VectorXd &q,
                           const VectorXd &v, bool predicted, VectorXd &tau, double **L, int k) {
  const int n = n_, m = m_;
  auto xd = ts.vec(B_XD, m), Z = ts.vec(B_Z, n), Gxn = ts.vec(B_GXN, m);
  const auto &g = ts.data().g;
  double U;
  if (!potential(ts, pterm_, q, v, U)) return 2;
  const double H = 0.5 * ts.Ln * ts.nu * ts.nu + U;
  double tau_n = Z.dot(g) - d_n_ * (H - H_d_) * ts.nu - Z.dot(dU_);
  if (coupling_) tau_n -= Gxn.dot(xd);
  if (!compose(ts, tau_n, tau)) return 1;
  if (L == nullptr) return 0;
  double Hm = H;
  Snapshot *lt = &ts;
  if (predicted) {
    lt = meas_.get();
    if (!lt->accepted(lt->update(q_meas, v_meas))) return 2;
    double Um;
    if (!potential(*lt, pterm_meas_, q_meas, v_meas, Um)) return 2;
    Hm = 0.5 * lt->Ln * lt->nu * lt->nu + Um;
  }
  log_task(*lt, L, k);
  L[4][k] = Hm;
  L[5][k] = Hm - H_d_;
  return 0;
}

}  // namespace vddo_core
