"""The fixed camera: PyBullet's TinyRenderer (default) or its eglRenderer plugin.

The camera looks at the action volume from the -y side, a little above, so a
push along +x reads left to right. Rendering is ~10x the physics per episode
on a CPU, so the renderer is a choice: ``egl`` on a GPU is many times faster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A pinhole camera given as PyBullet's look-at parameters."""

    eye: tuple[float, float, float] = (0.05, -1.0, 0.45)
    target: tuple[float, float, float] = (-0.12, 0.0, 0.15)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 60.0  # vertical
    width: int = 320
    height: int = 240
    near: float = 0.05
    far: float = 5.0

    def view_matrix(self) -> list[float]:
        import pybullet as p

        return p.computeViewMatrix(self.eye, self.target, self.up)

    def projection_matrix(self) -> list[float]:
        import pybullet as p

        return p.computeProjectionMatrixFOV(
            self.fov_deg, self.width / self.height, self.near, self.far
        )

    def intrinsics(self) -> np.ndarray:
        """3x3 K of the rendered image (square pixels, principal point at the centre)."""
        f = (self.height / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0], [0.0, 0.0, 1.0]])

    def optical_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose (position, xyzw) of the optical frame: +x right, +y down, +z forward."""
        from scipy.spatial.transform import Rotation

        eye = np.asarray(self.eye, float)
        forward = np.asarray(self.target, float) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rot = np.column_stack([right, down, forward])
        return eye, Rotation.from_matrix(rot).as_quat()


class Renderer:
    """Renders RGB frames of one client's world from a fixed camera."""

    def __init__(self, client: int, camera: Camera, kind: str = "tiny") -> None:
        import pybullet as p

        self.client = client
        self.camera = camera
        self.kind = kind
        self._view = camera.view_matrix()
        self._proj = camera.projection_matrix()
        if kind == "tiny":
            self._renderer = p.ER_TINY_RENDERER
        elif kind == "egl":
            self._renderer = p.ER_BULLET_HARDWARE_OPENGL
        else:
            raise ValueError(f"unknown renderer {kind!r} (tiny|egl)")

    def render(self) -> np.ndarray:
        """One (height, width, 3) uint8 frame."""
        import pybullet as p

        c = self.camera
        _, _, rgba, _, _ = p.getCameraImage(
            c.width,
            c.height,
            self._view,
            self._proj,
            renderer=self._renderer,
            shadow=0,
            flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(c.height, c.width, 4)[:, :, :3]
