// The controller alone, for a loop of the user's (vddo.load_controller, vddo/control/deployed.py):
// compute(q, v) is one control tick (compute, then commit: a sampled controller's memory moves
// on; a continuous one is a function of the state), with the GIL released and nothing allocated
// per call: τ and the task quantities of the call (the log arrays of controller.hpp, by the
// schema's names) are written into numpy arrays made once, which Python reads as read-only views.
#pragma once

#include "from_python.hpp"
#include "loop.hpp"

namespace vddo_core {

// a tick the law could not compute (IncomputableError on the Python side), or a state the task
// snapshot refused (the Python twin names why)
struct IncomputableTick : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct RefusedState : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class ControllerCore {
 public:
  ControllerCore(std::unique_ptr<Controller> c, const pin::Model &m)
      : ctrl_(std::move(c)), nq_(m.nq), nv_(m.nv) {
    work_.setZero(nv_);
    tau_ = py::array_t<double>(nv_);
    tau_ptr_ = tau_.mutable_data();
    std::fill_n(tau_ptr_, nv_, 0.0);
    for (const LogColumn &c : ctrl_->log_columns()) {
      std::vector<py::ssize_t> shape;
      if (c.vector) shape.push_back(c.width);
      py::array_t<double> a(shape);
      std::fill_n(a.mutable_data(), c.width, NAN);
      L_.push_back(a.mutable_data());
      views_[c.name] = a;
    }
    for (auto item : views_) item.second.attr("setflags")(py::arg("write") = false);
    tau_.attr("setflags")(py::arg("write") = false);
    ctrl_->reset();
  }

  // τ (nv) [N·m] at (q, v) into the controller's own array (returned: the same array each call)
  const py::array_t<double> &compute(const Eigen::Ref<const VectorXd> &q,
                                     const Eigen::Ref<const VectorXd> &v) {
    tick(q, v);
    return tau_;
  }

  // the same into `out` (nv, float64, writeable); the controller's array holds it too
  void compute_into(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v,
                    Eigen::Ref<VectorXd> out) {
    if (out.size() != nv_) throw std::invalid_argument("compute: out has nv entries");
    tick(q, v);
    out = work_;
  }

  void reset() { ctrl_->reset(); }
  bool sampled() const { return ctrl_->sampled(); }
  // the read-only views of the last call's τ and task quantities
  const py::array_t<double> &tau() const { return tau_; }
  const py::dict &quantities() const { return views_; }

 private:
  void tick(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v) {
    if (q.size() != nq_ || v.size() != nv_)
      throw std::invalid_argument("compute: q has nq = " + std::to_string(nq_) +
                                  " entries and v nv = " + std::to_string(nv_));
    Outcome o;
    bool logged = true;
    {
      py::gil_scoped_release nogil;
      q_ = q, v_ = v;
      o = ctrl_->compute(q_, v_, work_);
      if (o == Outcome::computed) {
        ctrl_->commit();
        logged = ctrl_->log(L_.data(), 0);
        Eigen::Map<VectorXd>(tau_ptr_, nv_) = work_;
      }
    }
    if (o == Outcome::incomputable) throw IncomputableTick("the law is incomputable here");
    if (o == Outcome::refused || !logged) throw RefusedState("the task snapshot refused it");
  }

  std::unique_ptr<Controller> ctrl_;
  int nq_, nv_;
  VectorXd q_, v_, work_;
  py::array_t<double> tau_;
  double *tau_ptr_ = nullptr;
  py::dict views_;
  std::vector<double *> L_;
};

inline void bind_compiled_controller(py::module_ &mod) {
  py::register_exception<IncomputableTick>(mod, "IncomputableTick");
  py::register_exception<RefusedState>(mod, "RefusedState");
  py::class_<ControllerCore>(mod, "ControllerCore")
      .def(py::init([](const TaskControllerSpec &s, bool vector_space) {
             return std::make_unique<ControllerCore>(make_controller(s, vector_space),
                                                     *need_model(s.model));
           }),
           py::arg("spec"), py::arg("vector_space"))
      .def(py::init([](const JointControllerSpec &s) {
             return std::make_unique<ControllerCore>(make_controller(s), *need_model(s.model));
           }),
           py::arg("spec"))
      .def("compute", &ControllerCore::compute, py::arg("q"), py::arg("v"),
           "τ at (q, v) as one tick: the controller's read-only array, the same every call")
      .def("compute_into", &ControllerCore::compute_into, py::arg("q"), py::arg("v"),
           py::arg("out"), "the same, written into out")
      .def("reset", &ControllerCore::reset)
      .def_property_readonly("sampled", &ControllerCore::sampled)
      .def_property_readonly("tau", &ControllerCore::tau)
      .def_property_readonly("quantities", &ControllerCore::quantities);
}

}  // namespace vddo_core
