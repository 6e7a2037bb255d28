"""The bench's generated robots: a planar revolute chain of any size (URDF text, a Robot) and
the hanging-chain scenario of the floor figures (vddo.cli.bench_floor)."""

from __future__ import annotations

import tempfile
from pathlib import Path


def chain_urdf(n: int, hanging: bool = False) -> str:
    """A planar chain of n revolute joints j1 … jn about y (links 1/n m, 1 kg each) ending in
    the frame "tip": the bench's robot of any size. Upright (+z) at q = 0, or ``hanging``
    (−z: at rest under gravity there)."""
    L = 1.0 / n
    z = -L if hanging else L
    parts = [f'<robot name="chain{n}"><link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {z if i > 1 else 0}"/><axis xyz="0 1 0"/>'
            '<limit lower="-3" upper="3" effort="100" velocity="10"/></joint>'
            f'<link name="l{i}"><inertial><origin xyz="0 0 {z / 2}"/><mass value="1"/>'
            f'<inertia ixx="{L * L / 12}" iyy="{L * L / 12}" izz="1e-4" ixy="0" ixz="0" '
            'iyz="0"/></inertial></link>'
        )
    parts.append(
        f'<joint name="tip_joint" type="fixed"><parent link="l{n}"/><child link="tip"/>'
        f'<origin xyz="0 0 {z}"/></joint><link name="tip"/></robot>'
    )
    return "".join(parts)


def chain_robot(n: int):
    """:func:`chain_urdf` loaded as a Robot (through a temporary file, removed at once)."""
    import tempfile
    from pathlib import Path

    from vddo.model import Robot

    with tempfile.TemporaryDirectory(prefix="vddo-chain-") as tmp:
        path = Path(tmp) / f"chain{n}.urdf"
        path.write_text(chain_urdf(n))
        return Robot.load(path)


CHAIN_LINKS = 60

# a hanging chain held straight (every joint but j1 at 0) while ZDA-VDDO drives j1 around the
# letter's spiric section: the loop's task algebra at m = n − 1 = 59. The constraint gains are
# the automatic inertia-shaped ones (fixed gains would put the light links' modes beyond the
# sampled loop's stability limit)
_CHAIN_TOML = """
name = "chain{n}_joint_spiric"
description = "a hanging {n}-link chain, joints j2 … j{n} held at 0, a spiric section on j1"

[robot]
urdf = "chain{n}.urdf"

[[constraint]]
type = "joints"
joints = "*"
except = ["j1"]

[nullspace]
type = "phase"
coordinate = {{ type = "joint", joint = "j1" }}

[orbit]
type = "spiric"
C1 = 1.21
C2 = 1.0
C3 = 1.0
alpha_theta = 2.0
alpha_omega = 0.5

[law]
type = "zda"
K_omega = 100.0
w_F = 0.01
u0 = 30.0

[simulation]
dt = 0.001
t_final = 5.0
saturate = false
"""


def chain_scenario(n: int = CHAIN_LINKS):
    """The bench's hanging n-link chain scenario (:func:`chain_urdf`, hanging),
    j2 … jn held by a joints constraint, a spiric orbit on j1; built from a temporary folder."""
    from vddo import scenario

    with tempfile.TemporaryDirectory(prefix="vddo-chain-") as tmp:
        (Path(tmp) / f"chain{n}.urdf").write_text(chain_urdf(n, hanging=True))
        file = Path(tmp) / f"chain{n}.toml"
        return scenario.loads(_CHAIN_TOML.format(n=n), str(file))


_CONTINUOUS_TOML = """
name = "planar3_joint_energy_continuous"
# the bench's continuous-time case: the energy law on joint 1 (2 and 3 held), at every RK4 stage
[robot]
name = "planar_3dof"
[[constraint]]
type = "joint"
joint = "joint2"
target = 0.0
[[constraint]]
type = "joint"
joint = "joint3"
target = 0.0
[constraint_controller]
K_x = 16.0
D_x = 4.0
[nullspace]
type = "energy"
potential = "joint"
k_n = 5.0
d_n = 8.0
H_d = 1.0
[simulation]
dt = 0.001
t_final = 5.0
sampled = false
q0 = [0.4, 0.6, -0.5]
"""


def continuous_scenario():
    """The bench's continuous-time case (``sampled = false``: the controller at every RK4
    stage): the joint-space energy law on planar_3dof's joint 1, joints 2 and 3 held."""
    from vddo import scenario

    return scenario.loads(_CONTINUOUS_TOML, "<bench: planar3_joint_energy_continuous>")
