// The plant's members that call Pinocchio's aba and M⁻¹ (vddo.plant.Plant): the acceleration
// under the held actuator torque with friction, external torques and holds, and the RK4 step of
// the plant or of a controller's model. Not inline (the tick loop and the controllers call
// them): compiled in bindings.cpp's translation unit, which balances the two compilers
// (docs/architecture.md).
#pragma once

#include "pin_calls.hpp"
#include "plant.hpp"

namespace vddo_core {

// q̈ of the plant under the held actuator torque (+ friction at the stage velocity)
void Plant::acc(const VectorXd &q, const VectorXd &v, const VectorXd &tau, VectorXd &a) {
  if (quiet_) {
    a = lib::aba(pm_, pd_, q, v, tau);
    return;
  }
  tt_ = tau;
  extras(q, v, tt_);
  a = lib::aba(pm_, pd_, q, v, tt_);
}

// what acts besides the actuators (Plant.acceleration): friction, this tick's external
// torques, and the holds' spring-dampers about their anchors
void Plant::extras(const VectorXd &q, const VectorXd &v, VectorXd &tt) {
  if (friction_.active) tt -= friction_.loss(v);
  if (has_ext_) tt += ext_now_;
  if (holds_now_.empty()) return;
  for (int i : holds_now_) {
    Hold &h = holds_[i];
    pin::difference(pm_, h.qa, q, hdq_);
    const int kk = static_cast<int>(h.sel.size());
    VectorXd dqs(kk), vs(kk);
    for (int j = 0; j < kk; ++j) dqs[j] = hdq_[h.sel[j]], vs[j] = v[h.sel[j]];
    const VectorXd f = h.K * dqs + h.D * vs;
    for (int j = 0; j < kk; ++j) tt[h.sel[j]] -= f[j];
  }
}

// Plant.begin_tick: the external torques and holds of the tick starting at t; a hold
// anchors at its first tick with K = ω²Λ_h, D = 2ωΛ_h, Λ_h = [(M⁻¹)_hh]⁻¹
void Plant::begin_tick(double t, const VectorXd &q) {
  auto within = [t](double t0, double t1) { return t0 - 1e-9 <= t && t < t1 - 1e-9; };
  has_ext_ = false;
  for (const auto &e : ext_)
    if (within(e.t0, e.t1)) {
      ext_now_ = has_ext_ ? VectorXd(ext_now_ + e.tau) : e.tau;
      has_ext_ = true;
    }
  holds_now_.clear();
  for (size_t i = 0; i < holds_.size(); ++i) {
    Hold &h = holds_[i];
    if (!within(h.t0, h.t1)) continue;
    if (!h.anchored) {
      lib::minverse(pm_, pd_, q);
      pd_.Minv.triangularView<Eigen::StrictlyLower>() =
          pd_.Minv.transpose().triangularView<Eigen::StrictlyLower>();
      const int kk = static_cast<int>(h.sel.size());
      MatrixXd Mh(kk, kk);
      for (int a = 0; a < kk; ++a)
        for (int b = 0; b < kk; ++b) Mh(a, b) = pd_.Minv(h.sel[a], h.sel[b]);
      const MatrixXd Lh = Mh.inverse();
      h.qa = q;
      h.K = (h.omega * h.omega) * Lh;
      h.D = (2.0 * h.omega) * Lh;
      h.anchored = true;
    }
    holds_now_.push_back(static_cast<int>(i));
  }
  quiet_ = !(friction_.active || has_ext_ || !holds_now_.empty());
}

// one RK4 step of the plant (or of a controller's model: a Plant without a spec) under a held
// torque; `a0`: the first stage's q̈, where known
void Plant::step(VectorXd &q, VectorXd &v, const VectorXd &tau, double h, const VectorXd *a0) {
  rk4_.step(
      pm_, vector_, q, v, h,
      [&](const VectorXd &qq, const VectorXd &vv, VectorXd &a) { acc(qq, vv, tau, a); }, a0);
}

}  // namespace vddo_core
