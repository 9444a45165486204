"""One episode: yaw the object, draw an action, move along it with IK, settle 1 s.

The action is one of the primitives of ``schemas/primitives.py`` (the paper's line of
4 s by default); every primitive runs as a path of per-step tool targets.

Everything an episode records is a function of (seed, object, index) and the
parameters: the world is rebuilt from scratch, the RNG is the episode's own,
and times are simulated time, never the wall clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from affordlake.rotations import quat_conj, quat_mul, yaw_quat
from affordlake.schemas.action_frame import DEFAULT_ACTION_FRAME
from affordlake.schemas.action_types import GRASP, LINE, check_params
from affordlake.schemas.primitives import ActionSpace, Plan, PrimitiveSpaces, primitive
from affordlake.schemas.tool_orientation import (
    DEFAULT_TOOL_ORIENTATION,
    LEGACY_TOOL_ORIENTATION,
    MIN_TOOL_HEIGHTS_M,
    TOOL_QUATS,
    check_tool_orientation,
)
from affordlake.sim_logger import distractors
from affordlake.sim_logger import robot as robot_mod
from affordlake.sim_logger.actions import draw_yaw, episode_rng, frame_origin
from affordlake.sim_logger.collision import CollisionModel
from affordlake.sim_logger.distractors import (
    Placement,
    choose,
    distractor_rng,
    footprint_radius,
    place,
)
from affordlake.sim_logger.objects import ObjectSpec
from affordlake.sim_logger.poses import effect
from affordlake.sim_logger.render import Camera, Renderer
from affordlake.sim_logger.scene import GRAVITY, TIMESTEP, build

# The lowest the tool point may go, world z: the fingertips' collision boxes
# reach 11 mm below panda_grasptarget (getAABB; tests/test_sim_action_frame.py),
# so this keeps them ~9 mm off the table.
MIN_TOOL_HEIGHT_M = MIN_TOOL_HEIGHTS_M[DEFAULT_TOOL_ORIENTATION]  # the default tool's


class EpisodeFailure(Exception):
    """An episode that cannot give a valid effect (IK, NaN, object through the floor)."""


@dataclass(frozen=True)
class SimParams:
    """Physics and logging parameters; all of them go into the ``sim`` metadata."""

    timestep: float = TIMESTEP
    duration_s: float = 4.0  # the line's motion (paper Sec. IV-C1)
    settle_s: float = 1.0  # then settling before the effect is measured
    pre_settle_s: float = 0.5  # the object comes to rest, arm already at the start
    pose_hz: float = 60.0  # FrameTransforms rate
    fps: float = 15.0
    renderer: str = "tiny"
    video: bool = True
    clearance_m: float = 0.005  # arm-object gap required at the start
    max_draws: int = 200  # action re-draws allowed when the start touches the object
    ik_tolerance_m: float = 0.01  # start/end points farther than this from the IK's reach fail
    action_space: ActionSpace = field(default_factory=ActionSpace)
    # where a = (x0, ..., zf) is measured from (schemas/action_frame.py): support | centroid
    action_frame: str = DEFAULT_ACTION_FRAME
    # The tool point stays this high above the table (world z): a start or end
    # below it is re-drawn, in any frame (only the support frame reaches it).
    min_tool_height_m: float = MIN_TOOL_HEIGHT_M
    # where the open gripper points in a line, poke or sweep (schemas/tool_orientation.py):
    # down | forward; ``for_tool`` sets the matching table clearance
    tool_orientation: str = DEFAULT_TOOL_ORIENTATION
    camera: Camera = field(default_factory=Camera)
    # (lateral, spinning) friction of the object as simulated; run_episode sets it.
    object_friction: tuple[float, float] | None = None
    # Other catalog objects stood around the target (sim_logger/distractors.py); recorded
    # in the ``scene`` metadata key, not in ``sim``, so episodes without them keep their bytes.
    distractors: int = 0
    # The primitives a batch draws (schemas/action_types.py), episode i the
    # (i mod n)-th, and their sampling volumes beyond the line's cubes.
    action_types: tuple[str, ...] = (LINE,)
    primitives: PrimitiveSpaces = field(default_factory=PrimitiveSpaces)

    def for_tool(self, orientation: str) -> SimParams:
        """These parameters with the tool pointing ``orientation`` and its table clearance."""
        check_tool_orientation(orientation)
        return replace(
            self, tool_orientation=orientation, min_tool_height_m=MIN_TOOL_HEIGHTS_M[orientation]
        )

    def steps(self, seconds: float) -> int:
        return int(round(seconds / self.timestep))

    @property
    def paper_setting(self) -> bool:
        """Lines of the fixed duration only: episodes are written as schema 3 wrote them."""
        return self.action_types == (LINE,) and self.primitives.line_duration_s is None

    def action_type_for(self, index: int) -> str:
        """Episode ``index``'s primitive: round robin, so a batch's types stay balanced."""
        return self.action_types[index % len(self.action_types)]

    @classmethod
    def from_json(cls, doc: dict | str) -> SimParams:
        """The parameters an episode recorded (its ``sim_params``), to run more like it.

        ``to_json``'s keys back into their fields (lists as tuples, nested
        dataclasses rebuilt); the keys it adds for readers (gravity, robot,
        width, height, the friction pair) are left out: ``run_episode`` sets
        the object's friction and the scene its gravity. A key the episode did
        not record (an older schema) keeps the default.
        """
        import json

        doc = json.loads(doc) if isinstance(doc, str) else doc
        return _dataclass_from(cls(), doc)

    def to_json(self) -> dict:
        """The parameters as run: the object's own friction and the scene's gravity.

        The paper's setting leaves out the primitives' keys, so its episodes
        keep the bytes they had before primitives existed.
        """
        d = asdict(self)
        del d["distractors"]
        if self.tool_orientation == LEGACY_TOOL_ORIENTATION:
            del d["tool_orientation"]  # as every episode before the option recorded it
        if self.paper_setting:
            del d["action_types"], d["primitives"]
        lateral, spinning = d.pop("object_friction") or (None, None)
        d["friction_lateral"] = lateral
        d["friction_spinning"] = spinning
        d["gravity"] = GRAVITY
        d["width"] = self.camera.width
        d["height"] = self.camera.height
        d["robot"] = "franka_panda (pybullet_data)"
        return d


def _dataclass_from(default, doc: dict):
    """``default`` (a dataclass instance) with the fields ``doc`` has, recursively."""
    from dataclasses import fields, is_dataclass

    changes = {}
    for f in fields(default):
        if f.name not in doc or f.name == "object_friction":
            continue
        value, current = doc[f.name], getattr(default, f.name)
        if is_dataclass(current) and isinstance(value, dict):
            changes[f.name] = _dataclass_from(current, value)
        else:
            changes[f.name] = _tuples(value)
    return replace(default, **changes)


def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


@dataclass
class ContactStep:
    """Robot-object contact points at one physics step (world frame); for a distractor,
    its contacts with the robot and the other objects."""

    time_s: float
    positions: np.ndarray  # (k, 3) on the object
    normals: np.ndarray  # (k, 3) from the object towards the robot (the other body)
    forces: np.ndarray  # (k,) normal force, N
    # distractors only: what each point touches (WITH_ROBOT, WITH_TARGET, WITH_TARGET + n)
    others: np.ndarray | None = None


WITH_ROBOT = 0  # a distractor contact's ``others``: the robot,
WITH_TARGET = 1  # the target, or WITH_TARGET + n: the n-th distractor (1-based)
MOVED_M = 0.01  # a distractor moved when its centroid went farther (as episode_outcomes' moved_m)


@dataclass
class DistractorLog:
    """One distractor as simulated: where it stood, its poses, its contacts."""

    spec: ObjectSpec
    placement: Placement
    poses: np.ndarray  # (N, 7) world, centroid and mesh-frame orientation, at the pose samples
    contacts: list[ContactStep]
    mesh_from_centroid: np.ndarray  # (7,)
    points: np.ndarray  # (m, 3) its hull vertices in its mesh frame

    def summary(self) -> dict:
        """Its entry in the ``scene`` metadata key."""
        e = effect(self.poses[0], self.poses[-1])
        touched = [c for c in self.contacts if np.any(c.others == WITH_ROBOT)]
        bumped = [c for c in self.contacts if np.any(c.others >= WITH_TARGET)]
        return {
            **self.spec.metadata(),
            "placement": self.placement.to_json(),
            "start_pose": [float(v) for v in self.poses[0]],
            "end_pose": [float(v) for v in self.poses[-1]],
            "effect": [float(v) for v in e],
            "translation_m": float(np.linalg.norm(e[:3])),
            "robot_contact_steps": len(touched),
            "object_contact_steps": len(bumped),
        }


@dataclass
class EpisodeRecord:
    """All an episode logs, in memory, before it is written."""

    episode_id: str
    object_id: str
    seed: int
    index: int
    yaw0: float
    action: np.ndarray
    draws: int
    params: SimParams
    times_s: np.ndarray  # (N,)
    object_poses: np.ndarray  # (N, 7) centroid, object frame orientation
    ee_poses: np.ndarray  # (N, 7)
    contacts: list[ContactStep]
    frames: list[np.ndarray]
    frame_times_s: np.ndarray
    ee_max_error_m: float
    mesh_from_centroid: np.ndarray  # (7,) pose of the mesh frame in the object frame
    action_origin: np.ndarray  # (3,) the action frame's origin, world (params.action_frame)
    link_poses: np.ndarray | None = None  # (N, len(robot.LINK_NAMES), 7) world link frames
    # (N, len(robot.JOINT_NAMES)) each: measured positions (rad, m) and velocities, and the
    # targets sent to the controller at each pose sample; None as schema_version <= 2 had.
    joint_positions: np.ndarray | None = None
    joint_velocities: np.ndarray | None = None
    joint_commands: np.ndarray | None = None
    distractors: list[DistractorLog] = field(default_factory=list)  # in placement order
    # the primitive (schemas/action_types.py) and its parameter vector, action frame;
    # ``action`` is its tool start and key point (Plan.key)
    action_type: str = LINE
    action_params: np.ndarray | None = None

    @property
    def effect(self) -> np.ndarray:
        return effect(self.object_poses[0], self.object_poses[-1])

    def scene_summary(self) -> dict:
        """The ``scene`` metadata key (written only when there are distractors)."""

        return {
            "target": self.object_id,
            "distractor_count": len(self.distractors),
            "distractors": [d.summary() for d in self.distractors],
            "moved_m": MOVED_M,
            "placement_volume": {
                "gap_m": distractors.GAP_M,
                "ring_width_m": distractors.RING_WIDTH_M,
                "bearing_deg": list(distractors.BEARING_DEG),
            },
        }

    def contact_summary(self) -> dict:
        forces = np.concatenate([c.forces for c in self.contacts]) if self.contacts else []
        return {
            "any_contact": bool(self.contacts),
            "first_contact_s": round(self.contacts[0].time_s, 6) if self.contacts else None,
            "max_normal_force_n": float(np.max(forces)) if len(forces) else 0.0,
            "contact_steps": len(self.contacts),
        }


def episode_id(object_id: str, seed: int, index: int) -> str:
    return f"{object_id}-s{seed}-{index:04d}"


def reach_error(
    robot: robot_mod.Robot,
    target: np.ndarray,
    quat: tuple[float, ...] = robot_mod.EE_QUAT,
    iterations: int = 40,
) -> float:
    """How far the IK's best joint solution leaves the tool from ``target`` (arm teleported).

    PyBullet's IK takes a damped step from the current joints, so it is rerun
    from its own answer until it converges (~20 rounds from the parked arm).
    The arm is left as ``Robot.reset`` of the last answer leaves it; the fingers
    (which nothing moves meanwhile) are opened and the motors commanded once,
    not each round: a sweep's re-draws run a few of these per draw.
    """
    err = float("inf")
    q = None
    for i in range(iterations):
        q = robot.ik(target, quat)
        robot.place_arm(q)
        if i == 0:
            robot.open_fingers()
        err = float(np.linalg.norm(robot.ee_pose()[0] - target))
        if err < 5e-4:
            break
    if q is not None:
        robot.command(q)
    return err


@dataclass
class _Trajectory:
    """What the motion and the settling log, step by step."""

    times: list[float] = field(default_factory=list)
    object_poses: list[tuple] = field(default_factory=list)
    ee_poses: list[tuple] = field(default_factory=list)
    # The links' poses, every sample's one after the other, as a flat list of floats: no
    # PyBullet tuple outlives its sample (kept, they made the garbage collector run often).
    link_values: list[float] = field(default_factory=list)
    link_count: int = 0
    link_poses: np.ndarray | None = None  # (N, len(robot.LINK_NAMES), 7), from link_values
    tracked: list = field(default_factory=list)  # (tool point, its target) while moving
    joint_positions: list = field(default_factory=list)  # per sample: len(robot.JOINT_NAMES)
    joint_velocities: list = field(default_factory=list)
    joint_commands: list = field(default_factory=list)  # the targets sent at the sample's step
    scene_poses: list = field(default_factory=list)  # per sample: (K, 7), the distractors
    scene_contacts: list = field(default_factory=list)  # per distractor: list[ContactStep]
    frames: list[np.ndarray] = field(default_factory=list)
    frame_times: list[float] = field(default_factory=list)
    contacts: list[ContactStep] = field(default_factory=list)
    max_error_m: float = 0.0

    def joint_arrays(self) -> dict[str, np.ndarray]:
        """The joint samples as EpisodeRecord's fields."""
        return {
            name: np.asarray(getattr(self, name), dtype=float)
            for name in ("joint_positions", "joint_velocities", "joint_commands")
        }


