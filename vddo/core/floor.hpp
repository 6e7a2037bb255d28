// The C++ floor of a control tick (vddo bench): the bare Pinocchio work one tick of the closed
// loop needs, timed in C++ on the same model and states, so that the loop's tick is measured
// against the real limit rather than against Pinocchio called from Python.
#pragma once

#include <algorithm>
#include <chrono>

#include "from_python.hpp"
#include "pin_calls.hpp"

namespace vddo_core {

// Seconds per tick, the median over `rounds` rounds of `reps` ticks each, of: crba (M),
// nonLinearEffects (h = C v + g), the constrained frames' J and J̇ (one
// computeJointJacobiansTimeVariation pass and, per frame, getFrameJacobian and
// getFrameJacobianTimeVariation in LOCAL_WORLD_ALIGNED, as the snapshot reads them; nothing
// where there is no frame) and the 4 aba of an RK4 step, at state i mod K of the K rows of
// Q (K × nq), V (K × nv), TAU (K × nv) [rad, rad/s, N·m], all through the library's
// exported instantiations (pin_calls.hpp), on a Data of its own, without the GIL.
//
// loop_calls = true: instead, the Pinocchio calls the compiled loop's tick makes for the same
// quantities (snapshot.hpp, loop.cpp): crba, computeCoriolisMatrix (whose forward pass also
// gives the joint Jacobians and their variation), computeGeneralizedGravity, the frames'
// placements, J and J̇, M = LLᵀ and its solve for the first RK4 stage's q̈ (in place of one aba)
// and the 3 aba of the other stages: the least the loop's tick can take with its algebra free.
inline double floor_tick(py::object model, Eigen::Ref<const RowMat> Q, Eigen::Ref<const RowMat> V,
                         Eigen::Ref<const RowMat> TAU, std::vector<int> frames, int reps,
                         int rounds, bool loop_calls) {
  const pin::Model &m = from_python<pin::Model>(model, "pinocchio.Model");
  const int K = static_cast<int>(Q.rows());
  if (K < 1 || Q.cols() != m.nq || V.rows() != K || V.cols() != m.nv || TAU.rows() != K ||
      TAU.cols() != m.nv)
    throw py::value_error("floor_tick: Q (K × nq), V and TAU (K × nv), K ≥ 1");
  if (reps < 1 || rounds < 1) throw py::value_error("floor_tick: reps and rounds ≥ 1");
  for (int f : frames)
    if (f < 0 || f >= m.nframes) throw py::value_error("floor_tick: frame id");
  // the states as contiguous columns: each call gets an Eigen::Ref<const VectorXd> view
  const MatrixXd Qc = Q.transpose(), Vc = V.transpose(), Tc = TAU.transpose();
  pin::Data d(m);
  std::vector<Matrix6x> J(frames.size(), Matrix6x::Zero(6, m.nv)), Jd = J;
  Eigen::LLT<MatrixXd> llt(m.nv);
  VectorXd a(m.nv);
  std::vector<double> per_tick(rounds);
  {
    py::gil_scoped_release nogil;
    int i = 0;
    for (int r = 0; r < rounds; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int k = 0; k < reps; ++k, i = (i + 1) % K) {
        const lib::CRef q(Qc.col(i)), v(Vc.col(i)), tau(Tc.col(i));
        lib::crba(m, d, q);
        if (loop_calls) {
          lib::computeCoriolisMatrix(m, d, q, v);
          for (int f : frames) pin::updateFramePlacement(m, d, f);
          lib::computeGeneralizedGravity(m, d, q);
        } else {
          lib::nonLinearEffects(m, d, q, v);
          if (!frames.empty()) lib::computeJointJacobiansTimeVariation(m, d, q, v);
        }
        for (size_t s = 0; s < frames.size(); ++s) {
          J[s].setZero();
          Jd[s].setZero();
          lib::frame_jacobians(m, d, frames[s], J[s], Jd[s]);
        }
        if (loop_calls) {
          d.M.triangularView<Eigen::StrictlyLower>() =
              d.M.transpose().triangularView<Eigen::StrictlyLower>();
          llt.compute(d.M);
          a = tau - d.g;
          a.noalias() -= d.C * Vc.col(i);
          llt.solveInPlace(a);
        }
        for (int s = loop_calls ? 1 : 0; s < 4; ++s) lib::aba(m, d, q, v, tau);
      }
      const std::chrono::duration<double> dt = std::chrono::steady_clock::now() - t0;
      per_tick[r] = dt.count() / reps;
    }
  }
  std::nth_element(per_tick.begin(), per_tick.begin() + rounds / 2, per_tick.end());
  return per_tick[rounds / 2];
}

}  // namespace vddo_core
