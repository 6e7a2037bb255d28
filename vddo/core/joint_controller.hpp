// The per-joint controller (vddo.control.joint_space.JointPhaseController, the multibody form of
// M20): computed torque with one VDDO-family law per chosen joint, PD on the others, and the
// built-in friction compensation.
#pragma once

#include "controller.hpp"
#include "friction.hpp"
#include "phase_law.hpp"
#include "pin_calls.hpp"

namespace vddo_core {

class JointPhaseController : public Controller {
 public:
  explicit JointPhaseController(const JointControllerSpec &s)
      : model_ptr_(need_model(s.model)),
        cm_(*model_ptr_),
        cd_(cm_),
        iq_(s.iq),
        iv_(s.iv),
        free_(s.free),
        kp_(s.kp),
        kd_(s.kd),
        q_hold_(s.q_hold) {
    const int n = cm_.nv, nq = cm_.nq;
    for (const auto &l : s.laws) laws_.emplace_back(l);
    const int kk = static_cast<int>(laws_.size());
    if (kk == 0 || static_cast<int>(iq_.size()) != kk || static_cast<int>(iv_.size()) != kk ||
        q_hold_.size() != nq)
      throw std::invalid_argument("ClosedLoop: joint controller spec");
    for (int i = 0; i < kk; ++i)
      if (iq_[i] < 0 || iq_[i] >= nq || iv_[i] < 0 || iv_[i] >= n)
        throw std::invalid_argument("ClosedLoop: joint index");
    for (int f : free_)
      if (f < 0 || f >= n) throw std::invalid_argument("ClosedLoop: free joint index");
    if (s.compensation) fc_ = Friction(*s.compensation, n);
    u_prev_.assign(kk, 0.0), u_.assign(kk, 0.0), xi_.assign(kk, 0.0);
    a_.setZero(n), dq_.setZero(n);
    reset();
  }

  void reset() override {
    for (size_t i = 0; i < laws_.size(); ++i) u_prev_[i] = laws_[i].u0;
  }

  // τ = M a + h − τ_f(v) (compensation), a_i = u_i on the joints with a law,
  // a_j = −k_p (q ⊖ q_hold)_j − k_d v_j on the others
  Outcome compute(const VectorXd &q, const VectorXd &v, VectorXd &tau) override {
    if (!q.allFinite() || !v.allFinite()) return Outcome::refused;
    q_ = q, v_ = v;
    lib::crba(cm_, cd_, q);
    cd_.M.template triangularView<Eigen::StrictlyLower>() =
        cd_.M.transpose().template triangularView<Eigen::StrictlyLower>();
    lib::nonLinearEffects(cm_, cd_, q, v);
    if (!free_.empty()) {
      pin::difference(cm_, q_hold_, q, dq_);
      for (int f : free_) a_[f] = -kp_ * dq_[f] - kd_ * v[f];
    }
    for (size_t i = 0; i < laws_.size(); ++i) {
      const double th = q[iq_[i]], om = v[iv_[i]];
      const double u = laws_[i].u(th, om, u_prev_[i]);
      if (!std::isfinite(u)) return Outcome::incomputable;
      u_[i] = u;
      a_[iv_[i]] = u;
      xi_[i] = laws_[i].xi(th, om);
    }
    out_.noalias() = cd_.M * a_;
    out_ += cd_.nle;
    if (fc_.active) out_ += fc_.loss(v);
    if (!out_.allFinite()) return Outcome::incomputable;
    tau = out_;
    return Outcome::computed;
  }

  void commit() override {
    for (size_t i = 0; i < laws_.size(); ++i)
      if (laws_[i].has_memory()) u_prev_[i] = u_[i];
  }

  // s, ṡ, u, ξ per law (JointPhaseController.log)
  bool log(double *const *L, int k) override {
    const size_t kk = laws_.size();
    for (size_t i = 0; i < kk; ++i) {
      const size_t r = static_cast<size_t>(k) * kk + i;
      L[0][r] = q_[iq_[i]];
      L[1][r] = v_[iv_[i]];
      L[2][r] = u_[i];
      L[3][r] = xi_[i];
    }
    return true;
  }

  std::vector<LogColumn> log_columns() const override {
    std::vector<LogColumn> c;
    for (const char *name : JOINT_LOGS) c.push_back({name, static_cast<int>(laws_.size()), true});
    return c;
  }

 private:
  ModelPtr model_ptr_;
  const pin::Model &cm_;
  pin::Data cd_;
  std::vector<PhaseLaw> laws_;
  std::vector<int> iq_, iv_, free_;
  double kp_, kd_;
  VectorXd q_hold_, q_, v_, a_, dq_, out_;
  Friction fc_;
  std::vector<double> u_prev_, u_, xi_;
};

}  // namespace vddo_core