def run_episode(
    client: int,
    spec: ObjectSpec,
    model: CollisionModel,
    seed: int,
    index: int,
    params: SimParams | None = None,
    renderer: Renderer | None = None,
    action: np.ndarray | None = None,
    action_type: str | None = None,
    pool: Sequence[tuple[ObjectSpec, CollisionModel]] = (),
) -> EpisodeRecord:
    """Simulate one episode in ``client`` (a fresh world is built); raise EpisodeFailure.

    ``action_type``: the primitive (default: the batch's for ``index``).
    ``action`` replaces the random draw (the yaw is still drawn): the type's
    parameter vector (a line's may leave out its duration), for tests and for
    replaying a chosen action. ``params.distractors`` objects are drawn from
    ``pool`` (the catalog; the target is left out of it).
    """
    import pybullet as p

    params = replace(
        params or SimParams(), object_friction=(spec.friction_lateral, spec.friction_spinning)
    )
    rng = episode_rng(seed, spec.object_id, index)
    yaw0 = draw_yaw(rng)
    yaw_q = yaw_quat(yaw0)
    others = place_distractors(spec, model, seed, index, params.distractors, pool)
    scene = build(client, spec, model, yaw_q, visual=params.video, distractors=others)
    centroid0 = np.asarray(
        p.getBasePositionAndOrientation(scene.object_body, physicsClientId=client)[0]
    )
    origin = frame_origin(params.action_frame, centroid0)
    action_type = action_type or params.action_type_for(index)
    if action is not None and action_type == LINE and len(action) == 6:
        action = np.append(action, params.duration_s)
    if action is not None:
        action = np.asarray(check_params(action_type, action, "action"))
    values, path_plan, draws = _clear_action(
        client, scene, origin, rng, params, action_type, action
    )
    _settle_at_start(client, scene.robot, path_plan, params)
    path = _move(client, scene, path_plan, params, renderer)

    # The inertial frame PyBullet reports is the centroid along the principal
    # axes; poses are logged in the object's own (mesh-aligned) orientation.
    obj_arr = mesh_oriented(np.asarray(path.object_poses, dtype=float), model)
    return EpisodeRecord(
        episode_id=episode_id(spec.object_id, seed, index),
        object_id=spec.object_id,
        seed=seed,
        index=index,
        yaw0=yaw0,
        action=path_plan.key,
        draws=draws,
        params=params,
        times_s=np.asarray(path.times),
        object_poses=obj_arr,
        ee_poses=np.asarray(path.ee_poses, dtype=float),
        contacts=path.contacts,
        frames=path.frames,
        frame_times_s=np.asarray(path.frame_times),
        ee_max_error_m=path.max_error_m,
        mesh_from_centroid=np.concatenate([-model.mass.centroid, [0.0, 0.0, 0.0, 1.0]]),
        action_origin=origin,
        link_poses=path.link_poses,
        **path.joint_arrays(),
        distractors=_distractor_logs(others, path),
        action_type=action_type,
        action_params=values,
    )


