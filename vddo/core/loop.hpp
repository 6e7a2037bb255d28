// The closed loop: Simulator.run (vddo.sim.simulator) for a built-in controller on a Plant. The
// Python loop is the reference; vddo/sim/compiled.py asks the Python parts for their specs
// (core_spec) and builds this. The loop knows its controller only through the interface of
// controller.hpp.
#pragma once

#include <memory>

#include "controller.hpp"
#include "plant.hpp"
#include "py_common.hpp"

namespace vddo_core {

// the controllers alone, for a loop of the user's (compiled_controller.hpp), made in loop.cpp
// with the loop's own instantiations; vector_space: the model's configurations add as vectors
std::unique_ptr<Controller> make_controller(const TaskControllerSpec &s, bool vector_space);
std::unique_ptr<Controller> make_controller(const JointControllerSpec &s);
// TaskKernel and CoordinateKernel into the module (kernels.hpp; defined in loop.cpp)
void bind_kernels(py::module_ &mod);

class ClosedLoop {
 public:
  ClosedLoop(const TaskControllerSpec &controller, const PlantSpec &plant, double dt, int substeps,
             int check_every, bool stop, bool vector_space);
  ClosedLoop(const JointControllerSpec &controller, const PlantSpec &plant, double dt, int substeps,
             int check_every, bool stop, bool vector_space);

  void reset();

  // Ticks k0 … k1−1 of a run (the state at k0 is Q row k0, the torque held so far is `tau0`):
  // writes Q, V rows k0+1 …, TAU and the logs rows k0 …, one step-doubling row per
  // check_every ticks.
  RunResult run(int k0, int k1, py::array_t<double, py::array::c_style> Q,
                py::array_t<double, py::array::c_style> V,
                py::array_t<double, py::array::c_style> TAU,
                py::array_t<double, py::array::c_style> noise, py::dict logs,
                py::array_t<double, py::array::c_style> checks,
                py::array_t<double, py::array::c_style> tau0);

  // The controller alone: τ at (q, v) (Controller.compute) and its memory committed, as one
  // control tick of a real loop. Raises on an incomputable state.
  VectorXd control(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v);

  // (name, width, vector) of each log array run fills
  std::vector<std::tuple<std::string, int, bool>> log_columns() const;

 private:
  void check(double dt, int substeps, int check_every);
  // one RK4 step of the plant from the tick's state or a stage of it: held torque, or the
  // controller at every stage; `a0`: the first stage's q̈
  void advance(VectorXd &q, VectorXd &v, const VectorXd &tau_app, double h, const VectorXd *a0);

  Plant plant_;
  std::unique_ptr<Controller> ctrl_;
  double dt_;
  int substeps_, check_every_;
  bool stop_, noisy_ = false, stage_failed_ = false;
  VectorXd dv_, vs_, tau_s_, tau_sa_, tt_;
};

}  // namespace vddo_core
