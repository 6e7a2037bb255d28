// The constraint-space law ConstraintPD (vddo.control.constraint, G20) at a task snapshot.
#pragma once

#include "coordinate_state.hpp"
#include "specs.hpp"

namespace vddo_core {

struct ConstraintPD {
  MatrixXd Kx, Dx;

  ConstraintPD(const ConstraintPDSpec &s, int m) : Kx(s.K_x), Dx(s.D_x) {
    if (Kx.rows() != m || Kx.cols() != m || Dx.rows() != m || Dx.cols() != m)
      throw std::invalid_argument("ConstraintPD: K_x and D_x must be m × m");
  }

  // τ_x = Γ_xn ν + J^{+M,T} g − D_x ẋ − K_x x (G20)
  void tau_x(const Snapshot &ts, VectorXd &out) const {
    const int m = ts.m();
    auto x = ts.vec(B_X, m), xd = ts.vec(B_XD, m), Gxn = ts.vec(B_GXN, m);
    out.noalias() = Gxn * ts.nu + ts.JpTg();  // J^{+M,T} g from the snapshot's factors
    out.noalias() -= Dx * xd + Kx * x;
  }

  // V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x
  double V_x(Snapshot &ts) const {
    const int m = ts.m();
    auto x = ts.vec(B_X, m);
    return 0.5 * ts.xLx() + 0.5 * x.dot(Kx * x);  // ẋᵀΛ_xẋ from the factors
  }

  // the same on the task state of k phase coordinates (Γ_xn ν with ν ∈ Rᵏ)
  void tau_x(const CoordinateState &ts, VectorXd &out) const {
    out.noalias() = ts.Gxn * ts.nu + ts.JpTg;
    out.noalias() -= Dx * ts.xd + Kx * ts.x;
  }
  double V_x(const CoordinateState &ts) const { return 0.5 * ts.xLx + 0.5 * ts.x.dot(Kx * ts.x); }
};

}  // namespace vddo_core
