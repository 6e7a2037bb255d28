// k VDDO-family laws, one per phase coordinate (vddo.control.coordinates.PhaseCoordinatesLaw),
// with the optional Kuramoto coupling of their orbits' time scales (vddo.phase.coupling):
//
//   τ_n = Λ_n u − Γ_xnᵀ ẋ + Γ_n ν + Z g ∈ Rᵏ,   u_i = λ_i² u'_i(θ_i, ω_i/λ_i) + λ̇_i ω_i/λ_i
//
// (λ = 1, λ̇ = 0 without a coupling), θ = s, ω = ṡ; derivation in docs/phase_coordinates.md.
#pragma once

#include "controller.hpp"
#include "coordinate_state.hpp"
#include "phase_law.hpp"

namespace vddo_core {

// the angle in (−π, π] [rad]: π − mod(π − a, 2π) with NumPy's mod (the divisor's sign)
inline double wrap_angle(double a) {
  double r = std::fmod(M_PI - a, 2.0 * M_PI);
  if (r < 0) r += 2.0 * M_PI;
  if (r == 0) r = 0.0;  // +0, as np.mod
  return M_PI - r;
}

// PhaseCoupling.scales: λ = 1 + (κ/Ω)c(φ(λ)), c = B sin e, e_p = wrap(φ_j − φ_i − Δ_p), by
// Newton steps from λ = 1 (the same steps, tolerance and clamps as the Python twin), then
// λ̇ = (κ/Ω) B (cos e ⊙ ė) with ė_p = λ_jΩ_j − λ_iΩ_i (B: +1 for the first of a pair, −1 the
// second; its products are written as the signed sums they are)
class Coupling {
 public:
  static constexpr int NEWTON_STEPS = 30;  // vddo.phase.coupling
  static constexpr double NEWTON_TOL = 1e-13;

  Coupling(const CouplingSpec &s, const std::vector<PhaseLaw> &laws)
      : k_(static_cast<int>(laws.size())), pairs_(s.pairs), gain_(s.gain) {
    const int p = static_cast<int>(pairs_.size());
    if (k_ < 2 || p < 1) throw std::invalid_argument("Coupling: two coordinates and one pair");
    if (static_cast<int>(s.phase_offset.size()) != p)
      throw std::invalid_argument("Coupling: one phase offset per pair");
    off_ = Eigen::Map<const VectorXd>(s.phase_offset.data(), p);
    std::vector<int> per(k_, 0);
    for (const auto &[i, j] : pairs_) {
      if (i < 0 || j < 0 || i >= k_ || j >= k_ || i == j)
        throw std::invalid_argument("Coupling: a pair of two coordinate indices");
      ++per[i], ++per[j];
    }
    at_.resize(k_), aw_.resize(k_), thc_.resize(k_), wc_.resize(k_), rate_.resize(k_);
    double bound = INFINITY;
    for (int i = 0; i < k_; ++i) {
      at_[i] = laws[i].at, aw_[i] = laws[i].aw, thc_[i] = laws[i].thc, wc_[i] = laws[i].omc;
      rate_[i] = at_[i] / aw_[i];
      if (per[i] > 0) bound = std::min(bound, rate_[i] / (2.0 * per[i]));
    }
    if (!(std::isfinite(gain_) && gain_ > 0 && gain_ <= bound * (1 + 1e-12)))
      throw std::invalid_argument("Coupling: the gain is in (0, Ω_i/(2 p_i)]");
    g_ = gain_ / rate_.array();
    tb_.resize(k_), y_.resize(k_), c_.resize(k_), G_.resize(k_), dphi_.resize(k_);
    D_.resize(k_, k_), de_.resize(p);
  }

  int pairs() const { return static_cast<int>(pairs_.size()); }

