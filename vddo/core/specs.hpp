// The typed seam between the Python classes and the core: plain structs with named fields, one
// per built-in Python class, each answered by that class's core_spec() (vddo/task/terms.py,
// vddo/phase/, vddo/control/, vddo/dynamics/friction.py, vddo/plant/plant.py) and bound in
// spec_bindings.hpp; the enums name the kinds and the statuses the core reports.
#pragma once

#include <iterator>
#include <optional>
#include <utility>

#include "common.hpp"

namespace vddo_core {

// ---- the constraint terms (vddo.task.terms)
enum class TermKind { joint = 1, position = 2, planar_angle = 3, orientation = 4, axis = 5 };
// Each enum's names: the one table that the bindings (spec_bindings.hpp: the Python enums) and
// the JSON reader (lib/spec_json.hpp) both read.
template <class E>
using EnumNames = std::pair<const char *, E>;
inline constexpr EnumNames<TermKind> TERM_KINDS[] = {{"joint", TermKind::joint},
                                                     {"position", TermKind::position},
                                                     {"planar_angle", TermKind::planar_angle},
                                                     {"orientation", TermKind::orientation},
                                                     {"axis", TermKind::axis}};
static_assert(std::size(TERM_KINDS) == static_cast<size_t>(TermKind::axis),
              "a name for every value");

struct TermSpec {
  TermKind kind = TermKind::joint;
  int row = 0;     // its row in x (set by the constraint map; 0 for a coordinate)
  int frame = -1;  // the frame id (position, planar angle)
  double target = 0;
  int iq = 0, iv = 0;  // joint offset: q and v index, continuous (cos, sin) joint, cos/sin target
  bool continuous = false;
  double cos = 1, sin = 0;
  int axis = 0;  // frame position: the world axis 0, 1, 2
  // planar angle: rotation axis, zero axis, the third axis, the frame axis; their signs
  int ia = 0, ir = 0, j = 0, ib = 0;
  double s_r = 1, s_sin = 1, s_b = 1;
  // orientation (3 rows): the target rotation R_t (vddo.task.orientation.FrameOrientation)
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  // axis (2 rows): the frame axis b and E (2×3), an orthonormal basis across the direction u
  Eigen::Vector3d frame_axis = Eigen::Vector3d::UnitZ();
  Eigen::Matrix<double, 2, 3> across = Eigen::Matrix<double, 2, 3>::Zero();
};

// ---- the phase orbits and laws (vddo.phase.orbits, vddo.phase.laws)
enum class OrbitKind { ellipse, super_ellipse, spiric, fourier, formula };
inline constexpr EnumNames<OrbitKind> ORBIT_KINDS[] = {{"ellipse", OrbitKind::ellipse},
                                                       {"super_ellipse", OrbitKind::super_ellipse},
                                                       {"spiric", OrbitKind::spiric},
                                                       {"fourier", OrbitKind::fourier},
                                                       {"formula", OrbitKind::formula}};
static_assert(std::size(ORBIT_KINDS) == static_cast<size_t>(OrbitKind::formula) + 1,
              "a name for every value");

// a formula orbit's postfix tape (tape.hpp): operands pushed (num takes the next value), the
// operators and functions applied to the top of the stack
enum class TapeOp {
  num,
  theta,
  omega,
  neg,
  add,
  sub,
  mul,
  div,
  pow,  // (keep add … pow contiguous: the arity)
  sin,
  cos,
  tan,
  exp,
  log,
  sqrt,
  abs,
  sign,
  tanh,
  sinh,
  cosh,
  arctan
};
inline constexpr EnumNames<TapeOp> TAPE_OPS[] = {
    {"num", TapeOp::num},   {"theta", TapeOp::theta}, {"omega", TapeOp::omega},
    {"neg", TapeOp::neg},   {"add", TapeOp::add},     {"sub", TapeOp::sub},
    {"mul", TapeOp::mul},   {"div", TapeOp::div},     {"pow", TapeOp::pow},
    {"sin", TapeOp::sin},   {"cos", TapeOp::cos},     {"tan", TapeOp::tan},
    {"exp", TapeOp::exp},   {"log", TapeOp::log},     {"sqrt", TapeOp::sqrt},
    {"abs", TapeOp::abs},   {"sign", TapeOp::sign},   {"tanh", TapeOp::tanh},
    {"sinh", TapeOp::sinh}, {"cosh", TapeOp::cosh},   {"arctan", TapeOp::arctan}};
static_assert(std::size(TAPE_OPS) == static_cast<size_t>(TapeOp::arctan) + 1,
              "a name for every value");

struct TapeSpec {
  std::vector<int> ops;        // TapeOp values
  std::vector<double> values;  // the numbers, in order
};
enum class LawKind { zda_vddo, vddo_ir, vddo };
enum class GainKind { omega_squared, constant };
inline constexpr EnumNames<LawKind> LAW_KINDS[] = {
    {"zda_vddo", LawKind::zda_vddo}, {"vddo_ir", LawKind::vddo_ir}, {"vddo", LawKind::vddo}};
static_assert(std::size(LAW_KINDS) == static_cast<size_t>(LawKind::vddo) + 1,
              "a name for every value");
inline constexpr EnumNames<GainKind> GAIN_KINDS[] = {{"omega_squared", GainKind::omega_squared},
                                                     {"constant", GainKind::constant}};
static_assert(std::size(GAIN_KINDS) == static_cast<size_t>(GainKind::constant) + 1,
              "a name for every value");

struct OrbitSpec {
  OrbitKind kind = OrbitKind::ellipse;
  double a = 1, b = 1;               // ellipse
  double n = 4;                      // super-ellipse
  double C1 = 0, C2 = 0, C3 = 0;     // spiric section
  std::vector<double> cosine, sine;  // Fourier: [c0, a1 … aN], [b1 … bN] (vddo.phase.fourier)
  TapeSpec xi, d_theta, d_omega;     // formula: ξ̄, ∂ξ̄/∂θ̄, ∂ξ̄/∂ω̄ (vddo.phase.formula)
  double alpha_theta = 1, alpha_omega = 1, theta_c = 0, omega_c = 0;  // Normalisation
};

struct PhaseLawSpec {
  LawKind kind = LawKind::vddo_ir;
  OrbitSpec orbit;
  GainKind gain = GainKind::omega_squared;
  double K_omega = 1;
  double w = 0.01;         // w_F (ZDA-VDDO), w_u (VDDO-IR)
  double u0 = 0;           // ZDA-VDDO's u_{−1}
  bool cancelled = false;  // VDDO in the cancelled form (M14)
};

// ---- the controllers' parts (vddo.control)
struct ConstraintPDSpec {
  MatrixXd K_x, D_x;
};

enum class PotentialKind { joint, task };
inline constexpr EnumNames<PotentialKind> POTENTIAL_KINDS[] = {{"joint", PotentialKind::joint},
                                                               {"task", PotentialKind::task}};
static_assert(std::size(POTENTIAL_KINDS) == static_cast<size_t>(PotentialKind::task) + 1,
              "a name for every value");

struct PotentialSpec {
  PotentialKind kind = PotentialKind::joint;
  double k_n = 1;
  VectorXd q_d;   // joint: the rest configuration (nq)
  TermSpec term;  // task: the one-row term
};

struct EnergyLawSpec {
  PotentialSpec potential;
  double d_n = 1, H_d = 1;
  bool coupling = true;
};

struct PhaseNullSpaceSpec {
  TermSpec coordinate;
  PhaseLawSpec law;
  double sigma_min = 1e-6;
};

// the Kuramoto coupling of k phase coordinates through their orbits' time scales
// (vddo.phase.coupling.PhaseCoupling): pairs (i, j), one offset Δ_ij [rad] per pair, gain κ [1/s]
struct CouplingSpec {
  std::vector<std::pair<int, int>> pairs;
  std::vector<double> phase_offset;
  double gain = 1;
};

// one VDDO-family law per phase coordinate, in the map's order, and the optional coupling
// (vddo.control.coordinates.PhaseCoordinatesLaw)
struct PhaseCoordinatesSpec {
  std::vector<PhaseLawSpec> laws;
  std::optional<CouplingSpec> coupling;
};

// a PhaseCoordinateMap (vddo.task.coordinates): m = n − k constraint rows (their rows set) and
// the k one-row phase coordinates (row 0 each)
struct PhaseCoordinateMapSpec {
  std::vector<TermSpec> terms, coordinates;
};

// smooth friction τ_f = −(b_v ⊙ v + b_c ⊙ tanh(v/ε)) (vddo.dynamics.friction.Friction, bound)
struct FrictionSpec {
  VectorXd viscous, coulomb;
  double eps = 0.01;
};

struct TaskControllerSpec {
  ModelPtr model;  // the controller's pinocchio.Model
  std::vector<TermSpec> terms;
  double cond_max = 1e6;
  ConstraintPDSpec constraint;
  // the k phase coordinates of a PhaseCoordinateMap (empty: the 1-D null space, m = n − 1)
  std::vector<TermSpec> coordinates;
  // exactly one of phase, energy (m = n − 1), phase_coordinates (k coordinates, m = n − k)
  std::optional<PhaseNullSpaceSpec> phase;
  std::optional<EnergyLawSpec> energy;
  std::optional<PhaseCoordinatesSpec> phase_coordinates;
  std::vector<FrictionSpec> additive;  // friction compensations, +b_v v + b_c tanh(v/ε) each
  bool sampled = true;
  double predict_dt = 0;
};

struct JointControllerSpec {
  ModelPtr model;
  std::vector<PhaseLawSpec> laws;
  std::vector<int> iq, iv, free;  // per law: q and v index; the joints held by PD
  double kp = 100, kd = 20;
  VectorXd q_hold;
  std::optional<FrictionSpec> compensation;
};

// ---- the plant (vddo.plant)
struct ExternalSpec {
  double t_start = 0, t_end = 0;
  VectorXd tau;
};

struct HoldSpec {
  double t_start = 0, t_end = 0;
  std::vector<int> joints;  // v indices
  double omega = 100;
};

struct PlantSpec {
  ModelPtr model;
  VectorXd limit;  // effort limits (nv), applied where clip
  bool clip = false;
  FrictionSpec friction;
  std::vector<ExternalSpec> external;
  std::vector<HoldSpec> holds;
};

// ---- what the core reports
// Snapshot::update's status (TaskKernel.update)
enum class SnapshotStatus {
  ok,
  ill_conditioned,
  rank_deficient,
  mass_not_positive,
  angle_undefined
};
inline constexpr EnumNames<SnapshotStatus> SNAPSHOT_STATUSES[] = {
    {"ok", SnapshotStatus::ok},
    {"ill_conditioned", SnapshotStatus::ill_conditioned},
    {"rank_deficient", SnapshotStatus::rank_deficient},
    {"mass_not_positive", SnapshotStatus::mass_not_positive},
    {"angle_undefined", SnapshotStatus::angle_undefined}};
static_assert(std::size(SNAPSHOT_STATUSES) ==
                  static_cast<size_t>(SnapshotStatus::angle_undefined) + 1,
              "a name for every value");

// how ClosedLoop.run ended: ok (all ticks), stopped (an incomputable tick with "stop": its
// index = ticks done), torque_not_finite, diverged (the state), refused (a snapshot refused a
// state, or a continuous controller could not be evaluated at an RK4 stage: the Python loop,
// run from the start, raises the precise error)
enum class RunStatus { ok, stopped, torque_not_finite, diverged, refused };
inline constexpr EnumNames<RunStatus> RUN_STATUSES[] = {
    {"ok", RunStatus::ok},
    {"stopped", RunStatus::stopped},
    {"torque_not_finite", RunStatus::torque_not_finite},
    {"diverged", RunStatus::diverged},
    {"refused", RunStatus::refused}};
static_assert(std::size(RUN_STATUSES) == static_cast<size_t>(RunStatus::refused) + 1,
              "a name for every value");

struct RunResult {
  int ticks = 0;
  RunStatus status = RunStatus::ok;
  int incomputable = 0;
};

}  // namespace vddo_core
