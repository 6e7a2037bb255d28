import numpy as np

import vddo

robot = vddo.Robot.load("planar_3dof")
cmap = vddo.ConstraintMap(
    robot, [vddo.JointOffset(robot, "joint2"), vddo.JointOffset(robot, "joint3")]
)
law = vddo.TaskController(
    robot,
    cmap,
    vddo.ConstraintPD(2, K_x=0.25, D_x=0.75),
    vddo.EnergyLaw(vddo.JointPotential(robot, k_n=5.0), d_n=8.0, H_d=1.0),
    sampled=False,
)
sim = vddo.Simulator(vddo.Plant(robot), law, dt=0.002)
traj = sim.run(np.array([0.4, 0.6, -0.5]), None, t_final=40.0)
summary = vddo.summarize(traj, robot, cmap, H_d=1.0)
print(
    f"|H - H_d| = {abs(traj.logs['H_tilde'][-1]):.1e} J, "
    f"max|x| = {np.abs(traj.logs['x'][-1]).max():.1e}, "
    f"{summary['verdict']}"
)
