"""Which way the open gripper points during an action: one rule, written and read here.

The paper (Sec. IV-B): the Robotiq gripper is "held in a fixed open position
for this study), mounted at a 90 degree angle so it is parallel to the ground
plane". Two readings, both run:

- ``forward`` (the default, docs/episode-format.md says why): the gripper
  parallel to the ground, pointing along the action frame's +x (the approach
  axis), fingers spread along y: the sentence read literally. The hand is 7.1 cm thick across its fingers' plane, so its
  lowest point sits 3.56 cm below the tool point (getAABB, against 1.13 cm
  pointing down) and the table clearance is raised to match;
- ``down``: the tool points straight down (-z), fingers spread along y: a
  +x line sweeps the open hand like a paddle. Every episode before 0.3.0.

An episode records it in ``sim_params`` (``SimParams.tool_orientation``),
as it records the action frame; one that records none pointed ``down``.
"""

from __future__ import annotations

from affordlake.errors import AffordlakeError
from affordlake.schemas.sim_setting import recorded, the_one

DOWN = "down"
FORWARD = "forward"
TOOL_ORIENTATIONS = (DOWN, FORWARD)
DEFAULT_TOOL_ORIENTATION = FORWARD
LEGACY_TOOL_ORIENTATION = DOWN  # episodes that record none
# xyzw: pointing down is 180 deg about x; forward, +90 deg about y (tool z -> world +x).
TOOL_QUATS = {
    DOWN: (1.0, 0.0, 0.0, 0.0),  # rotations.TOOL_DOWN, written out: --help must not load numpy
    FORWARD: (0.0, 0.7071067811865476, 0.0, 0.7071067811865476),
}
# The lowest the tool point may go (world z): the gripper's lowest point below the tool
# point (getAABB: 11.3 mm down, 35.6 mm forward) plus the same ~9 mm off the table.
MIN_TOOL_HEIGHTS_M = {DOWN: 0.02, FORWARD: 0.045}


def check_tool_orientation(orientation: str, where: str = "--tool-orientation") -> str:
    if orientation not in TOOL_ORIENTATIONS:
        raise AffordlakeError(
            f"{where}: unknown tool orientation {orientation!r} (choose down or forward)"
        )
    return orientation


def tool_orientation_of(sim_params: str | dict | None, where: str = "sim_params") -> str:
    """The orientation recorded in an episode's ``sim_params`` (JSON text or dict)."""
    return recorded(
        sim_params, "tool_orientation", LEGACY_TOOL_ORIENTATION, check_tool_orientation, where
    )


def single_tool_orientation(orientations: dict[str, int], where: str) -> str:
    """The one tool orientation of a set of episodes ({orientation: episodes}); mixing is refused.

    The same action meets the object with the palm in one and the fingertips in
    the other, so a model, a clearance or a search over both would mix two robots.
    """
    why = (
        "the same action touches the object with another part of the hand in each, so they"
        " cannot be learned together (simulate one --tool-orientation per lake)"
    )
    return the_one(orientations, where, "tool orientations", why, DEFAULT_TOOL_ORIENTATION)
