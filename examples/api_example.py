import numpy as np

from vddo import Plant, Robot, Simulator
from vddo.control.constraint import ConstraintPD
from vddo.control.nullspace import EnergyLaw
from vddo.control.potentials import JointPotential
from vddo.control.task_controller import TaskController
from vddo.task import ConstraintMap, JointOffset

robot = Robot.load("planar_3dof")
cmap = ConstraintMap(robot, [JointOffset(robot, "joint2"), JointOffset(robot, "joint3")])
law = TaskController(
    robot,
    cmap,
    ConstraintPD(2, K_x=0.25, D_x=0.75),
    EnergyLaw(JointPotential(robot, k_n=5.0), d_n=8.0, H_d=1.0),
    sampled=False,
)
traj = Simulator(Plant(robot), law, dt=0.002).run(np.array([0.4, 0.6, -0.5]), None, t_final=20.0)
print(
    f"|H - H_d| = {abs(traj.logs['H_tilde'][-1]):.1e} J, max|x| = {np.abs(traj.logs['x'][-1]).max():.1e}"
)
