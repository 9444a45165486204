"""A setting an episode records in ``sim_params``, read one way for every setting.

The action frame and the tool orientation both decide where an action's
numbers put the hand; each is recorded per episode, read with a legacy value
for episodes from before it, and must be one value over a training set.
"""

from __future__ import annotations

import json
from collections.abc import Callable

from affordlake.errors import AffordlakeError


def recorded(
    sim_params: str | dict | None,
    key: str,
    legacy: str,
    check: Callable[[str, str], str],
    where: str,
) -> str:
    """``sim_params[key]`` (JSON text or dict), checked; ``legacy`` where it is not recorded."""
    if sim_params is None:
        return legacy
    params = json.loads(sim_params) if isinstance(sim_params, str) else sim_params
    return check(params.get(key, legacy), where)


def the_one(counts: dict[str, int], where: str, kind: str, why: str, default: str) -> str:
    """The one value of a set of episodes ({value: episodes}); two are refused, naming ``why``."""
    present = sorted(v for v, n in counts.items() if n)
    if len(present) > 1:
        listed = ", ".join(f"{counts[v]} {v}" for v in present)
        raise AffordlakeError(f"{where}: episodes of two {kind} ({listed}); {why}")
    return present[0] if present else default