def mesh_oriented(poses: np.ndarray, model: CollisionModel) -> np.ndarray:
    """Inertial-frame poses (N, 7) as the object's own, mesh-aligned, orientation."""
    poses[:, 3:] = quat_mul(poses[:, 3:], quat_conj(model.mass.principal_axes_quat))
    return poses


def place_distractors(spec, model, seed: int, index: int, count: int, pool):
    """[(spec, model, placement)] for the episode's distractors; EpisodeFailure if none fit."""
    if not count:
        return []
    rng = distractor_rng(seed, spec.object_id, index)
    candidates = [(s, m) for s, m in pool if s.object_id != spec.object_id]
    try:
        chosen = choose(rng, candidates, count)
        placements = place(rng, footprint_radius(model), chosen)
    except ValueError as exc:
        raise EpisodeFailure(str(exc)) from None
    return [(s, m, pl) for (s, m), pl in zip(chosen, placements, strict=True)]


def _distractor_logs(others, path: _Trajectory) -> list[DistractorLog]:
    out = []
    for i, (spec, model, placement) in enumerate(others):
        poses = np.asarray([sample[i] for sample in path.scene_poses], dtype=float)
        out.append(
            DistractorLog(
                spec=spec,
                placement=placement,
                poses=mesh_oriented(poses, model),
                contacts=path.scene_contacts[i],
                mesh_from_centroid=np.concatenate([-model.mass.centroid, [0.0, 0.0, 0.0, 1.0]]),
                points=np.concatenate(model.parts),
            )
        )
    return out


