"""--tool-orientation: the open gripper pointing down (as before) or forward along +x."""

from __future__ import annotations

import json

import numpy as np
import pytest

from affordlake.schemas.tool_orientation import DOWN, FORWARD, TOOL_QUATS, tool_orientation_of
from affordlake.sim_logger.episode import SimParams


@pytest.mark.slow
def test_forward_low_push_moves_the_sugar_box_along_x(sim_episode):
    params = SimParams(video=False).for_tool(FORWARD)
    # support frame: a line 5 cm above the table, through the box's middle, along +x
    rec = sim_episode("004_sugar_box", action=[-0.17, 0.0, 0.05, 0.1, 0.0, 0.05], params=params)
    ee = rec.ee_poses[len(rec.ee_poses) // 2]
    from scipy.spatial.transform import Rotation

    tool_z = Rotation.from_quat(ee[3:]).apply([0.0, 0.0, 1.0])
    assert tool_z[0] > 0.99, tool_z  # the approach axis is +x
    dx, dy = rec.effect[0], rec.effect[1]
    assert dx > 0.03 and abs(dy) < dx / 2, rec.effect[:3]  # pushed along +x
    sim = rec.params.to_json()
    assert tool_orientation_of(json.dumps(sim)) == FORWARD
    assert sim["min_tool_height_m"] == 0.045
    down = SimParams(video=False).for_tool(DOWN).to_json()
    assert "tool_orientation" not in down and tool_orientation_of(down) == "down"  # bytes kept
    assert TOOL_QUATS[FORWARD][1] == pytest.approx(np.sqrt(0.5))
