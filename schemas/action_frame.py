"""The frame an episode's action is expressed in: one rule, written and read here.

The paper (Sec. IV-A, IV-B) draws a = (x0, y0, z0, xf, yf, zf) in "a
reference frame centered on the object being explored", with the start and
end cubes centred at z = alpha_z / 2: the cubes rest on the table when z = 0
is the surface the object stands on. Two frames, both aligned with the world
(not with the object):

- ``support`` (the default since episode schema 3): origin at the object's
  centroid x, y at t = 0, z = 0 on the surface it stands on (the plane);
- ``centroid`` (every episode before it): origin at the object's centroid
  at t = 0, so the cubes span 0 to 0.2 m above the object's mid-height.

An episode records its frame in ``sim_params`` (``SimParams.action_frame``)
and in the ``action_frame`` metadata key; one that records none is
``centroid``, the only frame there was.
"""

from __future__ import annotations

from affordlake.errors import AffordlakeError
from affordlake.schemas.sim_setting import recorded, the_one

SUPPORT = "support"
CENTROID = "centroid"
ACTION_FRAMES = (SUPPORT, CENTROID)
DEFAULT_ACTION_FRAME = SUPPORT
LEGACY_ACTION_FRAME = CENTROID  # episodes that record no frame


def check_action_frame(frame: str, where: str = "--action-frame") -> str:
    """``frame`` if it is one of ``ACTION_FRAMES``, else a one-line error naming ``where``."""
    if frame not in ACTION_FRAMES:
        raise AffordlakeError(
            f"{where}: unknown action frame {frame!r} (choose support or centroid)"
        )
    return frame


def action_frame_of(sim_params: str | dict | None, where: str = "sim_params") -> str:
    """The frame recorded in an episode's ``sim_params`` (JSON text or dict)."""
    return recorded(sim_params, "action_frame", LEGACY_ACTION_FRAME, check_action_frame, where)


def single_action_frame(frames: dict[str, int], where: str) -> str:
    """The one frame of a set of episodes ({frame: episodes}); mixing frames is refused.

    An action's numbers mean different positions in the two frames, so a
    model, a forward model or a search box over both would mix two spaces.
    """
    why = (
        "an action means a different position in each, so they cannot be learned together"
        " (simulate one frame per lake, or train on a lake of one frame)"
    )
    return the_one(frames, where, "action frames", why, DEFAULT_ACTION_FRAME)