def _clear_action(client, scene, origin, rng, params: SimParams, action_type: str, action):
    """(parameters, plan, draws): draw until the path clears the table and the start the object.

    The paper's start cube is meant to leave the arm clear of the object, but
    a 0.2 m cube can reach into a wide object; in the support frame the cubes
    also reach down to the table, and a tool point below
    ``min_tool_height_m`` would drive the fingers into it. Both are re-drawn
    (not clipped: clipping would pile actions onto the height floor), so
    actions stay uniform over what can run. A line whose start or end the arm
    cannot reach fails the episode (the paper's cubes are all in reach); the
    other primitives re-draw a path that leaves the reach (an arc can). A
    given ``action`` gets one try.
    """
    robot = scene.robot
    given = action is not None
    kind = primitive(action_type)
    for draws in range(1, params.max_draws + 1):
        if given and draws > 1:
            raise EpisodeFailure("the given action's start touches the object")
        if not given:
            action = kind.draw(rng, params.action_space, params.primitives, params.duration_s)
        path = kind.plan(action, origin, params.timestep, params.primitives)
        if action_type != GRASP:  # a grasp turns the tool about z itself (pointing down)
            path = replace(path, quat=TOOL_QUATS[params.tool_orientation])
        if any(below_table_clearance(point, params) for point in path.lowest):
            if given:
                low = min(float(point[2]) for point in path.lowest)
                raise EpisodeFailure(
                    f"the given action goes below the table clearance (tool point z"
                    f" {low:.3f} m < {params.min_tool_height_m} m)"
                )
            continue
        errors = [reach_error(robot, point, path.quat) for point in path.reach]
        if max(errors) > params.ik_tolerance_m:
            if given or action_type == LINE:
                i = (
                    len(errors) - 1
                    if errors[-1] > params.ik_tolerance_m
                    else errors.index(max(errors))
                )
                which = (
                    "start" if i == len(errors) - 1 else ("end" if action_type == LINE else "path")
                )
                raise EpisodeFailure(
                    f"IK failure: {which} point {np.round(path.reach[i], 3).tolist()}"
                    f" unreachable (off by {max(errors) * 1000:.0f} mm)"
                )
            continue
        if arm_is_clear(scene, params):
            return action, path, draws
    raise EpisodeFailure(f"no action clear of the table and the object in {params.max_draws} draws")


