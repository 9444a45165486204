"""What ``simulate`` lets a user choose, kept free of imports so the CLI can offer it."""

from __future__ import annotations

# PyBullet's CPU TinyRenderer, or its eglRenderer plugin (GPU EGL, or Mesa llvmpipe).
RENDERERS = ("tiny", "egl")
# local: this machine's process pool; ray: tasks on a Ray cluster (the `ray` extra)
EXECUTORS = ("local", "ray")
