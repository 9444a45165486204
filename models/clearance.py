"""Which action starts leave the arm clear of an object, learned by trying them in PyBullet.

An episode starts only where the arm, teleported to the start, is at least
``clearance_m`` from the object (``sim_logger.episode``; the start cube
reaches into wide objects), at whatever yaw the object was drawn. The lake
holds only starts that passed, so a search over the action box guided by the
forward model alone proposes starts inside the object, which then cannot run.
This tries the starts of ``samples`` actions drawn uniformly in the search
box (a line's: its start cube; a grasp's: the approach points above its
grasp points; ``Primitive.start_point``), each at a random yaw,
with the episode's own check, and estimates P(clear | start) by the share of
clear tries among the ``neighbors`` nearest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from affordlake.lake import Lake
from affordlake.models.verify_actions import Simulator, sim_params_of
from affordlake.schemas.action_types import LINE
from affordlake.schemas.primitives import PrimitiveSpaces, primitive


@dataclass(frozen=True)
class ClearanceParams:
    samples: int = 1000  # starts tried (2-4 ms each)
    neighbors: int = 10


@dataclass
class StartClearance:
    """P(clear | start) for starts in the action frame (metres), from simulated tries."""

    starts: np.ndarray  # (samples, 3)
    clear: np.ndarray  # (samples,) bool
    neighbors: int
    action_type: str = LINE  # whose parameter vectors ``of_actions`` takes
    spaces: PrimitiveSpaces = field(default_factory=PrimitiveSpaces)

    def __post_init__(self) -> None:
        from sklearn.neighbors import KNeighborsRegressor

        k = min(self.neighbors, len(self.starts))
        self._knn = KNeighborsRegressor(n_neighbors=k).fit(self.starts, self.clear.astype(float))

    @property
    def share(self) -> float:
        return float(self.clear.mean())

    def probability(self, starts: np.ndarray) -> np.ndarray:
        """The clear share of the ``neighbors`` nearest tries, per start."""
        return self._knn.predict(np.atleast_2d(np.asarray(starts, float)))

    def of_actions(self, actions: np.ndarray) -> np.ndarray:
        """P(clear) of each parameter vector's start (``Primitive.start_point``)."""
        return self.probability(primitive(self.action_type).start_point(actions, self.spaces))


def fit_clearance(
    lake: Lake,
    object_id: str,
    low: np.ndarray,
    high: np.ndarray,
    seed: int,
    frame: str,
    params: ClearanceParams | None = None,
    action_type: str = LINE,
    sim_params: str | None = None,
) -> StartClearance:
    """Try the starts of random actions in the box [low, high) at random yaws.

    The box is of ``action_type``'s parameters (action frame ``frame``); only
    the ones its start depends on are drawn (``Primitive.start_parameters``: a line's
    start cube), and each draw's start point is tried.
    """

    params = params or ClearanceParams()
    rng = np.random.default_rng([seed, 0xC1EA2])
    kind = primitive(action_type)
    k = kind.start_parameters
    drawn = rng.uniform(np.asarray(low)[:k], np.asarray(high)[:k], size=(params.samples, k))
    yaws = rng.uniform(-math.pi, math.pi, size=params.samples)
    sim = Simulator(lake, object_id, frame, sim_params_of(sim_params))
    spaces = sim.params.primitives
    starts = kind.start_point(drawn, spaces)
    try:
        clear = np.array([sim.start_is_clear(s, y) for s, y in zip(starts, yaws, strict=True)])
    finally:
        sim.close()
    return StartClearance(starts, clear, params.neighbors, action_type, spaces)
