"""Which episode a participant sees next: spread answers evenly, fewest first.

Ties are broken by a hash of (participant, episode), so participants who
arrive together start on different episodes instead of all on the first one.
One attention-check episode (known answer) is slipped in after a few answers.
"""

from __future__ import annotations

import hashlib
from collections.abc import Collection, Mapping


def _tiebreak(participant_id: str, episode_id: str) -> str:
    return hashlib.sha256(f"{participant_id}\0{episode_id}".encode()).hexdigest()


def next_episode(
    participant_id: str,
    episodes: Collection[str],
    answered: Collection[str],
    counts: Mapping[str, int],
    attention: Collection[str] = (),
    attention_after: int = 2,
) -> str | None:
    """The episode to show next, or None when the participant has seen every one."""
    seen = set(answered)
    if attention and len(seen) >= attention_after and not seen & set(attention):
        pending = sorted(set(attention) - seen)
        if pending:
            return pending[0]
    candidates = [e for e in episodes if e not in seen and e not in attention]
    if not candidates:
        return None
    return min(candidates, key=lambda e: (counts.get(e, 0), _tiebreak(participant_id, e)))
