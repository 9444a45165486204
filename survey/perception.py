"""What a person watching an episode's video could see, computed from its log.

The simulated crowd judges an episode from these features: the object's
logged trajectory (how far it moved, turned, tilted, how fast, whether it
fell over or rose) and the robot-object contacts (whether, how long, how
hard), plus how close the gripper passed when it did not touch, and for a
grasp whether the gripper closed, how long it held the object up and how far
the object fell back. They are the cues a video shows; the 7-D effect alone would hide e.g. a tip that rocked
back upright or a near miss.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from affordlake.errors import AffordlakeError
from affordlake.schemas.contact import is_touch
from affordlake.schemas.episode_metadata import MetadataValueError, decode
from affordlake.schemas.interchange import CROWD_VERSIONS
from affordlake.schemas.primitives import FINGER_OPEN
from affordlake.sim_logger.reader import read_episode
from affordlake.survey.image_cues import ImageCues, image_cues


@dataclass(frozen=True)
class EpisodeCues:
    episode_id: str
    object_id: str
    any_contact: bool
    contact_s: float  # how long robot and object were in contact
    max_force_n: float
    travel_max_m: float  # largest distance of the centroid from its start
    travel_final_m: float
    lift_max_m: float  # highest rise of the centroid above its start
    tilt_max_deg: float  # largest angle of the object's up axis from its start
    tilt_final_deg: float
    turn_final_deg: float  # angle of the start-to-end rotation
    yaw_final_deg: float  # |heading change| about world z
    peak_speed_mps: float  # fastest centroid speed (an abrupt knock reads as a hit)
    gap_min_m: float  # closest the gripper came to the object's surface (approx.)
    follow_s: float  # time the object moved while in contact (pushed or dragged along)
    # A grasp's cues (0 where the gripper stayed open, as in every line):
    gripper_closed_s: float = 0.0  # time the fingers were closing or closed
    gripped_s: float = 0.0  # time the closed fingers touched the object
    drop_m: float = 0.0  # how far it fell back from its highest rise by the end
    # What the video shows (crowd version image; survey/image_cues.py); None: not computed.
    image: ImageCues | None = None


def _rotations(quats_xyzw: np.ndarray):
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quats_xyzw)


def cues_from_log(log, touch_only: bool = True) -> EpisodeCues:
    """Cues of one ``affordlake.sim_logger.reader.EpisodeLog``.

    ``touch_only``: the contact cues count only points that touch (a normal
    force above ``schemas/contact.py``'s threshold); False counts every logged
    manifold point, zero force included, as crowd version ``logged`` did.
    """
    meta = log.metadata
    contacts = [c for c in log.contacts if not touch_only or is_touch(c.normal_force_n)]
    times = np.asarray(log.times_s, dtype=float)
    poses = np.asarray(log.object_poses, dtype=float)
    ee = np.asarray(log.ee_poses, dtype=float)
    pos = poses[:, :3]
    rot = _rotations(poses[:, 3:])
    rel = rot * rot[0].inv()
    up0 = rot[0].apply([0.0, 0.0, 1.0])
    ups = rot.apply([0.0, 0.0, 1.0])
    tilt = np.degrees(np.arccos(np.clip(ups @ up0, -1.0, 1.0)))
    travel = np.linalg.norm(pos - pos[0], axis=1)
    fwd = rot.apply([1.0, 0.0, 0.0])
    heading = np.arctan2(fwd[:, 1], fwd[:, 0])
    yaw = np.degrees(np.angle(np.exp(1j * (heading[-1] - heading[0]))))
    dt = np.diff(times)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.where(dt > 0, dt, np.inf)
    # Gripper-to-surface gap: distance to the centroid less the object's half width.
    try:
        dims = decode(meta, "object", {}).get("dimensions_m") or [0.08, 0.08, 0.1]
    except MetadataValueError:
        dims = [0.08, 0.08, 0.1]
    radius = 0.5 * float(max(dims[0], dims[1]))
    gap = float(np.min(np.linalg.norm(ee[:, :3] - pos, axis=1)) - radius) if len(ee) else 1.0
    contact_times = np.unique(np.round([c.time_s for c in contacts], 6))
    if len(contact_times) > 1:
        step = float(np.median(np.diff(contact_times)))
        contact_s = step * len(contact_times)
    else:
        contact_s = 0.02 * len(contact_times)
    forces = [c.normal_force_n for c in contacts]
    # Following: pose samples in contact (within one sample) while the object moves.
    follow = 0.0
    if len(contact_times) and len(times) > 1:
        in_contact = np.zeros(len(times) - 1, dtype=bool)
        idx = np.searchsorted(times, contact_times) - 1
        in_contact[np.clip(idx, 0, len(in_contact) - 1)] = True
        follow = float(np.sum(dt[in_contact & (speed > 0.01)]))
    rise = pos[:, 2] - pos[0, 2]
    closed_s, gripped_s = _grip(log, times, contact_times)
    return EpisodeCues(
        episode_id=meta["episode_id"],
        object_id=meta["object_id"],
        any_contact=bool(len(contact_times)),
        contact_s=float(contact_s),
        max_force_n=float(max(forces, default=0.0)),
        travel_max_m=float(travel.max()),
        travel_final_m=float(travel[-1]),
        lift_max_m=float(max(0.0, rise.max())),
        tilt_max_deg=float(tilt.max()),
        tilt_final_deg=float(tilt[-1]),
        turn_final_deg=float(np.degrees(rel[-1].magnitude())),
        yaw_final_deg=float(abs(yaw)),
        peak_speed_mps=float(speed.max()) if len(speed) else 0.0,
        gap_min_m=max(0.0, gap),
        follow_s=follow,
        gripper_closed_s=closed_s,
        gripped_s=gripped_s,
        drop_m=float(max(0.0, rise.max() - rise[-1])),
    )


def _grip(log, times: np.ndarray, contact_times: np.ndarray) -> tuple[float, float]:
    """(time the fingers were commanded shut, time they touched the object shut)."""
    names = list(getattr(log, "joint_names", ()))
    fingers = [i for i, n in enumerate(names) if "finger" in n]
    commands = np.asarray(getattr(log, "joint_commands", np.zeros((0, 0))))
    if not fingers or len(commands) != len(times) or len(times) < 2:
        return 0.0, 0.0

    closed = commands[:, fingers].mean(axis=1) < 0.5 * FINGER_OPEN
    dt = np.append(np.diff(times), 0.0)
    touching = np.zeros(len(times), dtype=bool)
    if len(contact_times):
        idx = np.clip(np.searchsorted(times, contact_times), 0, len(times) - 1)
        touching[idx] = True
    return float(dt[closed].sum()), float(dt[closed & touching].sum())


def episode_cues(path: Path, touch_only: bool = True, image: bool = False) -> EpisodeCues:
    """Read one episode MCAP and compute its cues (with ``image``, what the video shows too)."""
    from dataclasses import replace

    log = read_episode(Path(path))
    cues = cues_from_log(log, touch_only)
    return replace(cues, image=image_cues(log)) if image else cues


def crowd_cues(log, version: str) -> EpisodeCues:
    """Cues of ``log`` as crowd ``version`` perceives it (docs/simulated-crowd.md).

    ``logged`` counts every logged contact point (its answers stay those of the
    same seed); ``image`` only touches, and adds what the video shows. The one
    reading both the crowd that labels a lake and ``select-action --verify`` use.
    """
    from dataclasses import replace

    image, logged = CROWD_VERSIONS
    if version not in CROWD_VERSIONS:
        raise AffordlakeError(f"crowd version {version!r}: expected {' | '.join(CROWD_VERSIONS)}")
    cues = cues_from_log(log, touch_only=version != logged)
    return replace(cues, image=image_cues(log)) if version == image else cues