def below_table_clearance(point: np.ndarray, params: SimParams) -> bool:
    """Would the tool point here (world) bring the fingertips too near the table?"""
    return bool(point[2] < params.min_tool_height_m)


def arm_is_clear(scene, params: SimParams) -> bool:
    """Is the arm, where it stands now, at least ``clearance_m`` from every object?"""
    import pybullet as p

    return not any(
        p.getClosestPoints(scene.robot.body, body, params.clearance_m, physicsClientId=scene.client)
        for body in scene.object_bodies
    )


def _settle_at_start(client: int, robot: robot_mod.Robot, path: Plan, params: SimParams) -> None:
    """The arm goes to the start and the object comes to rest."""
    import pybullet as p

    robot.command(robot.ik(path.start, path.quat), float(path.fingers[0]))
    for _ in range(params.steps(params.pre_settle_s)):
        p.stepSimulation(physicsClientId=client)


def _move(client, scene, path_plan: Plan, params: SimParams, renderer) -> _Trajectory:
    """The primitive's motion, then settling: poses, frames and contacts as they come."""
    import pybullet as p

    robot, body = scene.robot, scene.object_body
    targets, fingers, quat = path_plan.targets, path_plan.fingers, path_plan.quat
    motion, settle = path_plan.steps, params.steps(params.settle_s)
    total = motion + settle
    pose_every = max(1, int(round(1.0 / (params.pose_hz * params.timestep))))
    frame_every = max(1, int(round(1.0 / (params.fps * params.timestep))))
    path = _Trajectory()
    path.scene_contacts = [[] for _ in scene.distractor_bodies]
    found = _Contacts()
    for k in range(total + 1):
        t = k * params.timestep
        sample = k % pose_every == 0 or k == total
        if sample:
            _log_pose(client, robot, body, path, t, targets[min(k, motion)], k <= motion)
            if scene.distractor_bodies:
                path.scene_poses.append(_scene_poses(scene))
        if renderer is not None and k % frame_every == 0:
            path.frames.append(renderer.render())
            path.frame_times.append(t)
        if k < motion:
            robot.command(robot.ik(targets[k + 1], quat), float(fingers[k + 1]))
        if sample:  # what the controller tracks from this sample on (held while settling)
            path.joint_commands.append(robot.target)
        if k == total:
            break
        p.stepSimulation(physicsClientId=client)
        pts = p.getContactPoints(robot.body, body, physicsClientId=client)
        if pts:
            found.add((k + 1) * params.timestep, pts)
        if scene.distractor_bodies:
            _log_scene_contacts(scene, path, (k + 1) * params.timestep)
    path.contacts = found.steps()
    _pose_arrays(path)
    return path


