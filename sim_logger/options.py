"""The simulate command's choices, in a module light enough for the CLI to import."""

from __future__ import annotations

RENDERERS = ("tiny", "egl")
# local: this machine's process pool; ray: tasks on a Ray cluster (the `ray` extra)
EXECUTORS = ("local", "ray")
