"""The robot model layer: a Pinocchio model and data (:class:`Robot`), the dynamic terms at one
state (:class:`RobotState`), and where robots come from (:mod:`vddo.model.resources`)."""

from vddo.model.resources import erd_names, robot_names, robots_dir, urdf_dir
from vddo.model.robot import Robot
from vddo.model.state import LWA, RobotState

__all__ = ["LWA", "Robot", "RobotState", "erd_names", "robot_names", "robots_dir", "urdf_dir"]
