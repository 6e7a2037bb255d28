// vddo's compiled core, on Pinocchio's and Eigen's own C++ API, bound with pybind11: the Python
// module vddo.core._core. The typed seam (specs.hpp, bound in spec_bindings.hpp: what each
// built-in Python class's core_spec() answers) and four parts, each the twin of a Python
// reference:
//
// TaskKernel (task_kernel.hpp): one control tick's task snapshot (vddo.task.state) on the very
// pinocchio.Model / pinocchio.Data of a Python RobotState, written into the TaskState's workspace.
// Rk4 (rk4.hpp): one RK4 step of the free forward dynamics (vddo.dynamics.rk4.rk4_step under a
// held torque).
// ClosedLoop (loop.hpp): Simulator.run for the built-in controllers (controller.hpp) and plant.
// phase_batch (phase_batch.hpp): the exact-step branch of vddo.sim.simulate_phase_batch.
//
// Layout (docs/architecture.md): one header per concept mirroring the Python layers, two
// translation units compiled in parallel (setup.py): this one (the bindings, the plant's and
// Rk4's aba) and loop.cpp (the tick loop, the controllers and the task kernels' bindings, which
// share the snapshots' code compiled there).
#include <iterator>

#include "compiled_controller.hpp"
#include "floor.hpp"
#include "joint_loop.hpp"
#include "loop.hpp"
#include "phase_batch.hpp"
#include "plant_dynamics.hpp"
#include "rk4.hpp"
#include "spec_bindings.hpp"

using namespace vddo_core;

PYBIND11_MODULE(_core, mod) {
  mod.doc() = "vddo's compiled core on Pinocchio's C++ API (see vddo/core/bindings.cpp)";
  mod.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  bind_specs(mod);
  // the names of the log arrays ClosedLoop.run fills, per controller (tested against the schema)
  auto names = [](std::vector<const char *> a) {
    py::tuple t(a.size());
    for (size_t i = 0; i < a.size(); ++i) t[i] = py::str(a[i]);
    return t;
  };
  const std::vector<const char *> state(std::begin(TASK_STATE_LOGS), std::end(TASK_STATE_LOGS));
  auto task = state, energy = state;
  task.insert(task.end(), std::begin(PHASE_LOGS), std::end(PHASE_LOGS));
  energy.insert(energy.end(), std::begin(ENERGY_LOGS), std::end(ENERGY_LOGS));
  py::dict log_names;
  log_names["task"] = names(task);
  log_names["energy"] = names(energy);
  log_names["joint"] = names({std::begin(JOINT_LOGS), std::end(JOINT_LOGS)});
  auto coords = state;  // k phase coordinates with a coupling (without one: all but its three)
  coords.insert(coords.end(), std::begin(COORDINATE_LOGS), std::end(COORDINATE_LOGS));
  coords.insert(coords.end(), std::begin(COUPLING_LOGS), std::end(COUPLING_LOGS));
  log_names["coordinates"] = names(coords);
  mod.attr("LOG_NAMES") = log_names;
  bind_kernels(mod);
  py::class_<ClosedLoop>(mod, "ClosedLoop")
      .def(py::init<const TaskControllerSpec &, const PlantSpec &, double, int, int, bool, bool>(),
           py::arg("controller"), py::arg("plant"), py::arg("dt"), py::arg("substeps"),
           py::arg("check_every"), py::arg("stop"), py::arg("vector_space"))
      .def(py::init<const JointControllerSpec &, const PlantSpec &, double, int, int, bool, bool>(),
           py::arg("controller"), py::arg("plant"), py::arg("dt"), py::arg("substeps"),
           py::arg("check_every"), py::arg("stop"), py::arg("vector_space"))
      .def("reset", &ClosedLoop::reset)
      .def("run", &ClosedLoop::run, py::arg("k0"), py::arg("k1"), py::arg("Q"), py::arg("V"),
           py::arg("TAU"), py::arg("noise"), py::arg("logs"), py::arg("checks"), py::arg("tau0"),
           "ticks k0 … k1−1 of a run (a RunResult); see the source")
      .def("control", &ClosedLoop::control, py::arg("q"), py::arg("v"),
           "the controller alone: τ (nv) [N·m] at (q, v), its memory committed")
      .def("log_columns", &ClosedLoop::log_columns,
           "(name, width, vector) of each log array run fills, in its order");
  bind_compiled_controller(mod);
  mod.def("phase_batch", &phase_batch, py::arg("ci"), py::arg("cf"), py::arg("th"), py::arg("om"),
          py::arg("u_prev"), py::arg("TH"), py::arg("OM"), py::arg("U"), py::arg("inc"),
          py::arg("K"), py::arg("dt"), py::arg("c2"), py::arg("I"), py::arg("I_hat"),
          "the letter's exact-step batch; see the source");
  mod.def("floor_tick", &floor_tick, py::arg("model"), py::arg("Q"), py::arg("V"), py::arg("TAU"),
          py::arg("frames"), py::arg("reps"), py::arg("rounds") = 5, py::arg("loop_calls") = false,
          "seconds per tick of the bare Pinocchio work of a tick (floor.hpp)");
  py::class_<Rk4>(mod, "Rk4")
      .def(py::init([](const py::object &m) { return std::make_unique<Rk4>(model_ptr(m)); }),
           py::arg("model"))
      .def("step", &Rk4::step, py::arg("q"), py::arg("v"), py::arg("tau"), py::arg("h"),
           "(q, v) after one RK4 step of length h [s] under the held tau (nv) [N·m]");
}
