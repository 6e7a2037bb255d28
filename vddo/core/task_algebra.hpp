// The snapshot's null-space algebra on the block structure of J (vddo.task.state, G5–G14): a
// joint term's row is a unit row e_cᵀ, so with the rows ordered (G general, P unit) and the
// columns (F free, H held by the unit rows, in the order of P)
//
//     J = [A  B]   A: g × f, B: g × p, f = g + 1 (m = n − 1),
//         [0  I]
//
// and everything the tick needs comes from f × f and g × g factors instead of m × m ones:
// - Z = [z_F; 0] with A z_F = 0: a Householder QR of Aᵀ (f × g), oriented as the generalised
//   cross product (det[J; Zᵀ] > 0 up to (−1)^{n−1}, the rows' and columns' permutation signs);
// - J^{+M} b is the w with J w = b and N w = 0 (N ∝ Z M): w_H = b_P and
//   Φ w_F = [b_G − B b_P; −(MZ)_H·b_P], Φ = [A; (MZ)_Fᵀ] (f × f, one LU per tick); its
//   transpose J^{+M,T} y from Φᵀ. Λ_x = J^{+M,T} M J^{+M} is only ever applied.
// - trace((JJᵀ)⁻¹) = p + ‖R_A⁻¹‖_F² + ‖R_A⁻ᵀB‖_F² (AAᵀ = R_AᵀR_A) ≤ p + gρ²(1 + ‖B‖_F²),
//   ρ ≥ ‖R_A⁻¹‖₁ estimated in O(g²) (inv_norm1, taken 3×): the condition bound's trace.
// For a robot held joint by joint (the bench's 60-link chain: g = 0, f = 1) this is O(n);
// with general rows only (p = 0) Φ = [J; Z M] is the n × n matrix J_N scaled, one LU.
#pragma once

#include <algorithm>

#include "common.hpp"

namespace vddo_core {

class TaskAlgebra {
 public:
  // unit[r]: the column of row r where it is a unit row by construction (a joint term), −1
  // where it is general (any other term, a row the Python side fills)
  void setup(int n, const std::vector<int> &unit) {
    n_ = n;
    const int m = n - 1;
    std::vector<char> held(n, 0);
    for (int r = 0; r < m; ++r) {
      const int c = unit[r];
      if (c < 0) {
        gr_.push_back(r);
        continue;
      }
      if (held[c]) dup_ = true;  // two rows e_cᵀ: J loses rank at every state
      held[c] = 1;
      pr_.push_back(r);
      hc_.push_back(c);
    }
    for (int c = 0; c < n; ++c)
      if (!held[c]) fc_.push_back(c);
    g_ = static_cast<int>(gr_.size());
    p_ = static_cast<int>(pr_.size());
    f_ = static_cast<int>(fc_.size());
    if (dup_) return;
    // det of [J; Zᵀ] with its rows as (G, Z, P) and its columns as (F, H): ± det[A; z_Fᵀ]
    std::vector<int> rows(gr_), cols(fc_);
    rows.push_back(m);
    rows.insert(rows.end(), pr_.begin(), pr_.end());
    cols.insert(cols.end(), hc_.begin(), hc_.end());
    sign_ = ((n % 2) ? 1.0 : -1.0) * parity(rows) * parity(cols);  // (−1)^{n−1} · perms
    A_.setZero(g_, f_);
    B_.setZero(g_, p_);
    Phi_.setZero(f_, f_);
    for (VectorXd *w : {&zf_, &rf_, &wf_, &yf_, &t_, &sc_}) w->setZero(f_);
    for (VectorXd *w : {&bp_, &rp_, &mzh_}) w->setZero(p_);
  }

  // the number g of general rows (the others are joints' unit rows, whose J̇ rows are 0)
  int general_rows() const { return g_; }

  // Z (n) from J (m × n); trace ≥ trace((JJᵀ)⁻¹). false: J rank-deficient.
  template <class JM, class ZV>
  bool null_space(const JM &J, ZV &Z, double &trace) {
    if (dup_) return false;
    for (int i = 0; i < g_; ++i) {
      for (int j = 0; j < f_; ++j) A_(i, j) = J(gr_[i], fc_[j]);
      for (int k = 0; k < p_; ++k) B_(i, k) = J(gr_[i], hc_[k]);
    }
    double s = sign_;
    trace = p_;
    zf_.setZero();
    zf_[f_ - 1] = 1.0;
    if (g_ > 0) {
      // Aᵀ = Q [R; 0]: u = Q e_f spans A's null space and det[A; uᵀ] = det R · det Q
      qa_.compute(A_.transpose());
      for (int i = 0; i < g_; ++i) {
        const double rii = qa_.matrixQR()(i, i);
        if (!(std::abs(rii) > 0.0) || !std::isfinite(rii)) return false;
        if (rii < 0) s = -s;
        if (qa_.hCoeffs()[i] != 0.0) s = -s;  // a reflection: det −1
      }
      zf_.applyOnTheLeft(qa_.householderQ());
      const double rho = 3.0 * inv_norm1();
      trace += g_ * rho * rho * (1.0 + B_.squaredNorm());
    }
    Z.setZero();
    for (int j = 0; j < f_; ++j) Z[fc_[j]] = s * zf_[j];
    return true;
  }

  // Φ = [A; (MZ)_Fᵀ] factorised (MZ = M Zᵀ); false where it is singular
  bool factor(const VectorXd &MZ) {
    Phi_.topRows(g_) = A_;
    for (int j = 0; j < f_; ++j) Phi_(g_, j) = MZ[fc_[j]];
    for (int k = 0; k < p_; ++k) mzh_[k] = MZ[hc_[k]];
    if (f_ == 1) {  // every row but one a joint's (the held chains): Φ is the scalar (MZ)_F
      phi_ = Phi_(0, 0);
      return std::isfinite(phi_) && std::abs(phi_) > 0.0;
    }
    lu_.compute(Phi_);
    const auto d = lu_.matrixLU().diagonal();
    return d.allFinite() && d.cwiseAbs().minCoeff() > 0.0;
  }

