// The task state of k phase coordinates (vddo.task.coordinates.PhaseCoordinateState): m = n − k
// constraint rows x(q) (J ∈ R^{m×n}) and k one-row coordinates s(q) (S ∈ R^{k×n}); with
// A = [J; S] ∈ R^{n×n} (docs/phase_coordinates.md)
//
//   Zᵀ = A⁻¹[0; I_k] (n × k),  Żᵀ = −A⁻¹[J̇; Ṡ]Zᵀ,  Λ_x = (J M⁻¹ Jᵀ)⁻¹ (m × m),
//   Λ_n = Z M Zᵀ (k × k),  N = Λ_n⁻¹ Z M (k × n),  ẋ = J v,  ν = N v,  ṡ = S v,
//   Γ_xn = Λ_x(J M⁻¹ C − J̇)Zᵀ (m × k),  Γ_n = Z(C Zᵀ + M Żᵀ) (k × k),  J^{+M,T} g = Λ_x J M⁻¹ g.
//
// Pinocchio's pass and the rows are the Snapshot's (snapshot.hpp: robot, frame_jacobians, rows,
// fill); the algebra runs on factorisations: LLT of M and of J M⁻¹ Jᵀ, PartialPivLU of A, LLT of
// Λ_n. Where cond(A) > cond_max the coordinates do not parametrise the submanifold: the
// null-space quantities are NaN and coordinates_ok is false (the law refuses the tick).
#pragma once

#include "snapshot.hpp"

namespace vddo_core {

class CoordinateState {
 public:
  CoordinateState(const pin::Model &model, pin::Data &data, const std::vector<Term> &terms,
                  const std::vector<TermSpec> &coordinates, double cond_max)
      : k(static_cast<int>(coordinates.size())),
        n(model.nv),
        m(model.nv - k),
        cond_max_(cond_max),
        snap_(model, data, terms, cond_max, false, k) {
    if (k < 1 || m < 1) throw std::invalid_argument("CoordinateState: needs 1 <= k <= nv - 1");
    for (const TermSpec &c : coordinates) {
      Term t = parse_term(c, 1, model.nframes);
      if (t.kind >= 4) throw std::invalid_argument("CoordinateState: a coordinate is one row");
      if (t.kind >= 2) t.frame = snap_.slot(t.frame);
      coords_.push_back(t);
    }
    x.setZero(m), xd.setZero(m), J.setZero(m, n), Jd.setZero(m, n);
    s.setZero(k), s_dot.setZero(k), S.setZero(k, n), Sd.setZero(k, n);
    A_.setZero(n, n), Ad_.setZero(n, n), E_.setZero(n, k);
    E_.bottomRows(k).setIdentity();
    nu.setConstant(k, NAN), Zt.setConstant(n, k, NAN), Zdt.setConstant(n, k, NAN);
    N.setConstant(k, n, NAN), Ln.setConstant(k, k, NAN), Gxn.setConstant(m, k, NAN);
    Gn.setConstant(k, k, NAN);
  }

  const pin::Data &data() const { return snap_.data(); }

  // Pinocchio's pass, the rows and the k-D quantities at (q, v). false: the state is refused
  // (a planar angle undefined, J rank-deficient beyond cond_max, M not positive definite; the
  // Python twin raises there). true with coordinates_ok false: the null-space part is NaN.
  bool update(const VectorXd &q, const VectorXd &v) {
    snap_.robot(q, v);
    snap_.frame_jacobians();
    VecMap xm(x.data(), m);
    RowMap Jm(J.data(), m, n), Jdm(Jd.data(), m, n);
    if (!snap_.rows(q, v, xm, Jm, Jdm)) return false;
    for (int i = 0; i < k; ++i)
      if (!snap_.fill(coords_[i], q, v, s[i], S.row(i), Sd.row(i))) return false;
    s_dot.noalias() = S * v;
    const auto &M = data().M;
    const auto &C = data().C;
    // cond(J)² ≤ ‖J‖_F²·trace((JJᵀ)⁻¹) first, the SVD only past it (TaskState._check_rank)
    jj_.compute(J * J.transpose());
    const bool bound_ok =
        jj_.info() == Eigen::Success &&
        J.squaredNorm() * jj_.solve(MatrixXd::Identity(m, m)).trace() <= cond_max_ * cond_max_;
    if (!bound_ok) {
      if (!J.allFinite()) return false;
      Eigen::JacobiSVD<MatrixXd> svd(J);
      const auto &sv = svd.singularValues();
      if (!(sv[m - 1] > sv[0] / cond_max_) || jj_.info() != Eigen::Success) return false;
    }
    llt_.compute(M);
    if (llt_.info() != Eigen::Success) return false;
    MiJt_ = llt_.solve(J.transpose());  // M⁻¹Jᵀ (n × m)
    W_.compute(J * MiJt_);              // Λ_x⁻¹ = J M⁻¹ Jᵀ
    if (W_.info() != Eigen::Success) return false;
    xd.noalias() = J * v;
    JpTg = W_.solve(MiJt_.transpose() * data().g);  // Λ_x J M⁻¹ g
    xLx = xd.dot(W_.solve(xd));
    coordinates_ok = coordinates(M, C, v);
    if (!coordinates_ok) {
      for (MatrixXd *b : {&Zt, &Zdt, &N, &Ln, &Gxn, &Gn}) b->setConstant(NAN);
      nu.setConstant(NAN);
    }
    return true;
  }

