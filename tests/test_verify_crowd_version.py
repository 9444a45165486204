"""select-action --verify judges with the crowd version that labelled the lake.

A lake labelled by crowd ``image`` (what the video shows) judged by crowd
``logged`` (every logged contact point) would measure the gap between two
crowds, not the chosen actions: the verifying panel must be the lake's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from affordlake.models.features import ACTION_FEATURES
from affordlake.survey.image_cues import ImageCues
from affordlake.survey.perception import EpisodeCues


def _cues(visible_px: float) -> EpisodeCues:
    """A push that moved the mug 8 cm; the video shows ``visible_px`` of it (the arm hid the rest)."""
    image = ImageCues(
        raw_px=60.0,
        visible_px=visible_px,
        visible_final_px=visible_px,
        hidden_share=0.9,
        image_gap_px=0.0,
        gap_3d_m=0.0,
    )
    return EpisodeCues(
        episode_id="mug-push",
        object_id="025_mug",
        any_contact=True,
        contact_s=1.5,
        max_force_n=4.0,
        travel_max_m=0.08,
        travel_final_m=0.08,
        lift_max_m=0.0,
        tilt_max_deg=1.0,
        tilt_final_deg=1.0,
        turn_final_deg=2.0,
        yaw_final_deg=2.0,
        peak_speed_mps=0.05,
        gap_min_m=0.0,
        follow_s=1.2,
        image=image,
    )


def test_the_panel_perceives_as_its_crowd_version():
    """A push the arm hid: crowd logged sees it move, crowd image sees nothing change."""
    from affordlake.models.verify_actions import crowd_judges, crowd_panel

    logged, image = crowd_panel(0, "logged"), crowd_panel(0, "image")
    assert all(p.visible_px == 0.0 for p in logged) and all(p.visible_px >= 1.0 for p in image)
    hidden, shown = _cues(visible_px=0.0), _cues(visible_px=200.0)
    assert crowd_judges(hidden, "move", logged, 0, False, "logged")
    assert not crowd_judges(hidden, "nothing", logged, 0, False, "logged")
    assert not crowd_judges(hidden, "move", image, 0, False, "image")
    assert crowd_judges(hidden, "nothing", image, 0, False, "image")
    assert crowd_judges(shown, "move", image, 0, False, "image")  # in view, image sees it too


@dataclass(frozen=True)
class TravelledFar:
    """A labeling function in closed form: P(move | e) = sigmoid((|dx,dy| - 2 cm) / 5 mm)."""

    action_frame: str = "support"
    action_type: str = "line"
    action_features: tuple[str, ...] = ACTION_FEATURES

    def probabilities(self, action, effect, feature_set: str = "effects") -> dict:
        e = np.atleast_2d(np.asarray(effect, float))
        return {"move": 1.0 / (1.0 + np.exp(-(np.hypot(e[:, 0], e[:, 1]) - 0.02) / 0.005))}

    def no_action(self) -> np.ndarray:
        return np.zeros(len(self.action_features))

    def threshold(self, label: str, feature_set: str) -> float:
        return 0.5


@pytest.mark.slow
def test_verify_and_the_base_rate_judge_with_the_lakes_crowd_version(tmp_path):
    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.lake import Lake
    from affordlake.models.verify_actions import base_rates, lake_crowd_version, verify_actions
    from affordlake.sim_logger.batch import simulate
    from affordlake.survey.crowd import simulate_crowd

    root = tmp_path / "lake"
    assert not simulate(root, objects=["025_mug"], episodes_per_object=2, video=False,
                        progress=False).failed  # fmt: skip
    ingest_episodes(root)
    lake = Lake.of(root)
    assert lake_crowd_version(lake) == "image"  # no answers yet: the default crowd
    simulate_crowd(root, responses=4, seed=0, crowd_version="logged")
    assert lake_crowd_version(lake) == "logged"
    model = TravelledFar()
    action = np.array([-0.12, 0.0, 0.05, 0.05, 0.0, 0.05])  # through the mug along +x
    checked = verify_actions(lake, model, "025_mug", "move", action[None, :], 2, 0, False)
    base = base_rates(lake, model, "025_mug", "move", 0, False, episodes=2)
    assert checked["crowd_version"] == "logged" and base["crowd_version"] == "logged"
    asked = verify_actions(lake, model, "025_mug", "move", action[None, :], 2, 0, False,
                           crowd_version="image")  # fmt: skip
    assert asked["crowd_version"] == "image"
    simulate_crowd(root, responses=8, seed=1)  # more answers from crowd image: the majority
    assert lake_crowd_version(lake) == "image"
