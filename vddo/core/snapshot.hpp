// The task state at one state (vddo.task.state): Pinocchio's pass, the constraint rows and the
// null-space quantities into ten output blocks; the TaskState's workspace or an own buffer.
#pragma once

#include "pin_calls.hpp"
#include "terms.hpp"

namespace vddo_core {

// the output blocks of the TaskState workspace, in vddo.task.state._BLOCKS order
enum Block { B_X, B_XD, B_J, B_JD, B_Z, B_ZD, B_LX, B_JPM, B_N, B_GXN, NBLOCKS };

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
    for (const Term &t : terms_)
      if (!fill(t, q, v, x[t.row], J.row(t.row), Jd.row(t.row))) return 4;
    // ---- Z from a Householder QR of Jᵀ = Q [R; 0]: u = Q e_n spans J's null space and
    // det[J; uᵀ] = det R · det Q, so Z = ±u oriented as the generalised cross product z
    // (z_i = (−1)^i det J₋ᵢ, det[J; zᵀ] = (−1)^{n−1}|z|²). A function of J alone.
    qr_.compute(J.transpose());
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
    // ---- condition: cond(J)² = cond(JJᵀ) ≤ ‖J‖_F² · trace((JJᵀ)⁻¹) with trace((RᵀR)⁻¹) =
    // ‖R⁻¹‖_F² ≤ m ‖R⁻¹‖₁², ‖R⁻¹‖₁ estimated in O(m²) (inv_norm1) and taken 3× (the estimate
    // is a lower bound, rarely below a third of the truth): at most about 9m³ above the
    // truth; only a bound over cond_max² asks for the exact SVD (accepted()), as in Python
    const double r1 = 3.0 * inv_norm1();
    const int status = J.squaredNorm() * m * r1 * r1 > cond2_max_ ? 1 : 0;
    // ---- with M = LLᵀ and W = L⁻¹Jᵀ: J M⁻¹ Jᵀ = WᵀW = Λ_x⁻¹ = L₀L₀ᵀ, M⁻¹Jᵀ = L⁻ᵀW, so
    // Λ_x b = L₀⁻ᵀL₀⁻¹b and J^{+M} b = L⁻ᵀW Λ_x b: every product below is a solve with these
    // two factors (O(n² + m²) per vector); Λ_x and J^{+M} themselves are formed only for the
    // Python workspace (dense_)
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
    l0_.compute(A0_);  // reads the lower triangle
    if (l0_.info() != Eigen::Success) return 2;
    if (dense_) {
      Li0_.setIdentity(m, m);
      l0_.matrixL().solveInPlace(Li0_);
      RowMap Lx(ptr_[B_LX], m, m), Jp(ptr_[B_JPM], n, m);
      if (small) {  // Λ_x = L₀⁻ᵀL₀⁻¹: its lower triangle, mirrored (exactly symmetric)
        tmp_m_.noalias() = Li0_.transpose().lazyProduct(Li0_);
      } else {
        tmp_m_.setZero(m, m);
        tmp_m_.selfadjointView<Eigen::Lower>().rankUpdate(Li0_.transpose());
      }
      Lx = tmp_m_.selfadjointView<Eigen::Lower>();
      MiJt_ = W_;
      llt_.matrixU().solveInPlace(MiJt_);
      if (small)
        Jp.noalias() = MiJt_.lazyProduct(Lx);
      else
        Jp.noalias() = MiJt_ * Lx;
    }
    // ---- Żᵀ = Z (Z·y) − y, y = J^{+M} J̇ Zᵀ
    JdZ_.noalias() = Jd * Z;
    tm_ = JdZ_;
    l0_.solveInPlace(tm_);
    yv_.noalias() = W_ * tm_;
    llt_.matrixU().solveInPlace(yv_);
    Zd = Z * Z.dot(yv_) - yv_;
    // ---- Λ_n = Z M Zᵀ, N = Z M / Λ_n, ẋ = J v, ν = N v, ẋᵀΛ_xẋ = |L₀⁻¹ẋ|²
    MZ_.noalias() = M * Z;
    Ln = Z.dot(MZ_);
    N = MZ_ / Ln;
    xd = J * v;
    nu = N.dot(v);
    tm_ = xd;
    l0_.matrixL().solveInPlace(tm_);
    xLx_ = tm_.squaredNorm();
    // ---- Γ_xn = Λ_x (J M⁻¹ C − J̇) Zᵀ = Λ_x (Wᵀ L⁻¹ C Zᵀ − J̇ Zᵀ) (Γ_x, which no controller
    // uses, is formed in Python on access), Γ_n = Z(C Zᵀ + M Żᵀ), J^{+M,T} g = Λ_x Wᵀ L⁻¹ g
    CZ_.noalias() = C * Z;
    Gn = Z.dot(CZ_) + Zd.dot(MZ_);  // Z M Żᵀ = (M Zᵀ)·Żᵀ, M symmetric
    llt_.matrixL().solveInPlace(CZ_);
    tm_.noalias() = W_.transpose() * CZ_;
    tm_ -= JdZ_;
    l0_.solveInPlace(tm_);
    Gxn = tm_;
    gl_ = data_.g;
    llt_.matrixL().solveInPlace(gl_);
    JpTg_.noalias() = W_.transpose() * gl_;
    l0_.solveInPlace(JpTg_);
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