  // (λ, λ̇ [1/s], φ, e) at (θ, ω) ∈ Rᵏ each
  void scales(const VectorXd &th, const VectorXd &om, VectorXd &lam, VectorXd &lam_dot,
              VectorXd &phi, VectorXd &e) {
    const int p = pairs();
    lam.setOnes(k_), phi.resize(k_), e.resize(p), lam_dot.resize(k_);
    for (int i = 0; i < k_; ++i) tb_[i] = at_[i] * (th[i] - thc_[i]);
    for (int it = 0; it < NEWTON_STEPS; ++it) {
      for (int i = 0; i < k_; ++i) {
        y_[i] = -aw_[i] * (om[i] / lam[i] - wc_[i]);  // −ω̄'
        phi[i] = std::atan2(y_[i], tb_[i]);
      }
      errors(phi, e, true);
      c_.setZero();
      for (int q = 0; q < p; ++q) {
        const double se = std::sin(e[q]);
        c_[pairs_[q].first] += se, c_[pairs_[q].second] -= se;
      }
      for (int i = 0; i < k_; ++i) G_[i] = lam[i] - 1.0 - g_[i] * c_[i];
      if (G_.cwiseAbs().maxCoeff() < NEWTON_TOL) break;
      for (int i = 0; i < k_; ++i) {  // ∂φ/∂λ
        const double r2 = tb_[i] * tb_[i] + y_[i] * y_[i];
        dphi_[i] = tb_[i] * aw_[i] * om[i] / (lam[i] * lam[i] * std::max(r2, 1e-300));
      }
      // dG/dλ = I + diag(κ/Ω) B diag(cos e) Bᵀ diag(∂φ/∂λ)
      D_.setZero();
      for (int q = 0; q < p; ++q) {
        const auto [i, j] = pairs_[q];
        const double ce = std::cos(e[q]);
        D_(i, i) += g_[i] * ce, D_(j, j) += g_[j] * ce;
        D_(i, j) -= g_[i] * ce, D_(j, i) -= g_[j] * ce;
      }
      for (int i = 0; i < k_; ++i)
        for (int j = 0; j < k_; ++j) D_(i, j) = (i == j ? 1.0 : 0.0) + D_(i, j) * dphi_[j];
      lu_.compute(D_);
      lam -= lu_.solve(G_);
      lam = lam.cwiseMax(0.5).cwiseMin(1.5);
    }
    for (int q = 0; q < p; ++q) {  // ė on the time-scaled orbits, φ̇ = λΩ
      const auto [i, j] = pairs_[q];
      de_[q] = lam[j] * rate_[j] - lam[i] * rate_[i];
    }
    lam_dot.setZero();
    for (int q = 0; q < p; ++q) {
      const double t = std::cos(e[q]) * de_[q];
      lam_dot[pairs_[q].first] += t, lam_dot[pairs_[q].second] -= t;
    }
    lam_dot = g_.cwiseProduct(lam_dot);
  }

  // wrap(φ_j − φ_i [− Δ]) per pair (PhaseCoupling.errors / .differences)
  void errors(const VectorXd &phi, VectorXd &e, bool offset) const {
    e.resize(pairs());
    for (int q = 0; q < pairs(); ++q) {
      const double d = phi[pairs_[q].second] - phi[pairs_[q].first];
      e[q] = wrap_angle(offset ? d - off_[q] : d);
    }
  }

 private:
  int k_;
  std::vector<std::pair<int, int>> pairs_;
  double gain_;
  VectorXd off_, at_, aw_, thc_, wc_, rate_, g_, tb_, y_, c_, G_, dphi_, de_;
  MatrixXd D_;
  Eigen::PartialPivLU<MatrixXd> lu_;
};

class PhaseCoordinatesLaw {
 public:
  PhaseCoordinatesLaw(const PhaseCoordinatesSpec &s, int k) : k_(k) {
    for (const PhaseLawSpec &l : s.laws) laws_.emplace_back(l);
    if (static_cast<int>(laws_.size()) != k)
      throw std::invalid_argument("PhaseCoordinatesLaw: one law per phase coordinate");
    if (s.coupling) coupling_ = std::make_unique<Coupling>(*s.coupling, laws_);
    for (VectorXd *w : {&th_, &om_, &w_, &u_, &uo_, &uout_, &lam_, &lamd_, &phi_}) w->setZero(k);
    lam_.setOnes(), e_.setZero(p());
    u_prev_.resize(k);
    reset();
  }

