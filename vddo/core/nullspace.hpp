// The null-space laws (vddo.control.nullspace): the interface the task controller composes,
// and PhaseNullSpaceLaw, a VDDO-family law on a phase coordinate restricted to the submanifold.
// EnergyLaw is in energy_law.hpp.
#pragma once

#include "controller.hpp"
#include "phase_law.hpp"
#include "snapshot.hpp"

namespace vddo_core {

class NullSpaceLaw {
 public:
  virtual ~NullSpaceLaw() = default;
  // the scalar τ_n at the snapshot's state (q, v) (NullSpaceLaw.tau_n)
  virtual Outcome tau_n(Snapshot &ts, const VectorXd &q, const VectorXd &v, double &tau_n) = 0;
  // the law's logs of tick k into L[] (log_columns' order): its own at its last tau_n, the
  // state quantities again at `measured` (q, v) where given (NullSpaceLaw.log, .measure)
  virtual bool log(Snapshot *measured, const VectorXd &q, const VectorXd &v, double *const *L,
                   int k) = 0;
  virtual std::vector<LogColumn> log_columns() const = 0;
  virtual void reset() {}
  virtual void commit() {}
};

// a one-row term of a controller's snapshots: its frame's slot is the same in both (they are
// built from the same terms and get their slots in the same order)
inline Term bind_term(const TermSpec &s, Snapshot &ts, Snapshot &meas, int nframes) {
  Term t = parse_term(s, 1, nframes);
  if (t.kind >= 2) {
    const int slot = ts.slot(t.frame);
    if (meas.slot(t.frame) != slot) throw std::logic_error("snapshot frame slots differ");
    t.frame = slot;
  }
  return t;
}

// ν̇_des = (u − σ̇ν)/σ, σ = S Zᵀ, σ̇ = Ṡ Zᵀ + S Żᵀ; τ_n = Λ_n ν̇_des − Γ_xnᵀẋ + Γ_n ν + Z g;
// |σ| < sigma_min is incomputable
class PhaseNullSpaceLaw : public NullSpaceLaw {
 public:
  PhaseNullSpaceLaw(const PhaseNullSpaceSpec &s, Snapshot &ts, Snapshot &meas, int nframes)
      : coord_(bind_term(s.coordinate, ts, meas, nframes)), law_(s.law), sigma_min_(s.sigma_min) {
    const int n = ts.n();
    S_.setZero(n), Sd_.setZero(n);
    reset();
  }

  void reset() override { u_prev_ = law_.u0; }
  void commit() override {
    if (law_.has_memory()) u_prev_ = u_;
  }

  Outcome tau_n(Snapshot &ts, const VectorXd &q, const VectorXd &v, double &out) override {
    const int n = ts.n(), m = ts.m();
    auto xd = ts.vec(B_XD, m), Z = ts.vec(B_Z, n), Zd = ts.vec(B_ZD, n), Gxn = ts.vec(B_GXN, m);
    if (!phase(ts, q, v, th_, om_, sigma_)) return Outcome::refused;
    if (!(std::abs(sigma_) >= sigma_min_)) return Outcome::incomputable;
    const double u = law_.u(th_, om_, u_prev_);
    if (!std::isfinite(u)) return Outcome::incomputable;
    u_ = u;
    const double sigma_dot = Sd_.dot(Z) + S_.dot(Zd);
    const double nud = (u - sigma_dot * ts.nu) / sigma_;
    out = ts.Ln * nud - Gxn.dot(xd) + ts.Gn * ts.nu + Z.dot(ts.data().g);
    return Outcome::computed;
  }

  bool log(Snapshot *measured, const VectorXd &q, const VectorXd &v, double *const *L,
           int k) override {
    double th = th_, om = om_, sig = sigma_;
    if (measured != nullptr && !phase(*measured, q, v, th, om, sig)) return false;
    L[0][k] = th;
    L[1][k] = om;
    L[2][k] = u_;
    L[3][k] = sig;
    L[4][k] = law_.xi(th, om);
    return true;
  }

  std::vector<LogColumn> log_columns() const override {
    std::vector<LogColumn> c;
    for (const char *name : PHASE_LOGS) c.push_back({name, 1, false});
    return c;
  }

 private:
  // θ = s(q), ω = S v, σ = S Zᵀ at a snapshot (PhaseNullSpaceLaw.phase); false where the
  // coordinate is undefined
  bool phase(Snapshot &ts, const VectorXd &q, const VectorXd &v, double &th, double &om,
             double &sigma) {
    const int n = ts.n();
    Eigen::Map<Eigen::RowVectorXd> Sr(S_.data(), n), Sdr(Sd_.data(), n);
    if (!ts.fill(coord_, q, v, th, Sr, Sdr)) return false;
    om = S_.dot(v);
    sigma = S_.dot(ts.vec(B_Z, n));
    return true;
  }

  Term coord_;
  PhaseLaw law_;
  double sigma_min_;
  double u_prev_ = 0, u_ = 0, th_ = 0, om_ = 0, sigma_ = 0;
  VectorXd S_, Sd_;
};

}  // namespace vddo_core
