// ClosedLoop: the tick loop (Simulator.run) on the controller interface and the plant. One of
// the two translation units (the other is bindings.cpp): with the task controllers and the task
// kernels' bindings (bind_kernels), which share the snapshots' code compiled here once. The
// per-joint controller, which shares nothing with them, is compiled in bindings.cpp
// (joint_loop.hpp), which balances the two compilers.
#include "loop.hpp"
#include "coordinates_controller.hpp"
#include "kernels.hpp"

namespace vddo_core {

ClosedLoop::ClosedLoop(const TaskControllerSpec &c, const PlantSpec &p, double dt, int substeps,
                       int check_every, bool stop, bool vector_space)
    : plant_(p.model, vector_space, &p),
      ctrl_(make_task_controller(c, plant_.model(), vector_space)),
      dt_(dt),
      substeps_(substeps),
      check_every_(check_every),
      stop_(stop) {
  check(dt, substeps, check_every);
}

void ClosedLoop::check(double dt, int substeps, int check_every) {
  if (!(dt > 0) || substeps < 1 || check_every < 1)
    throw py::value_error("ClosedLoop: dt > 0, substeps >= 1, check_every >= 1");
  const auto &m = plant_.model();
  const int n = m.nv;
  dv_.setZero(n), vs_.setZero(n), tau_s_.setZero(n), tau_sa_.setZero(n), tt_.setZero(n);
  reset();
}

void ClosedLoop::reset() {
  plant_.reset();
  ctrl_->reset();
}

std::vector<std::tuple<std::string, int, bool>> ClosedLoop::log_columns() const {
  std::vector<std::tuple<std::string, int, bool>> out;
  for (const LogColumn &c : ctrl_->log_columns()) out.emplace_back(c.name, c.width, c.vector);
  return out;
}

void ClosedLoop::advance(VectorXd &q, VectorXd &v, const VectorXd &tau_app, double h,
                         const VectorXd *a0) {
  if (ctrl_->sampled()) return plant_.step(q, v, tau_app, h, a0);
  // continuous: the controller at the stage's state (with the tick's velocity noise), the
  // actuators' output of it, and q̈ from the controller's own snapshot where it is the plant's
  plant_.step_with(
      q, v, h,
      [&](const VectorXd &qq, const VectorXd &vv, VectorXd &a) {
        vs_ = vv;
        if (noisy_) vs_ += dv_;
        if (stage_failed_ || ctrl_->compute(qq, vs_, tau_s_) != Outcome::computed) {
          stage_failed_ = true;  // the Python loop raises here: the run is handed back
          a.setZero();
          return;
        }
        plant_.saturate(tau_s_, tau_sa_);
        if (noisy_ || !ctrl_->at_plant_state()) return plant_.acc(qq, vv, tau_sa_, a);
        tt_ = tau_sa_;
        if (!plant_.quiet()) plant_.extras(qq, vv, tt_);
        ctrl_->forward(vv, tt_, a);
      },
      a0);
}

RunResult ClosedLoop::run(int k0, int k1, py::array_t<double, py::array::c_style> Q,
                          py::array_t<double, py::array::c_style> V,
                          py::array_t<double, py::array::c_style> TAU,
                          py::array_t<double, py::array::c_style> noise, py::dict logs,
                          py::array_t<double, py::array::c_style> checks,
                          py::array_t<double, py::array::c_style> tau0) {
  const int n = plant_.model().nv, nq = plant_.model().nq;
  auto need = [](const py::array &a, py::ssize_t rows, py::ssize_t cols, const std::string &what) {
    if (a.ndim() < 1 || a.shape(0) < rows || (cols > 0 && a.size() != a.shape(0) * cols))
      throw py::value_error("ClosedLoop.run: " + what + " shape");
  };
  if (k0 < 0 || k1 < k0) throw py::value_error("ClosedLoop.run: 0 <= k0 <= k1");
  need(Q, k1 + 1, nq, "Q");
  need(V, k1 + 1, n, "V");
  need(TAU, k1, n, "TAU");
  need(checks, (k1 + check_every_ - 1) / check_every_, 3, "checks");
  if (tau0.size() != n) throw py::value_error("ClosedLoop.run: tau0 size");
  noisy_ = noise.size() > 0;
  if (noisy_) need(noise, k1, n, "noise");
  std::vector<double *> L;
  for (const LogColumn &c : ctrl_->log_columns()) {
    auto a = logs[c.name].cast<py::array_t<double, py::array::c_style>>();
    need(a, k1, c.width, c.name);
    L.push_back(a.mutable_data());
  }
  double *Qp = Q.mutable_data(), *Vp = V.mutable_data(), *Tp = TAU.mutable_data();
  double *Cp = checks.mutable_data();
  const double *Np = noisy_ ? noise.data() : nullptr;
  auto row = [](double *p, int k, int w) { return VecMap(p + static_cast<size_t>(k) * w, w); };
  VectorXd tau = Eigen::Map<const VectorXd>(tau0.data(), n);
  RunResult res;
  int k = k0;
  {
    py::gil_scoped_release nogil;
    VectorXd q = row(Qp, k0, nq), v = row(Vp, k0, n);
    VectorXd vm(n), tau_app(n), tt(n), a_first(n), qk, vk, q2, v2, dq(n);
    stage_failed_ = false;
    for (; k < k1; ++k) {
      const double t = k * dt_;
      plant_.begin_tick(t, q);
      if (noisy_) dv_ = Eigen::Map<const VectorXd>(Np + static_cast<size_t>(k) * n, n);
      vm = v;
      if (noisy_) vm += dv_;
      const Outcome c = ctrl_->compute(q, vm, tau);
      if (c == Outcome::refused) {
        res.status = RunStatus::refused;
        break;
      }
      if (c == Outcome::incomputable) {  // the previous torque is held
        ++res.incomputable;
        if (stop_) {
          res.status = RunStatus::stopped;
          break;
        }
      } else {
        ctrl_->commit();
        if (!ctrl_->log(L.data(), k)) {
          res.status = RunStatus::refused;
          break;
        }
      }
      row(Tp, k, n) = tau;
      if (!tau.allFinite()) {
        res.status = RunStatus::torque_not_finite;
        break;
      }
      plant_.saturate(tau, tau_app);
      // the first RK4 stage is at the tick's state: where the controller's snapshot is of
      // that very state and model, its M, C, g give q̈ without another pass (same numbers to
      // round-off as aba); a continuous controller's first stage is the tick's torque
      const bool known = !noisy_ && ctrl_->at_plant_state();
      if (known) {
        tt = tau_app;
        if (!plant_.quiet()) plant_.extras(q, v, tt);
        ctrl_->forward(v, tt, a_first);
      } else if (!ctrl_->sampled()) {
        plant_.acc(q, v, tau_app, a_first);
      }
      const VectorXd *a0 = known || !ctrl_->sampled() ? &a_first : nullptr;
      const bool check = k % check_every_ == 0;
      if (check) qk = q, vk = v;  // the tick's start, for step doubling
      const double h = dt_ / substeps_;
      for (int s = 0; s < substeps_; ++s) advance(q, v, tau_app, h, s == 0 ? a0 : nullptr);
      if (check) {  // step doubling: the same tick at h/2
        q2 = qk, v2 = vk;
        for (int s = 0; s < 2 * substeps_; ++s)
          advance(q2, v2, tau_app, 0.5 * h, s == 0 ? a0 : nullptr);
        if (plant_.vector_space())
          dq = q - q2;
        else
          pin::difference(plant_.model(), q2, q, dq);
        double *r = Cp + 3 * static_cast<size_t>(k / check_every_);
        r[0] = t, r[1] = dq.cwiseAbs().maxCoeff(), r[2] = (v - v2).cwiseAbs().maxCoeff();
      }
      if (stage_failed_) {
        res.status = RunStatus::refused;
        break;
      }
      row(Qp, k + 1, nq) = q, row(Vp, k + 1, n) = v;
      if (!(v.cwiseAbs().maxCoeff() < 1e6 && q.allFinite())) {  // NaN fails the comparison
        res.status = RunStatus::diverged;
        break;
      }
    }
  }
  res.ticks = k - k0;
  return res;
}

std::unique_ptr<Controller> make_controller(const TaskControllerSpec &s, bool vector_space) {
  return make_task_controller(s, *need_model(s.model), vector_space);
}

VectorXd ClosedLoop::control(const Eigen::Ref<const VectorXd> &q,
                             const Eigen::Ref<const VectorXd> &v) {
  const auto &m = plant_.model();
  if (q.size() != m.nq || v.size() != m.nv) throw py::value_error("ClosedLoop.control: sizes");
  VectorXd tau = VectorXd::Zero(m.nv);
  const Outcome c = ctrl_->compute(q, v, tau);
  if (c == Outcome::incomputable) throw std::domain_error("the law is incomputable at this state");
  if (c == Outcome::refused) throw std::domain_error("the task snapshot failed at this state");
  ctrl_->commit();
  return tau;
}

}  // namespace vddo_core
