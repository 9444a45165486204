"""The arm's visual meshes, read from its URDF: one mesh per link, in the link's frame.

The episode log names the URDF (``robot`` metadata) and logs each link's
frame; a viewer puts these meshes on those frames. Only ``<visual>`` meshes
count (not collision), each moved by its ``<origin>`` and scaled by its
``scale``, as PyBullet draws them.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_RGBA = (0.92, 0.92, 0.92, 1.0)


@dataclass(frozen=True)
class LinkMesh:
    link: str
    vertices: np.ndarray  # (n, 3) in the link frame
    faces: np.ndarray  # (m, 3)
    normals: np.ndarray  # (n, 3)
    rgba: tuple[float, float, float, float]


def urdf_path(urdf: str, package: str = "pybullet_data") -> Path:
    """The URDF file the episode metadata names (only pybullet_data's are known)."""
    if package != "pybullet_data":
        raise ValueError(f"unknown URDF package {package!r}")
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / urdf


def _origin(elem) -> np.ndarray:
    """4x4 from a URDF <origin xyz rpy> (fixed-axis roll, pitch, yaw)."""
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    if elem is None:
        return out
    xyz = [float(v) for v in elem.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in elem.get("rpy", "0 0 0").split()]
    out[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    out[:3, 3] = xyz
    return out


def _mesh_file(urdf: Path, filename: str) -> Path:
    name = filename.removeprefix("package://")
    return (urdf.parent / name).resolve()


@functools.cache
def link_meshes(urdf: Path) -> dict[str, LinkMesh]:
    """link name -> its visual mesh (links without a visual mesh are left out)."""
    import trimesh

    root = ET.parse(urdf).getroot()
    colors = {
        m.get("name"): tuple(float(v) for v in m.find("color").get("rgba").split())
        for m in root.iter("material")
        if m.find("color") is not None
    }
    out = {}
    for link in root.findall("link"):
        parts, rgba = [], DEFAULT_RGBA
        for visual in link.findall("visual"):
            mesh_elem = visual.find("geometry/mesh")
            if mesh_elem is None:
                continue
            mesh = trimesh.load(_mesh_file(urdf, mesh_elem.get("filename")), force="mesh")
            scale = [float(v) for v in mesh_elem.get("scale", "1 1 1").split()]
            mesh = trimesh.Trimesh(vertices=np.asarray(mesh.vertices) * scale, faces=mesh.faces)
            mesh.apply_transform(_origin(visual.find("origin")))
            parts.append(mesh)
            material = visual.find("material")
            if material is not None:
                color = material.find("color")
                named = colors.get(material.get("name"))
                if color is not None:
                    rgba = tuple(float(v) for v in color.get("rgba").split())
                elif named:
                    rgba = named
        if parts:
            mesh = trimesh.util.concatenate(parts)
            out[link.get("name")] = LinkMesh(
                link=link.get("name"),
                vertices=np.asarray(mesh.vertices, dtype=np.float32),
                faces=np.asarray(mesh.faces, dtype=np.uint32),
                normals=np.asarray(mesh.vertex_normals, dtype=np.float32),
                rgba=rgba,
            )
    return out
