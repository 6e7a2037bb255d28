// The phase law (vddo.phase): the built-in orbits' ξ and its gradient (vddo.phase.orbits) and the
// VDDO-family laws on them (vddo.phase.laws).
#pragma once

#include "common.hpp"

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

inline double sign(double x) { return x > 0 ? 1.0 : x < 0 ? -1.0 : x == 0 ? 0.0 : x; }  // np.sign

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

inline PhaseLaw parse_law(const py::dict &law) {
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

}  // namespace vddo_core