  // a ← M⁻¹a from the last update's factor of M
  void solve_M(VectorXd &a) const { llt_.solveInPlace(a); }

  const int k, n, m;
  VectorXd x, xd, s, s_dot, nu, JpTg;
  RowMat J, Jd, S, Sd;
  MatrixXd Zt, Zdt, N, Ln, Gxn, Gn;  // Zᵀ, Żᵀ (n × k), N (k × n), Λ_n, Γ_xn (m × k), Γ_n
  double xLx = 0, cond = NAN;        // ẋᵀΛ_xẋ; cond([J; S]) (or its bound where accepted)
  bool coordinates_ok = false;

 private:
  // the null-space part from A = [J; S]; false where cond(A) > cond_max (or A is singular)
  template <class MM, class CM>
  bool coordinates(const MM &M, const CM &C, const VectorXd &v) {
    A_.topRows(m) = J, A_.bottomRows(k) = S;
    lu_.compute(A_);
    const auto d = lu_.matrixLU().diagonal();
    if (!d.allFinite() || !(d.cwiseAbs().minCoeff() > 0.0)) {
      cond = INFINITY;
      return false;
    }
    // cond(A) ≤ ‖A‖_F‖A⁻¹‖_F (at most √n above it; A⁻¹ only for this norm), the SVD past it
    cond = std::sqrt(A_.squaredNorm() * lu_.inverse().squaredNorm());
    if (!(cond <= cond_max_)) {
      Eigen::JacobiSVD<MatrixXd> svd(A_);
      const auto &sv = svd.singularValues();
      cond = sv[0] / std::max(sv[n - 1], 1e-300);
      if (!(cond <= cond_max_)) return false;
    }
    Zt = lu_.solve(E_);  // A⁻¹[0; I_k]
    Ad_.topRows(m) = Jd, Ad_.bottomRows(k) = Sd;
    Zdt = -lu_.solve(Ad_ * Zt);
    MZt_.noalias() = M * Zt;
    Ln.noalias() = Zt.transpose() * MZt_;
    Ln = 0.5 * (Ln + Ln.transpose()).eval();
    lln_.compute(Ln);
    if (lln_.info() != Eigen::Success) return false;
    N = lln_.solve(MZt_.transpose());  // Λ_n⁻¹ Z M
    nu.noalias() = N * v;
    // Γ_xn = Λ_x(J M⁻¹ C − J̇)Zᵀ = Λ_x((M⁻¹Jᵀ)ᵀ C Zᵀ − J̇ Zᵀ)
    CZt_.noalias() = C * Zt;
    Gxn = W_.solve(MiJt_.transpose() * CZt_ - Jd * Zt);
    Gn.noalias() = Zt.transpose() * (CZt_ + M * Zdt);
    return true;
  }

  double cond_max_;
  Snapshot snap_;
  std::vector<Term> coords_;
  MatrixXd A_, Ad_, E_, MiJt_, MZt_, CZt_;
  Eigen::LLT<MatrixXd> llt_, jj_, W_, lln_;
  Eigen::PartialPivLU<MatrixXd> lu_;
};

}  // namespace vddo_core
