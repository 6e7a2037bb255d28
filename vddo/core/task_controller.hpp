// The task controller (vddo.control.task_controller.TaskController): τ = Jᵀτ_x + Nᵀτ_n + Σ
// additive (G11) with ConstraintPD's τ_x and a PhaseNullSpaceLaw's or EnergyLaw's τ_n, sampled
// (optionally at the state predicted with its own model) or continuous.
#pragma once

#include "constraint_law.hpp"
#include "energy_law.hpp"
#include "friction.hpp"
#include "plant.hpp"

namespace vddo_core {

class TaskController : public Controller {
 public:
  TaskController(const TaskControllerSpec &s, const pin::Model &plant_model, bool vector_space)
      : model_(s.model, vector_space),
        cm_(model_.model()),
        cd_(cm_),
        cd_meas_(cm_),
        sampled_(s.sampled),
        predict_dt_(s.predict_dt) {
    const int n = cm_.nv, m = n - 1;
    if (n < 2) throw std::invalid_argument("TaskController: needs nv >= 2");
    const auto terms = parse_terms(s.terms, m, cm_.nframes);
    snap_ = std::make_unique<Snapshot>(cm_, cd_, terms, s.cond_max, false);
    snap_->own();
    meas_ = std::make_unique<Snapshot>(cm_, cd_meas_, terms, s.cond_max, false);
    meas_->own();
    cpd_ = std::make_unique<ConstraintPD>(s.constraint, m);
    if (s.phase.has_value() == s.energy.has_value())
      throw std::invalid_argument("TaskController: one null-space law, phase or energy");
    if (s.phase)
      law_ = std::make_unique<PhaseNullSpaceLaw>(*s.phase, *snap_, *meas_, cm_.nframes);
    else
      law_ = std::make_unique<EnergyLaw>(*s.energy, cm_, vector_space, *snap_, *meas_);
    for (const auto &f : s.additive) additive_.emplace_back(f, n);
    if (predict_dt_ < 0 || (predict_dt_ > 0 && !sampled_))
      throw std::invalid_argument("TaskController: predict_dt is >= 0 and for a sampled one only");
    same_model_ = cm_ == plant_model;
    tau_prev_.setZero(n);
    reset();
  }

  void reset() override {
    law_->reset();
    have_tau_prev_ = predicted_ = at_state_ = false;
  }

  // TaskController.compute: the law at the measured state, or at the state its own model
  // predicts predict_dt ahead under the previous torque
  Outcome compute(const VectorXd &q_meas, const VectorXd &v_meas, VectorXd &tau) override {
    const int n = cm_.nv, m = n - 1;
    q_ = q_meas, v_ = v_meas;
    predicted_ = predict_dt_ > 0 && have_tau_prev_;
    if (predicted_) {
      q_meas_ = q_meas, v_meas_ = v_meas;
      model_.step(q_, v_, tau_prev_, predict_dt_);
    }
    at_state_ = false;
    if (!q_.allFinite() || !v_.allFinite()) return Outcome::refused;
    Snapshot &ts = *snap_;
    if (!ts.accepted(ts.update(q_, v_))) return Outcome::refused;
    at_state_ = same_model_ && !predicted_;
    double tau_n = 0;
    const Outcome o = law_->tau_n(ts, q_, v_, tau_n);
    if (o != Outcome::computed) return o;
    cpd_->tau_x(ts, tau_x_);
    out_.noalias() = ts.mat(B_J, m, n).transpose() * tau_x_;
    out_.noalias() += ts.vec(B_N, n) * tau_n;
    for (const Friction &f : additive_) out_ += f.loss(v_);  // at the law's state, as in Python
    if (!out_.allFinite()) return Outcome::incomputable;
    tau = out_;
    tau_prev_ = out_;
    have_tau_prev_ = true;
    return Outcome::computed;
  }

  void commit() override { law_->commit(); }

  // TaskController.log: x, ẋ, ν, V_x and the law's quantities at the measured state (with the
  // prediction the snapshot is taken again there; the law's output u stays)
  bool log(double *const *L, int k) override {
    const int m = cm_.nv - 1;
    Snapshot *lt = snap_.get();
    if (predicted_) {
      lt = meas_.get();
      if (!lt->accepted(lt->update(q_meas_, v_meas_))) return false;
    }
    Eigen::Map<VectorXd>(L[0] + static_cast<size_t>(k) * m, m) = lt->vec(B_X, m);
    Eigen::Map<VectorXd>(L[1] + static_cast<size_t>(k) * m, m) = lt->vec(B_XD, m);
    L[2][k] = lt->nu;
    L[3][k] = cpd_->V_x(*lt);
    if (predicted_) return law_->log(lt, q_meas_, v_meas_, L + 4, k);
    return law_->log(nullptr, q_, v_, L + 4, k);
  }

  std::vector<LogColumn> log_columns() const override {
    const int m = cm_.nv - 1;
    std::vector<LogColumn> c = {{TASK_STATE_LOGS[0], m, true},
                                {TASK_STATE_LOGS[1], m, true},
                                {TASK_STATE_LOGS[2], 1, false},
                                {TASK_STATE_LOGS[3], 1, false}};
    for (const LogColumn &l : law_->log_columns()) c.push_back(l);
    return c;
  }

  bool sampled() const override { return sampled_; }
  bool at_plant_state() const override { return at_state_; }
  void forward(const VectorXd &v, const VectorXd &tau, VectorXd &a) override {
    snap_->forward(v, tau, a);
  }

 private:
  Plant model_;  // the controller's model alone, for the prediction (ModelDynamics)
  const pin::Model &cm_;
  pin::Data cd_, cd_meas_;
  std::unique_ptr<Snapshot> snap_, meas_;
  std::unique_ptr<ConstraintPD> cpd_;
  std::unique_ptr<NullSpaceLaw> law_;
  std::vector<Friction> additive_;
  bool sampled_;
  double predict_dt_;
  bool same_model_ = false, have_tau_prev_ = false, predicted_ = false, at_state_ = false;
  VectorXd q_, v_, q_meas_, v_meas_, tau_prev_, tau_x_, out_;
};

}  // namespace vddo_core
