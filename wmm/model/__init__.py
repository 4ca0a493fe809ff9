"""What the robot is: parameters, URDF, the Pinocchio model, the drive, coordinates, robots.

Nothing here knows of control or time. :class:`MobileManipulator` is the leaf every other
layer builds on: the model, the drive's constant null space S, the coordinates and the sizes.
"""

from wmm.model.params import PaperParameters
from wmm.model.robot import MobileManipulator
from wmm.model.robots import paper_robot, tiago

__all__ = ["MobileManipulator", "PaperParameters", "paper_robot", "tiago"]
