"""Which episode ids the survey can show, and where their videos are.

The web app resolves a video by looking an episode id up in this mapping,
built once from the lake's video folder: no part of a request is ever joined
onto a filesystem path.
"""

from __future__ import annotations

import re
from pathlib import Path

from affordlake.atomic import is_temporary
from affordlake.lake import Lake

# Episode ids as the simulator makes them; anything else is not served.
EPISODE_ID = re.compile(r"^[A-Za-z0-9_.-]{1,128}$")


def video_catalog(lake: Lake) -> dict[str, Path]:
    """episode_id -> MP4 path, for every finished video under ``LAKE/videos/<object>/``."""
    out: dict[str, Path] = {}
    root = lake.videos_dir
    if not root.is_dir():
        return out
    for path in sorted(root.glob("*/*.mp4")):
        if is_temporary(path) or not path.is_file() or not EPISODE_ID.match(path.stem):
            continue
        out[path.stem] = path.resolve()
    return out
