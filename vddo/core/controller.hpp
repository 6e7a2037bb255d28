// The controller interface of the closed loop (vddo.control.base.Controller): compute, commit,
// log, reset. The loop (loop.cpp) knows only this; the implementations are the task controller
// (task_controller.hpp) and the per-joint controller (joint_controller.hpp).
#pragma once

#include "common.hpp"

namespace vddo_core {

// the log arrays each controller writes, by the schema's names (vddo/control/logs.py; exported
// as _core.LOG_NAMES and tested against it): the task controller's state quantities, then its
// null-space law's
inline constexpr const char *TASK_STATE_LOGS[4] = {"x", "x_dot", "nu", "V_x"};
inline constexpr const char *PHASE_LOGS[5] = {"s", "s_dot", "u", "sigma", "xi"};
inline constexpr const char *ENERGY_LOGS[2] = {"H", "H_tilde"};
inline constexpr const char *JOINT_LOGS[4] = {"s", "s_dot", "u", "xi"};
// k phase coordinates (PhaseCoordinatesLaw: k each), and with a coupling (k, then p, p)
inline constexpr const char *COORDINATE_LOGS[5] = {"s", "s_dot", "u", "xi", "phase"};
inline constexpr const char *COUPLING_LOGS[3] = {"speed_factor", "phase_difference", "phase_error"};

// one log array: K rows of `width` values (`vector`: a row is an array even of one value)
struct LogColumn {
  const char *name;
  int width;
  bool vector;
};

// what an evaluation gave: τ; incomputable at this state (IncomputableError: τ kept, the tick
// counted); or refused (a snapshot refused the state: the Python loop says precisely why)
enum class Outcome { computed, incomputable, refused };

class Controller {
 public:
  virtual ~Controller() = default;
  // forget any memory (Controller.reset)
  virtual void reset() = 0;
  // τ (nv) [N·m] at the measured (q, v); tau is left as it was unless computed
  virtual Outcome compute(const VectorXd &q, const VectorXd &v, VectorXd &tau) = 0;
  // the tick's torque was accepted: update the memory (Controller.commit)
  virtual void commit() = 0;
  // row k of the log arrays L[] (log_columns' order) for the last computed tick; false where
  // a state the logs need was refused
  virtual bool log(double *const *L, int k) = 0;
  virtual std::vector<LogColumn> log_columns() const = 0;
  // zero-order hold (true) or evaluated at every RK4 stage (Controller.sampled)
  virtual bool sampled() const { return true; }
  // whether the last evaluation's model and state are the plant's own at that (q, v); then
  // forward gives the plant's q̈ = M⁻¹(τ − C v − g) from it without another pass (τ: all
  // that acts)
  virtual bool at_plant_state() const { return false; }
  virtual void forward(const VectorXd &v, const VectorXd &tau, VectorXd &a) {}
};

}  // namespace vddo_core
