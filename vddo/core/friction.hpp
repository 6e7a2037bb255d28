// Smooth viscous + Coulomb friction (vddo.dynamics.friction.Friction), the one model of it in the
// core: the plant's friction (plant_dynamics.hpp) and the controllers' compensation of it.
#pragma once

#include "specs.hpp"

namespace vddo_core {

struct Friction {
  VectorXd bv, bc;      // b_v [N·m·s/rad], b_c [N·m] (nv)
  double eps = 0.01;    // ε [rad/s]
  bool active = false;  // a coefficient is non-zero (Friction.active)

  Friction() = default;
  Friction(const FrictionSpec &s, int n) : bv(s.viscous), bc(s.coulomb), eps(s.eps) {
    if (bv.size() != n || bc.size() != n || !(eps > 0))
      throw std::invalid_argument("friction: viscous, coulomb (nv each) and eps > 0");
    active = bv.cwiseAbs().maxCoeff() > 0 || bc.cwiseAbs().maxCoeff() > 0;
  }

  // −τ_f(v) = b_v ⊙ v + b_c ⊙ tanh(v/ε) [N·m]: what friction takes, what a compensation adds
  template <class V>
  auto loss(const V &v) const {
    return bv.cwiseProduct(v) + bc.cwiseProduct((v / eps).array().tanh().matrix());
  }
};

}  // namespace vddo_core
