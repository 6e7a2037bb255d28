// The plant (vddo.plant.Plant; its base vddo.dynamics.rk4.ModelDynamics without a spec): forward
// dynamics under the held actuator torque with friction, saturation, external torques over a
// time window and holds (joint spring-dampers about an anchor taken at the window's first tick),
// and its RK4 step. The members that call aba are in plant_dynamics.hpp.
#pragma once

#include "friction.hpp"
#include "rk4.hpp"

namespace vddo_core {

struct External {
  double t0, t1;
  VectorXd tau;
};
struct Hold {
  double t0 = 0, t1 = 0, omega = 0;
  std::vector<int> sel;
  bool anchored = false;
  VectorXd qa;
  MatrixXd K, D;
};

class Plant {
 public:
  // the plant of a PlantSpec; without one the model alone (frictionless, unsaturated, nothing
  // scheduled: ModelDynamics, the controller's own model for its prediction)
  Plant(ModelPtr model, bool vector_space, const PlantSpec *spec = nullptr)
      : pm_ptr_(need_model(model)), pm_(*pm_ptr_), pd_(pm_), vector_(vector_space) {
    const int n = pm_.nv;
    rk4_.resize(pm_.nq, n);
    hdq_.setZero(n);
    limit_.setConstant(n, INFINITY);
    if (spec != nullptr) {
      friction_ = Friction(spec->friction, n);
      clip_ = spec->clip;
      if (clip_) limit_ = spec->limit;
      if (limit_.size() != n) throw std::invalid_argument("Plant: limit size");
      for (const auto &e : spec->external) {
        if (e.tau.size() != n) throw std::invalid_argument("ClosedLoop: external torque size");
        ext_.push_back({e.t_start, e.t_end, e.tau});
      }
      for (const auto &hs : spec->holds) {
        Hold h;
        h.t0 = hs.t_start, h.t1 = hs.t_end, h.sel = hs.joints, h.omega = hs.omega;
        for (int j : h.sel)
          if (j < 0 || j >= n) throw std::invalid_argument("ClosedLoop: hold joint index");
        holds_.push_back(h);
      }
    }
    reset();
  }

  void reset() {
    for (Hold &h : holds_) h.anchored = false;
    has_ext_ = false;
    holds_now_.clear();
    quiet_ = !friction_.active;
  }

  // the actuators' output: the commanded torque clipped at the effort limits (Plant.saturated)
  void saturate(const VectorXd &tau, VectorXd &out) const {
    if (clip_)
      out = tau.cwiseMax(-limit_).cwiseMin(limit_);
    else
      out = tau;
  }

  void begin_tick(double t, const VectorXd &q);
  // q̈ under the actuator torque, with what else acts (extras) where anything does
  void acc(const VectorXd &q, const VectorXd &v, const VectorXd &tau, VectorXd &a);
  // tt += what acts besides the actuators: friction, external torques, holds
  void extras(const VectorXd &q, const VectorXd &v, VectorXd &tt);
  // one RK4 step under a held torque; `a0`: the first stage's q̈, where known
  void step(VectorXd &q, VectorXd &v, const VectorXd &tau, double h, const VectorXd *a0 = nullptr);
  // one RK4 step with q̈ from A(q, v, a) (a continuous controller's torque at every stage)
  template <class Accel>
  void step_with(VectorXd &q, VectorXd &v, double h, Accel A, const VectorXd *a0) {
    rk4_.step(pm_, vector_, q, v, h, A, a0);
  }

  bool quiet() const { return quiet_; }  // only the actuator torque acts in this tick
  const pin::Model &model() const { return pm_; }
  const ModelPtr &model_ptr() const { return pm_ptr_; }
  bool vector_space() const { return vector_; }

 private:
  ModelPtr pm_ptr_;
  const pin::Model &pm_;
  pin::Data pd_;
  bool vector_;
  Friction friction_;
  bool clip_ = false, quiet_ = true;
  VectorXd limit_, tt_, hdq_, ext_now_;
  Rk4Stages rk4_;
  std::vector<External> ext_;
  std::vector<Hold> holds_;
  std::vector<int> holds_now_;
  bool has_ext_ = false;
};

}  // namespace vddo_core
