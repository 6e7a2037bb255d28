// The JSON of vddo/control/spec_json.py → the typed specs of specs.hpp, strictly: every field
// present with its type, no key unknown, enums by name. The text is parsed by Boost.JSON (RFC
// 8259, strict by default: no comments, no trailing commas, no NaN), which comes with the pin
// wheel's Boost (cmeel-boost), with correctly rounded numbers, so the doubles Python wrote come
// back bit for bit.
#pragma once

#include <boost/json.hpp>

#include <set>

#include "../specs.hpp"

namespace vddo_core {
namespace spec_json {

namespace js = boost::json;

struct SpecError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

inline js::value parse(const std::string &text) {
  js::parse_options opt;
  opt.numbers = js::number_precision::precise;
  boost::system::error_code ec;
  js::value v = js::parse(text, ec, {}, opt);
  if (ec) throw SpecError("the spec is not valid JSON: " + ec.message());
  return v;
}

// an object read field by field; done() refuses the keys nobody read
class Obj {
 public:
  Obj(const js::value &v, std::string where) : where_(std::move(where)) {
    if (!v.is_object()) fail("", "an object");
    o_ = &v.as_object();
  }

  const js::value &at(const std::string &k) {
    auto it = o_->find(k);
    if (it == o_->end()) throw SpecError(where_ + ": no key '" + k + "'");
    seen_.insert(k);
    return it->value();
  }
  bool has(const std::string &k) const { return o_->contains(k); }
  std::string path(const std::string &k) const { return where_ + "." + k; }

  double num(const std::string &k) { return number(at(k), path(k)); }
  int integer(const std::string &k) {
    const js::value &v = at(k);
    if (!v.is_int64() || v.as_int64() < INT32_MIN || v.as_int64() > INT32_MAX)
      fail(k, "an integer");
    return static_cast<int>(v.as_int64());
  }
  bool boolean(const std::string &k) {
    const js::value &v = at(k);
    if (!v.is_bool()) fail(k, "true or false");
    return v.as_bool();
  }
  std::string str(const std::string &k) {
    const js::value &v = at(k);
    if (!v.is_string()) fail(k, "a string");
    return std::string(v.as_string());
  }
  const js::array &arr(const std::string &k) {
    const js::value &v = at(k);
    if (!v.is_array()) fail(k, "an array");
    return v.as_array();
  }
  VectorXd vec(const std::string &k) {
    const js::array &a = arr(k);
    VectorXd out(static_cast<Eigen::Index>(a.size()));
    for (size_t i = 0; i < a.size(); ++i) out[i] = number(a[i], path(k));
    return out;
  }
  std::vector<int> ints(const std::string &k) {
    std::vector<int> out;
    for (const js::value &x : arr(k)) {
      if (!x.is_int64()) fail(k, "an array of integers");
      out.push_back(static_cast<int>(x.as_int64()));
    }
    return out;
  }
  MatrixXd mat(const std::string &k) {  // a list of rows
    const js::array &a = arr(k);
    const size_t cols = a.empty() || !a[0].is_array() ? 0 : a[0].as_array().size();
    MatrixXd out(static_cast<Eigen::Index>(a.size()), static_cast<Eigen::Index>(cols));
    for (size_t i = 0; i < a.size(); ++i) {
      if (!a[i].is_array() || a[i].as_array().size() != cols) fail(k, "a list of equal rows");
      for (size_t j = 0; j < cols; ++j) out(i, j) = number(a[i].as_array()[j], path(k));
    }
    return out;
  }
  // a fixed-size matrix (rows × cols; a vector for cols = 1: a flat list)
  template <int R, int C>
  Eigen::Matrix<double, R, C> fixed(const std::string &k) {
    Eigen::Matrix<double, R, C> out;
    if constexpr (C == 1) {
      const VectorXd x = vec(k);
      if (x.size() != R) fail(k, "a vector of the right size");
      out = x;
    } else {
      const MatrixXd x = mat(k);
      if (x.rows() != R || x.cols() != C) fail(k, "a matrix of the right shape");
      out = x;
    }
    return out;
  }
  // an enum by its name among `names` (their values in order)
  template <class E, size_t N>
  E choice(const std::string &k, const EnumNames<E> (&names)[N]) {
    const std::string s = str(k);
    std::string all;
    for (const auto &n : names) {
      if (s == n.first) return n.second;
      all += std::string(all.empty() ? "" : ", ") + n.first;
    }
    throw SpecError(path(k) + ": '" + s + "' is none of " + all);
  }
  void done() const {
    for (const auto &kv : *o_)
      if (!seen_.count(std::string(kv.key())))
        throw SpecError(where_ + ": unknown key '" + std::string(kv.key()) + "'");
  }
  [[noreturn]] void fail(const std::string &k, const char *what) const {
    throw SpecError((k.empty() ? where_ : path(k)) + ": expected " + what);
  }