def _scene_poses(scene) -> list[tuple]:
    """The distractors' inertial-frame poses now, in placement order."""
    import pybullet as p

    out = []
    for body in scene.distractor_bodies:
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=scene.client)
        out.append((*pos, *orn))
    return out


def _log_scene_contacts(scene, path: _Trajectory, t: float) -> None:
    """Each distractor's contacts with the robot and the other objects (not the table)."""
    import pybullet as p

    code = {scene.robot.body: WITH_ROBOT, scene.object_body: WITH_TARGET}
    code.update({b: WITH_TARGET + n for n, b in enumerate(scene.distractor_bodies, start=1)})
    for i, body in enumerate(scene.distractor_bodies):
        pts = [
            c
            for c in p.getContactPoints(bodyA=body, physicsClientId=scene.client)
            if c[2] != scene.plane
        ]
        if pts:
            path.scene_contacts[i].append(
                ContactStep(
                    time_s=t,
                    positions=np.array([c[5] for c in pts]),  # on the distractor (A)
                    normals=-np.array([c[7] for c in pts]),  # on B towards A, turned outwards
                    forces=np.array([c[9] for c in pts]),
                    others=np.array([code[c[2]] for c in pts]),
                )
            )


def _log_pose(client, robot, body, path: _Trajectory, t: float, target, moving: bool) -> None:
    """One pose sample, kept as PyBullet gives it (arrays are made once, at the end:
    :func:`_pose_arrays`); EpisodeFailure on a lost object."""
    import pybullet as p

    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    states = robot.frame_states()
    ee = states[-1]
    path.times.append(t)
    path.object_poses.append(pos + orn)
    path.ee_poses.append(ee[4] + ee[5])
    links = path.link_values
    for state in states[:-1]:
        links += state[4]
        links += state[5]
    path.link_count = len(states) - 1
    positions, velocities = robot.joint_states()
    path.joint_positions.append(positions)
    path.joint_velocities.append(velocities)
    if moving:
        path.tracked.append((ee[4], target))
    if not all(map(math.isfinite, pos + orn)):
        raise EpisodeFailure(f"NaN in the object pose at t={t:.3f}s")
    if pos[2] < 0.0:
        raise EpisodeFailure(
            f"object fell through the floor at t={t:.3f}s (centroid z={pos[2]:.3f} m)"
        )
    if abs(pos[0]) > 5.0 or abs(pos[1]) > 5.0:
        raise EpisodeFailure(f"object left the scene at t={t:.3f}s")


