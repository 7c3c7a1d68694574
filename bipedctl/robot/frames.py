"""Re-expressing a URDF's root body in a turned frame (a robot drawn facing −x)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def turn_root_body(model: pin.Model, joint_id: int, yaw_rad: float) -> None:
    """Turn everything ``joint_id`` carries by ``yaw_rad`` about its z axis, in place.

    The body of the joint (the URDF's root link), its frames and the placements of
    its child joints are re-expressed in a frame turned by the yaw: the joint's own
    coordinates keep their meaning (x forward, z up) while the robot on it faces
    another way. ``robots import`` uses π for a URDF whose robot faces −x (iCub).
    """
    turn = pin.SE3(pin.utils.rotate("z", yaw_rad), np.zeros(3))
    model.inertias[joint_id] = turn.act(model.inertias[joint_id])
    for child in range(joint_id + 1, model.njoints):
        if model.parents[child] == joint_id:
            model.jointPlacements[child] = turn * model.jointPlacements[child]
    for frame in model.frames:
        if frame.parentJoint == joint_id and frame.name not in ("universe", "root_joint"):
            frame.placement = turn * frame.placement


def world_axis(model: pin.Model, data: pin.Data, joint_id: int) -> np.ndarray:
    """World rotation axis of a revolute joint at the neutral configuration."""
    jdata = data.joints[joint_id]
    motion = np.asarray(jdata.S).reshape(6, -1)
    return np.asarray(data.oMi[joint_id].rotation @ motion[3:, 0])
