// vddo's compiled core, on Pinocchio's and Eigen's own C++ API (bound with pybind11).
//
// TaskKernel: one control tick's task snapshot. It runs Pinocchio's algorithms on the very
// pinocchio.Model / pinocchio.Data objects of a Python RobotState (taken by reference through
// boost::python, which Pinocchio's bindings are made of), so the Python side sees M, C, g,
// the frame placements and Jacobians it would have computed itself; then the built-in
// constraint rows and the null-space quantities of vddo.task.state (module docstring there),
// written into the Python TaskState's workspace. The NumPy path in state.py is its twin and its
// reference (tests/test_core.py).
//
// Rk4: one RK4 step of the free forward dynamics (pinocchio::aba, stages composed with
// pinocchio::integrate), the twin of vddo.dynamics.rk4.rk4_step under a held torque.

#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/SVD>

#include <boost/python.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace py = pybind11;
namespace bp = boost::python;
namespace pin = pinocchio;

using Eigen::Dynamic;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMat = Eigen::Matrix<double, Dynamic, Dynamic, Eigen::RowMajor>;
using RowMap = Eigen::Map<RowMat>;
using VecMap = Eigen::Map<VectorXd>;
using Matrix6x = pin::Data::Matrix6x;

namespace {

constexpr double RHO_MIN = 1e-12;  // vddo.task.terms.RHO_MIN

template <class T>
T &from_python(const py::object &o, const char *what) {
  bp::object b(bp::handle<>(bp::borrowed(o.ptr())));
  bp::extract<T &> ex(b);
  if (!ex.check()) throw py::type_error(std::string("expected a ") + what);
  return ex();
}

// the output blocks of the TaskState workspace, in vddo.task.state._BLOCKS order
enum Block { B_X, B_XD, B_J, B_JD, B_Z, B_ZD, B_LX, B_JPM, B_N, B_GXN, NBLOCKS };

struct Term {
  int kind, row, frame;  // kind: 1 joint, 2 position, 3 planar angle (terms.kernel_spec)
  int i[4];
  double f[4];
};

// (kind, row, frame id or -1, ints[4], floats[4]) as built by TaskState._setup_kernel
Term parse_term(const py::handle &item, int rows, int nframes) {
  auto t = item.cast<py::tuple>();
  Term tm{};
  tm.kind = t[0].cast<int>();
  tm.row = t[1].cast<int>();
  tm.frame = t[2].cast<int>();
  auto ti = t[3].cast<std::vector<int>>();
  auto tf = t[4].cast<std::vector<double>>();
  if (tm.kind < 1 || tm.kind > 3 || tm.row < 0 || tm.row >= rows || ti.size() != 4 ||
      tf.size() != 4)
    throw py::value_error("TaskKernel: bad term spec");
  if (tm.kind >= 2 && (tm.frame < 0 || tm.frame >= nframes))
    throw py::value_error("TaskKernel: bad frame id");
  for (int k = 0; k < 4; ++k) tm.i[k] = ti[k], tm.f[k] = tf[k];
  return tm;
}

// The task snapshot at one state: Pinocchio's pass on (model, data), the constraint rows and
// the null-space quantities (vddo.task.state), into ten output blocks at ptr[].
class Snapshot {
 public:
  // all_frames: every frame placement is updated (the Python side may read any); otherwise
  // only the frames the terms use
  Snapshot(const pin::Model &model, pin::Data &data, const std::vector<Term> &terms,
           double cond_max, bool all_frames = true)
      : model_(model),
        data_(data),
        cond_max_(cond_max),
        cond2_max_(cond_max * cond_max),
        all_frames_(all_frames) {
    n_ = model_.nv;
    m_ = n_ - 1;
    for (Term tm : terms) {
      if (tm.kind >= 2) tm.frame = slot(tm.frame);
      terms_.push_back(tm);
    }
    qr_ = Eigen::HouseholderQR<MatrixXd>(n_, m_);
  }

  // a frame's place among the Jacobians computed per update (added once)
  int slot(int frame_id) {
    for (size_t s = 0; s < frames_.size(); ++s)
      if (frames_[s] == frame_id) return static_cast<int>(s);
    frames_.push_back(frame_id);
    Jf_.emplace_back(Matrix6x::Zero(6, n_));
    Jdf_.emplace_back(Matrix6x::Zero(6, n_));
    return static_cast<int>(frames_.size()) - 1;
  }

  // storage of the outputs: the Python workspace, or an own buffer
  void bind(double *const ptr[NBLOCKS]) {
    for (int k = 0; k < NBLOCKS; ++k) ptr_[k] = ptr[k];
  }
  void own() {
    const int n = n_, m = m_;
    const int size[NBLOCKS] = {m, m, m * n, m * n, n, n, m * m, n * m, n, m};
    int total = 0;
    for (int k = 0; k < NBLOCKS; ++k) total += size[k];
    buf_.assign(total, 0.0);
    double *p = buf_.data();
    for (int k = 0; k < NBLOCKS; ++k) ptr_[k] = p, p += size[k];
  }

  // Pinocchio's pass of RobotState.update(q, v, with_dJ=True): J, J̇, oMf, M (both
  // triangles), C, g into the data. computeCoriolisMatrix's forward pass sets data.J,
  // data.dJ, oMi and ov exactly as computeJointJacobiansTimeVariation does (the same
  // expressions in Pinocchio's rnea.hxx), so that call is not repeated here.
  template <class Q, class V>
  void robot(const Q &q, const V &v) {
    pin::crba(model_, data_, q);
    data_.M.triangularView<Eigen::StrictlyLower>() =
        data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    pin::computeCoriolisMatrix(model_, data_, q, v);
    if (all_frames_)
      pin::updateFramePlacements(model_, data_);
    else
      for (int f : frames_) pin::updateFramePlacement(model_, data_, f);
    pin::computeGeneralizedGravity(model_, data_, q);
  }

