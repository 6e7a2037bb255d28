"""The simulated robot on MuJoCo: the accelerations vddo's RK4 integrates come from MuJoCo's
forward dynamics of the same URDF (:mod:`vddo.plant.mujoco_model`), with contact.

At each RK4 stage, ``mj_forward`` runs at (q, v) with ``qfrc_applied`` = the actuator torque
plus vddo's friction, external torques and holds (as :class:`~vddo.plant.Plant` adds them), and
q̈ = M⁻¹(τ + passive + contact − c(q, v) − g(q)) is MuJoCo's ``qacc``. MuJoCo's own integrator
is not used: the step, substeps, step doubling and divergence checks are the simulator's, so a
contact-free run differs from the Pinocchio engine only by the two libraries' round-off.

Before anything runs, MuJoCo's M(q) (``mj_fullM``) and bias forces c + g (``qfrc_bias``) are
compared with Pinocchio's (``crba``, ``nonLinearEffects``) at :data:`CHECK_STATES` random states;
beyond :data:`MATCH_TOL` relative the plant is refused, naming the largest difference, unless
MuJoCo's own modelling (armature, damping, frictionloss) is asked for: then
:attr:`MujocoPlant.model_mismatch` reports it (the run's summary shows it).

Contacts are read at each tick's start state (the first RK4 stage of the tick): their number and
the largest contact force ‖f‖ [N] (normal and friction, ``mj_contactForce``), returned by
:meth:`MujocoPlant.tick_log` as ``contact_count`` and ``contact_force`` (K,) arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vddo.dynamics.friction import Friction
from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.plant.interaction import ExternalTorque, Hold
from vddo.plant.mujoco_model import MujocoModel, MujocoOptions, compile_model, mujoco_module
from vddo.plant.plant import Plant

MATCH_TOL = 1e-9
"""Largest relative difference of M(q) or c + g between MuJoCo and Pinocchio that is accepted
without MuJoCo's own modelling asked for (each relative to its largest entry at that state)."""
CHECK_STATES = 20
"""Random states (q uniform in [−π, π], v standard normal; seeded) of the model check."""
CONTACT_LOGS = ("contact_count", "contact_force")


def available() -> str | None:
    """None if MuJoCo can be imported, else why not (one line)."""
    try:
        import mujoco  # noqa: F401
    except ImportError as e:
        return f"MuJoCo is not installed ({e}): pip install mujoco (or vddo[mujoco])"
    return None


