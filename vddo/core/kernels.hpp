// The task snapshots alone, bound for the Python side: TaskKernel (task_kernel.hpp, the 1-D
// TaskState's compiled backend) and CoordinateKernel (the k-D task state, for the comparison
// with PhaseCoordinateState). Bound by bind_kernels (loop.hpp), defined in loop.cpp: the snapshots'
// code is compiled once, in the translation unit of the controllers that use it (compiling it in
// bindings.cpp too cost 36 s of the install and a third of that compiler's memory).
#pragma once

#include "coordinate_state.hpp"
#include "task_kernel.hpp"

namespace vddo_core {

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

void bind_kernels(py::module_ &mod) {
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
  py::class_<CoordinateKernel>(mod, "CoordinateKernel")
      .def(py::init<const py::object &, const PhaseCoordinateMapSpec &, double>(), py::arg("model"),
           py::arg("map"), py::arg("cond_max"))
      .def("update", &CoordinateKernel::update, py::arg("q"), py::arg("v"),
           "the k-D task state's quantities at (q, v) (a dict), None where it refuses the state");
}

}  // namespace vddo_core
