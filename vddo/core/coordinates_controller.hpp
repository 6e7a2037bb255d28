// The task controller on k phase coordinates (vddo.control.task_controller.TaskController with a
// PhaseCoordinateMap and a PhaseCoordinatesLaw): τ = Jᵀτ_x + Nᵀτ_n + Σ additive (G11) with
// N ∈ R^{k×n} and τ_n ∈ Rᵏ, ConstraintPD's τ_x (G20), sampled (optionally at the state its own
// model predicts) or continuous. The 1-D null space is task_controller.hpp.
#pragma once

#include "constraint_law.hpp"
#include "coordinates_law.hpp"
#include "friction.hpp"
#include "plant.hpp"
#include "task_controller.hpp"

namespace vddo_core {

class CoordinatesController : public Controller {
 public:
  CoordinatesController(const TaskControllerSpec &s, const pin::Model &plant_model,
                        bool vector_space)
      : model_(s.model, vector_space),
        cm_(model_.model()),
        cd_(cm_),
        cd_meas_(cm_),
        k_(static_cast<int>(s.coordinates.size())),
        sampled_(s.sampled),
        predict_dt_(s.predict_dt) {
    const int n = cm_.nv, m = n - k_;
    if (!s.phase_coordinates || s.phase || s.energy)
      throw std::invalid_argument("CoordinatesController: the phase-coordinates law alone");
    if (k_ < 1 || m < 1)
      throw std::invalid_argument("CoordinatesController: 1 <= k <= nv - 1 phase coordinates");
    const auto terms = parse_terms(s.terms, m, cm_.nframes);
    int rows = 0;
    for (const Term &t : terms) rows += t.rows();
    if (rows != m) throw std::invalid_argument("CoordinatesController: m = nv − k rows");
    snap_ = std::make_unique<CoordinateState>(cm_, cd_, terms, s.coordinates, s.cond_max);
    meas_ = std::make_unique<CoordinateState>(cm_, cd_meas_, terms, s.coordinates, s.cond_max);
    cpd_ = std::make_unique<ConstraintPD>(s.constraint, m);
    law_ = std::make_unique<PhaseCoordinatesLaw>(*s.phase_coordinates, k_);
    if (law_->has_memory() && !sampled_)
      throw std::invalid_argument("CoordinatesController: a law with memory is sampled");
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
    q_ = q_meas, v_ = v_meas;
    predicted_ = predict_dt_ > 0 && have_tau_prev_;
    if (predicted_) {
      q_meas_ = q_meas, v_meas_ = v_meas;
      model_.step(q_, v_, tau_prev_, predict_dt_);
    }
    at_state_ = false;
    if (!q_.allFinite() || !v_.allFinite()) return Outcome::refused;
    CoordinateState &ts = *snap_;
    if (!ts.update(q_, v_)) return Outcome::refused;
    at_state_ = same_model_ && !predicted_;
    const Outcome o = law_->tau_n(ts, tau_n_);
    if (o != Outcome::computed) return o;
    cpd_->tau_x(ts, tau_x_);
    out_.noalias() = ts.J.transpose() * tau_x_;
    out_.noalias() += ts.N.transpose() * tau_n_;
    for (const Friction &f : additive_) out_ += f.loss(v_);  // at the law's state, as in Python
    if (!out_.allFinite()) return Outcome::incomputable;
    tau = out_;
    tau_prev_ = out_;
    have_tau_prev_ = true;
    return Outcome::computed;
  }

  void commit() override { law_->commit(); }

  // TaskController.log: x, ẋ, ν, V_x and the law's quantities at the measured state (with the
  // prediction the state is taken again there; the law's output u stays)
  bool log(double *const *L, int r) override {
    const int m = cm_.nv - k_;
    CoordinateState *lt = snap_.get();
    if (predicted_) {
      lt = meas_.get();
      if (!lt->update(q_meas_, v_meas_)) return false;
    }
    VecMap(L[0] + static_cast<size_t>(r) * m, m) = lt->x;
    VecMap(L[1] + static_cast<size_t>(r) * m, m) = lt->xd;
    VecMap(L[2] + static_cast<size_t>(r) * k_, k_) = lt->nu;
    L[3][r] = cpd_->V_x(*lt);
    law_->log(predicted_ ? lt : nullptr, L + 4, r);
    return true;
  }

  std::vector<LogColumn> log_columns() const override {
    const int m = cm_.nv - k_;
    std::vector<LogColumn> c = {{TASK_STATE_LOGS[0], m, true},
                                {TASK_STATE_LOGS[1], m, true},
                                {TASK_STATE_LOGS[2], k_, true},
                                {TASK_STATE_LOGS[3], 1, false}};
    for (const LogColumn &l : law_->log_columns()) c.push_back(l);
    return c;
  }

  bool sampled() const override { return sampled_; }
  bool at_plant_state() const override { return at_state_; }
  // q̈ = M⁻¹(τ − C v − g) at the last update (M, C, g of the controller's data)
  void forward(const VectorXd &v, const VectorXd &tau, VectorXd &a) override {
    a.noalias() = tau - cd_.g;
    a.noalias() -= cd_.C * v;
    snap_->solve_M(a);
  }

 private:
  Plant model_;  // the controller's model alone, for the prediction (ModelDynamics)
  const pin::Model &cm_;
  pin::Data cd_, cd_meas_;
  int k_;
  std::unique_ptr<CoordinateState> snap_, meas_;
  std::unique_ptr<ConstraintPD> cpd_;
  std::unique_ptr<PhaseCoordinatesLaw> law_;
  std::vector<Friction> additive_;
  bool sampled_;
  double predict_dt_;
  bool same_model_ = false, have_tau_prev_ = false, predicted_ = false, at_state_ = false;
  VectorXd q_, v_, q_meas_, v_meas_, tau_prev_, tau_x_, tau_n_, out_;
};

// the task controller a spec asks for: k phase coordinates (this file) or the 1-D null space
inline std::unique_ptr<Controller> make_task_controller(const TaskControllerSpec &s,
                                                        const pin::Model &plant_model,
                                                        bool vector_space) {
  if (s.phase_coordinates || !s.coordinates.empty())
    return std::make_unique<CoordinatesController>(s, plant_model, vector_space);
  return std::make_unique<TaskController>(s, plant_model, vector_space);
}

}  // namespace vddo_core
