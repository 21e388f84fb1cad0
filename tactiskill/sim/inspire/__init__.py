"""The Inspire RH56 hand: tables from the fact sheet and the MjSpec builder."""

from .model import HandPhysics, hand_spec, joint_names, rpy_to_quat
from .tables import ACTUATED_JOINTS, ACTUATOR_ORDER, FINGERS, PADS

__all__ = ["ACTUATED_JOINTS", "ACTUATOR_ORDER", "FINGERS", "PADS", "HandPhysics", "hand_spec",
           "joint_names", "rpy_to_quat"]
