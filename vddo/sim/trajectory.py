"""A simulated run and its ``.npz`` file."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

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
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    incomputable_ticks: int = 0
    stopped_incomputable_at: float | None = None
    wall_seconds: float = 0.0
    step_errors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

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
        arrays = {f"log__{k}": v for k, v in self.logs.items()}
        np.savez_compressed(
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
        """Read a trajectory written by :meth:`save`.

        Raises:
            ConfigError: the file is missing or is not a vddo trajectory.
        """
        try:
            return cls._load(path)
        except (OSError, ValueError, KeyError) as e:
            raise ConfigError(
                f"cannot read trajectory {str(path)!r}: {e} (expected a "
                "trajectory.npz written by vddo run)"
            ) from None

    @classmethod
    def _load(cls, path: str | Path) -> Trajectory:
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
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
