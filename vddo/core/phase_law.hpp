// The phase law (vddo.phase): the built-in orbits' ξ and its gradient (vddo.phase.orbits) and the
// VDDO-family laws on them (vddo.phase.laws).
#pragma once

#include "specs.hpp"
#include "tape.hpp"

namespace vddo_core {

// orbits.power for a whole exponent 0 ≤ e ≤ 64: the same products in the same order
inline double int_power(double x, int k) {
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

inline double power(double x, double e) {
  return (e == std::floor(e) && e >= 0 && e <= 64) ? int_power(x, static_cast<int>(e))
                                                   : std::pow(x, e);
}

// A VDDO-family law on a built-in orbit (vddo.phase.laws / orbits): ξ, a = ξ_ω, b = ξ_θ ω + Kξ;
// u = (w_m u₋ − a b)/(w + a²) (ZDA-VDDO: w = w_m = w_F; VDDO-IR: w = w_u, w_m = 0) or −b/a
// (VDDO; in the cancelled form a = ω̄Â, b = ω̄B̂ where it applies).
struct PhaseLaw {
  OrbitKind orbit = OrbitKind::ellipse;
  double oc[3] = {};  // the orbit's constants: ellipse a, b; super-ellipse n; spiric C1, C2, C3
  std::vector<double> fc, fs;  // Fourier: g's cosine [c0, a1 … aN] and sine [b1 … bN] terms
  Tape fx, ft, fw;             // formula: ξ̄, ∂ξ̄/∂θ̄, ∂ξ̄/∂ω̄
  double at = 1, aw = 1, thc = 0, omc = 0;  // Normalisation
  GainKind gain = GainKind::omega_squared;  // K_ω(α_ω ω)² or K_ω
  double Kw = 1;
  LawKind law = LawKind::zda_vddo;
  double w = 0.01, u0 = 0;
  bool cancelled = false;

  PhaseLaw() = default;
  explicit PhaseLaw(const PhaseLawSpec &s)
      : orbit(s.orbit.kind),
        at(s.orbit.alpha_theta),
        aw(s.orbit.alpha_omega),
        thc(s.orbit.theta_c),
        omc(s.orbit.omega_c),
        gain(s.gain),
        Kw(s.K_omega),
        law(s.kind),
        w(s.kind == LawKind::vddo ? 0.0 : s.w),
        u0(s.kind == LawKind::zda_vddo ? s.u0 : 0.0),
        cancelled(s.kind == LawKind::vddo && s.cancelled) {
    const OrbitSpec &o = s.orbit;
    const double c[3][3] = {{o.a, o.b, 0}, {o.n, 0, 0}, {o.C1, o.C2, o.C3}};
    if (orbit == OrbitKind::fourier) {
      if (o.cosine.empty() || o.sine.size() + 1 != o.cosine.size())
        throw std::invalid_argument(
            "PhaseLaw: a Fourier orbit needs N + 1 cosine and N sine terms");
      fc = o.cosine, fs = o.sine;
    } else if (orbit == OrbitKind::formula) {
      fx = Tape(o.xi), ft = Tape(o.d_theta), fw = Tape(o.d_omega);
    } else {
      for (int k = 0; k < 3; ++k) oc[k] = c[static_cast<int>(orbit)][k];
    }
  }
  bool has_memory() const { return law == LawKind::zda_vddo; }

  double xi(double th, double om) const {
    double gt, gw, dsq;
    return terms(at * (th - thc), aw * (om - omc), gt, gw, dsq);
  }

  double terms(double tb, double wb, double &gt, double &gw, double &dsq) const {
    if (orbit == OrbitKind::ellipse) {
      const double p = tb / oc[0], r = wb / oc[1];
      gt = 2.0 * tb / (oc[0] * oc[0]);
      gw = 2.0 * wb / (oc[1] * oc[1]);
      dsq = 1.0 / (oc[1] * oc[1]);
      return p * p + r * r - 1.0;
    }
    if (orbit == OrbitKind::super_ellipse) {
      const double n = oc[0], a_ = std::abs(tb), w_ = std::abs(wb);
      gt = n * power(a_, n - 1) * sign(tb);
      gw = n * power(w_, n - 1) * sign(wb);
      dsq = 0.5 * n * power(w_, n - 2.0);
      return power(a_, n) + power(w_, n) - 1.0;
    }
    if (orbit == OrbitKind::fourier) return fourier(tb, wb, gt, gw, dsq);
    if (orbit == OrbitKind::formula) {
      gt = ft(tb, wb), gw = fw(tb, wb), dsq = 0.0;  // not even in ω̄: no cancelled form
      return fx(tb, wb);
    }
    const double r2 = tb * tb + wb * wb;
    gt = 4 * tb * (r2 - oc[0]);
    gw = 4 * wb * (r2 - oc[1]);
    dsq = 2.0 * (tb * tb + wb * wb - oc[1]);
    return r2 * r2 - 2.0 * oc[0] * tb * tb - 2.0 * oc[1] * wb * wb + oc[2];
  }

  // ξ̄ = ρ̄² g(φ) − 1, ∇ξ̄ = (2θ̄g − ω̄g′, 2ω̄g + θ̄g′) with g(φ) = c₀ + Σ a_k cos kφ + b_k sin kφ,
  // the powers e^{ikφ} by repeated complex products, as FourierOrbit._scalar_terms
  double fourier(double tb, double wb, double &gt, double &gw, double &dsq) const {
    const double rho = std::sqrt(tb * tb + wb * wb);
    double zr = 1.0, zi = 0.0;
    if (rho > 0) zr = tb / rho, zi = wb / rho;
    double g = fc[0], dg = 0.0, kr = 1.0, ki = 0.0;
    for (size_t k = 1; k < fc.size(); ++k) {
      const double r = kr * zr - ki * zi, i = kr * zi + ki * zr;
      kr = r, ki = i;
      const double a = fc[k], b = fs[k - 1];
      g += a * kr + b * ki;
      dg += static_cast<double>(k) * (b * kr - a * ki);
    }
    gt = 2.0 * tb * g - wb * dg;
    gw = 2.0 * wb * g + tb * dg;
    dsq = 0.0;  // not even in ω̄: the cancelled form never applies
    return (tb * tb + wb * wb) * g - 1.0;
  }

  // u [rad/s²]; not finite where the law is incomputable
  double u(double th, double om, double u_prev) const {
    const double tb = at * (th - thc), wb = aw * (om - omc);
    double gt, gw, dsq;
    const double x = terms(tb, wb, gt, gw, dsq);
    double a, b;
    if (law == LawKind::vddo && cancelled) {
      a = 2.0 * aw * dsq;
      b = at * gt / aw + Kw * wb * x;
    } else {
      const double K = gain == GainKind::omega_squared ? Kw * ((aw * om) * (aw * om)) : Kw;
      a = aw * gw;
      b = at * gt * om + K * x;
    }
    if (law == LawKind::vddo) return a != 0 ? -b / a : std::nan("");
    if (law == LawKind::vddo_ir) return -a * b / (w + a * a);
    return (w * u_prev + a * (-b)) / (a * a + w);
  }
};

}  // namespace vddo_core
