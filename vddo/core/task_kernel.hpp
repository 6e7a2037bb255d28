// TaskState's compiled backend (vddo.task.state): a Snapshot on the Python RobotState's own
// pinocchio.Model and pinocchio.Data, so the Python side sees the M, C, g, frame placements and
// Jacobians it would have computed itself; the NumPy path in state.py is its twin and its
// reference (tests/core/test_core.py).
#pragma once

#include "from_python.hpp"
#include "snapshot.hpp"

namespace vddo_core {

class TaskKernel {
 public:
  TaskKernel(py::object model, py::object data, py::list terms, double cond_max,
             py::array_t<double, py::array::c_style> ws, std::vector<int64_t> offsets)
      : model_obj_(model),
        data_obj_(data),
        ws_obj_(ws),
        model_(from_python<pin::Model>(model, "pinocchio.Model")),
        data_(from_python<pin::Data>(data, "pinocchio.Data")) {
    const int n = model_.nv, m = n - 1;
    if (n < 2) throw py::value_error("TaskKernel needs nv >= 2");
    if (static_cast<int>(offsets.size()) != NBLOCKS)
      throw py::value_error("TaskKernel: one offset per output block");
    const int64_t size[NBLOCKS] = {m, m, m * n, m * n, n, n, m * m, n * m, n, m};
    for (int k = 0; k < NBLOCKS; ++k)
      if (offsets[k] < 0 || offsets[k] + size[k] > ws.size())
        throw py::value_error("TaskKernel: workspace too small");
    double *w = ws.mutable_data();
    double *ptr[NBLOCKS];
    for (int k = 0; k < NBLOCKS; ++k) ptr[k] = w + offsets[k];
    snap_ = std::make_unique<Snapshot>(
        model_, data_, parse_terms(terms.cast<std::vector<TermSpec>>(), m, model_.nframes),
        cond_max);
    snap_->bind(ptr);
  }

  void check(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v) const {
    if (q.size() != model_.nq || v.size() != model_.nv)
      throw py::value_error("TaskKernel: q (nq) and v (nv) sizes");
  }

  void robot_update(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v) {
    check(q, v);
    snap_->robot(q, v);
  }

  // (status, Λ_n, ν, Γ_n) after writing the workspace (status: Snapshot::update)
  std::tuple<int, double, double, double> update(const Eigen::Ref<const VectorXd> &q,
                                                 const Eigen::Ref<const VectorXd> &v, bool robot) {
    check(q, v);
    const int status = snap_->update(q, v, robot);
    return {status, snap_->Ln, snap_->nu, snap_->Gn};
  }

 private:
  py::object model_obj_, data_obj_, ws_obj_;  // keep the referenced objects alive
  pin::Model &model_;
  pin::Data &data_;
  std::unique_ptr<Snapshot> snap_;
};

}  // namespace vddo_core
