// The constraint-space law ConstraintPD (vddo.control.constraint, G20) at a task snapshot.
#pragma once

#include "snapshot.hpp"
#include "specs.hpp"

namespace vddo_core {

struct ConstraintPD {
  MatrixXd Kx, Dx;

  ConstraintPD(const ConstraintPDSpec &s, int m) : Kx(s.K_x), Dx(s.D_x) {
    if (Kx.rows() != m || Kx.cols() != m || Dx.rows() != m || Dx.cols() != m)
      throw py::value_error("ConstraintPD: K_x and D_x must be m × m");
  }

  // τ_x = Γ_xn ν + J^{+M,T} g − D_x ẋ − K_x x (G20)
  void tau_x(const Snapshot &ts, VectorXd &out) const {
    const int n = ts.n(), m = ts.m();
    auto x = ts.vec(B_X, m), xd = ts.vec(B_XD, m), Gxn = ts.vec(B_GXN, m);
    auto Jp = ts.mat(B_JPM, n, m);
    out.noalias() = Gxn * ts.nu + Jp.transpose() * ts.data().g;
    out.noalias() -= Dx * xd + Kx * x;
  }

  // V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x
  double V_x(const Snapshot &ts) const {
    const int m = ts.m();
    auto x = ts.vec(B_X, m), xd = ts.vec(B_XD, m);
    const auto Lx = ts.mat(B_LX, m, m);
    return 0.5 * xd.dot(Lx * xd) + 0.5 * x.dot(Kx * x);
  }
};

}  // namespace vddo_core