  // ‖R⁻¹‖₁ of the QR's triangle R (m × m), estimated with Hager's method as refined by Higham
  // (LAPACK's xLACN2, as in xTRCON): a few solves with R and Rᵀ, O(m²); a lower bound, in
  // practice the exact value or close to it. Non-finite where R is singular.
  double inv_norm1() {
    const int m = m_;
    const auto R = qr_.matrixQR().topLeftCorner(m, m).triangularView<Eigen::Upper>();
    est_x_.setConstant(m, 1.0 / m);
    double est = 0;
    int j_prev = -1;
    for (int it = 0; it < 5; ++it) {
      est_y_ = est_x_;
      R.solveInPlace(est_y_);
      const double e = est_y_.lpNorm<1>();
      if (!std::isfinite(e)) return e;
      if (it > 0 && e <= est) break;
      est = e;
      for (int i = 0; i < m; ++i) est_y_[i] = est_y_[i] >= 0 ? 1.0 : -1.0;
      R.transpose().solveInPlace(est_y_);  // z = R⁻ᵀ sign(y)
      int j = 0;
      est_y_.cwiseAbs().maxCoeff(&j);
      if (it > 0 && (j == j_prev || std::abs(est_y_[j]) <= est_y_.dot(est_x_))) break;
      j_prev = j;
      est_x_.setZero();
      est_x_[j] = 1.0;
    }
    // Higham's alternating vector, which catches the cases the iteration misses
    for (int i = 0; i < m; ++i)
      est_x_[i] = (i % 2 ? -1.0 : 1.0) * (1.0 + (m > 1 ? double(i) / (m - 1) : 0.0));
    R.solveInPlace(est_x_);
    return std::max(est, 2.0 * est_x_.lpNorm<1>() / (3.0 * m));
  }

  int n() const { return n_; }
  int m() const { return m_; }
  const pin::Data &data() const { return data_; }
  // J^{+M,T} g (m) and ẋᵀΛ_xẋ of the last update
  const VectorXd &JpTg() const { return JpTg_; }
  double xLx() const { return xLx_; }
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
  bool dense_ = true;  // Λ_x and J^{+M} formed (the Python workspace reads them)
  MatrixXd W_, Li0_, MiJt_, A0_, tmp_m_;
  VectorXd tm_, yv_, MZ_, JdZ_, CZ_, gl_, JpTg_, est_x_, est_y_;
  double xLx_ = 0;
};

}  // namespace vddo_core
