// ClosedLoop's controllers: the task controller (vddo.control.task_controller with
// PhaseNullSpaceLaw or EnergyLaw) and the per-joint controller (vddo.control.joint_space).
// ClosedLoop members, compiled in loop.cpp's translation unit (which calls them).
#pragma once

#include "constraint_law.hpp"
#include "energy_law.hpp"
#include "loop.hpp"

namespace vddo_core {

// JointPhaseController.compute + log: τ = M a + h − τ_f(v) (compensation), a_i = u_i on the
// joints with a law, a_j = −k_p (q ⊖ q_hold)_j − k_d v_j on the others; same return codes
template <class Q, class V>
int ClosedLoop::compute_joint(const Q &q, const V &v, VectorXd &tau, double **L, int k) {
  first_known_ = false;
  if (!q.allFinite() || !v.allFinite()) return 2;
  pin::crba(cm_, cd_, q);
  cd_.M.template triangularView<Eigen::StrictlyLower>() =
      cd_.M.transpose().template triangularView<Eigen::StrictlyLower>();
  pin::nonLinearEffects(cm_, cd_, q, v);
  if (!jfree_.empty()) {
    pin::difference(cm_, q_hold_, q, jdq_);
    for (int f : jfree_) ja_[f] = -kp_ * jdq_[f] - kd_ * v[f];
  }
  const int kk = static_cast<int>(jlaws_.size());
  for (int i = 0; i < kk; ++i) {
    const double th = q[jiq_[i]], om = v[jiv_[i]];
    const double u = jlaws_[i].u(th, om, ju_prev_[i]);
    if (!std::isfinite(u)) return 1;
    ju_now_[i] = u;
    ja_[jiv_[i]] = u;
    jxi_[i] = jlaws_[i].xi(th, om);
  }
  VectorXd out = cd_.M * ja_ + cd_.nle;
  if (fc_) out += fcv_.cwiseProduct(v) + fcc_.cwiseProduct((v / fce_).array().tanh().matrix());
  if (!out.allFinite()) return 1;
  tau = out;
  if (L == nullptr) return 0;
  for (int i = 0; i < kk; ++i) {
    const size_t r = static_cast<size_t>(k) * kk + i;
    L[0][r] = q[jiq_[i]];
    L[1][r] = v[jiv_[i]];
    L[2][r] = ju_now_[i];
    L[3][r] = jxi_[i];
  }
  return 0;
}

// TaskController.compute + log: 0 computed (tau set, logs row k written), 1 incomputable
// (tau kept, logs NaN), 2 the snapshot failed
template <class Q, class V>
int ClosedLoop::compute(const Q &q_meas, const V &v_meas, VectorXd &tau, double **L, int k) {
  if (joint_mode_) return compute_joint(q_meas, v_meas, tau, L, k);
  const int n = n_, m = m_;
  qc_ = q_meas;
  vc_ = v_meas;
  VectorXd &q = qc_, &v = vc_;
  const bool predicted = predict_dt_ > 0 && have_tau_prev_;
  if (predicted) step(q, v, tau_prev_, predict_dt_, true);
  if (!q.allFinite() || !v.allFinite()) return 2;
  Snapshot &ts = *snap_;
  first_known_ = false;
  if (!ts.accepted(ts.update(q, v))) return 2;
  first_known_ = same_model_ && !predicted && !noisy_;
  auto xd = ts.vec(B_XD, m), Z = ts.vec(B_Z, n), Zd = ts.vec(B_ZD, n), Gxn = ts.vec(B_GXN, m);
  const auto &g = ts.data().g;
  if (energy_) return energy_law(ts, q_meas, v_meas, q, v, predicted, tau, L, k);
  // the phase coordinate (PhaseNullSpaceLaw.phase)
  double th;
  Eigen::Map<Eigen::RowVectorXd> Sr(S_.data(), n), Sdr(Sd_.data(), n);
  if (!ts.fill(coord_, q, v, th, Sr, Sdr)) return 2;
  const double om = S_.dot(v);
  const double sigma = S_.dot(Z);
  if (!(std::abs(sigma) >= sigma_min_)) return 1;
  const double u = law_.u(th, om, u_prev_);
  if (!std::isfinite(u)) return 1;
  const double sigma_dot = Sd_.dot(Z) + S_.dot(Zd);
  const double nud = (u - sigma_dot * ts.nu) / sigma;
  const double tau_n = ts.Ln * nud - Gxn.dot(xd) + ts.Gn * ts.nu + Z.dot(g);
  if (!compose(ts, tau_n, tau)) return 1;
  u_now_ = u;
  if (L == nullptr) return 0;
  // logs at the measured state (TaskController.log): x, ẋ, ν, V_x there; u from the law;
  // s, ṡ, σ, ξ again at the measured state
  double ths = th, oms = om, sig = sigma;
  Snapshot *lt = &ts;
  if (predicted) {
    lt = meas_.get();
    if (!lt->accepted(lt->update(q_meas, v_meas))) return 2;
    Eigen::Map<Eigen::RowVectorXd> S2(Sm_.data(), n), Sd2(Sdm_.data(), n);
    if (!lt->fill(coord_meas_, q_meas, v_meas, ths, S2, Sd2)) return 2;
    oms = Sm_.dot(v_meas);
    sig = Sm_.dot(lt->vec(B_Z, n));
  }
  log_task(*lt, L, k);
  L[4][k] = ths;
  L[5][k] = oms;
  L[6][k] = u;
  L[7][k] = sig;
  L[8][k] = law_.xi(ths, oms);
  return 0;
}

}  // namespace vddo_core