def _pose_arrays(path: _Trajectory) -> None:
    """The samples' link poses as (N, len(LINK_NAMES), 7), and the largest distance from
    the tool point to its target while moving (as the per-sample numpy did it)."""
    shape = (len(path.times), path.link_count, 7)
    path.link_poses = np.array(path.link_values, dtype=float).reshape(shape)
    for position, target in path.tracked:
        path.max_error_m = max(path.max_error_m, float(np.linalg.norm(position - target)))


class _Contacts:
    """The robot-object contacts of an episode's steps, kept as floats until the end."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.counts: list[int] = []
        self.values: list[float] = []  # per point: position, normal, normal force

    def add(self, t: float, pts: tuple) -> None:
        """A step's getContactPoints (A the robot, B the object): on B, B towards A."""
        self.times.append(t)
        self.counts.append(len(pts))
        values = self.values
        for c in pts:
            values += c[6]
            values += c[7]
            values.append(c[9])

    def steps(self) -> list[ContactStep]:
        """One ContactStep per step with contacts, its arrays views of one per column."""
        rows = np.array(self.values, dtype=float).reshape(-1, 7)
        positions, normals = (np.ascontiguousarray(rows[:, a : a + 3]) for a in (0, 3))
        forces = np.ascontiguousarray(rows[:, 6])
        steps, at = [], 0
        for t, count in zip(self.times, self.counts, strict=True):
            end = at + count
            steps.append(ContactStep(t, positions[at:end], normals[at:end], forces[at:end]))
            at = end
        return steps