  void frame_jacobians() {
    for (size_t s = 0; s < frames_.size(); ++s) {
      Jf_[s].setZero();
      Jdf_[s].setZero();
      pin::getFrameJacobian(model_, data_, frames_[s], pin::LOCAL_WORLD_ALIGNED, Jf_[s]);
      pin::getFrameJacobianTimeVariation(model_, data_, frames_[s], pin::LOCAL_WORLD_ALIGNED,
                                         Jdf_[s]);
    }
  }

  // one row of a built-in term (vddo.task.terms): x[0], J row, J̇ row; false where a planar
  // angle is undefined. `t.frame` is a slot.
  template <class Q, class V, class R>
  bool fill(const Term &t, const Q &q, const V &v, double &x, R Jr, R Jdr) const {
    if (t.kind == 1) {  // i: iq, iv, continuous; f: target, cos, sin
      const int iq = t.i[0], iv = t.i[1];
      if (t.i[2]) {
        const double c = q[iq], s = q[iq + 1];
        x = std::atan2(s * t.f[1] - c * t.f[2], c * t.f[1] + s * t.f[2]);
      } else {
        x = q[iq] - t.f[0];
      }
      Jr.setZero();
      Jdr.setZero();
      Jr(iv) = 1.0;
    } else if (t.kind == 2) {  // i: axis; f: target
      const int k = t.i[0];
      x = data_.oMf[frames_[t.frame]].translation()[k] - t.f[0];
      Jr = Jf_[t.frame].row(k);
      Jdr = Jdf_[t.frame].row(k);
    } else {  // i: ia, ir, j, ib; f: target, s_r, s_sin, s_b
      const int ia = t.i[0], ir = t.i[1], jj = t.i[2], ib = t.i[3];
      const auto Ja = Jf_[t.frame].bottomRows<3>();
      const auto Jda = Jdf_[t.frame].bottomRows<3>();
      const Eigen::Vector3d d = t.f[3] * data_.oMf[frames_[t.frame]].rotation().col(ib);
      const Eigen::Vector3d o = Ja * v;
      const Eigen::Vector3d dd = o.cross(d);  // ḋ = ω × d
      const double al = d[ia], rho = 1.0 - al * al, ald = dd[ia];
      if (rho <= RHO_MIN) return false;
      const double kk = 2.0 * al * ald / rho;
      Eigen::Vector3d w = -al * d / rho;
      w[ia] += 1.0 / rho;
      const Eigen::Vector3d wd = (-ald * d - al * dd) / rho + w * kk;
      const double phi = std::atan2(t.f[2] * d[jj], t.f[1] * d[ir]) - t.f[0];
      double rr = std::fmod(phi + M_PI, 2.0 * M_PI);  // Python's %: in [0, 2π)
      if (rr < 0) rr += 2.0 * M_PI;
      x = rr - M_PI;
      Jr = w.transpose() * Ja;
      Jdr = wd.transpose() * Ja + w.transpose() * Jda;
    }
    return true;
  }

  // status 0 ok, 1 the condition bound exceeded cond_max (all computed; the caller decides
  // with an SVD), 2 J rank-deficient, 3 M not positive definite, 4 a planar angle undefined.
  // robot = false: Pinocchio's pass ran already and Python-defined rows are in place.
  template <class Q, class V>
  int update(const Q &q, const V &v, bool robot_pass = true) {
    if (robot_pass) robot(q, v);
    frame_jacobians();
    const int n = n_, m = m_;
    VecMap x(ptr_[B_X], m), xd(ptr_[B_XD], m), Z(ptr_[B_Z], n), Zd(ptr_[B_ZD], n),
        N(ptr_[B_N], n), Gxn(ptr_[B_GXN], m);
    RowMap J(ptr_[B_J], m, n), Jd(ptr_[B_JD], m, n), Lx(ptr_[B_LX], m, m), Jp(ptr_[B_JPM], n, m);
    Ln = nu = Gn = std::nan("");
    for (const Term &t : terms_)
      if (!fill(t, q, v, x[t.row], J.row(t.row), Jd.row(t.row))) return 4;
    // ---- Z from a Householder QR of Jᵀ = Q [R; 0]: u = Q e_n spans J's null space and
    // det[J; uᵀ] = det R · det Q, so Z = ±u oriented as the generalised cross product z
    // (z_i = (−1)^i det J₋ᵢ, det[J; zᵀ] = (−1)^{n−1}|z|²). A function of J alone.
    qr_.compute(J.transpose());
    const auto R = qr_.matrixQR().topRows(m).triangularView<Eigen::Upper>();
    double sign = (n % 2) ? 1.0 : -1.0;
    for (int i = 0; i < m; ++i) {
      const double rii = qr_.matrixQR()(i, i);
      if (!(std::abs(rii) > 0.0) || !std::isfinite(rii)) return 2;
      if (rii < 0) sign = -sign;
      if (qr_.hCoeffs()[i] != 0.0) sign = -sign;  // a reflection: det −1
    }
    Z = VectorXd::Unit(n, n - 1);
    Z.applyOnTheLeft(qr_.householderQ());
    Z *= sign;
    // ---- condition: cond(J)² = cond(JJᵀ) ≤ ‖J‖_F² · trace((JJᵀ)⁻¹), trace((RᵀR)⁻¹) =
    // ‖R⁻¹‖_F² (at most m² above the truth: an orthonormal J gives m², not 1)
    Ri_.setIdentity(m, m);
    R.solveInPlace(Ri_);
    const int status = J.squaredNorm() * Ri_.squaredNorm() > cond2_max_ ? 1 : 0;
    // ---- with M = LLᵀ and W = L⁻¹Jᵀ: J M⁻¹ Jᵀ = WᵀW, M⁻¹Jᵀ = L⁻ᵀW; Λ_x = (WᵀW)⁻¹ through
    // its Cholesky factor; J^{+M} = M⁻¹ Jᵀ Λ_x (M⁻¹ itself, which no controller uses, is formed
    // in Python on access)
    const auto &M = data_.M;
    const auto &C = data_.C;
    llt_.compute(M);
    if (llt_.info() != Eigen::Success) return 3;
    W_ = J.transpose();
    llt_.matrixL().solveInPlace(W_);
    // small matrices: lazy products (the blocked kernels' set-up costs more than they save);
    // larger: the symmetric rank update, half the work
    const bool small = m <= 8;
    if (small) {
      A0_.noalias() = W_.transpose().lazyProduct(W_);
    } else {
      A0_.setZero(m, m);
      A0_.selfadjointView<Eigen::Lower>().rankUpdate(W_.transpose());
    }
    MiJt_ = W_;
    llt_.matrixU().solveInPlace(MiJt_);
    l0_.compute(A0_);  // reads the lower triangle
    if (l0_.info() != Eigen::Success) return 2;
    Li0_.setIdentity(m, m);
    l0_.matrixL().solveInPlace(Li0_);
    if (small) {  // Λ_x = L₀⁻ᵀL₀⁻¹: its lower triangle, mirrored (exactly symmetric)
      tmp_m_.noalias() = Li0_.transpose().lazyProduct(Li0_);
    } else {
      tmp_m_.setZero(m, m);
      tmp_m_.selfadjointView<Eigen::Lower>().rankUpdate(Li0_.transpose());
    }
    Lx = tmp_m_.selfadjointView<Eigen::Lower>();
    if (small)
      Jp.noalias() = MiJt_.lazyProduct(Lx);
    else
      Jp.noalias() = MiJt_ * Lx;
    // ---- Żᵀ = Z (Z·y) − y, y = J^{+M} J̇ Zᵀ
    tm_.noalias() = Jd * Z;
    yv_.noalias() = Jp * tm_;
    Zd = Z * Z.dot(yv_) - yv_;
    // ---- Λ_n = Z M Zᵀ, N = Z M / Λ_n, ẋ = J v, ν = N v
    MZ_.noalias() = M * Z;
    Ln = Z.dot(MZ_);
    N = MZ_ / Ln;
    xd = J * v;
    nu = N.dot(v);
    // ---- Γ_xn = Λ_x (J M⁻¹ C − J̇) Zᵀ (Γ_x, which no controller uses, is formed in Python
    // on access), Γ_n = Z(C Zᵀ + M Żᵀ)
    Gxn = Lx * (MiJt_.transpose() * (C * Z) - Jd * Z);
    Gn = Z.dot(C * Z + M * Zd);
    return status;
  }

