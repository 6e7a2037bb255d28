// The letter's phase batch (vddo.sim.phase_batch): many independent one-joint trials at once.
#pragma once

#include "phase_law.hpp"
#include "py_common.hpp"

namespace vddo_core {

// The exact-step branch of vddo.sim.simulate_phase_batch for the built-in orbits: every trial
// (column) independent, per tick its orbit terms, its law's u and the exact held-acceleration
// step, operation for operation the NumPy branch's (equal bit for bit, tested; the core is
// built with -ffp-contract=off). Layout of ci (B, 4) int64 and cf (B, 16) float64 as
// phase_batch._phase_columns writes them; TH, OM (K+1, B), U (K, B), inc (B) written.
inline void phase_batch(
    py::array_t<int64_t, py::array::c_style> ci_a, py::array_t<double, py::array::c_style> cf_a,
    py::array_t<double, py::array::c_style> th_a, py::array_t<double, py::array::c_style> om_a,
    py::array_t<double, py::array::c_style> up_a, py::array_t<double, py::array::c_style> TH_a,
    py::array_t<double, py::array::c_style> OM_a, py::array_t<double, py::array::c_style> U_a,
    py::array_t<int64_t, py::array::c_style> inc_a, long K, double dt, double c2, double I,
    double I_hat) {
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
}  // namespace vddo_core
