"""A simulated run and its ``.npz`` file."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vddo.exceptions import ConfigError


@dataclass
class Trajectory:
    """A simulated run. K ticks of period dt.

    t ∈ R^{K+1} [s]; q ∈ R^{(K+1)×nq}; v ∈ R^{(K+1)×nv}; tau ∈ R^{K×n} (torque the controller
    commanded at tick k, before saturation); logs: name → array with K rows (controller
    quantities at t[k]). ``incomputable_ticks`` counts ticks the law could not compute;
    ``stopped_incomputable_at`` is the time the run stopped because of one (None if it did not).
    ``step_errors`` ∈ R^{C×3}: (t [s], |δq|∞, |δv|∞) of the simulator's step-doubling checks.
    ``path``: the .npz it was read from (:meth:`load`; None for a run made in this process).

    In a notebook it shows itself (``_repr_mimebundle_``): its length and sizes, and, read from
    its run folder, the verdict, the recorded page and the figures (:mod:`vddo.sim.display`,
    which reads files and imports no viz: this layer may not).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    incomputable_ticks: int = 0
    stopped_incomputable_at: float | None = None
    wall_seconds: float = 0.0
    step_errors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    path: Path | None = field(default=None, compare=False, repr=False)

    @property
    def t_ticks(self) -> np.ndarray:
        return self.t[: len(self.tau)]

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` atomically (a temporary file renamed in place)."""
        path = Path(path)
        tmp = path.with_suffix(".tmp.npz")
        meta = dict(
            self.meta,
            incomputable_ticks=self.incomputable_ticks,
            stopped_incomputable_at=self.stopped_incomputable_at,
            wall_seconds=self.wall_seconds,
        )
        # Any: numpy's stub would read ** of arrays as its allow_pickle keyword
        arrays: dict[str, Any] = {f"log__{k}": v for k, v in self.logs.items()}
        # uncompressed: 3 ms instead of 190 ms for the default run's 2.0 MB (1.77 MB compressed)
        np.savez(
            tmp,
            t=self.t,
            q=self.q,
            v=self.v,
            tau=self.tau,
            step_errors=self.step_errors,
            meta=json.dumps(meta),
            **arrays,
        )
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`save`, checking its keys, shapes and meta.

        Raises:
            ConfigError: the file is missing, truncated or is not a vddo trajectory.
        """
        try:
            tr = cls._load(path)
            tr.path = Path(path).resolve()
        except ConfigError as e:
            raise ConfigError(f"cannot read trajectory {str(path)!r}: {e}") from None
        except Exception as e:  # zipfile, zlib, json and numpy all have their own errors
            why = " ".join(str(e).split()) or type(e).__name__
            raise ConfigError(
                f"cannot read trajectory {str(path)!r}: {why} (expected a trajectory.npz written "
                "by vddo run)"
            ) from None
        return tr

    def describe(self) -> str:
        """One line: its length, ticks, sizes, robot and the file it came from."""
        robot = self.meta.get("robot")
        dur = float(self.t[-1] - self.t[0]) if len(self.t) else 0.0
        return (
            f"Trajectory: {dur:.3f} s, {len(self.tau)} ticks, nq = {self.q.shape[1]}, "
            f"nv = {self.v.shape[1]}"
            + (f", robot {robot}" if robot else "")
            + (f", {self.path}" if self.path else "")
        )

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None) -> dict[str, str]:
        """What Jupyter shows: :meth:`describe`, and the run folder's verdict, page (in an
        iframe) and figures where it was loaded from one (:func:`vddo.sim.display.run_files`)."""
        from vddo.sim import display

        page: Path | None = None
        figures: list[Path] = []
        summary: dict | None = None
        if self.path is not None:
            page, figures = display.run_files(self.path)
            summary = display.read_summary(self.path.parent) if page or figures else None
        return display.bundle(self.describe(), self.describe(), summary, page, figures)

    def check_against(self, nq: int, nv: int, path: str | Path = "the trajectory") -> None:
        """Raise :class:`ConfigError` unless q has nq columns and v nv (the robot's sizes)."""
        if self.q.shape[1] != nq or self.v.shape[1] != nv:
            raise ConfigError(
                f"{str(path)!r}: q has {self.q.shape[1]} columns and v {self.v.shape[1]}, but the "
                f"run's robot has nq = {nq}, nv = {nv}; it was not written for this scenario"
            )

    @staticmethod
    def _check_arrays(f: Any) -> None:
        missing = [k for k in ("t", "q", "v", "tau", "meta") if k not in f.files]
        if missing:
            raise ConfigError(f"missing array(s) {', '.join(missing)}")
        t, q, v, tau = (f[k] for k in ("t", "q", "v", "tau"))
        for name, a, nd in (("t", t, 1), ("q", q, 2), ("v", v, 2), ("tau", tau, 2)):
            if a.ndim != nd or a.dtype.kind not in "fi":
                raise ConfigError(
                    f"{name} must be a {nd}-D array of numbers, got {a.dtype} {a.shape}"
                )
        if (
            not len(t)
            or len(q) != len(t)
            or len(v) != len(t)
            or len(tau) not in (len(t) - 1, len(t))
        ):
            raise ConfigError(
                f"inconsistent lengths: t {len(t)}, q {len(q)}, v {len(v)}, tau {len(tau)}"
            )
        if not np.isfinite(t).all():
            raise ConfigError("t holds non-finite times")
        for k in f.files:
            if k.startswith("log__") and (f[k].ndim == 0 or len(f[k]) != len(tau)):
                raise ConfigError(f"log {k[5:]!r} has {f[k].shape} rows, tau {len(tau)}")

    @classmethod
    def _load(cls, path: str | Path) -> Trajectory:
        with np.load(path, allow_pickle=False) as f:
            cls._check_arrays(f)
            meta = json.loads(str(f["meta"]))
            if not isinstance(meta, dict):
                raise ConfigError("meta is not a JSON object")
            dt = meta.get("dt")
            if dt is not None and not (isinstance(dt, int | float) and 0 < dt < float("inf")):
                raise ConfigError(f"meta dt = {dt!r} is not a positive number")
            logs = {k[5:]: f[k] for k in f.files if k.startswith("log__")}
            return cls(
                t=f["t"],
                q=f["q"],
                v=f["v"],
                tau=f["tau"],
                logs=logs,
                meta=meta,
                incomputable_ticks=int(meta.pop("incomputable_ticks", 0)),
                stopped_incomputable_at=meta.pop("stopped_incomputable_at", None),
                wall_seconds=float(meta.pop("wall_seconds", 0.0)),
                step_errors=f["step_errors"] if "step_errors" in f.files else np.zeros((0, 3)),
            )
