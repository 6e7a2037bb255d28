// vddo's controller for a C++ loop (a ros2_control or libfranka callback, another simulator):
// the very code of vddo's compiled core (vddo/core/*.hpp) behind a small interface, made from
// the JSON that Python's vddo.load_controller(scenario).spec() writes (the robot's URDF, its
// locked joints and inertias, the typed specs of specs.hpp; vddo/control/spec_json.py).
//
//   auto c = vddo::Controller::from_file("panda.json");
//   Eigen::VectorXd tau(c.nv());
//   c.compute(q, v, tau);  // one control tick, every ΔT = c.dt()
//
// Build: CMake's find_package(vddo CONFIG) with vddo_DIR = vddo/core/cmake of the installed
// package (examples/cpp/CMakeLists.txt) gives the target vddo::controller, compiled against the
// pin wheel's Pinocchio. One object serves one loop: not safe to call from several threads.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <stdexcept>
#include <string>

namespace vddo {

// the law cannot be computed at this state (VDDO where ξ_ω = 0; vddo's IncomputableError): hold
// the previous torque, as vddo's simulator does
struct Incomputable : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// a spec vddo cannot read, a model that differs from the one it was written for, a state of the
// wrong size, or one the task snapshot refuses (a singular constraint Jacobian)
struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Controller {
 public:
  // from the JSON text; a relative URDF path is read from `base_dir`
  static Controller from_json(const std::string &text, const std::string &base_dir = ".");
  // from a JSON file (a relative URDF path is read from the file's folder)
  static Controller from_file(const std::string &path);

  Controller(Controller &&) noexcept;
  Controller &operator=(Controller &&) noexcept;
  ~Controller();

  // τ (nv) [N·m] at the measured (q (nq), v (nv)), as one control tick: a sampled controller's
  // memory (ZDA-VDDO's u_{k−1}) moves on; a continuous one is a function of the state. Nothing
  // is allocated. Throws Incomputable (tau left as it was) or Error.
  void compute(const Eigen::Ref<const Eigen::VectorXd> &q,
               const Eigen::Ref<const Eigen::VectorXd> &v, Eigen::Ref<Eigen::VectorXd> tau);
  // forget the memory (before a run)
  void reset();

  int nq() const;
  int nv() const;
  double dt() const;     // the control period ΔT [s] the controller was designed for
  bool sampled() const;  // zero-order hold once per ΔT (true), or continuous
  // the last call's task quantity by vddo's log name (x, x_dot, nu, V_x, s, s_dot, u, sigma,
  // xi, H, H_tilde); Error for a name this controller does not log
  Eigen::Map<const Eigen::VectorXd> quantity(const std::string &name) const;

 private:
  struct Impl;
  explicit Controller(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vddo
