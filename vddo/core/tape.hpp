// A formula orbit's expression (vddo.phase.formula), compiled once in Python into a postfix tape
// (FormulaOrbit.core_spec) and evaluated here per tick: ξ̄ and its two symbolic derivatives, each
// a tape. The operations are numpy's on float64 (np.power is C's pow, np.sign keeps NaN).
#pragma once

#include "specs.hpp"

namespace vddo_core {

inline double sign(double x) { return x > 0 ? 1.0 : x < 0 ? -1.0 : x == 0 ? 0.0 : x; }  // np.sign

// one checked tape: every operation finds its operands, one value is left
class Tape {
 public:
  Tape() = default;
  explicit Tape(const TapeSpec &s) : ops_(s.ops), values_(s.values) {
    int depth = 0, top = 0;
    size_t next = 0;
    for (int op : ops_) {
      if (op < 0 || op > static_cast<int>(TapeOp::arctan))
        throw std::invalid_argument("Tape: unknown operation");
      const auto o = static_cast<TapeOp>(op);
      if (o == TapeOp::num && next++ >= values_.size())
        throw std::invalid_argument("Tape: a number without its value");
      const int need = arity(o);
      if (depth < need) throw std::invalid_argument("Tape: an operation without its operands");
      depth += 1 - need;
      top = std::max(top, depth);
    }
    if (depth != 1 || next != values_.size())
      throw std::invalid_argument("Tape: not one expression");
    stack_.assign(top, 0.0);
  }

  double operator()(double tb, double wb) const {
    int sp = 0;
    size_t next = 0;
    double *s = stack_.data();
    for (int op : ops_) {
      switch (static_cast<TapeOp>(op)) {
        case TapeOp::num:
          s[sp++] = values_[next++];
          break;
        case TapeOp::theta:
          s[sp++] = tb;
          break;
        case TapeOp::omega:
          s[sp++] = wb;
          break;
        case TapeOp::neg:
          s[sp - 1] = -s[sp - 1];
          break;
        case TapeOp::add:
          --sp, s[sp - 1] = s[sp - 1] + s[sp];
          break;
        case TapeOp::sub:
          --sp, s[sp - 1] = s[sp - 1] - s[sp];
          break;
        case TapeOp::mul:
          --sp, s[sp - 1] = s[sp - 1] * s[sp];
          break;
        case TapeOp::div:
          --sp, s[sp - 1] = s[sp - 1] / s[sp];
          break;
        case TapeOp::pow:
          --sp, s[sp - 1] = std::pow(s[sp - 1], s[sp]);
          break;
        default:
          s[sp - 1] = function(static_cast<TapeOp>(op), s[sp - 1]);
      }
    }
    return s[0];
  }

 private:
  static int arity(TapeOp o) {
    if (o == TapeOp::num || o == TapeOp::theta || o == TapeOp::omega) return 0;
    if (o >= TapeOp::add && o <= TapeOp::pow) return 2;
    return 1;
  }
  static double function(TapeOp o, double x) {
    switch (o) {
      case TapeOp::sin:
        return std::sin(x);
      case TapeOp::cos:
        return std::cos(x);
      case TapeOp::tan:
        return std::tan(x);
      case TapeOp::exp:
        return std::exp(x);
      case TapeOp::log:
        return std::log(x);
      case TapeOp::sqrt:
        return std::sqrt(x);
      case TapeOp::abs:
        return std::abs(x);
      case TapeOp::sign:
        return sign(x);
      case TapeOp::tanh:
        return std::tanh(x);
      case TapeOp::sinh:
        return std::sinh(x);
      case TapeOp::cosh:
        return std::cosh(x);
      default:
        return std::atan(x);
    }
  }
  std::vector<int> ops_;
  std::vector<double> values_;
  mutable std::vector<double> stack_;  // sized once: evaluation allocates nothing
};

}  // namespace vddo_core