  void reset() {
    for (int i = 0; i < k_; ++i) u_prev_[i] = laws_[i].u0;  // 0 but for ZDA-VDDO's u_{−1}
  }
  void commit() {
    for (int i = 0; i < k_; ++i)
      if (laws_[i].has_memory()) u_prev_[i] = u_[i];
  }
  bool has_memory() const {
    for (const PhaseLaw &l : laws_)
      if (l.has_memory()) return true;
    return false;
  }

  // τ_n (k) at the state; incomputable where the coordinates do not parametrise the
  // submanifold or a law divides by zero (u not finite)
  Outcome tau_n(const CoordinateState &ts, VectorXd &out) {
    if (!ts.coordinates_ok) return Outcome::incomputable;
    th_ = ts.s, om_ = ts.s_dot, w_ = om_;
    if (coupling_) {
      coupling_->scales(th_, om_, lam_, lamd_, phi_, e_);
      w_ = om_.cwiseQuotient(lam_);
    }
    for (int i = 0; i < k_; ++i) {
      uo_[i] = laws_[i].u(th_[i], w_[i], u_prev_[i]);
      if (!std::isfinite(uo_[i])) return Outcome::incomputable;
    }
    u_ = uo_;  // the laws' own u', remembered by those with memory
    uout_ = u_;
    if (coupling_)
      for (int i = 0; i < k_; ++i) uout_[i] = lam_[i] * lam_[i] * u_[i] + lamd_[i] * w_[i];
    out.noalias() = ts.Ln * uout_;
    out.noalias() -= ts.Gxn.transpose() * ts.xd;
    out.noalias() += ts.Gn * ts.nu;
    out.noalias() += ts.Zt.transpose() * ts.data().g;
    return Outcome::computed;
  }

  // row r of the law's log arrays (log_columns' order): its u, and the state quantities at
  // its last tau_n, or again at `measured` (the prediction's measured state) where given
  void log(const CoordinateState *measured, double *const *L, int r) {
    VectorXd th = th_, om = om_, lam = lam_, lamd, phi = phi_, e = e_;
    if (measured != nullptr) {
      th = measured->s, om = measured->s_dot;
      if (coupling_) coupling_->scales(th, om, lam, lamd, phi, e);
    }
    if (!coupling_)  // φ = atan2(−ω̄, θ̄) on each orbit (phase_angles)
      for (int i = 0; i < k_; ++i)
        phi[i] = std::atan2(-(laws_[i].aw * (om[i] - laws_[i].omc)),
                            laws_[i].at * (th[i] - laws_[i].thc));
    VectorXd xi(k_);
    for (int i = 0; i < k_; ++i) xi[i] = laws_[i].xi(th[i], om[i]);
    const VectorXd *col[] = {&th, &om, &uout_, &xi, &phi, &lam};
    int c = 0;
    for (; c < (coupling_ ? 6 : 5); ++c) row(L[c], r, k_) = *col[c];
    if (!coupling_) return;
    VectorXd d;
    coupling_->errors(phi, d, false);
    row(L[c++], r, p()) = d;
    row(L[c], r, p()) = e;
  }

  std::vector<LogColumn> log_columns() const {
    std::vector<LogColumn> c;
    for (const char *name : COORDINATE_LOGS) c.push_back({name, k_, true});
    if (coupling_) {
      c.push_back({COUPLING_LOGS[0], k_, true});
      for (int i = 1; i < 3; ++i) c.push_back({COUPLING_LOGS[i], p(), true});
    }
    return c;
  }

 private:
  int p() const { return coupling_ ? coupling_->pairs() : 0; }
  static VecMap row(double *L, int r, int width) {
    return VecMap(L + static_cast<size_t>(r) * width, width);
  }

  int k_;
  std::vector<PhaseLaw> laws_;
  std::unique_ptr<Coupling> coupling_;
  std::vector<double> u_prev_;
  VectorXd th_, om_, w_, u_, uo_, uout_, lam_, lamd_, phi_, e_;
};

}  // namespace vddo_core