  static double number(const js::value &v, const std::string &where) {
    if (v.is_double()) return v.as_double();
    if (v.is_int64()) return static_cast<double>(v.as_int64());
    if (v.is_uint64()) return static_cast<double>(v.as_uint64());
    throw SpecError(where + ": expected a number");
  }

 private:
  const js::object *o_ = nullptr;
  std::string where_;
  std::set<std::string> seen_;
};

inline TermSpec term(const js::value &v, const std::string &where) {
  Obj o(v, where);
  TermSpec s;
  s.kind = o.choice("kind", TERM_KINDS);
  s.row = o.integer("row"), s.frame = o.integer("frame"), s.target = o.num("target");
  s.iq = o.integer("iq"), s.iv = o.integer("iv"), s.continuous = o.boolean("continuous");
  s.cos = o.num("cos"), s.sin = o.num("sin"), s.axis = o.integer("axis");
  s.ia = o.integer("ia"), s.ir = o.integer("ir"), s.j = o.integer("j"), s.ib = o.integer("ib");
  s.s_r = o.num("s_r"), s.s_sin = o.num("s_sin"), s.s_b = o.num("s_b");
  s.rotation = o.fixed<3, 3>("rotation");
  s.frame_axis = o.fixed<3, 1>("frame_axis");
  s.across = o.fixed<2, 3>("across");
  o.done();
  return s;
}

inline TapeSpec tape(const js::value &v, const std::string &where) {
  Obj o(v, where);
  TapeSpec s;
  s.ops = o.ints("ops");
  const VectorXd values = o.vec("values");
  s.values.assign(values.data(), values.data() + values.size());
  o.done();
  return s;
}

inline OrbitSpec orbit(const js::value &v, const std::string &where) {
  Obj o(v, where);
  OrbitSpec s;
  s.kind = o.choice("kind", ORBIT_KINDS);
  s.a = o.num("a"), s.b = o.num("b"), s.n = o.num("n");
  s.C1 = o.num("C1"), s.C2 = o.num("C2"), s.C3 = o.num("C3");
  const VectorXd c = o.vec("cosine"), sn = o.vec("sine");
  s.cosine.assign(c.data(), c.data() + c.size()), s.sine.assign(sn.data(), sn.data() + sn.size());
  s.xi = tape(o.at("xi"), o.path("xi"));
  s.d_theta = tape(o.at("d_theta"), o.path("d_theta"));
  s.d_omega = tape(o.at("d_omega"), o.path("d_omega"));
  s.alpha_theta = o.num("alpha_theta"), s.alpha_omega = o.num("alpha_omega");
  s.theta_c = o.num("theta_c"), s.omega_c = o.num("omega_c");
  o.done();
  return s;
}

inline PhaseLawSpec phase_law(const js::value &v, const std::string &where) {
  Obj o(v, where);
  PhaseLawSpec s;
  s.kind = o.choice("kind", LAW_KINDS);
  s.orbit = orbit(o.at("orbit"), o.path("orbit"));
  s.gain = o.choice("gain", GAIN_KINDS);
  s.K_omega = o.num("K_omega"), s.w = o.num("w"), s.u0 = o.num("u0");
  s.cancelled = o.boolean("cancelled");
  o.done();
  return s;
}

inline FrictionSpec friction(const js::value &v, const std::string &where) {
  Obj o(v, where);
  FrictionSpec s;
  s.viscous = o.vec("viscous"), s.coulomb = o.vec("coulomb"), s.eps = o.num("eps");
  o.done();
  return s;
}

inline EnergyLawSpec energy(const js::value &v, const std::string &where) {
  Obj o(v, where);
  EnergyLawSpec s;
  Obj p(o.at("potential"), o.path("potential"));
  s.potential.kind = p.choice("kind", POTENTIAL_KINDS);
  s.potential.k_n = p.num("k_n");
  s.potential.q_d = p.vec("q_d");
  s.potential.term = term(p.at("term"), p.path("term"));
  p.done();
  s.d_n = o.num("d_n"), s.H_d = o.num("H_d"), s.coupling = o.boolean("coupling");
  o.done();
  return s;
}

inline PhaseNullSpaceSpec phase_nullspace(const js::value &v, const std::string &where) {
  Obj o(v, where);
  PhaseNullSpaceSpec s;
  s.coordinate = term(o.at("coordinate"), o.path("coordinate"));
  s.law = phase_law(o.at("law"), o.path("law"));
  s.sigma_min = o.num("sigma_min");
  o.done();
  return s;
}

inline CouplingSpec coupling(const js::value &v, const std::string &where) {
  Obj o(v, where);
  CouplingSpec s;
  for (const js::value &p : o.arr("pairs")) {
    if (!p.is_array() || p.as_array().size() != 2 || !p.as_array()[0].is_int64() ||
        !p.as_array()[1].is_int64())
      o.fail("pairs", "an array of [i, j] index pairs");
    const js::array &a = p.as_array();
    s.pairs.emplace_back(static_cast<int>(a[0].as_int64()), static_cast<int>(a[1].as_int64()));
  }
  const VectorXd off = o.vec("phase_offset");
  s.phase_offset.assign(off.data(), off.data() + off.size());
  s.gain = o.num("gain");
  o.done();
  return s;
}

inline PhaseCoordinatesSpec phase_coordinates(const js::value &v, const std::string &where) {
  Obj o(v, where);
  PhaseCoordinatesSpec s;
  for (const js::value &l : o.arr("laws")) s.laws.push_back(phase_law(l, o.path("laws")));
  if (!o.at("coupling").is_null()) s.coupling = coupling(o.at("coupling"), o.path("coupling"));
  o.done();
  return s;
}

// TaskControllerSpec without its model (the caller sets it)
inline TaskControllerSpec task_controller(const js::value &v, const std::string &where) {
  Obj o(v, where);
  TaskControllerSpec s;
  int i = 0;
  for (const js::value &t : o.arr("terms"))
    s.terms.push_back(term(t, o.path("terms") + "[" + std::to_string(i++) + "]"));
  i = 0;
  for (const js::value &t : o.arr("coordinates"))
    s.coordinates.push_back(term(t, o.path("coordinates") + "[" + std::to_string(i++) + "]"));
  s.cond_max = o.num("cond_max");
  Obj c(o.at("constraint"), o.path("constraint"));
  s.constraint.K_x = c.mat("K_x"), s.constraint.D_x = c.mat("D_x");
  c.done();
  if (!o.at("phase").is_null()) s.phase = phase_nullspace(o.at("phase"), o.path("phase"));
  if (!o.at("energy").is_null()) s.energy = energy(o.at("energy"), o.path("energy"));
  if (!o.at("phase_coordinates").is_null())
    s.phase_coordinates = phase_coordinates(o.at("phase_coordinates"), o.path("phase_coordinates"));
  for (const js::value &f : o.arr("additive"))
    s.additive.push_back(friction(f, o.path("additive")));
  s.sampled = o.boolean("sampled");
  s.predict_dt = o.num("predict_dt");
  o.done();
  return s;
}

// JointControllerSpec without its model
inline JointControllerSpec joint_controller(const js::value &v, const std::string &where) {
  Obj o(v, where);
  JointControllerSpec s;
  for (const js::value &l : o.arr("laws")) s.laws.push_back(phase_law(l, o.path("laws")));
  s.iq = o.ints("iq"), s.iv = o.ints("iv"), s.free = o.ints("free");
  s.kp = o.num("kp"), s.kd = o.num("kd"), s.q_hold = o.vec("q_hold");
  if (!o.at("compensation").is_null())
    s.compensation = friction(o.at("compensation"), o.path("compensation"));
  o.done();
  return s;
}

}  // namespace spec_json
}  // namespace vddo_core
