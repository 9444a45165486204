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

import json

from affordlake.errors import AffordlakeError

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
    if sim_params is None:
        return LEGACY_ACTION_FRAME
    params = json.loads(sim_params) if isinstance(sim_params, str) else sim_params
    return check_action_frame(params.get("action_frame", LEGACY_ACTION_FRAME), where)


def single_action_frame(frames: dict[str, int], where: str) -> str:
    """The one frame of a set of episodes ({frame: episodes}); mixing frames is refused.

    An action's numbers mean different positions in the two frames, so a
    model, a forward model or a search box over both would mix two spaces.
    """
    present = sorted(f for f, n in frames.items() if n)
    if len(present) > 1:
        counts = ", ".join(f"{frames[f]} {f}" for f in present)
        raise AffordlakeError(
            f"{where}: episodes of two action frames ({counts}); an action means a different"
            " position in each, so they cannot be learned together (simulate one frame per"
            " lake, or train on a lake of one frame)"
        )
    return present[0] if present else DEFAULT_ACTION_FRAME
