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
// Rk4's aba, the task kernel) and loop.cpp (the tick loop and the controllers).
#include <iterator>

#include "compiled_controller.hpp"
#include "coordinate_state.hpp"
#include "floor.hpp"
#include "loop.hpp"
#include "phase_batch.hpp"
#include "plant_dynamics.hpp"
#include "rk4.hpp"
#include "spec_bindings.hpp"
#include "task_kernel.hpp"

using namespace vddo_core;

// the k-D task state alone (coordinate_state.hpp) on its own data, for the comparison with
// PhaseCoordinateState at random states (tests/task/test_coordinate_state.py)
struct CoordinateKernel {
  ModelPtr model;
  pin::Data data;
  CoordinateState state;
  CoordinateKernel(const py::object &m, const PhaseCoordinateMapSpec &s, double cond_max)
      : model(model_ptr(m)),
        data(*model),
        state(*model, data,
              parse_terms(s.terms, model->nv - int(s.coordinates.size()), model->nframes),
              s.coordinates, cond_max) {}

  // the state's quantities by PhaseCoordinateState's names (Z as k × n), None where refused
  py::object update(const VectorXd &q, const VectorXd &v) {
    if (q.size() != model->nq || v.size() != model->nv) throw py::value_error("q, v sizes");
    if (!state.update(q, v)) return py::none();
    const CoordinateState &t = state;
    py::dict d;
    d["x"] = t.x, d["xd"] = t.xd, d["J"] = t.J, d["Jd"] = t.Jd, d["s"] = t.s;
    d["s_dot"] = t.s_dot, d["S"] = t.S, d["Sd"] = t.Sd;
    d["Z"] = MatrixXd(t.Zt.transpose()), d["Zd"] = MatrixXd(t.Zdt.transpose());
    d["Lambda_n"] = t.Ln, d["N"] = t.N, d["nu"] = t.nu, d["Gamma_xn"] = t.Gxn;
    d["Gamma_n"] = t.Gn, d["JpTg"] = t.JpTg, d["xLx"] = t.xLx;
    d["coordinates_ok"] = t.coordinates_ok, d["cond"] = t.cond;
    return d;
  }
};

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
  py::class_<TaskKernel>(mod, "TaskKernel")
      .def(py::init<py::object, py::object, py::list, double,
                    py::array_t<double, py::array::c_style>, std::vector<int64_t>>(),
           py::arg("model"), py::arg("data"), py::arg("terms"), py::arg("cond_max"),
           py::arg("workspace"), py::arg("offsets"))
      .def("robot_update", &TaskKernel::robot_update, py::arg("q"), py::arg("v"))
      .def(
          "update",
          [](TaskKernel &k, const Eigen::Ref<const VectorXd> &q,
             const Eigen::Ref<const VectorXd> &v, bool robot) {
            auto [status, Ln, nu, Gn] = k.update(q, v, robot);
            return std::make_tuple(static_cast<SnapshotStatus>(status), Ln, nu, Gn);
          },
          py::arg("q"), py::arg("v"), py::arg("robot") = true,
          "(SnapshotStatus, Lambda_n, nu, Gamma_n) after writing the workspace; see the source");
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
  py::class_<CoordinateKernel>(mod, "CoordinateKernel")
      .def(py::init<const py::object &, const PhaseCoordinateMapSpec &, double>(), py::arg("model"),
           py::arg("map"), py::arg("cond_max"))
      .def("update", &CoordinateKernel::update, py::arg("q"), py::arg("v"),
           "the k-D task state's quantities at (q, v) (a dict), None where it refuses the state");
  bind_compiled_controller(mod);
  mod.def("phase_batch", &phase_batch, py::arg("ci"), py::arg("cf"), py::arg("th"), py::arg("om"),
          py::arg("u_prev"), py::arg("TH"), py::arg("OM"), py::arg("U"), py::arg("inc"),
          py::arg("K"), py::arg("dt"), py::arg("c2"), py::arg("I"), py::arg("I_hat"),
          "the letter's exact-step batch; see the source");
  mod.def("floor_tick", &floor_tick, py::arg("model"), py::arg("Q"), py::arg("V"), py::arg("TAU"),
          py::arg("frames"), py::arg("reps"), py::arg("rounds") = 5,
          "seconds per tick of the bare Pinocchio work of a tick (floor.hpp)");
  py::class_<Rk4>(mod, "Rk4")
      .def(py::init([](const py::object &m) { return std::make_unique<Rk4>(model_ptr(m)); }),
           py::arg("model"))
      .def("step", &Rk4::step, py::arg("q"), py::arg("v"), py::arg("tau"), py::arg("h"),
           "(q, v) after one RK4 step of length h [s] under the held tau (nv) [N·m]");
}
