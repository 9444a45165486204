"""A reach check leaves the arm exactly as resetting every joint each IK round did."""

from __future__ import annotations

import numpy as np


def _rounds_reset_one_by_one(robot, target, quat, iterations=40):
    """The reach check as it was: each round every joint reset alone, fingers and motors too."""
    import pybullet as p

    from affordlake.schemas.primitives import FINGER_OPEN
    from affordlake.sim_logger.robot import ARM_JOINTS, FINGER_JOINTS

    err = float("inf")
    for _ in range(iterations):
        q = robot.ik(target, quat)
        for j, v in zip(ARM_JOINTS, q, strict=True):
            p.resetJointState(robot.body, j, float(v), physicsClientId=robot.client)
        for j in FINGER_JOINTS:
            p.resetJointState(robot.body, j, FINGER_OPEN, physicsClientId=robot.client)
        robot.command(q)
        err = float(np.linalg.norm(robot.ee_pose()[0] - target))
        if err < 5e-4:
            break
    return err


def _state(robot) -> tuple:
    import pybullet as p

    joints = p.getJointStates(robot.body, range(12), physicsClientId=robot.client)
    links = p.getLinkStates(
        robot.body, range(12), computeForwardKinematics=True, physicsClientId=robot.client
    )
    return [s[:2] for s in joints], [s[4:6] for s in links], list(robot.target)


def test_reach_checks_leave_the_joints_links_and_motor_targets_of_the_old_loop():
    import pybullet as p

    from affordlake.rotations import TOOL_DOWN
    from affordlake.schemas.primitives import tool_quat
    from affordlake.sim_logger.episode import reach_error
    from affordlake.sim_logger.robot import Robot
    from affordlake.sim_logger.scene import connect

    # in reach, in reach turned, and out of reach (all 40 rounds), one after the other:
    # each check starts where the one before left the arm, as a sweep's re-draws do
    checks = [
        (np.array([-0.1, 0.05, 0.2]), TOOL_DOWN),
        (np.array([0.1, -0.1, 0.12]), tool_quat(0.7)),
        (np.array([0.9, 0.0, 0.9]), TOOL_DOWN),
        (np.array([-0.05, 0.1, 0.15]), TOOL_DOWN),
    ]
    new, old = connect("tiny"), connect("tiny")
    try:
        arm, reference = Robot.load(new), Robot.load(old)
        for target, quat in checks:
            err = reach_error(arm, target, quat)
            assert err == _rounds_reset_one_by_one(reference, target, quat)
            assert _state(arm) == _state(reference)  # bit for bit
        assert err < 5e-4
        assert reach_error(arm, checks[2][0], TOOL_DOWN) > 0.1  # the far point stays out
    finally:
        p.disconnect(new)
        p.disconnect(old)
