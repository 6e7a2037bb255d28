// The energy law (vddo.control.nullspace.EnergyLaw, G24 + G29) with a joint or task-coordinate
// potential (vddo.control.potentials).
#pragma once

#include "nullspace.hpp"

namespace vddo_core {

class EnergyLaw : public NullSpaceLaw {
 public:
  EnergyLaw(const EnergyLawSpec &s, const pin::Model &model, bool vector_space, Snapshot &ts,
            Snapshot &meas)
      : model_(model),
        d_n_(s.d_n),
        H_d_(s.H_d),
        k_n_(s.potential.k_n),
        vector_(vector_space),
        coupling_(s.coupling),
        task_(s.potential.kind == PotentialKind::task) {
    const int n = model.nv;
    if (task_)
      term_ = bind_term(s.potential.term, ts, meas, model.nframes);
    else if ((q_d_ = s.potential.q_d).size() != model.nq)
      throw std::invalid_argument("EnergyLaw: q_d size");
    dU_.setZero(n), row_.setZero(n), rowd_.setZero(n);
  }

  // EnergyLaw.tau_n: τ_n = Z g − d_n H̃ ν − Z ∂U/∂qᵀ [− Γ_xnᵀẋ], H = ½Λ_nν² + U
  Outcome tau_n(Snapshot &ts, const VectorXd &q, const VectorXd &v, double &out) override {
    const int n = ts.n(), m = ts.m();
    auto xd = ts.vec(B_XD, m), Z = ts.vec(B_Z, n), Gxn = ts.vec(B_GXN, m);
    double U;
    if (!potential(ts, q, v, U)) return Outcome::refused;
    H_ = 0.5 * ts.Ln * ts.nu * ts.nu + U;
    out = Z.dot(ts.data().g) - d_n_ * (H_ - H_d_) * ts.nu - Z.dot(dU_);
    if (coupling_) out -= Gxn.dot(xd);
    return Outcome::computed;
  }

  // H, H̃ (at the measured state where given)
  bool log(Snapshot *measured, const VectorXd &q, const VectorXd &v, double *const *L,
           int k) override {
    double H = H_, U;
    if (measured != nullptr) {
      if (!potential(*measured, q, v, U)) return false;
      H = 0.5 * measured->Ln * measured->nu * measured->nu + U;
    }
    L[0][k] = H;
    L[1][k] = H - H_d_;
    return true;
  }

  std::vector<LogColumn> log_columns() const override {
    return {{ENERGY_LOGS[0], 1, false}, {ENERGY_LOGS[1], 1, false}};
  }

 private:
  // U, ∂U/∂q at a snapshot's state (JointPotential: ½k|q ⊖ q_d|², G33;
  // TaskCoordinatePotential: ½k e², e the one-row term, G35); false where the term is undefined
  bool potential(Snapshot &ts, const VectorXd &q, const VectorXd &v, double &U) {
    if (task_) {
      double e;
      Eigen::Map<Eigen::RowVectorXd> r(row_.data(), row_.size()), rd(rowd_.data(), rowd_.size());
      if (!ts.fill(term_, q, v, e, r, rd)) return false;
      U = 0.5 * k_n_ * e * e;
      dU_ = k_n_ * e * row_;
    } else {
      if (vector_)  // q ⊖ q_d is the difference of the vectors, as pin.difference computes it
        dU_.noalias() = q - q_d_;
      else
        pin::difference(model_, q_d_, q, dU_);
      U = 0.5 * k_n_ * dU_.squaredNorm();
      dU_ *= k_n_;
    }
    return true;
  }

  const pin::Model &model_;
  double d_n_, H_d_, k_n_;
  bool vector_, coupling_, task_;
  Term term_{};
  double H_ = 0;
  VectorXd q_d_, dU_, row_, rowd_;
};

}  // namespace vddo_core
