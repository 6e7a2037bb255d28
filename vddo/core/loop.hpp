// The closed loop: Simulator.run for the built-in controllers on a Plant (vddo.sim.simulator,
// vddo.control, vddo.plant). The Python classes are the reference; vddo/sim/compiled.py decides
// when a run qualifies and builds this. Members by concept: loop.cpp (construction, the tick
// loop, the controller alone), plant_dynamics.hpp (the plant's acceleration and RK4 step),
// controllers.hpp (the task and per-joint controllers), constraint_law.hpp, energy_law.hpp.
#pragma once

#include <memory>

#include "phase_law.hpp"
#include "plant.hpp"
#include "rk4.hpp"
#include "snapshot.hpp"

namespace vddo_core {

// the log arrays ClosedLoop::run writes, per controller, by the schema's names
// (vddo/control/logs.py; exported as _core.LOG_NAMES and tested against it)
inline constexpr const char *TASK_LOGS[9] = {"x",     "x_dot", "nu",    "V_x", "s",
                                             "s_dot", "u",     "sigma", "xi"};
inline constexpr const char *JOINT_LOGS[4] = {"s", "s_dot", "u", "xi"};
inline constexpr const char *ENERGY_LOGS[6] = {"x", "x_dot", "nu", "V_x", "H", "H_tilde"};

// Simulator.run for TaskController(ConstraintPD, PhaseNullSpaceLaw or EnergyLaw) or
// JointPhaseController on a Plant with saturation, friction, external torques and holds.
class ClosedLoop {
 public:
  ClosedLoop(py::object ctrl_model, py::object plant_model, py::list terms, double cond_max,
             py::tuple coordinate, Eigen::Ref<const MatrixXd> Kx, Eigen::Ref<const MatrixXd> Dx,
             py::dict law, double sigma_min, double predict_dt, Eigen::Ref<const VectorXd> limit,
             bool clip, Eigen::Ref<const VectorXd> viscous, Eigen::Ref<const VectorXd> coulomb,
             double eps, bool friction, double dt, int substeps, int check_every, bool stop,
             bool vector_space, bool same_model, py::object joint, py::object energy,
             py::object interaction);

  void reset();

  // Ticks k0 … k1−1 of a run (the state at k0 is Q row k0, the torque held so far is `tau`):
  // writes Q, V rows k0+1 …, TAU and the logs rows k0 …, one step-doubling row per
  // check_every ticks. Returns (ticks done, status, incomputable ticks, message); status 0
  // ok, 1 stopped at an incomputable tick (its index = ticks done), 2 diverged, 3 the
  // snapshot failed (a singularity or a mass matrix: the Python path raises the precise
  // error when run from that state).
  std::tuple<int, int, int, std::string> run(
      int k0, int k1, py::array_t<double, py::array::c_style> Q,
      py::array_t<double, py::array::c_style> V, py::array_t<double, py::array::c_style> TAU,
      py::array_t<double, py::array::c_style> noise, py::dict logs,
      py::array_t<double, py::array::c_style> checks, py::array_t<double, py::array::c_style> tau0);

  // The controller alone: τ at (q, v) (TaskController.compute, prediction included) and its
  // memory committed, as one control tick of a real loop. Raises on an incomputable state.
  VectorXd control(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v);

 private:
  // the plant (plant_dynamics.hpp)
  void acc(const VectorXd &q, const VectorXd &v, const VectorXd &tau, VectorXd &a);
  void extras(const VectorXd &q, const VectorXd &v, VectorXd &tt);
  void begin_tick(double t, const VectorXd &q);
  void step(VectorXd &q, VectorXd &v, const VectorXd &tau, double h, bool model = false,
            bool first = false);
  // the controllers (controllers.hpp, constraint_law.hpp, energy_law.hpp)
  template <class Q, class V>
  int compute_joint(const Q &q, const V &v, VectorXd &tau, double **L, int k);
  template <class Q, class V>
  int compute(const Q &q_meas, const V &v_meas, VectorXd &tau, double **L, int k);
  bool compose(const Snapshot &ts, double tau_n, VectorXd &tau);
  void log_task(const Snapshot &lt, double **L, int k) const;
  template <class Q, class V>
  bool potential(Snapshot &ts, const Term &term, const Q &q, const V &v, double &U);
  template <class QM, class VM>
  int energy_law(Snapshot &ts, const QM &q_meas, const VM &v_meas, const VectorXd &q,
                 const VectorXd &v, bool predicted, VectorXd &tau, double **L, int k);

  py::object cm_obj_, pm_obj_;
  pin::Model &cm_, &pm_;
  pin::Data cd_, cd_meas_, pd_, md_;
  std::unique_ptr<Snapshot> snap_, meas_;
  Term coord_{}, coord_meas_{};
  PhaseLaw law_;
  MatrixXd Kx_, Dx_;
  double sigma_min_, predict_dt_;
  VectorXd limit_;
  bool clip_;
  VectorXd bv_, bc_;
  double eps_;
  bool friction_;
  double dt_;
  int substeps_, check_every_;
  bool stop_, vector_, same_model_;
  bool first_known_ = false;  // the snapshot is of this tick's plant state: its q̈ is known
  int n_ = 0, nq_ = 0, m_ = 0;
  bool has_memory_ = false, have_tau_prev_ = false, noisy_ = false;
  double u_prev_ = 0, u_now_ = 0;
  VectorXd tau_prev_, S_, Sd_, tt_;
  Rk4Stages rk4_;
  VectorXd a_first_, qk_, vk_, qc_, vc_, tt_first_, tau_x_, out_;
  VectorXd Sm_, Sdm_;
  // the plant's interaction schedule
  std::vector<External> ext_;
  std::vector<Hold> holds_;
  std::vector<int> holds_now_;
  VectorXd ext_now_, hdq_;
  bool has_ext_ = false, quiet_ = true;
  // the energy law
  bool energy_ = false, coupling_ = true, task_potential_ = false;
  double d_n_ = 0, H_d_ = 0, k_n_ = 0;
  Term pterm_{}, pterm_meas_{};
  VectorXd q_d_, dU_, prow_, prowd_;
  // the per-joint controller
  bool joint_mode_ = false;
  std::vector<PhaseLaw> jlaws_;
  std::vector<int> jiq_, jiv_, jfree_;
  double kp_ = 0, kd_ = 0, fce_ = 1;
  VectorXd q_hold_, fcv_, fcc_, ja_, jdq_;
  bool fc_ = false;
  std::vector<double> ju_prev_, ju_now_, jxi_;
};

}  // namespace vddo_core
