// Pinocchio's algorithms through the instantiations libpinocchio_default exports: with
// PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION (setup.py) its headers declare them `extern template`
// for Eigen::Ref<const VectorXd> arguments, so a call whose vectors are of exactly that type
// links to the library's code instead of instantiating the template here. Why: the library's
// build is faster (10–12 % over 4 aba, issue 22) and the core's compile shorter and smaller.
// Same algorithms, same numbers to round-off.
#pragma once

#include "common.hpp"

namespace vddo_core {
namespace lib {

using CRef = Eigen::Ref<const VectorXd>;

// q̈ = ABA(q, v, τ) into data.ddq (LOCAL convention, pin.aba's)
inline const VectorXd &aba(const pin::Model &m, pin::Data &d, const CRef &q, const CRef &v,
                           const CRef &tau) {
  return pin::aba(m, d, q, v, tau, pin::Convention::LOCAL);
}

// M's upper triangle into data.M (LOCAL convention, pin.crba's)
inline void crba(const pin::Model &m, pin::Data &d, const CRef &q) {
  pin::crba(m, d, q, pin::Convention::LOCAL);
}

inline void nonLinearEffects(const pin::Model &m, pin::Data &d, const CRef &q, const CRef &v) {
  pin::nonLinearEffects(m, d, q, v);
}

inline void computeCoriolisMatrix(const pin::Model &m, pin::Data &d, const CRef &q, const CRef &v) {
  pin::computeCoriolisMatrix(m, d, q, v);
}

inline void computeGeneralizedGravity(const pin::Model &m, pin::Data &d, const CRef &q) {
  pin::computeGeneralizedGravity(m, d, q);
}

inline void computeJointJacobiansTimeVariation(const pin::Model &m, pin::Data &d, const CRef &q,
                                               const CRef &v) {
  pin::computeJointJacobiansTimeVariation(m, d, q, v);
}

// M⁻¹ into data.Minv (its upper triangle): aba in the WORLD convention, then the exported
// two-argument computeMinverse, which continues from that pass. Equal bit for bit to
// pin.computeMinverse(model, data, q) (tests/core/test_pin_calls.py); that three-argument form
// is not among the library's instantiations, and instantiating it here took 73 s of the
// compile and 1.6 GB of its memory.
inline const pin::Data::RowMatrixXs &minverse(const pin::Model &m, pin::Data &d, const CRef &q) {
  const VectorXd zero = VectorXd::Zero(m.nv);
  pin::aba(m, d, q, CRef(zero), CRef(zero), pin::Convention::WORLD);
  return pin::computeMinverse(m, d);
}

// a frame's J and J̇ (6 × nv, LOCAL_WORLD_ALIGNED) from the joint Jacobians in the data; the
// outputs are not cleared first (columns outside the frame's support are left as they are)
inline void frame_jacobians(const pin::Model &m, pin::Data &d, int frame, Matrix6x &J,
                            Matrix6x &Jd) {
  const auto f = static_cast<pin::FrameIndex>(frame);
  pin::getFrameJacobian(m, d, f, pin::LOCAL_WORLD_ALIGNED, J);
  pin::getFrameJacobianTimeVariation(m, d, f, pin::LOCAL_WORLD_ALIGNED, Jd);
}

}  // namespace lib
}  // namespace vddo_core
