// The built-in constraint terms (vddo.task.terms): a term's TermSpec as the Python side hands it
// over (ConstraintTerm.core_spec), checked once; Snapshot::fill evaluates a row.
#pragma once

#include "specs.hpp"

namespace vddo_core {

constexpr double RHO_MIN = 1e-12;     // vddo.task.terms.RHO_MIN
constexpr double SMALL_ANGLE = 1e-2;  // vddo.task.orientation.SMALL_ANGLE [rad]

struct Term {
  int kind, row, frame;  // kind: TermKind (1 joint, 2 position, 3 planar angle, 4 orientation,
  int i[4];              // 5 axis)
  double f[4];
  Eigen::Matrix3d R;              // orientation: the target R_t
  Eigen::Vector3d b;              // axis: the frame axis
  Eigen::Matrix<double, 2, 3> E;  // axis: the basis across the world direction
  int rows() const { return kind == 4 ? 3 : kind == 5 ? 2 : 1; }
};

// a TermSpec (a built-in term's core_spec, its row set by the constraint map) as Snapshot::fill
// reads it: i[], f[] per kind (snapshot.hpp)
inline Term parse_term(const TermSpec &s, int rows, int nframes) {
  Term tm{};
  tm.kind = static_cast<int>(s.kind);
  tm.row = s.row;
  tm.frame = s.frame;
  if (tm.kind < 1 || tm.kind > 5 || tm.row < 0 || tm.row + tm.rows() > rows)
    throw std::invalid_argument("TaskKernel: bad term spec");
  if (tm.kind >= 2 && (tm.frame < 0 || tm.frame >= nframes))
    throw std::invalid_argument("TaskKernel: bad frame id");
  tm.R = s.rotation, tm.b = s.frame_axis, tm.E = s.across;
  if (tm.kind >= 4) return tm;  // i[], f[] unused
  const int ints[3][4] = {
      {s.iq, s.iv, s.continuous ? 1 : 0, 0}, {s.axis, 0, 0, 0}, {s.ia, s.ir, s.j, s.ib}};
  const double floats[3][4] = {
      {s.target, s.cos, s.sin, 0}, {s.target, 0, 0, 0}, {s.target, s.s_r, s.s_sin, s.s_b}};
  for (int k = 0; k < 4; ++k) tm.i[k] = ints[tm.kind - 1][k], tm.f[k] = floats[tm.kind - 1][k];
  return tm;
}

inline std::vector<Term> parse_terms(const std::vector<TermSpec> &terms, int rows, int nframes) {
  std::vector<Term> out;
  for (const auto &s : terms) out.push_back(parse_term(s, rows, nframes));
  return out;
}

}  // namespace vddo_core
