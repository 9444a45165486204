"""The arm: pybullet_data's Franka Panda standing in for the paper's Kinova Jaco + Robotiq 2F.

Both are 7-DoF arms with a two-finger parallel gripper; the Panda ships with
PyBullet (no download) and its hand is about the Robotiq's size. The gripper
is held open, as in the paper's study. The tool point is ``panda_grasptarget``
(between the fingertips), pointing straight down with the fingers spread
along the world y axis, so a +x motion sweeps the open hand like a paddle.
A grasp (``schemas/primitives.py``) turns the tool about z and closes the fingers;
their targets are in the JointStates commands, their opening in the states.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from affordlake.rotations import TOOL_DOWN
from affordlake.schemas.primitives import FINGER_OPEN

URDF = "franka_panda/panda.urdf"
ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
FINGER_JOINTS = (9, 10)
EE_LINK = 11  # panda_grasptarget
GRIPPER_LINKS = (8, 9, 10)  # panda_hand, panda_leftfinger, panda_rightfinger
# The links whose frames an episode logs (the URDF's names, link index = position):
# enough for a viewer to place each visual mesh. panda_link0 is the base
# (robot_base); panda_grasptarget has no geometry (it is the ee frame).
BASE_LINK = "panda_link0"
LINK_NAMES = (
    "panda_link1",
    "panda_link2",
    "panda_link3",
    "panda_link4",
    "panda_link5",
    "panda_link6",
    "panda_link7",
    "panda_link8",
    "panda_hand",
    "panda_leftfinger",
    "panda_rightfinger",
)
_FRAME_INDICES = [*range(len(LINK_NAMES)), EE_LINK]  # Robot.frame_states
# The 9 actuated joints an episode logs (JointStates), in PyBullet's index
# order: the URDF's names of ARM_JOINTS then FINGER_JOINTS.
JOINT_NAMES = (
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
    "panda_finger_joint1",
    "panda_finger_joint2",
)
# Mounted 0.55 m behind the object (-x), on the floor: every point of the
# action volume is 0.4-0.75 m away, well inside the Panda's 0.855 m reach.
BASE_POSITION = (-0.55, 0.0, 0.0)
# Tool pointing down (-z), fingers spread along y.
EE_QUAT = TOOL_DOWN
# Elbow-up rest posture that the null-space IK is pulled towards.
REST_POSE = (0.0, 0.3, 0.0, -2.2, 0.0, 2.5, 0.785)
# Where the arm waits while the world is built: swung aside (joint 1 at -90 deg).
PARK_POSE = (-1.5708, 0.3, 0.0, -2.2, 0.0, 2.5, 0.785)
ARM_FORCES = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # N m, the URDF's limits
# The per-step call arguments, as the lists PyBullet takes.
_REST = list(REST_POSE)
_COMMANDED_JOINTS = [*ARM_JOINTS, *FINGER_JOINTS]
_COMMAND_FORCES = [*ARM_FORCES, 20.0, 20.0]
_ARM, _ARM_AT_REST = list(ARM_JOINTS), [[0.0]] * len(ARM_JOINTS)
_FINGERS, _FINGERS_AT_REST = list(FINGER_JOINTS), [[0.0]] * len(FINGER_JOINTS)
_FINGERS_OPEN = [[FINGER_OPEN]] * len(FINGER_JOINTS)


@dataclass
class Robot:
    """A loaded Panda in one PyBullet client."""

    client: int
    body: int
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        # IK and motor commands run every 1/240 s step: build their lists once.
        # ``target``: the joint targets last sent to the controller (JOINT_NAMES order).
        self.target: list[float] = []
        self._ik_lower = [float(v) for v in self.lower]
        self._ik_upper = [float(v) for v in self.upper]
        self._ik_ranges = [float(v) for v in self.upper - self.lower]

    @classmethod
    def load(cls, client: int) -> Robot:
        import pybullet as p

        body = p.loadURDF(
            URDF,
            BASE_POSITION,
            useFixedBase=True,
            physicsClientId=client,
            flags=p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES,
        )
        lower = np.array([p.getJointInfo(body, j, physicsClientId=client)[8] for j in ARM_JOINTS])
        upper = np.array([p.getJointInfo(body, j, physicsClientId=client)[9] for j in ARM_JOINTS])
        robot = cls(client, body, lower, upper)
        robot.reset(PARK_POSE)
        return robot

    def ik(self, position: np.ndarray, quat: tuple[float, ...] = EE_QUAT) -> np.ndarray:
        """Joint angles that put the tool point at ``position`` with orientation ``quat``."""
        import pybullet as p

        q = p.calculateInverseKinematics(
            self.body,
            EE_LINK,
            list(map(float, position)),
            quat,
            lowerLimits=self._ik_lower,
            upperLimits=self._ik_upper,
            jointRanges=self._ik_ranges,
            restPoses=_REST,
            maxNumIterations=20,
            residualThreshold=1e-4,
            physicsClientId=self.client,
        )
        return np.asarray(q[: len(ARM_JOINTS)])

    def reset(self, q: np.ndarray | tuple[float, ...]) -> None:
        """Teleport the arm (no dynamics) and hold the gripper open."""
        self.place_arm(q)
        self.open_fingers()
        self.command(q)

    def place_arm(self, q: np.ndarray | tuple[float, ...]) -> None:
        """Teleport the arm joints to ``q`` at rest (no dynamics, motors untouched): one call,
        the state the joints reset one by one gave."""
        import pybullet as p

        if len(q) != len(ARM_JOINTS):
            raise ValueError(f"{len(q)} joint values for the {len(ARM_JOINTS)} arm joints")
        p.resetJointStatesMultiDof(
            self.body,
            _ARM,
            [[float(v)] for v in q],
            _ARM_AT_REST,
            physicsClientId=self.client,
        )

    def open_fingers(self) -> None:
        """Teleport the fingers open, at rest (motors untouched)."""
        import pybullet as p

        p.resetJointStatesMultiDof(
            self.body, _FINGERS, _FINGERS_OPEN, _FINGERS_AT_REST, physicsClientId=self.client
        )

    def command(self, q: np.ndarray | tuple[float, ...], fingers: float = FINGER_OPEN) -> None:
        """Position-control the arm to ``q`` and each finger to ``fingers`` (m; open default)."""
        import pybullet as p

        self.target = [float(v) for v in q] + [fingers, fingers]
        p.setJointMotorControlArray(
            self.body,
            _COMMANDED_JOINTS,
            p.POSITION_CONTROL,
            targetPositions=self.target,
            forces=_COMMAND_FORCES,
            physicsClientId=self.client,
        )

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and xyzw quaternion of the tool point."""
        import pybullet as p

        s = p.getLinkState(
            self.body, EE_LINK, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.asarray(s[4]), np.asarray(s[5])

    def frame_states(self) -> tuple:
        """PyBullet's link states of the LINK_NAMES links, then of the tool point (EE_LINK):
        one batched call and one forward kinematics for every frame a pose sample logs
        (each state's [4] and [5] are the link frame's world position and xyzw)."""
        import pybullet as p

        return p.getLinkStates(
            self.body, _FRAME_INDICES, computeForwardKinematics=True, physicsClientId=self.client
        )

    def joint_states(self) -> tuple[list[float], list[float]]:
        """Measured (positions, velocities) of the JOINT_NAMES joints, one batched call."""
        import pybullet as p

        states = p.getJointStates(self.body, _COMMANDED_JOINTS, physicsClientId=self.client)
        return [s[0] for s in states], [s[1] for s in states]


@functools.cache
def gripper_outline(per_edge: int = 8) -> np.ndarray:
    """Points on the edges of the open gripper's hand and finger boxes, in the ``ee`` frame.

    The episode log carries the tool's pose but no robot geometry; this
    sketch, logged once in the ``ee`` frame, moves with it in a 3D view. It is
    measured in a scratch PyBullet client (the tool pointing down, as in every
    episode), never in an episode's world, so logging it cannot change the
    physics. The boxes are PyBullet's world AABBs, tight while the tool points
    straight down (the hand is then aligned with the world axes).
    """
    import pybullet as p

    client = p.connect(p.DIRECT)
    try:
        import pybullet_data

        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
        robot = Robot.load(client)
        robot.reset(robot.ik(np.array(BASE_POSITION) + (0.55, 0.0, 0.15)))
        pos, quat = robot.ee_pose()
        inv_pos, inv_quat = p.invertTransform(pos, quat)
        rot = np.array(p.getMatrixFromQuaternion(inv_quat)).reshape(3, 3)
        t = np.linspace(0.0, 1.0, per_edge)
        edges = []
        for link in GRIPPER_LINKS:
            box = p.getAABB(robot.body, link, physicsClientId=client)
            lo, hi = (np.asarray(v) for v in box)
            for axis in range(3):  # the 4 edges along each axis
                others = [a for a in range(3) if a != axis]
                for corner in ((0, 0), (0, 1), (1, 0), (1, 1)):
                    edge = np.empty((per_edge, 3))
                    edge[:, axis] = lo[axis] + t * (hi[axis] - lo[axis])
                    for a, pick in zip(others, corner, strict=True):
                        edge[:, a] = hi[a] if pick else lo[a]
                    edges.append(edge)
    finally:
        p.disconnect(client)
    return np.concatenate(edges) @ rot.T + np.asarray(inv_pos)