class MujocoPlant(Plant):
    """:class:`~vddo.plant.Plant`'s interface with MuJoCo's dynamics and contacts.

    Args:
        robot: vddo's robot (its URDF is compiled by MuJoCo; locked joints, a welded base and
            the joint order are mapped by name).
        friction, saturate, external, holds: as :class:`~vddo.plant.Plant` (vddo's friction
            model and interaction, added to ``qfrc_applied``).
        options: MuJoCo's joint modelling and the obstacles.
        inertia_scale: the plant's masses and inertias × this (``[simulation.plant]``; the
            ``robot`` given is already scaled on the Pinocchio side).
        check: compare M and c + g with Pinocchio's (refusing a mismatch, see the module).

    Raises:
        ConfigError: MuJoCo is missing, refuses the robot, or its dynamics are not Pinocchio's.
    """

    def __init__(
        self,
        robot: Robot,
        friction: Friction | None = None,
        saturate: bool = True,
        external: Sequence[ExternalTorque] = (),
        holds: Sequence[Hold] = (),
        options: MujocoOptions | None = None,
        inertia_scale: float = 1.0,
        check: bool = True,
    ) -> None:
        why = available()
        if why:
            raise ConfigError(f"engine = 'mujoco': {why}")
        mujoco = mujoco_module()

        self._mujoco = mujoco
        self.options = options or MujocoOptions()
        self.notes: list[str] = []
        self.mj: MujocoModel = compile_model(robot, self.options, inertia_scale, self.notes)
        self.mjdata = mujoco.MjData(self.mj.model)
        self._f6 = np.zeros(6)
        self._counts: list[int] = []
        self._forces: list[float] = []
        self._pending = False
        super().__init__(robot, friction, saturate, external, holds)
        self._core_rk4 = None  # the core's RK4 steps Pinocchio's aba: never for this plant
        self.model_mismatch: dict[str, Any] = self.compare()
        if check and not self.options.own_modelling:
            worst = self.model_mismatch["worst"]
            if max(self.model_mismatch["M_relative"], self.model_mismatch["bias_relative"]) > (
                MATCH_TOL
            ):
                raise ConfigError(
                    f"engine = 'mujoco': MuJoCo's dynamics of {robot.name!r} differ from "
                    f"Pinocchio's beyond {MATCH_TOL:g} relative: {worst} (the URDF's <mujoco> "
                    "extension or MuJoCo's compiler changed the model); give [simulation.mujoco] "
                    "armature, damping or frictionloss to accept MuJoCo's own modelling"
                )

    @property
    def quiet(self) -> bool:
        return False  # never pin.aba alone: every stage goes through MuJoCo

    def reset(self) -> None:
        super().reset()
        self._counts, self._forces, self._pending = [], [], False

    def begin_tick(self, t: float, q: np.ndarray) -> None:
        super().begin_tick(t, q)
        self._pending = True  # the tick's first stage (its start state) records the contacts

    def _set(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> None:
        d, mj = self.mjdata, self.mj
        if mj.identity:
            d.qpos[:] = q
            d.qvel[:] = v
            d.qfrc_applied[:] = tau
            return
        one = mj.iq >= 0
        d.qpos[mj.qpos[one]] = q[mj.iq[one]]
        cs = mj.iq_cs[~one]
        d.qpos[mj.qpos[~one]] = np.arctan2(q[cs + 1], q[cs])
        d.qvel[mj.dof] = v
        d.qfrc_applied[mj.dof] = tau

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ ∈ R^n from MuJoCo under the actuator torque ``tau`` (already saturated) plus
        vddo's friction, external torques and holds of this tick, and MuJoCo's contacts."""
        self._set(q, v, self._applied(q, v, tau))
        self._mujoco.mj_forward(self.mj.model, self.mjdata)
        if self._pending:
            self._pending = False
            self._record()
        acc = self.mjdata.qacc
        return acc.copy() if self.mj.identity else acc[self.mj.dof]

    def _record(self) -> None:
        d, f6, fmax = self.mjdata, self._f6, 0.0
        for i in range(d.ncon):
            self._mujoco.mj_contactForce(self.mj.model, d, i, f6)
            fmax = max(fmax, float(np.linalg.norm(f6[:3])))
        self._counts.append(int(d.ncon))
        self._forces.append(fmax)

    def tick_log(self, K: int) -> dict[str, np.ndarray]:
        """Per tick of the last run (K of them): ``contact_count`` and ``contact_force`` (the
        largest contact force ‖f‖ [N], 0 without contact); NaN at ticks not integrated."""
        out = {}
        for name, xs in zip(CONTACT_LOGS, (self._counts, self._forces), strict=True):
            a = np.full(K, np.nan)
            k = min(K, len(xs))
            a[:k] = xs[:k]
            out[name] = a
        return out

    def compare(self, states: int = CHECK_STATES, seed: int = 0) -> dict[str, Any]:
        """M(q) and c(q, v) + g(q) of MuJoCo against Pinocchio's at ``states`` random states:
        the largest relative differences (MuJoCo's M without the scenario's armature, so that
        ``M_relative`` is the robot's own part), where the worst was, and the joint
        modelling MuJoCo adds (armature, damping, frictionloss per joint)."""
        mujoco, m, d, mj = self._mujoco, self.mj.model, self.mjdata, self.mj
        pm, pd, n = self.model, self.data, self.model.nv
        rng = np.random.default_rng(seed)
        names = [self.robot.joint_of_v(i) for i in range(n)]
        arm = self.options.per_joint(n)["armature"]  # the scenario's, beyond the robot's own
        full = np.zeros((m.nv, m.nv))
        worst = {"M": (0.0, ""), "bias": (0.0, "")}
        for k in range(states):
            q, v = self.robot.random_state(rng)
            self._set(q, v, np.zeros(n))
            mujoco.mj_forward(m, d)
            mujoco.mj_fullM(m, d, full)
            Mm = full[np.ix_(mj.dof, mj.dof)] - np.diag(arm)
            Mp = pin.crba(pm, pd, q)
            Mp = np.triu(Mp) + np.triu(Mp, 1).T
            bm, bp = d.qfrc_bias[mj.dof], pin.nonLinearEffects(pm, pd, q, v)
            for key, a, b in (("M", Mm, Mp), ("bias", bm, bp)):
                diff = np.abs(a - b)
                rel = float(diff.max() / max(np.abs(b).max(), 1e-300))
                if rel > worst[key][0]:
                    i = np.unravel_index(int(diff.argmax()), diff.shape)
                    at = f"M[{names[i[0]]}, {names[i[1]]}]" if key == "M" else f"c+g[{names[i[0]]}]"
                    worst[key] = (
                        rel,
                        f"{at} at random state {k}: MuJoCo {float(a[i]):.6g}, Pinocchio "
                        f"{float(b[i]):.6g} ({rel:.3g} relative)",
                    )
        key = "M" if worst["M"][0] >= worst["bias"][0] else "bias"
        out: dict[str, Any] = {
            "engine": "mujoco",
            "states": states,
            "M_relative": worst["M"][0],
            "bias_relative": worst["bias"][0],
            "worst": worst[key][1] or "none (equal)",
            "own_modelling": self.options.own_modelling,
        }
        if self.options.own_modelling:
            per = self.options.per_joint(n)
            out.update({k: per[k].tolist() for k in per})
        return out
