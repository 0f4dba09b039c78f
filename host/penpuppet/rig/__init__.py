"""The character model: rigs, poses, forward and inverse kinematics, rig files, the library."""

from penpuppet.rig.files import load_rig, rig_from_dict, rig_to_dict, save_rig
from penpuppet.rig.ik import IKResult, solve_ik
from penpuppet.rig.kinematics import Drag, drag, forward, joint_positions, rotate_toward, translate
from penpuppet.rig.model import Joint, Rig
from penpuppet.rig.pose import Pose, lerp

__all__ = [
    "Drag",
    "IKResult",
    "Joint",
    "Pose",
    "Rig",
    "drag",
    "forward",
    "joint_positions",
    "lerp",
    "load_rig",
    "rig_from_dict",
    "rig_to_dict",
    "rotate_toward",
    "save_rig",
    "solve_ik",
    "translate",
]
