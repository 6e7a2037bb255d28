// The task state at one state (vddo.task.state): Pinocchio's pass, the constraint rows and the
// null-space quantities into ten output blocks; the TaskState's workspace or an own buffer.
#pragma once

#include <pinocchio/spatial.hpp>

#include "pin_calls.hpp"
#include "task_algebra.hpp"
#include "terms.hpp"

namespace vddo_core {

// the output blocks of the TaskState workspace, in vddo.task.state._BLOCKS order
enum Block { B_X, B_XD, B_J, B_JD, B_Z, B_ZD, B_LX, B_JPM, B_N, B_GXN, NBLOCKS };

// The task snapshot at one state: Pinocchio's pass on (model, data), the constraint rows and
// the null-space quantities (vddo.task.state), into ten output blocks at ptr[].
class Snapshot {
 public:
  // all_frames: every frame placement is updated (the Python side may read any); otherwise
  // only the frames the terms use. null_dim k > 1: m = n − k rows, for the k-D task state
  // (coordinate_state.hpp), which uses the pass and the rows (robot, frame_jacobians, rows)
  // and not update
  Snapshot(const pin::Model &model, pin::Data &data, const std::vector<Term> &terms,
           double cond_max, bool all_frames = true, int null_dim = 1)
      : model_(model),
        data_(data),
        cond_max_(cond_max),
        cond2_max_(cond_max * cond_max),
        all_frames_(all_frames) {
    n_ = model_.nv;
    m_ = n_ - null_dim;
    for (Term tm : terms) {
      if (tm.kind >= 2) tm.frame = slot(tm.frame);
      terms_.push_back(tm);
    }
    if (null_dim != 1) return;
    std::vector<int> unit(m_, -1);  // a joint term's row is e_ivᵀ (Snapshot::fill)
    for (const Term &tm : terms_)
      if (tm.kind == 1) unit[tm.row] = tm.i[1];
    alg_.setup(n_, unit);
    for (VectorXd *w : {&tn_, &yv_, &MZ_, &Mw_, &CZ_}) w->setZero(n_);
    for (VectorXd *w : {&tm_, &JdZ_, &JpTg_}) w->setZero(m_);
    JwL_.setZero(3, n_);
    JdwL_.setZero(3, n_);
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
  // (the loop's snapshot: Λ_x and J^{+M} only applied, never formed; their blocks stay 0)
  void own() {
    dense_ = false;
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
    lib::crba(model_, data_, q);
    data_.M.triangularView<Eigen::StrictlyLower>() =
        data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    lib::computeCoriolisMatrix(model_, data_, q, v);
    if (all_frames_)
      pin::updateFramePlacements(model_, data_);
    else
      for (int f : frames_) pin::updateFramePlacement(model_, data_, f);
    lib::computeGeneralizedGravity(model_, data_, q);
  }

  void frame_jacobians() {
    for (size_t s = 0; s < frames_.size(); ++s) {
      Jf_[s].setZero();
      Jdf_[s].setZero();
      lib::frame_jacobians(model_, data_, frames_[s], Jf_[s], Jdf_[s]);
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

  // the rows of an orientation (kind 4) or axis (kind 5) term (vddo.task.orientation), from the
  // frame's angular Jacobian J_ω (LOCAL_WORLD_ALIGNED, rows 3–5) and J̇_ω. `t.frame` is a slot.
  template <class V>
  void fill_rotation(const Term &t, const V &v, VecMap &x, RowMap &J, RowMap &Jd) const {
    using Eigen::Matrix3d;
    using Eigen::Vector3d;
    const Matrix3d &R = data_.oMf[frames_[t.frame]].rotation();
    const auto Jw = Jf_[t.frame].bottomRows<3>();
    const auto Jdw = Jdf_[t.frame].bottomRows<3>();
    if (t.kind == 5) {  // x = E d, d = R b; J = −E[d]× J_ω, J̇ = −E[ḋ]× J_ω − E[d]× J̇_ω
      const Vector3d d = R * t.b, dd = (Jw * v).cross(d);
      const Eigen::Matrix<double, 2, 3> Ed = t.E * pin::skew(d), Edd = t.E * pin::skew(dd);
      x.segment<2>(t.row) = t.E * d;
      J.middleRows<2>(t.row).noalias() = -Ed * Jw;
      Jd.middleRows<2>(t.row).noalias() = -Edd * Jw - Ed * Jdw;
      return;
    }
    // x = log₃(R_e), R_e = R_tᵀR; J = Jlog₃ J_ω^L, J̇ = Hlog₃ J_ω^L + Jlog₃ J̇_ω^L with
    // J_ω^L = Rᵀ J_ω, J̇_ω^L = Rᵀ J̇_ω − [ω_b]× J_ω^L, ω_b = J_ω^L v
    const Matrix3d Re = t.R.transpose() * R;
    double th = 0;
    const Vector3d e = pin::log3(Re, th);
    JwL_.noalias() = R.transpose() * Jw;
    const Vector3d wb = JwL_ * v;
    JdwL_.noalias() = R.transpose() * Jdw;
    JdwL_.noalias() -= pin::skew(wb) * JwL_;
    Matrix3d Jl, Hl;
    jlog3(e, th, wb, Jl, Hl);
    x.segment<3>(t.row) = e;
    J.middleRows<3>(t.row).noalias() = Jl * JwL_;
    Jd.middleRows<3>(t.row).noalias() = Hl * JwL_;
    Jd.middleRows<3>(t.row).noalias() += Jl * JdwL_;
  }

  // (Jlog₃(R_e), d/dt Jlog₃ along ω_b): Pinocchio's above SMALL_ANGLE, the series below it
  // (vddo.task.orientation._jlog3: Pinocchio's closed forms cancel near the identity)
  static void jlog3(const Eigen::Vector3d &e, double th, const Eigen::Vector3d &wb,
                    Eigen::Matrix3d &Jl, Eigen::Matrix3d &Hl) {
    const double th2 = e.dot(e);
    if (th2 >= SMALL_ANGLE * SMALL_ANGLE) {
      pin::Jlog3(th, e, Jl);
      pin::Hlog3(th, e, wb, Hl);
      return;
    }
    const Eigen::Matrix3d X = pin::skew(e), X2 = X * X;
    const double c = 1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0;
    Jl = Eigen::Matrix3d::Identity() + 0.5 * X + c * X2;
    const Eigen::Vector3d ed = Jl * wb;
    const Eigen::Matrix3d Xd = pin::skew(ed);
    const double cd = e.dot(ed) * (1.0 / 360.0 + th2 / 7560.0);
    Hl = 0.5 * Xd + c * (Xd * X + X * Xd) + cd * X2;
  }

  // the constraint rows x, J, J̇ of every term (after the pass and frame_jacobians); false where
  // a planar angle is undefined
  template <class Q, class V>
  bool rows(const Q &q, const V &v, VecMap &x, RowMap &J, RowMap &Jd) const {
    for (const Term &t : terms_) {
      if (t.kind >= 4)
        fill_rotation(t, v, x, J, Jd);
      else if (!fill(t, q, v, x[t.row], J.row(t.row), Jd.row(t.row)))
        return false;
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
    VecMap x(ptr_[B_X], m), xd(ptr_[B_XD], m), Z(ptr_[B_Z], n), Zd(ptr_[B_ZD], n), N(ptr_[B_N], n),
        Gxn(ptr_[B_GXN], m);
    RowMap J(ptr_[B_J], m, n), Jd(ptr_[B_JD], m, n);
    Ln = nu = Gn = std::nan("");
    if (!rows(q, v, x, J, Jd)) return 4;
    // ---- Z, the condition bound's trace and J^{+M} from J's block structure (unit rows of
    // the joint terms, general rows; task_algebra.hpp): f × f and g × g factors, no m × m one
    double trace = 0;
    if (!alg_.null_space(J, Z, trace)) return 2;
    // ---- condition: cond(J)² = cond(JJᵀ) ≤ ‖J‖_F² · trace((JJᵀ)⁻¹) (trace as bounded there,
    // exact for the unit rows); only a bound over cond_max² asks for the exact SVD
    // (accepted()), as in Python, so the fast path decides nothing the SVD would not
    const int status = J.squaredNorm() * trace > cond2_max_ ? 1 : 0;
    // ---- M = LLᵀ: M positive definite, and forward()'s q̈; Λ_n = Z M Zᵀ, N = Z M / Λ_n
    const auto &M = data_.M;
    const auto &C = data_.C;
    llt_.compute(M);
    if (llt_.info() != Eigen::Success) return 3;
    MZ_.noalias() = M * Z;
    Ln = Z.dot(MZ_);
    if (!alg_.factor(MZ_)) return 2;
    N = MZ_ / Ln;
    xd.noalias() = J * v;
    nu = N.dot(v);
    // ---- Żᵀ = Z (Z·y) − y, y = J^{+M} J̇ Zᵀ; 0 where every row is a joint's (J̇ = 0)
    if (alg_.general_rows() > 0) {
      JdZ_.noalias() = Jd * Z;
      alg_.jpm(JdZ_, yv_);
      Zd = Z * Z.dot(yv_) - yv_;
    } else {
      yv_.setZero();
      Zd.setZero();
    }
    // ---- Γ_xn = Λ_x (J M⁻¹ C − J̇) Zᵀ = J^{+M,T}(C Zᵀ − M y) (Λ_x J M⁻¹ = J^{+M,T}), Γ_n =
    // Z(C Zᵀ + M Żᵀ), J^{+M,T} g (Γ_x, which no controller uses, is formed in Python on access)
    CZ_.noalias() = C * Z;
    Gn = Z.dot(CZ_) + Zd.dot(MZ_);  // Z M Żᵀ = (M Zᵀ)·Żᵀ, M symmetric
    if (alg_.general_rows() > 0) {
      Mw_.noalias() = M * yv_;
      CZ_ -= Mw_;
    }
    alg_.jpmt(CZ_, Gxn);
    alg_.jpmt(data_.g, JpTg_);
    if (dense_) {  // the Python workspace's views: J^{+M} column by column, Λ_x = J^{+M,T}MJ^{+M}
      RowMap Lx(ptr_[B_LX], m, m), Jp(ptr_[B_JPM], n, m);
      for (int j = 0; j < m; ++j) {
        tm_.setZero(m);
        tm_[j] = 1.0;
        alg_.jpm(tm_, tn_);
        Jp.col(j) = tn_;
      }
      MJp_.noalias() = M * Jp;
      tmp_m_.noalias() = Jp.transpose() * MJp_;
      Lx = 0.5 * (tmp_m_ + tmp_m_.transpose());
    }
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
  // J^{+M,T} g (m) of the last update
  const VectorXd &JpTg() const { return JpTg_; }
  // ẋᵀΛ_xẋ = wᵀ M w with w = J^{+M} ẋ (Λ_x = J^{+M,T} M J^{+M}) at the last update's state, from
  // its factors: formed when asked (V_x's log, once per tick), not at every RK4 stage of a
  // continuous law
  double xLx() {
    alg_.jpm(vec(B_XD, m_), tn_);
    Mw_.noalias() = data_.M * tn_;
    return tn_.dot(Mw_);
  }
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
  TaskAlgebra alg_;
  Eigen::LLT<MatrixXd> llt_;
  bool dense_ = true;  // Λ_x and J^{+M} formed (the Python workspace reads them)
  MatrixXd MJp_, tmp_m_;
  mutable Eigen::Matrix<double, 3, Eigen::Dynamic> JwL_, JdwL_;  // orientation rows' scratch
  VectorXd tm_, tn_, yv_, MZ_, Mw_, JdZ_, CZ_, JpTg_;
};

}  // namespace vddo_core