  // q̈ = M⁻¹(τ − C v − g) from this snapshot's factorised M, C and g (the state of its last
  // update): the forward dynamics of the same model at the same state, without a pass
  void forward(const VectorXd &v, const VectorXd &tau, VectorXd &a) {
    a.noalias() = tau - data_.g;
    a.noalias() -= data_.C * v;
    llt_.solveInPlace(a);
  }

  // whether an update's status lets the tick go on: 0, or 1 with the exact condition number
  // (an SVD, as TaskState._check_rank) within cond_max
  bool accepted(int status) const {
    if (status == 0) return true;
    if (status != 1) return false;
    const RowMap J(ptr_[B_J], m_, n_);
    if (!J.allFinite()) return false;
    Eigen::JacobiSVD<MatrixXd> svd(J);
    const auto &sv = svd.singularValues();
    return sv[sv.size() - 1] > sv[0] / cond_max_;
  }

  int n() const { return n_; }
  int m() const { return m_; }
  const pin::Data &data() const { return data_; }
  VecMap vec(Block b, int size) const { return VecMap(ptr_[b], size); }
  RowMap mat(Block b, int rows, int cols) const { return RowMap(ptr_[b], rows, cols); }

  double Ln = 0, nu = 0, Gn = 0;

 private:
  const pin::Model &model_;
  pin::Data &data_;
  double cond_max_, cond2_max_;
  bool all_frames_;
  int n_ = 0, m_ = 0;
  double *ptr_[NBLOCKS] = {};
  std::vector<double> buf_;
  std::vector<Term> terms_;
  std::vector<int> frames_;
  std::vector<Matrix6x> Jf_, Jdf_;
  Eigen::HouseholderQR<MatrixXd> qr_;
  Eigen::LLT<MatrixXd> llt_, l0_;
  MatrixXd Ri_, W_, Li0_, MiJt_, A0_, tmp_m_;
  VectorXd tm_, yv_, MZ_;
};

std::vector<Term> parse_terms(const py::list &terms, int rows, int nframes) {
  std::vector<Term> out;
  for (auto item : terms) out.push_back(parse_term(item, rows, nframes));
  return out;
}

// TaskState's compiled backend: a Snapshot on the Python RobotState's own Model and Data,
// writing into the TaskState's workspace.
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
    snap_ = std::make_unique<Snapshot>(model_, data_, parse_terms(terms, m, model_.nframes),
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
                                                 const Eigen::Ref<const VectorXd> &v,
                                                 bool robot) {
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

// One RK4 step on the configuration manifold under a held torque, the twin of
// vddo.dynamics.rk4.rk4_step: q_i = q ⊕ c_i h v_i (a sum where the model is a vector space),
// A(q, v, a) writes q̈; a known first-stage q̈ may be handed in. The stage storage is kept.
struct Rk4Stages {
  VectorXd a1, a2, a3, a4, v2, v3, v4, q2, q3, q4, qn, dq;

  void resize(int nq, int nv) {
    for (VectorXd *w : {&a1, &a2, &a3, &a4, &v2, &v3, &v4, &dq}) w->setZero(nv);
    for (VectorXd *w : {&q2, &q3, &q4, &qn}) w->setZero(nq);
  }

  static void integrate(const pin::Model &m, bool vector, const VectorXd &q, const VectorXd &d,
                        VectorXd &out) {
    if (vector)
      out.noalias() = q + d;
    else
      pin::integrate(m, q, d, out);
  }

  template <class Accel>
  void step(const pin::Model &m, bool vector, VectorXd &q, VectorXd &v, double h, Accel A,
            const VectorXd *first = nullptr) {
    if (first)
      a1 = *first;
    else
      A(q, v, a1);
    v2.noalias() = v + (0.5 * h) * a1;
    dq.noalias() = (0.5 * h) * v;
    integrate(m, vector, q, dq, q2);
    A(q2, v2, a2);
    v3.noalias() = v + (0.5 * h) * a2;
    dq.noalias() = (0.5 * h) * v2;
    integrate(m, vector, q, dq, q3);
    A(q3, v3, a3);
    v4.noalias() = v + h * a3;
    dq.noalias() = h * v3;
    integrate(m, vector, q, dq, q4);
    A(q4, v4, a4);
    dq.noalias() = (h / 6.0) * (v + 2.0 * (v2 + v3) + v4);
    integrate(m, vector, q, dq, qn);
    v.noalias() += (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4);
    q.swap(qn);
  }
};

// One RK4 step of q̈ = aba(q, v, τ) under a held τ (ZOH), its own Data: the Python loop's step
// for a Held torque on a quiet plant.
class Rk4 {
 public:
  explicit Rk4(py::object model)
      : model_obj_(model), model_(from_python<pin::Model>(model, "pinocchio.Model")),
        data_(model_) {
    work_.resize(model_.nq, model_.nv);
  }

  std::tuple<VectorXd, VectorXd> step(const Eigen::Ref<const VectorXd> &q,
                                      const Eigen::Ref<const VectorXd> &v,
                                      const Eigen::Ref<const VectorXd> &tau, double h) {
    const int nq = model_.nq, nv = model_.nv;
    if (q.size() != nq || v.size() != nv || tau.size() != nv)
      throw py::value_error("Rk4.step: q, v, tau sizes");
    VectorXd qn = q, vn = v;
    work_.step(model_, false, qn, vn, h, [&](const VectorXd &qq, const VectorXd &vv, VectorXd &a) {
      a = pin::aba(model_, data_, qq, vv, tau);
    });
    return {qn, vn};
  }

 private:
  py::object model_obj_;
  pin::Model &model_;
  pin::Data data_;
  Rk4Stages work_;
};


// ---------------------------------------------------------------- the phase law (vddo.phase)

// orbits.power for a whole exponent 0 ≤ e ≤ 64: the same products in the same order
double int_power(double x, int k) {
  double base = x, out = 1.0;
  bool first = true;
  while (k) {
    if (k & 1) {
      out = first ? base : out * base;
      first = false;
    }
    k >>= 1;
    if (k) base = base * base;
  }
  return out;
}

double power(double x, double e) {
  return (e == std::floor(e) && e >= 0 && e <= 64) ? int_power(x, static_cast<int>(e))
                                                   : std::pow(x, e);
}

double sign(double x) { return x > 0 ? 1.0 : x < 0 ? -1.0 : x == 0 ? 0.0 : x; }  // np.sign

// A VDDO-family law on a built-in orbit (vddo.phase.laws / orbits): ξ, a = ξ_ω, b = ξ_θ ω + Kξ;
// u = (w_m u₋ − a b)/(w + a²) (ZDA-VDDO: w = w_m = w_F; VDDO-IR: w = w_u, w_m = 0) or −b/a
// (VDDO; in the cancelled form a = ω̄Â, b = ω̄B̂ where it applies).
struct PhaseLaw {
  int orbit = 0;      // 0 ellipse (a, b), 1 super-ellipse (n), 2 spiric (C1, C2, C3)
  double oc[3] = {};  // the orbit's constants
  double at = 1, aw = 1, thc = 0, omc = 0;  // Normalisation
  int gain = 0;                             // 0 K_ω(α_ω ω)², 1 K_ω
  double Kw = 1;
  int law = 0;  // 0 ZDA-VDDO, 1 VDDO-IR, 2 VDDO
  double w = 0.01, u0 = 0;
  bool cancelled = false;

  double xi(double th, double om) const {
    double gt, gw, dsq;
    return terms(at * (th - thc), aw * (om - omc), gt, gw, dsq);
  }

  double terms(double tb, double wb, double &gt, double &gw, double &dsq) const {
    if (orbit == 0) {
      const double p = tb / oc[0], r = wb / oc[1];
      gt = 2.0 * tb / (oc[0] * oc[0]);
      gw = 2.0 * wb / (oc[1] * oc[1]);
      dsq = 1.0 / (oc[1] * oc[1]);
      return p * p + r * r - 1.0;
    }
    if (orbit == 1) {
      const double n = oc[0], a_ = std::abs(tb), w_ = std::abs(wb);
      gt = n * power(a_, n - 1) * sign(tb);
      gw = n * power(w_, n - 1) * sign(wb);
      dsq = 0.5 * n * power(w_, n - 2.0);
      return power(a_, n) + power(w_, n) - 1.0;
    }
    const double r2 = tb * tb + wb * wb;
    gt = 4 * tb * (r2 - oc[0]);
    gw = 4 * wb * (r2 - oc[1]);
    dsq = 2.0 * (tb * tb + wb * wb - oc[1]);
    return r2 * r2 - 2.0 * oc[0] * tb * tb - 2.0 * oc[1] * wb * wb + oc[2];
  }

  // u [rad/s²]; not finite where the law is incomputable
  double u(double th, double om, double u_prev) const {
    const double tb = at * (th - thc), wb = aw * (om - omc);
    double gt, gw, dsq;
    const double x = terms(tb, wb, gt, gw, dsq);
    double a, b;
    if (law == 2 && cancelled) {
      a = 2.0 * aw * dsq;
      b = at * gt / aw + Kw * wb * x;
    } else {
      const double K = gain == 0 ? Kw * ((aw * om) * (aw * om)) : Kw;
      a = aw * gw;
      b = at * gt * om + K * x;
    }
    if (law == 2) return a != 0 ? -b / a : std::nan("");
    if (law == 1) return -a * b / (w + a * a);
    return (w * u_prev + a * (-b)) / (a * a + w);
  }
};

PhaseLaw parse_law(const py::dict &law) {
  PhaseLaw p;
  p.orbit = law["orbit"].cast<int>();
  auto oc = law["orbit_constants"].cast<std::vector<double>>();
  for (size_t k = 0; k < 3 && k < oc.size(); ++k) p.oc[k] = oc[k];
  auto nm = law["norm"].cast<std::vector<double>>();
  p.at = nm.at(0), p.aw = nm.at(1), p.thc = nm.at(2), p.omc = nm.at(3);
  p.gain = law["gain"].cast<int>();
  p.Kw = law["K_omega"].cast<double>();
  p.law = law["law"].cast<int>();
  p.w = law["w"].cast<double>();
  p.u0 = law["u0"].cast<double>();
  p.cancelled = law["cancelled"].cast<bool>();
  return p;
}

// ---------------------------------------------------------------- the closed loop

// Simulator.run for TaskController(ConstraintPD, PhaseNullSpaceLaw) on a Plant with
// saturation and friction (vddo.sim.simulator, vddo.control, vddo.plant): the Python classes
// are the reference; vddo/sim/compiled.py decides when a run qualifies and builds this.
class ClosedLoop {
 public:
  ClosedLoop(py::object ctrl_model, py::object plant_model, py::list terms, double cond_max,
             py::tuple coordinate, Eigen::Ref<const MatrixXd> Kx,
             Eigen::Ref<const MatrixXd> Dx, py::dict law, double sigma_min, double predict_dt,
             Eigen::Ref<const VectorXd> limit, bool clip, Eigen::Ref<const VectorXd> viscous,
             Eigen::Ref<const VectorXd> coulomb, double eps, bool friction, double dt,
             int substeps, int check_every, bool stop, bool vector_space, bool same_model,
             py::object joint, py::object energy, py::object interaction)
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
      for (auto item : jd["laws"].cast<py::list>()) jlaws_.push_back(parse_law(item.cast<py::dict>()));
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

  void reset() {
    for (Hold &h : holds_) h.anchored = false;
    for (size_t i = 0; i < jlaws_.size(); ++i) ju_prev_[i] = jlaws_[i].u0;
    u_prev_ = law_.u0;
    have_tau_prev_ = false;
    tau_prev_.setZero(n_);
  }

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
    const char *names[9] = {"x", "x_dot", "nu", "V_x", "s", "s_dot", "u", "sigma", "xi"};
    const char *jnames[4] = {"s", "s_dot", "u", "xi"};
    const char *enames[6] = {"x", "x_dot", "nu", "V_x", "H", "H_tilde"};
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

  // The controller alone: τ at (q, v) (TaskController.compute, prediction included) and its
  // memory committed, as one control tick of a real loop. Raises on an incomputable state.
  VectorXd control(const Eigen::Ref<const VectorXd> &q, const Eigen::Ref<const VectorXd> &v) {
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

 private:
  // q̈ of the plant under the held actuator torque (+ friction at the stage velocity)
  void acc(const VectorXd &q, const VectorXd &v, const VectorXd &tau, VectorXd &a) {
    if (quiet_) {
      a = pin::aba(pm_, pd_, q, v, tau);
      return;
    }
    tt_ = tau;
    extras(q, v, tt_);
    a = pin::aba(pm_, pd_, q, v, tt_);
  }

  // what acts besides the actuators (Plant.acceleration): friction, this tick's external
  // torques, and the holds' spring-dampers about their anchors
  void extras(const VectorXd &q, const VectorXd &v, VectorXd &tt) {
    if (friction_) tt -= bv_.cwiseProduct(v) + bc_.cwiseProduct((v / eps_).array().tanh().matrix());
    if (has_ext_) tt += ext_now_;
    if (holds_now_.empty()) return;
    for (int i : holds_now_) {
      Hold &h = holds_[i];
      pin::difference(pm_, h.qa, q, hdq_);
      const int kk = static_cast<int>(h.sel.size());
      VectorXd dqs(kk), vs(kk);
      for (int j = 0; j < kk; ++j) dqs[j] = hdq_[h.sel[j]], vs[j] = v[h.sel[j]];
      const VectorXd f = h.K * dqs + h.D * vs;
      for (int j = 0; j < kk; ++j) tt[h.sel[j]] -= f[j];
    }
  }

  // Plant.begin_tick: the external torques and holds of the tick starting at t; a hold
  // anchors at its first tick with K = ω²Λ_h, D = 2ωΛ_h, Λ_h = [(M⁻¹)_hh]⁻¹
  void begin_tick(double t, const VectorXd &q) {
    auto within = [t](double t0, double t1) { return t0 - 1e-9 <= t && t < t1 - 1e-9; };
    has_ext_ = false;
    for (const auto &e : ext_)
      if (within(e.t0, e.t1)) {
        ext_now_ = has_ext_ ? VectorXd(ext_now_ + e.tau) : e.tau;
        has_ext_ = true;
      }
    holds_now_.clear();
    for (size_t i = 0; i < holds_.size(); ++i) {
      Hold &h = holds_[i];
      if (!within(h.t0, h.t1)) continue;
      if (!h.anchored) {
        pin::computeMinverse(pm_, pd_, q);
        pd_.Minv.triangularView<Eigen::StrictlyLower>() =
            pd_.Minv.transpose().triangularView<Eigen::StrictlyLower>();
        const int kk = static_cast<int>(h.sel.size());
        MatrixXd Mh(kk, kk);
        for (int a = 0; a < kk; ++a)
          for (int b = 0; b < kk; ++b) Mh(a, b) = pd_.Minv(h.sel[a], h.sel[b]);
        const MatrixXd Lh = Mh.inverse();
        h.qa = q;
        h.K = (h.omega * h.omega) * Lh;
        h.D = (2.0 * h.omega) * Lh;
        h.anchored = true;
      }
      holds_now_.push_back(static_cast<int>(i));
    }
    quiet_ = !(friction_ || has_ext_ || !holds_now_.empty());
  }

  // one RK4 step of the plant, or of the controller's model (the prediction), under a held
  // torque; `first`: the first stage's q̈ is a_first_
  void step(VectorXd &q, VectorXd &v, const VectorXd &tau, double h, bool model = false,
            bool first = false) {
    const VectorXd *a0 = first ? &a_first_ : nullptr;
    if (model)
      rk4_.step(cm_, vector_, q, v, h, [&](const VectorXd &qq, const VectorXd &vv, VectorXd &a) {
        a = pin::aba(cm_, md_, qq, vv, tau);
      }, a0);
    else
      rk4_.step(pm_, vector_, q, v, h, [&](const VectorXd &qq, const VectorXd &vv, VectorXd &a) {
        acc(qq, vv, tau, a);
      }, a0);
  }

  // JointPhaseController.compute + log: τ = M a + h − τ_f(v) (compensation), a_i = u_i on the
  // joints with a law, a_j = −k_p (q ⊖ q_hold)_j − k_d v_j on the others; same return codes
  template <class Q, class V>
  int compute_joint(const Q &q, const V &v, VectorXd &tau, double **L, int k) {
    first_known_ = false;
    if (!q.allFinite() || !v.allFinite()) return 2;
    pin::crba(cm_, cd_, q);
    cd_.M.template triangularView<Eigen::StrictlyLower>() =
        cd_.M.transpose().template triangularView<Eigen::StrictlyLower>();
    pin::nonLinearEffects(cm_, cd_, q, v);
    if (!jfree_.empty()) {
      pin::difference(cm_, q_hold_, q, jdq_);
      for (int f : jfree_) ja_[f] = -kp_ * jdq_[f] - kd_ * v[f];
    }
    const int kk = static_cast<int>(jlaws_.size());
    for (int i = 0; i < kk; ++i) {
      const double th = q[jiq_[i]], om = v[jiv_[i]];
      const double u = jlaws_[i].u(th, om, ju_prev_[i]);
      if (!std::isfinite(u)) return 1;
      ju_now_[i] = u;
      ja_[jiv_[i]] = u;
      jxi_[i] = jlaws_[i].xi(th, om);
    }
    VectorXd out = cd_.M * ja_ + cd_.nle;
    if (fc_) out += fcv_.cwiseProduct(v) + fcc_.cwiseProduct((v / fce_).array().tanh().matrix());
    if (!out.allFinite()) return 1;
    tau = out;
    if (L == nullptr) return 0;
    for (int i = 0; i < kk; ++i) {
      const size_t r = static_cast<size_t>(k) * kk + i;
      L[0][r] = q[jiq_[i]];
      L[1][r] = v[jiv_[i]];
      L[2][r] = ju_now_[i];
      L[3][r] = jxi_[i];
    }
    return 0;
  }

  // TaskController.compute + log: 0 computed (tau set, logs row k written), 1 incomputable
  // (tau kept, logs NaN), 2 the snapshot failed
  template <class Q, class V>
  int compute(const Q &q_meas, const V &v_meas, VectorXd &tau, double **L, int k) {
    if (joint_mode_) return compute_joint(q_meas, v_meas, tau, L, k);
    const int n = n_, m = m_;
    qc_ = q_meas;
    vc_ = v_meas;
    VectorXd &q = qc_, &v = vc_;
    const bool predicted = predict_dt_ > 0 && have_tau_prev_;
    if (predicted) step(q, v, tau_prev_, predict_dt_, true);
    if (!q.allFinite() || !v.allFinite()) return 2;
    Snapshot &ts = *snap_;
    first_known_ = false;
    if (!ts.accepted(ts.update(q, v))) return 2;
    first_known_ = same_model_ && !predicted && !noisy_;
    auto xd = ts.vec(B_XD, m), Z = ts.vec(B_Z, n), Zd = ts.vec(B_ZD, n), Gxn = ts.vec(B_GXN, m);
    const auto &g = ts.data().g;
    if (energy_) return energy_law(ts, q_meas, v_meas, q, v, predicted, tau, L, k);
    // the phase coordinate (PhaseNullSpaceLaw.phase)
    double th;
    Eigen::Map<Eigen::RowVectorXd> Sr(S_.data(), n), Sdr(Sd_.data(), n);
    if (!ts.fill(coord_, q, v, th, Sr, Sdr)) return 2;
    const double om = S_.dot(v);
    const double sigma = S_.dot(Z);
    if (!(std::abs(sigma) >= sigma_min_)) return 1;
    const double u = law_.u(th, om, u_prev_);
    if (!std::isfinite(u)) return 1;
    const double sigma_dot = Sd_.dot(Z) + S_.dot(Zd);
    const double nud = (u - sigma_dot * ts.nu) / sigma;
    const double tau_n = ts.Ln * nud - Gxn.dot(xd) + ts.Gn * ts.nu + Z.dot(g);
    if (!compose(ts, tau_n, tau)) return 1;
    u_now_ = u;
    if (L == nullptr) return 0;
    // logs at the measured state (TaskController.log): x, ẋ, ν, V_x there; u from the law;
    // s, ṡ, σ, ξ again at the measured state
    double ths = th, oms = om, sig = sigma;
    Snapshot *lt = &ts;
    if (predicted) {
      lt = meas_.get();
      if (!lt->accepted(lt->update(q_meas, v_meas))) return 2;
      Eigen::Map<Eigen::RowVectorXd> S2(Sm_.data(), n), Sd2(Sdm_.data(), n);
      if (!lt->fill(coord_meas_, q_meas, v_meas, ths, S2, Sd2)) return 2;
      oms = Sm_.dot(v_meas);
      sig = Sm_.dot(lt->vec(B_Z, n));
    }
    log_task(*lt, L, k);
    L[4][k] = ths;
    L[5][k] = oms;
    L[6][k] = u;
    L[7][k] = sig;
    L[8][k] = law_.xi(ths, oms);
    return 0;
  }

  // TaskController's τ = Jᵀτ_x + Nᵀτ_n (G11) with ConstraintPD's τ_x = Γ_xn ν + J^{+M,T} g −
  // D_x ẋ − K_x x (G20); false (τ kept) where it is not finite
  bool compose(const Snapshot &ts, double tau_n, VectorXd &tau) {
    const int n = n_, m = m_;
    auto x = ts.vec(B_X, m), xd = ts.vec(B_XD, m), N = ts.vec(B_N, n), Gxn = ts.vec(B_GXN, m);
    auto J = ts.mat(B_J, m, n), Jp = ts.mat(B_JPM, n, m);
    tau_x_.noalias() = Gxn * ts.nu + Jp.transpose() * ts.data().g;
    tau_x_.noalias() -= Dx_ * xd + Kx_ * x;
    out_.noalias() = J.transpose() * tau_x_;
    out_.noalias() += N * tau_n;
    if (!out_.allFinite()) return false;
    tau = out_;
    tau_prev_ = out_;
    have_tau_prev_ = true;
    return true;
  }

  // the TaskController's and ConstraintPD's logs of tick k: x, ẋ, ν, V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x
  void log_task(const Snapshot &lt, double **L, int k) const {
    const int m = m_;
    auto xm = lt.vec(B_X, m), xdm = lt.vec(B_XD, m);
    const auto Lxm = lt.mat(B_LX, m, m);
    Eigen::Map<VectorXd>(L[0] + static_cast<size_t>(k) * m, m) = xm;
    Eigen::Map<VectorXd>(L[1] + static_cast<size_t>(k) * m, m) = xdm;
    L[2][k] = lt.nu;
    L[3][k] = 0.5 * xdm.dot(Lxm * xdm) + 0.5 * xm.dot(Kx_ * xm);
  }

  // U, ∂U/∂q of the energy law's potential at a snapshot's state (JointPotential: ½k|q ⊖ q_d|²,
  // TaskCoordinatePotential: ½k e², e the one-row term); false where the term is undefined
  template <class Q, class V>
  bool potential(Snapshot &ts, const Term &term, const Q &q, const V &v, double &U) {
    if (task_potential_) {
      double e;
      Eigen::Map<Eigen::RowVectorXd> r(prow_.data(), n_), rd(prowd_.data(), n_);
      if (!ts.fill(term, q, v, e, r, rd)) return false;
      U = 0.5 * k_n_ * e * e;
      dU_ = k_n_ * e * prow_;
    } else {
      pin::difference(cm_, q_d_, q, dU_);
      U = 0.5 * k_n_ * dU_.squaredNorm();
      dU_ *= k_n_;
    }
    return true;
  }

  // EnergyLaw.tau_n: τ_n = Z g − d_n H̃ ν − Z ∂U/∂qᵀ [− Γ_xnᵀẋ], H = ½Λ_nν² + U; logs x, ẋ, ν,
  // V_x, H, H̃ at the measured state
  template <class QM, class VM>
  int energy_law(Snapshot &ts, const QM &q_meas, const VM &v_meas, const VectorXd &q,
                 const VectorXd &v, bool predicted, VectorXd &tau, double **L, int k) {
    const int n = n_, m = m_;
    auto xd = ts.vec(B_XD, m), Z = ts.vec(B_Z, n), Gxn = ts.vec(B_GXN, m);
    const auto &g = ts.data().g;
    double U;
    if (!potential(ts, pterm_, q, v, U)) return 2;
    const double H = 0.5 * ts.Ln * ts.nu * ts.nu + U;
    double tau_n = Z.dot(g) - d_n_ * (H - H_d_) * ts.nu - Z.dot(dU_);
    if (coupling_) tau_n -= Gxn.dot(xd);
    if (!compose(ts, tau_n, tau)) return 1;
    if (L == nullptr) return 0;
    double Hm = H;
    Snapshot *lt = &ts;
    if (predicted) {
      lt = meas_.get();
      if (!lt->accepted(lt->update(q_meas, v_meas))) return 2;
      double Um;
      if (!potential(*lt, pterm_meas_, q_meas, v_meas, Um)) return 2;
      Hm = 0.5 * lt->Ln * lt->nu * lt->nu + Um;
    }
    log_task(*lt, L, k);
    L[4][k] = Hm;
    L[5][k] = Hm - H_d_;
    return 0;
  }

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
  struct External {
    double t0, t1;
    VectorXd tau;
  };
  struct Hold {
    double t0 = 0, t1 = 0, omega = 0;
    std::vector<int> sel;
    bool anchored = false;
    VectorXd qa;
    MatrixXd K, D;
  };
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


// ---------------------------------------------------------------- the letter's phase batch

// The exact-step branch of vddo.sim.simulate_phase_batch for the built-in orbits: every trial
// (column) independent, per tick its orbit terms, its law's u and the exact held-acceleration
// step, operation for operation the NumPy branch's (equal bit for bit, tested; the core is
// built with -ffp-contract=off). Layout of ci (B, 4) int64 and cf (B, 16) float64 as
// phase_batch._phase_columns writes them; TH, OM (K+1, B), U (K, B), inc (B) written.
void phase_batch(py::array_t<int64_t, py::array::c_style> ci_a,
                 py::array_t<double, py::array::c_style> cf_a,
                 py::array_t<double, py::array::c_style> th_a,
                 py::array_t<double, py::array::c_style> om_a,
                 py::array_t<double, py::array::c_style> up_a,
                 py::array_t<double, py::array::c_style> TH_a,
                 py::array_t<double, py::array::c_style> OM_a,
                 py::array_t<double, py::array::c_style> U_a,
                 py::array_t<int64_t, py::array::c_style> inc_a, long K, double dt, double c2,
                 double I, double I_hat) {
  const py::ssize_t B = th_a.size();
  constexpr int NI = 4, NF = 16;
  if (ci_a.size() != B * NI || cf_a.size() != B * NF || om_a.size() != B || up_a.size() != B ||
      TH_a.size() != (K + 1) * B || OM_a.size() != (K + 1) * B || U_a.size() != K * B ||
      inc_a.size() != B)
    throw py::value_error("phase_batch: array sizes");
  const int64_t *ci = ci_a.data();
  const double *cf = cf_a.data(), *th0 = th_a.data(), *om0 = om_a.data(), *up0 = up_a.data();
  double *TH = TH_a.mutable_data(), *OM = OM_a.mutable_data(), *U = U_a.mutable_data();
  int64_t *inc = inc_a.mutable_data();
  py::gil_scoped_release nogil;
    for (py::ssize_t j = 0; j < B; j++) {
        const int64_t *pi = ci + NI * j;
        const double *pf = cf + NF * j, *o = pf + 8;
        const int orbit = (int)pi[0], gk = (int)pi[1], div = (int)pi[2], canc = (int)pi[3];
        const double at = pf[0], aw = pf[1], thc = pf[2], omc = pf[3], Kw = pf[4];
        const double w = pf[5], wm = pf[6], aw2 = pf[7];
        double th = th0[j], om = om0[j], u_prev = up0[j];
        int alive = 1;
        inc[j] = -1;
        TH[j] = th;
        OM[j] = om;
        for (long k = 0; k < K; k++) {
            double u = 0.0;
            if (alive) {
                const double tb = at * (th - thc), wb = aw * (om - omc);
                double xi, gt, gw, dsq = 0.0;
                if (orbit == 0) { /* ellipse: a, b, a², b², 1/b² */
                    const double p = tb / o[0], r = wb / o[1];
                    xi = p * p + r * r - 1.0;
                    gt = 2.0 * tb / o[2];
                    gw = 2.0 * wb / o[3];
                    dsq = o[4];
                } else if (orbit == 1) { /* super-ellipse: n, n − 1, 0.5 n, n − 2 */
                    const double at_ = std::fabs(tb), aw_ = std::fabs(wb);
                    const int n0 = (int)o[0], n1 = (int)o[1], n2 = (int)o[3];
                    xi = int_power(at_, n0) + int_power(aw_, n0) - 1.0;
                    gt = o[0] * int_power(at_, n1) * sign(tb);
                    gw = o[0] * int_power(aw_, n1) * sign(wb);
                    if (canc) dsq = o[2] * int_power(aw_, n2);
                } else { /* spiric: C₁, C₂, C₃, 2C₁, 2C₂ */
                    const double r2 = tb * tb + wb * wb;
                    xi = r2 * r2 - o[3] * tb * tb - o[4] * wb * wb + o[2];
                    gt = 4 * tb * (r2 - o[0]);
                    gw = 4 * wb * (r2 - o[1]);
                    if (canc) dsq = 2.0 * (tb * tb + wb * wb - o[1]);
                }
                double Kg;
                if (gk == 0) {
                    const double s = aw * om;
                    Kg = Kw * (s * s);
                } else {
                    Kg = Kw + 0.0 * om;
                }
                double a, bb;
                if (canc) {
                    a = aw2 * dsq;
                    bb = at * gt / aw + Kw * wb * xi;
                } else {
                    a = aw * gw;
                    bb = at * gt * om + Kg * xi;
                }
                u = div ? -bb / a : (wm * u_prev - a * bb) / (w + a * a);
                if (!std::isfinite(u)) {
                    inc[j] = k;
                    alive = 0;
                    om = 0.0; /* frozen: zero velocity and input keep θ where it is */
                    u = 0.0;
                }
            }
            const double tau = I_hat * u + 0.0;
            const double acc0 = alive ? tau / I : 0.0;
            th = th + dt * om + c2 * acc0;
            om = om + dt * acc0;
            u_prev = u;
            U[k * B + j] = u;
            TH[(k + 1) * B + j] = th;
            OM[(k + 1) * B + j] = om;
        }
    }
}
}  // namespace

PYBIND11_MODULE(_core, mod) {
  mod.doc() = "vddo's compiled core on Pinocchio's C++ API (see vddo/core/_core.cpp)";
  mod.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  py::class_<TaskKernel>(mod, "TaskKernel")
      .def(py::init<py::object, py::object, py::list, double,
                    py::array_t<double, py::array::c_style>, std::vector<int64_t>>(),
           py::arg("model"), py::arg("data"), py::arg("terms"), py::arg("cond_max"),
           py::arg("workspace"), py::arg("offsets"))
      .def("robot_update", &TaskKernel::robot_update, py::arg("q"), py::arg("v"))
      .def("update", &TaskKernel::update, py::arg("q"), py::arg("v"), py::arg("robot") = true,
           "(status, Lambda_n, nu, Gamma_n) after writing the workspace; see the source");
  py::class_<ClosedLoop>(mod, "ClosedLoop")
      .def(py::init<py::object, py::object, py::list, double, py::tuple,
                    Eigen::Ref<const MatrixXd>, Eigen::Ref<const MatrixXd>, py::dict, double,
                    double, Eigen::Ref<const VectorXd>, bool, Eigen::Ref<const VectorXd>,
                    Eigen::Ref<const VectorXd>, double, bool, double, int, int, bool, bool,
                    bool, py::object, py::object, py::object>(),
           py::arg("ctrl_model"), py::arg("plant_model"), py::arg("terms"), py::arg("cond_max"),
           py::arg("coordinate"), py::arg("K_x"), py::arg("D_x"), py::arg("law"),
           py::arg("sigma_min"), py::arg("predict_dt"), py::arg("limit"), py::arg("clip"),
           py::arg("viscous"), py::arg("coulomb"), py::arg("eps"), py::arg("friction"),
           py::arg("dt"), py::arg("substeps"), py::arg("check_every"), py::arg("stop"),
           py::arg("vector_space"), py::arg("same_model") = false,
           py::arg("joint") = py::none(), py::arg("energy") = py::none(),
           py::arg("interaction") = py::none())
      .def("reset", &ClosedLoop::reset)
      .def("run", &ClosedLoop::run, py::arg("k0"), py::arg("k1"), py::arg("Q"), py::arg("V"),
           py::arg("TAU"), py::arg("noise"), py::arg("logs"), py::arg("checks"),
           py::arg("tau0"), "ticks k0 … k1−1 of a run; see the source")
      .def("control", &ClosedLoop::control, py::arg("q"), py::arg("v"),
           "the controller alone: τ (nv) [N·m] at (q, v), its memory committed");
  mod.def("phase_batch", &phase_batch, py::arg("ci"), py::arg("cf"), py::arg("th"),
          py::arg("om"), py::arg("u_prev"), py::arg("TH"), py::arg("OM"), py::arg("U"),
          py::arg("inc"), py::arg("K"), py::arg("dt"), py::arg("c2"), py::arg("I"),
          py::arg("I_hat"), "the letter's exact-step batch; see the source");
  py::class_<Rk4>(mod, "Rk4")
      .def(py::init<py::object>(), py::arg("model"))
      .def("step", &Rk4::step, py::arg("q"), py::arg("v"), py::arg("tau"), py::arg("h"),
           "(q, v) after one RK4 step of length h [s] under the held tau (nv) [N·m]");
}
