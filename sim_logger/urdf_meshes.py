"""Where the URDF an episode names is: the ``robot`` metadata's ``urdf`` in its package.

(The view draws the arm with Rerun's own URDF loader: sim_logger/urdf_arm.py.)
"""

from __future__ import annotations

from pathlib import Path


def urdf_path(urdf: str, package: str = "pybullet_data") -> Path:
    """The URDF file the episode metadata names (only pybullet_data's are known)."""
    if package != "pybullet_data":
        raise ValueError(f"unknown URDF package {package!r}")
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / urdf
