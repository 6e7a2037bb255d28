"""Garofalo, Ott, Albu-Schäffer, Section VI on ``planar_3dof``: three cases, continuous-time
controller (evaluated at every RK4 stage, as the paper's Simulink model), 40 s from a
configuration off the submanifold; and the same cases sampled at 2 ms / 1 ms with zero-order
hold, with and without the mid-interval state prediction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vddo.control import logs
from vddo.control.constraint import ConstraintPD
from vddo.control.nullspace import EnergyLaw
from vddo.control.potentials import JointPotential, TaskCoordinatePotential
from vddo.control.task_controller import TaskController
from vddo.model import Robot
from vddo.plant.plant import Plant
from vddo.sim.metrics import window_max_abs, window_mean_abs
from vddo.sim.simulator import Simulator
from vddo.sim.trajectory import Trajectory
from vddo.task.state import ConstraintMap
from vddo.task.terms import FramePlanarAngle, FramePosition, JointOffset

T_FINAL = 40.0
WINDOW = 5.0
# start configurations off the submanifold (like the paper's Fig. 2)
Q0 = {
    "joint": np.array([0.4, 0.6, -0.5]),
    "cartesian_joint_potential": np.array([0.9, 0.9, 0.0]),
    "cartesian_task_potential": np.array([0.9, 0.9, 0.0]),
}
CASES = tuple(Q0)


def controller(robot: Robot, case: str, sampled: bool, predict_dt: float = 0.0):
    if case == "joint":
        cmap = ConstraintMap(
            robot, [JointOffset(robot, "joint2", 0.0), JointOffset(robot, "joint3", 0.0)]
        )
        cx = ConstraintPD(2, 0.25, 0.75)
        law = EnergyLaw(JointPotential(robot, 5.0), d_n=8.0, H_d=1.0)
    else:
        cmap = ConstraintMap(
            robot, [FramePosition(robot, "ee", "x", 0.85), FramePlanarAngle(robot, "ee", np.pi / 2)]
        )
        cx = ConstraintPD(2, 4.0, 3.0)
        if case == "cartesian_joint_potential":
            law = EnergyLaw(JointPotential(robot, 0.1), d_n=8.0, H_d=0.1)
        else:
            law = EnergyLaw(
                TaskCoordinatePotential(robot, 5.0, FramePosition(robot, "ee", "z", 0.85)),
                d_n=8.0,
                H_d=0.1,
            )
    return TaskController(robot, cmap, cx, law, sampled=sampled, predict_dt=predict_dt)


@dataclass
class CaseResult:
    case: str
    traj: Trajectory
    H_d: float
    figures: dict

    def as_json(self):
        return self.figures


def period(t, y) -> float:
    """Mean spacing of upward zero crossings of y − mean(y) over the last half of the run."""
    h = t >= t[-1] / 2
    tt, yy = t[h], y[h] - y[h].mean()
    idx = np.nonzero((yy[:-1] < 0) & (yy[1:] >= 0))[0]
    if len(idx) < 2:
        return float("nan")
    tc = tt[idx] - yy[idx] * (tt[idx + 1] - tt[idx]) / (yy[idx + 1] - yy[idx])
    return float(np.mean(np.diff(tc)))


def errors(tr: Trajectory) -> dict:
    t = tr.t_ticks
    return {
        "energy_error_final": window_mean_abs(t, tr.logs[logs.H_TILDE], WINDOW),
        "constraint_error_final": window_max_abs(t, tr.logs[logs.X], WINDOW),
    }


def run_case(
    case: str,
    sampled: bool = False,
    dt: float = 0.002,
    predict: bool = False,
    t_final: float = T_FINAL,
    robot: Robot | None = None,
) -> Trajectory:
    robot = robot or Robot.load("planar_3dof")
    c = controller(robot, case, sampled, 0.5 * dt if predict else 0.0)
    sim = Simulator(Plant(robot, saturate=False), c, dt=dt)
    return sim.run(Q0[case], None, t_final)


def run_all(progress: bool = False, sampled_variants: bool = True) -> dict[str, CaseResult]:
    robot = Robot.load("planar_3dof")
    out = {}
    for case in CASES:
        tr = run_case(case, robot=robot)
        H_d = 1.0 if case == "joint" else 0.1
        figs = errors(tr)
        figs["period"] = period(tr.t_ticks, tr.q[:-1, 0])
        figs["H_d"] = H_d
        V = tr.logs[logs.V_X]
        figs["V_x_max_increase"] = float(max(0.0, np.max(np.diff(V))))
        if sampled_variants:
            figs["sampled"] = {}
            for label, dt, pred in (
                ("2ms", 0.002, False),
                ("1ms", 0.001, False),
                ("2ms_predicted", 0.002, True),
            ):
                e = errors(run_case(case, True, dt, pred, robot=robot))
                e["energy_error_relative"] = e["energy_error_final"] / H_d
                figs["sampled"][label] = e
        if progress:
            print(f"  {case}: done", flush=True)
        out[case] = CaseResult(case, tr, H_d, figs)
    return out


def as_json(res) -> dict:
    return {c: r.as_json() for c, r in res.items()}


def table(res) -> str:
    lines = [
        f"{'case':28s}{'|H~| [J]':>11s}{'max|x|':>11s}{'period':>9s}{'dVx+':>10s}"
        f"{'2ms |H~|/Hd':>13s}{'2ms |x|':>10s}{'2ms pred':>10s}{'pred |x|':>10s}"
        f"{'1ms |H~|/Hd':>13s}"
    ]
    for c, r in res.items():
        f = r.figures
        s = f.get("sampled", {})
        row = (
            f"{c:28s}{f['energy_error_final']:11.2e}{f['constraint_error_final']:11.2e}"
            f"{f['period']:9.3f}{f['V_x_max_increase']:10.1e}"
        )
        if s:
            row += (
                f"{s['2ms']['energy_error_relative']:13.2e}"
                f"{s['2ms']['constraint_error_final']:10.2e}"
                f"{s['2ms_predicted']['energy_error_relative']:10.2e}"
                f"{s['2ms_predicted']['constraint_error_final']:10.2e}"
                f"{s['1ms']['energy_error_relative']:13.2e}"
            )
        lines.append(row)
    return "\n".join(lines)


def figures(res, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pinocchio as pin

    from vddo.viz.figures import save_figure

    out.mkdir(parents=True, exist_ok=True)
    robot = Robot.load("planar_3dof")
    fid = robot.frame_id("ee")
    d = robot.model.createData()
    paths = []
    for c, r in res.items():
        tr = r.traj
        t = tr.t_ticks
        ee = []
        for q in tr.q[:-1]:
            pin.framesForwardKinematics(robot.model, d, q)
            ee.append(d.oMf[fid].translation[[0, 2]].copy())
        ee = np.array(ee)
        phi = tr.q[:-1].sum(axis=1)
        fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        ax[0].plot(t, tr.q[:-1], lw=0.8)
        ax[0].legend(["q1", "q2", "q3"], fontsize=8)
        ax[0].set_ylabel("q [rad]")
        ax[1].plot(t, ee[:, 0], label="x_ee [m]")
        ax[1].plot(t, ee[:, 1], label="z_ee [m]")
        ax[1].plot(t, phi, label="tool angle [rad]")
        ax[1].legend(fontsize=8)
        ax[1].set_ylabel("end effector")
        ax[2].plot(t, tr.logs[logs.H_TILDE], lw=0.8)
        ax[2].set_ylabel(r"$\tilde H$ [J]")
        ax[2].set_xlabel("t [s]")
        for a in ax:
            a.grid(alpha=0.3)
        fig.suptitle(f"Garofalo Sec. VI — {c} (H_d = {r.H_d} J)")
        fig.tight_layout()
        p = out / f"garofalo_{c}.png"
        paths.append(save_figure(fig, p, dpi=100))
    return paths
