// The built-in constraint terms (vddo.task.terms): a term's spec as the Python side hands it
// over (terms.kernel_spec), checked once; Snapshot::fill evaluates a row.
#pragma once

#include "common.hpp"

namespace vddo_core {

constexpr double RHO_MIN = 1e-12;  // vddo.task.terms.RHO_MIN

struct Term {
  int kind, row, frame;  // kind: 1 joint, 2 position, 3 planar angle (terms.kernel_spec)
  int i[4];
  double f[4];
};

// (kind, row, frame id or -1, ints[4], floats[4]) as built by TaskState._setup_kernel
inline Term parse_term(const py::handle &item, int rows, int nframes) {
  auto t = item.cast<py::tuple>();
  Term tm{};
  tm.kind = t[0].cast<int>();
  tm.row = t[1].cast<int>();
  tm.frame = t[2].cast<int>();
  auto ti = t[3].cast<std::vector<int>>();
  auto tf = t[4].cast<std::vector<double>>();
  if (tm.kind < 1 || tm.kind > 3 || tm.row < 0 || tm.row >= rows || ti.size() != 4 ||
      tf.size() != 4)
    throw py::value_error("TaskKernel: bad term spec");
  if (tm.kind >= 2 && (tm.frame < 0 || tm.frame >= nframes))
    throw py::value_error("TaskKernel: bad frame id");
  for (int k = 0; k < 4; ++k) tm.i[k] = ti[k], tm.f[k] = tf[k];
  return tm;
}

inline std::vector<Term> parse_terms(const py::list &terms, int rows, int nframes) {
  std::vector<Term> out;
  for (auto item : terms) out.push_back(parse_term(item, rows, nframes));
  return out;
}

}  // namespace vddo_core
