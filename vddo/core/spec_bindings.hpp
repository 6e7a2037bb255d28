// The Python side of the typed seam (specs.hpp): the enums and spec structs bound with their
// field names, each constructible with keywords (TermSpec(kind=TermKind.joint, iq=1, ...)); an
// unknown keyword is an error.
#pragma once

#include "from_python.hpp"
#include "specs.hpp"

namespace vddo_core {

// a spec class with a default constructor, keyword construction and a repr of its fields
template <class T>
py::class_<T> spec_class(py::module_ &m, const char *name, const char *doc) {
  py::class_<T> c(m, name, doc);
  c.def(py::init<>());
  c.def(py::init([](py::kwargs kw) {
    py::object o = py::cast(T{});
    for (auto item : kw) o.attr(item.first) = item.second;
    return o.cast<T>();
  }));
  return c;
}

// a Python enum with the names of the enum's one table (specs.hpp)
template <class E, size_t N>
void bind_enum(py::module_ &m, const char *name, const EnumNames<E> (&names)[N]) {
  py::enum_<E> e(m, name);
  for (const auto &[n, value] : names) e.value(n, value);
}

inline void bind_specs(py::module_ &m) {
  bind_enum(m, "TermKind", TERM_KINDS);
  bind_enum(m, "OrbitKind", ORBIT_KINDS);
  bind_enum(m, "TapeOp", TAPE_OPS);
  bind_enum(m, "LawKind", LAW_KINDS);
  bind_enum(m, "GainKind", GAIN_KINDS);
  bind_enum(m, "PotentialKind", POTENTIAL_KINDS);
  bind_enum(m, "SnapshotStatus", SNAPSHOT_STATUSES);
  bind_enum(m, "RunStatus", RUN_STATUSES);
  spec_class<TermSpec>(m, "TermSpec", "a built-in constraint term (ConstraintTerm.core_spec)")
      .def_readwrite("kind", &TermSpec::kind)
      .def_readwrite("row", &TermSpec::row)
      .def_readwrite("frame", &TermSpec::frame)
      .def_readwrite("target", &TermSpec::target)
      .def_readwrite("iq", &TermSpec::iq)
      .def_readwrite("iv", &TermSpec::iv)
      .def_readwrite("continuous", &TermSpec::continuous)
      .def_readwrite("cos", &TermSpec::cos)
      .def_readwrite("sin", &TermSpec::sin)
      .def_readwrite("axis", &TermSpec::axis)
      .def_readwrite("ia", &TermSpec::ia)
      .def_readwrite("ir", &TermSpec::ir)
      .def_readwrite("j", &TermSpec::j)
      .def_readwrite("ib", &TermSpec::ib)
      .def_readwrite("s_r", &TermSpec::s_r)
      .def_readwrite("s_sin", &TermSpec::s_sin)
      .def_readwrite("s_b", &TermSpec::s_b)
      .def_readwrite("rotation", &TermSpec::rotation)
      .def_readwrite("frame_axis", &TermSpec::frame_axis)
      .def_readwrite("across", &TermSpec::across);
  spec_class<TapeSpec>(m, "TapeSpec", "a formula's postfix tape (vddo/core/tape.hpp)")
      .def_readwrite("ops", &TapeSpec::ops)
      .def_readwrite("values", &TapeSpec::values);
  spec_class<OrbitSpec>(m, "OrbitSpec", "a built-in orbit with its Normalisation")
      .def_readwrite("kind", &OrbitSpec::kind)
      .def_readwrite("a", &OrbitSpec::a)
      .def_readwrite("b", &OrbitSpec::b)
      .def_readwrite("n", &OrbitSpec::n)
      .def_readwrite("C1", &OrbitSpec::C1)
      .def_readwrite("C2", &OrbitSpec::C2)
      .def_readwrite("C3", &OrbitSpec::C3)
      .def_readwrite("cosine", &OrbitSpec::cosine)
      .def_readwrite("sine", &OrbitSpec::sine)
      .def_readwrite("xi", &OrbitSpec::xi)
      .def_readwrite("d_theta", &OrbitSpec::d_theta)
      .def_readwrite("d_omega", &OrbitSpec::d_omega)
      .def_readwrite("alpha_theta", &OrbitSpec::alpha_theta)
      .def_readwrite("alpha_omega", &OrbitSpec::alpha_omega)
      .def_readwrite("theta_c", &OrbitSpec::theta_c)
      .def_readwrite("omega_c", &OrbitSpec::omega_c);
  spec_class<PhaseLawSpec>(m, "PhaseLawSpec", "a VDDO-family law (PhaseLaw.core_spec)")
      .def_readwrite("kind", &PhaseLawSpec::kind)
      .def_readwrite("orbit", &PhaseLawSpec::orbit)
      .def_readwrite("gain", &PhaseLawSpec::gain)
      .def_readwrite("K_omega", &PhaseLawSpec::K_omega)
      .def_readwrite("w", &PhaseLawSpec::w)
      .def_readwrite("u0", &PhaseLawSpec::u0)
      .def_readwrite("cancelled", &PhaseLawSpec::cancelled);
  spec_class<ConstraintPDSpec>(m, "ConstraintPDSpec", "ConstraintPD's gains (m × m)")
      .def_readwrite("K_x", &ConstraintPDSpec::K_x)
      .def_readwrite("D_x", &ConstraintPDSpec::D_x);
  spec_class<PotentialSpec>(m, "PotentialSpec", "the energy law's potential")
      .def_readwrite("kind", &PotentialSpec::kind)
      .def_readwrite("k_n", &PotentialSpec::k_n)
      .def_readwrite("q_d", &PotentialSpec::q_d)
      .def_readwrite("term", &PotentialSpec::term);
  spec_class<EnergyLawSpec>(m, "EnergyLawSpec", "EnergyLaw (G24 + G29)")
      .def_readwrite("potential", &EnergyLawSpec::potential)
      .def_readwrite("d_n", &EnergyLawSpec::d_n)
      .def_readwrite("H_d", &EnergyLawSpec::H_d)
      .def_readwrite("coupling", &EnergyLawSpec::coupling);
  spec_class<PhaseNullSpaceSpec>(m, "PhaseNullSpaceSpec", "PhaseNullSpaceLaw")
      .def_readwrite("coordinate", &PhaseNullSpaceSpec::coordinate)
      .def_readwrite("law", &PhaseNullSpaceSpec::law)
      .def_readwrite("sigma_min", &PhaseNullSpaceSpec::sigma_min);
  spec_class<CouplingSpec>(m, "CouplingSpec", "PhaseCoupling: pairs (i, j), offsets, gain")
      .def_readwrite("pairs", &CouplingSpec::pairs)
      .def_readwrite("phase_offset", &CouplingSpec::phase_offset)
      .def_readwrite("gain", &CouplingSpec::gain);
  spec_class<PhaseCoordinatesSpec>(m, "PhaseCoordinatesSpec", "PhaseCoordinatesLaw")
      .def_readwrite("laws", &PhaseCoordinatesSpec::laws)
      .def_readwrite("coupling", &PhaseCoordinatesSpec::coupling);
  spec_class<PhaseCoordinateMapSpec>(m, "PhaseCoordinateMapSpec",
                                     "PhaseCoordinateMap: constraint rows and phase coordinates")
      .def_readwrite("terms", &PhaseCoordinateMapSpec::terms)
      .def_readwrite("coordinates", &PhaseCoordinateMapSpec::coordinates);
  spec_class<FrictionSpec>(m, "FrictionSpec", "a bound Friction (nv coefficients)")
      .def_readwrite("viscous", &FrictionSpec::viscous)
      .def_readwrite("coulomb", &FrictionSpec::coulomb)
      .def_readwrite("eps", &FrictionSpec::eps);
  model_property(spec_class<TaskControllerSpec>(m, "TaskControllerSpec", "TaskController (G11)"),
                 &TaskControllerSpec::model)
      .def_readwrite("terms", &TaskControllerSpec::terms)
      .def_readwrite("cond_max", &TaskControllerSpec::cond_max)
      .def_readwrite("constraint", &TaskControllerSpec::constraint)
      .def_readwrite("coordinates", &TaskControllerSpec::coordinates)
      .def_readwrite("phase", &TaskControllerSpec::phase)
      .def_readwrite("energy", &TaskControllerSpec::energy)
      .def_readwrite("phase_coordinates", &TaskControllerSpec::phase_coordinates)
      .def_readwrite("additive", &TaskControllerSpec::additive)
      .def_readwrite("sampled", &TaskControllerSpec::sampled)
      .def_readwrite("predict_dt", &TaskControllerSpec::predict_dt);
  model_property(spec_class<JointControllerSpec>(m, "JointControllerSpec", "JointPhaseController"),
                 &JointControllerSpec::model)
      .def_readwrite("laws", &JointControllerSpec::laws)
      .def_readwrite("iq", &JointControllerSpec::iq)
      .def_readwrite("iv", &JointControllerSpec::iv)
      .def_readwrite("free", &JointControllerSpec::free)
      .def_readwrite("kp", &JointControllerSpec::kp)
      .def_readwrite("kd", &JointControllerSpec::kd)
      .def_readwrite("q_hold", &JointControllerSpec::q_hold)
      .def_readwrite("compensation", &JointControllerSpec::compensation);
  spec_class<ExternalSpec>(m, "ExternalSpec", "an ExternalTorque")
      .def_readwrite("t_start", &ExternalSpec::t_start)
      .def_readwrite("t_end", &ExternalSpec::t_end)
      .def_readwrite("tau", &ExternalSpec::tau);
  spec_class<HoldSpec>(m, "HoldSpec", "a Hold (its joints as v indices)")
      .def_readwrite("t_start", &HoldSpec::t_start)
      .def_readwrite("t_end", &HoldSpec::t_end)
      .def_readwrite("joints", &HoldSpec::joints)
      .def_readwrite("omega", &HoldSpec::omega);
  model_property(
      spec_class<PlantSpec>(m, "PlantSpec", "Plant: saturation, friction, external torques, holds"),
      &PlantSpec::model)
      .def_readwrite("limit", &PlantSpec::limit)
      .def_readwrite("clip", &PlantSpec::clip)
      .def_readwrite("friction", &PlantSpec::friction)
      .def_readwrite("external", &PlantSpec::external)
      .def_readwrite("holds", &PlantSpec::holds);
  py::class_<RunResult>(m, "RunResult", "how ClosedLoop.run ended")
      .def_readonly("ticks", &RunResult::ticks)
      .def_readonly("status", &RunResult::status)
      .def_readonly("incomputable", &RunResult::incomputable);
}

}  // namespace vddo_core
