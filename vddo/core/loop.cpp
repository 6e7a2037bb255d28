// ClosedLoop: construction from the Python side's specs, the tick loop (Simulator.run) and the
// controller alone. One of the two translation units (the other is bindings.cpp): with the
// controllers, which instantiate Pinocchio's crba, Coriolis matrix, gravity and nonlinear
// effects on the loop's own vectors.
#include "loop.hpp"
#include "controllers.hpp"
#include "from_python.hpp"

namespace vddo_core {

ClosedLoop::ClosedLoop(py::object ctrl_model, py::object plant_model, py::list terms,
                       double cond_max, py::tuple coordinate, Eigen::Ref<const MatrixXd> Kx,
                       Eigen::Ref<const MatrixXd> Dx, py::dict law, double sigma_min,
                       double predict_dt, Eigen::Ref<const VectorXd> limit, bool clip,
                       Eigen::Ref<const VectorXd> viscous, Eigen::Ref<const VectorXd> coulomb,
                       double eps, bool friction, double dt, int substeps, int check_every,
                       bool stop, bool vector_space, bool same_model, py::object joint,
                       py::object energy, py::object interaction)
    : cm_obj_(ctrl_model),
      pm_obj_(plant_model),
      cm_(from_python<pin::Model>(ctrl_model, "pinocchio.Model")),
      pm_(from_python<pin::Model>(plant_model, "pinocchio.Model")),
      cd_(cm_),
      cd_meas_(cm_),
      pd_(pm_),
      md_(cm_),
      Kx_(Kx),
      Dx_(Dx),
      sigma_min_(sigma_min),
      predict_dt_(predict_dt),
      limit_(limit),
      clip_(clip),
      bv_(viscous),
      bc_(coulomb),
      eps_(eps),
      friction_(friction),
      dt_(dt),
      substeps_(substeps),
      check_every_(check_every),
      stop_(stop),
      vector_(vector_space),
      same_model_(same_model) {
  n_ = pm_.nv;
  nq_ = pm_.nq;
  m_ = n_ - 1;
  if (cm_.nv != n_ || cm_.nq != nq_) throw py::value_error("ClosedLoop: models differ in size");
  rk4_.resize(nq_, n_);
  a_first_.setZero(n_);
  tau_prev_.setZero(n_);
  hdq_.setZero(n_);
  quiet_ = !friction_;
  if (!interaction.is_none()) {  // Plant's external torques and holds
    auto id = interaction.cast<py::dict>();
    for (auto e : id["external"].cast<py::list>()) {
      auto t = e.cast<py::tuple>();
      ext_.push_back({t[0].cast<double>(), t[1].cast<double>(), t[2].cast<VectorXd>()});
      if (ext_.back().tau.size() != n_) throw py::value_error("ClosedLoop: external torque size");
    }
    for (auto e : id["holds"].cast<py::list>()) {
      auto t = e.cast<py::tuple>();
      Hold h;
      h.t0 = t[0].cast<double>();
      h.t1 = t[1].cast<double>();
      h.sel = t[2].cast<std::vector<int>>();
      h.omega = t[3].cast<double>();
      for (int j : h.sel)
        if (j < 0 || j >= n_) throw py::value_error("ClosedLoop: hold joint index");
      holds_.push_back(h);
    }
  }
  if (!joint.is_none()) {  // the per-joint computed-torque controller (JointPhaseController)
    joint_mode_ = true;
    auto jd = joint.cast<py::dict>();
    for (auto item : jd["laws"].cast<py::list>())
      jlaws_.push_back(parse_law(item.cast<py::dict>()));
    jiq_ = jd["iq"].cast<std::vector<int>>();
    jiv_ = jd["iv"].cast<std::vector<int>>();
    jfree_ = jd["free"].cast<std::vector<int>>();
    kp_ = jd["kp"].cast<double>();
    kd_ = jd["kd"].cast<double>();
    q_hold_ = jd["q_hold"].cast<VectorXd>();
    fc_ = jd["fc"].cast<bool>();
    fcv_ = jd["fc_viscous"].cast<VectorXd>();
    fcc_ = jd["fc_coulomb"].cast<VectorXd>();
    fce_ = jd["fc_eps"].cast<double>();
    const int kk = static_cast<int>(jlaws_.size());
    if (static_cast<int>(jiq_.size()) != kk || static_cast<int>(jiv_.size()) != kk ||
        q_hold_.size() != nq_ || (fc_ && (fcv_.size() != n_ || fcc_.size() != n_)))
      throw py::value_error("ClosedLoop: joint controller spec");
    for (int i = 0; i < kk; ++i)
      if (jiq_[i] < 0 || jiq_[i] >= nq_ || jiv_[i] < 0 || jiv_[i] >= n_)
        throw py::value_error("ClosedLoop: joint index");
    for (int f : jfree_)
      if (f < 0 || f >= n_) throw py::value_error("ClosedLoop: free joint index");
    ju_prev_.assign(kk, 0.0);
    ju_now_.assign(kk, 0.0);
    jxi_.assign(kk, 0.0);
    ja_.setZero(n_);
    jdq_.setZero(n_);
    reset();
    return;
  }
  auto ts = parse_terms(terms, m_, cm_.nframes);
  snap_ = std::make_unique<Snapshot>(cm_, cd_, ts, cond_max, false);
  snap_->own();
  meas_ = std::make_unique<Snapshot>(cm_, cd_meas_, ts, cond_max, false);
  meas_->own();
  coord_ = parse_term(coordinate, 1, cm_.nframes);
  coord_meas_ = coord_;
  if (coord_.kind >= 2) {
    coord_.frame = snap_->slot(coord_.frame);
    coord_meas_.frame = meas_->slot(coord_meas_.frame);
  }
  law_ = parse_law(law);
  has_memory_ = law_.law == 0;
  if (!energy.is_none()) {  // EnergyLaw (G24 + G29) with a joint or task potential
    energy_ = true;
    has_memory_ = false;
    auto ed = energy.cast<py::dict>();
    d_n_ = ed["d_n"].cast<double>();
    H_d_ = ed["H_d"].cast<double>();
    coupling_ = ed["coupling"].cast<bool>();
    k_n_ = ed["k_n"].cast<double>();
    task_potential_ = ed["potential"].cast<std::string>() == "task";
    if (task_potential_) {
      pterm_ = parse_term(ed["term"], 1, cm_.nframes);
      pterm_meas_ = pterm_;
      if (pterm_.kind >= 2) {
        pterm_.frame = snap_->slot(pterm_.frame);
        pterm_meas_.frame = meas_->slot(pterm_meas_.frame);
      }
    } else {
      q_d_ = ed["q_d"].cast<VectorXd>();
      if (q_d_.size() != nq_) throw py::value_error("ClosedLoop: q_d size");
    }
    dU_.setZero(n_);
    prow_.setZero(n_);
    prowd_.setZero(n_);
  }
  S_.setZero(n_);
  Sd_.setZero(n_);
  Sm_.setZero(n_);
  Sdm_.setZero(n_);
  reset();
}

void ClosedLoop::reset() {
  for (Hold &h : holds_) h.anchored = false;
  for (size_t i = 0; i < jlaws_.size(); ++i) ju_prev_[i] = jlaws_[i].u0;
  u_prev_ = law_.u0;
  have_tau_prev_ = false;
  tau_prev_.setZero(n_);
}

std::tuple<int, int, int, std::string> ClosedLoop::run(
    int k0, int k1, py::array_t<double, py::array::c_style> Q,
    py::array_t<double, py::array::c_style> V, py::array_t<double, py::array::c_style> TAU,
    py::array_t<double, py::array::c_style> noise, py::dict logs,
    py::array_t<double, py::array::c_style> checks, py::array_t<double, py::array::c_style> tau0) {
  const int n = n_, m = m_, nq = nq_;
  auto need = [](const py::array &a, py::ssize_t rows, py::ssize_t cols, const char *what) {
    if (a.ndim() < 1 || a.shape(0) < rows || (cols > 0 && a.size() != a.shape(0) * cols))
      throw py::value_error(std::string("ClosedLoop.run: ") + what + " shape");
  };
  need(Q, k1 + 1, nq, "Q");
  need(V, k1 + 1, n, "V");
  need(TAU, k1, n, "TAU");
  need(checks, (k1 + check_every_ - 1) / check_every_, 3, "checks");
  if (tau0.size() != n) throw py::value_error("ClosedLoop.run: tau0 size");
  const bool noisy = noise.size() > 0;
  noisy_ = noisy;
  if (noisy) need(noise, k1, n, "noise");
  double *L[9];
  const char *const *names = TASK_LOGS, *const *jnames = JOINT_LOGS, *const *enames = ENERGY_LOGS;
  const int kk = static_cast<int>(jlaws_.size());
  const int widths[9] = {m, m, 1, 1, 1, 1, 1, 1, 1};
  const int nl = joint_mode_ ? 4 : energy_ ? 6 : 9;
  for (int j = 0; j < nl; ++j) {
    if (energy_) {
      auto a = logs[enames[j]].cast<py::array_t<double, py::array::c_style>>();
      need(a, k1, widths[j], enames[j]);
      L[j] = a.mutable_data();
      continue;
    }
    if (joint_mode_) {
      auto a = logs[jnames[j]].cast<py::array_t<double, py::array::c_style>>();
      need(a, k1, kk, jnames[j]);
      L[j] = a.mutable_data();
      continue;
    }
    auto a = logs[names[j]].cast<py::array_t<double, py::array::c_style>>();
    need(a, k1, widths[j], names[j]);
    L[j] = a.mutable_data();
  }
  double *Qp = Q.mutable_data(), *Vp = V.mutable_data(), *Tp = TAU.mutable_data();
  double *Cp = checks.mutable_data();
  const double *Np = noisy ? noise.data() : nullptr;
  VectorXd tau = Eigen::Map<const VectorXd>(tau0.data(), n);
  int k = k0, status = 0, incomp = 0;
  std::string msg;
  {
    py::gil_scoped_release nogil;
    VectorXd q = Eigen::Map<VectorXd>(Qp + static_cast<size_t>(k0) * nq, nq);
    VectorXd v = Eigen::Map<VectorXd>(Vp + static_cast<size_t>(k0) * n, n);
    VectorXd vm(n), tau_app(n), q2, v2;
    for (; k < k1; ++k) {
      const double t = k * dt_;
      begin_tick(t, q);
      vm = v;
      if (noisy) vm += Eigen::Map<const VectorXd>(Np + static_cast<size_t>(k) * n, n);
      const int c = compute(q, vm, tau, L, k);
      if (c == 1) {  // incomputable
        ++incomp;
        if (stop_) {
          status = 1;
          break;
        }
      } else if (c == 2) {
        status = 3;
        msg = "the task snapshot failed";
        break;
      } else if (joint_mode_) {
        for (int i = 0; i < kk; ++i)
          if (jlaws_[i].law == 0) ju_prev_[i] = ju_now_[i];
      } else if (has_memory_) {
        u_prev_ = u_now_;
      }
      Eigen::Map<VectorXd>(Tp + static_cast<size_t>(k) * n, n) = tau;
      if (!tau.allFinite()) {
        status = 2;
        msg = "non-finite torque";
        break;
      }
      tau_app = clip_ ? tau.cwiseMax(-limit_).cwiseMin(limit_) : tau;
      const bool check = k % check_every_ == 0;
      if (check) qk_ = q, vk_ = v;  // the tick's start, for step doubling
      const double h = dt_ / substeps_;
      // the first RK4 stage is at the tick's state: where the controller's snapshot is of
      // that very state and model, its M, C, g give q̈ without another pass (same numbers to
      // round-off as aba)
      const bool known = first_known_ && c != 2;
      if (known) {
        tt_first_ = tau_app;
        if (!quiet_) extras(q, v, tt_first_);
        snap_->forward(v, tt_first_, a_first_);
      }
      for (int s = 0; s < substeps_; ++s) step(q, v, tau_app, h, false, known && s == 0);
      if (check) {  // step doubling: the same tick at h/2
        q2 = qk_;
        v2 = vk_;
        for (int s = 0; s < 2 * substeps_; ++s)
          step(q2, v2, tau_app, 0.5 * h, false, known && s == 0);
        VectorXd dq(n);
        if (vector_)
          dq = q - q2;
        else
          pin::difference(pm_, q2, q, dq);
        double *row = Cp + 3 * static_cast<size_t>(k / check_every_);
        row[0] = t;
        row[1] = dq.cwiseAbs().maxCoeff();
        row[2] = (v - v2).cwiseAbs().maxCoeff();
      }
      if (!(v.cwiseAbs().maxCoeff() < 1e6 && q.allFinite())) {
        status = 2;
        msg = "the state diverged";
        ++k;
        Eigen::Map<VectorXd>(Qp + static_cast<size_t>(k) * nq, nq) = q;
        Eigen::Map<VectorXd>(Vp + static_cast<size_t>(k) * n, n) = v;
        --k;
        break;
      }
      Eigen::Map<VectorXd>(Qp + static_cast<size_t>(k + 1) * nq, nq) = q;
      Eigen::Map<VectorXd>(Vp + static_cast<size_t>(k + 1) * n, n) = v;
    }
  }
  return {k - k0, status, incomp, msg};
}

VectorXd ClosedLoop::control(const Eigen::Ref<const VectorXd> &q,
                             const Eigen::Ref<const VectorXd> &v) {
  if (q.size() != nq_ || v.size() != n_) throw py::value_error("ClosedLoop.control: sizes");
  VectorXd tau = tau_prev_;
  const int c = compute(q, v, tau, nullptr, 0);
  if (c == 1) throw std::domain_error("the law is incomputable at this state");
  if (c == 2) throw std::domain_error("the task snapshot failed at this state");
  if (joint_mode_) {
    for (size_t i = 0; i < jlaws_.size(); ++i)
      if (jlaws_[i].law == 0) ju_prev_[i] = ju_now_[i];
  } else if (has_memory_) {
    u_prev_ = u_now_;
  }
  return tau;
}

}  // namespace vddo_core