  // w = J^{+M} b (b: m, w: n)
  template <class BV, class WV>
  void jpm(const BV &b, WV &w) {
    for (int k = 0; k < p_; ++k) bp_[k] = b[pr_[k]];
    for (int i = 0; i < g_; ++i) rf_[i] = b[gr_[i]];
    if (g_ > 0) rf_.head(g_).noalias() -= B_ * bp_;
    rf_[g_] = -mzh_.dot(bp_);
    solve(rf_, wf_);
    for (int j = 0; j < f_; ++j) w[fc_[j]] = wf_[j];
    for (int k = 0; k < p_; ++k) w[hc_[k]] = bp_[k];
  }

  // r = J^{+M,T} y (y: n, r: m): [t_G; y_H − Bᵀt_G − (MZ)_H t_g] with t = Φ⁻ᵀ y_F
  template <class YV, class RV>
  void jpmt(const YV &y, RV &r) {
    for (int j = 0; j < f_; ++j) yf_[j] = y[fc_[j]];
    solve_transposed(yf_, t_);
    for (int k = 0; k < p_; ++k) rp_[k] = y[hc_[k]] - t_[g_] * mzh_[k];
    if (g_ > 0) rp_.noalias() -= B_.transpose() * t_.head(g_);
    for (int i = 0; i < g_; ++i) r[gr_[i]] = t_[i];
    for (int k = 0; k < p_; ++k) r[pr_[k]] = rp_[k];
  }

 private:
  // x = Φ⁻¹ b and x = Φ⁻ᵀ b (Φ = P⁻¹LU): PartialPivLU's solve and transposed solve step for step
  // (the same operations, so the same numbers) without the temporary its permutation product
  // allocates on every call, a third of these solves' time at f = 1 (perf, issue 22)
  // (f = 1: the 1 × 1 LU's own steps, P = L = 1, U = φ)
  void solve(const VectorXd &b, VectorXd &x) const {
    if (f_ == 1) {
      x[0] = b[0] / phi_;
      return;
    }
    const auto &P = lu_.permutationP().indices();
    for (int i = 0; i < f_; ++i) x[P[i]] = b[i];
    lu_.matrixLU().triangularView<Eigen::UnitLower>().solveInPlace(x);
    lu_.matrixLU().triangularView<Eigen::Upper>().solveInPlace(x);
  }
  void solve_transposed(const VectorXd &b, VectorXd &x) {
    if (f_ == 1) {
      x[0] = b[0] / phi_;
      return;
    }
    sc_ = b;
    lu_.matrixLU().triangularView<Eigen::Upper>().transpose().solveInPlace(sc_);
    lu_.matrixLU().triangularView<Eigen::UnitLower>().transpose().solveInPlace(sc_);
    const auto &P = lu_.permutationP().indices();
    for (int i = 0; i < f_; ++i) x[i] = sc_[P[i]];
  }

  // the sign of the permutation that sorts `order`
  static double parity(std::vector<int> order) {
    double s = 1.0;
    for (size_t i = 0; i < order.size(); ++i)
      while (order[i] != static_cast<int>(i)) {
        std::swap(order[i], order[order[i]]);
        s = -s;
      }
    return s;
  }

  // ‖R_A⁻¹‖₁ of the QR's triangle (g × g), estimated with Hager's method as refined by Higham
  // (LAPACK's xLACN2, as in xTRCON): a few solves with R and Rᵀ, O(g²); a lower bound, in
  // practice the exact value or close to it
  double inv_norm1() {
    const int g = g_;
    const auto R = qa_.matrixQR().topLeftCorner(g, g).triangularView<Eigen::Upper>();
    ex_.setConstant(g, 1.0 / g);
    double est = 0;
    int j_prev = -1;
    for (int it = 0; it < 5; ++it) {
      ey_ = ex_;
      R.solveInPlace(ey_);
      const double e = ey_.lpNorm<1>();
      if (!std::isfinite(e)) return e;
      if (it > 0 && e <= est) break;
      est = e;
      for (int i = 0; i < g; ++i) ey_[i] = ey_[i] >= 0 ? 1.0 : -1.0;
      R.transpose().solveInPlace(ey_);  // z = R⁻ᵀ sign(y)
      int j = 0;
      ey_.cwiseAbs().maxCoeff(&j);
      if (it > 0 && (j == j_prev || std::abs(ey_[j]) <= ey_.dot(ex_))) break;
      j_prev = j;
      ex_.setZero();
      ex_[j] = 1.0;
    }
    // Higham's alternating vector, which catches the cases the iteration misses
    for (int i = 0; i < g; ++i)
      ex_[i] = (i % 2 ? -1.0 : 1.0) * (1.0 + (g > 1 ? double(i) / (g - 1) : 0.0));
    R.solveInPlace(ex_);
    return std::max(est, 2.0 * ex_.lpNorm<1>() / (3.0 * g));
  }

  int n_ = 0, g_ = 0, p_ = 0, f_ = 0;
  bool dup_ = false;
  double sign_ = 1.0, phi_ = 0.0;
  std::vector<int> gr_, pr_, hc_, fc_;
  MatrixXd A_, B_, Phi_;
  Eigen::HouseholderQR<MatrixXd> qa_;
  Eigen::PartialPivLU<MatrixXd> lu_;
  VectorXd zf_, rf_, wf_, yf_, t_, sc_, bp_, rp_, mzh_, ex_, ey_;
};

}  // namespace vddo_core
