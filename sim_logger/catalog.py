"""The 9 objects of the paper (Fig. 3), procedural by default, real YCB meshes on request.

No YCB download is possible at run time, so each object is rebuilt with trimesh
in the shape it has (cans are cylinders, balls spheres, ...) at the size and
mass that the YCB set publishes:

    B. Calli, A. Walsman, A. Singh, S. Srinivasa, P. Abbeel, A. M. Dollar,
    "Benchmarking in Manipulation Research Using the Yale-CMU-Berkeley Object
    and Model Set", IEEE Robotics & Automation Magazine 22(3), 2015, Table I
    (dimensions in mm, mass in g).

``--ycb-dir`` replaces the procedural meshes with real scans laid out the way a
YCB download is; their mass stays the published one.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from affordlake.errors import AffordlakeError

FRICTION_LATERAL = 1.0  # paper, footnote 4
FRICTION_SPINNING = 0.001  # paper, footnote 4


@dataclass(frozen=True)
class Reference:
    """One row of Calli et al. 2015, Table I, as printed there."""

    object_id: str
    name: str
    size_mm: tuple[float, ...]  # as printed: diameter x height, or box edges
    mass_g: float
    shape: str  # how the procedural mesh is built


# The paper's order (Fig. 3): left to right, top to bottom.
REFERENCES: tuple[Reference, ...] = (
    Reference("006_mustard_bottle", "mustard bottle", (50, 85, 175), 603, "bottle"),
    Reference("002_master_chef_can", "master chef can", (102, 139), 414, "cylinder"),
    Reference("021_bleach_cleanser", "bleach cleanser", (250, 98, 65), 1131, "bottle"),
    Reference("005_tomato_soup_can", "tomato soup can", (66, 101), 349, "cylinder"),
    Reference("004_sugar_box", "sugar box", (38, 89, 175), 514, "box"),
    Reference("019_pitcher_base", "pitcher base", (108, 235), 178, "pitcher"),
    Reference("055_baseball", "baseball", (75,), 148, "sphere"),
    Reference("053_mini_soccer_ball", "mini soccer ball", (140,), 123, "sphere"),
    Reference("025_mug", "mug", (80, 82), 118, "mug"),
)
OBJECT_IDS: tuple[str, ...] = tuple(r.object_id for r in REFERENCES)


@dataclass(frozen=True)
class ObjectSpec:
    """One object as simulated: its mesh, mass and friction.

    ``mesh`` is in metres, z up, in its rest orientation (the scene stands it on
    the plane and puts the physics frame at the centroid).
    ``dimensions_m`` is the mesh's bounding box (x, y, z), i.e. the object as
    simulated; ``reference`` keeps the published figures it was built from.
    """

    object_id: str
    name: str
    mass_kg: float
    dimensions_m: tuple[float, float, float]
    mesh_source: str  # "procedural" | "ycb"
    mesh_sha256: str
    friction_lateral: float
    friction_spinning: float
    reference: Reference
    mesh: trimesh.Trimesh = field(repr=False, compare=False)
    mesh_path: Path | None = None  # the scan, for --ycb-dir
    collision_path: Path | None = None  # a ready-made decomposition, when given

    def metadata(self) -> dict:
        """The ``object`` entry of an episode's metadata."""
        return {
            "object_id": self.object_id,
            "name": self.name,
            "mass_kg": self.mass_kg,
            "dimensions_m": [round(float(d), 6) for d in self.dimensions_m],
            "mesh_source": self.mesh_source,
            "mesh_sha256": self.mesh_sha256,
            "friction_lateral": self.friction_lateral,
            "friction_spinning": self.friction_spinning,
        }


def _revolve(profile: list[tuple[float, float]], sections: int = 48) -> trimesh.Trimesh:
    """A solid of revolution about z from an (r, z) outline that starts and ends on the axis."""
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=sections)


def _bottle(width: float, depth: float, height: float, neck: float) -> trimesh.Trimesh:
    """A bottle: an elliptic body, a shoulder and a capped neck (mustard, bleach)."""
    s = height
    profile = [
        (0.0, 0.0),
        (1.0, 0.0),
        (1.0, 0.70 * s),
        (0.85, 0.78 * s),
        (neck, 0.86 * s),
        (neck, s),
        (0.0, s),
    ]
    mesh = _revolve(profile)
    mesh.apply_scale([width / 2.0, depth / 2.0, 1.0])
    return mesh


def _handle(
    x_body: float, z_low: float, z_high: float, reach: float, bar: float
) -> trimesh.Trimesh:
    """A square handle on the +x side of a body whose wall is at x = x_body."""
    parts = []
    for zc in (z_low, z_high):
        strut = trimesh.creation.box(extents=[reach, bar, bar])
        strut.apply_translation([x_body + reach / 2.0 - bar / 2.0, 0.0, zc])
        parts.append(strut)
    upright = trimesh.creation.box(extents=[bar, bar, z_high - z_low + bar])
    upright.apply_translation([x_body + reach - bar, 0.0, (z_low + z_high) / 2.0])
    parts.append(upright)
    return trimesh.util.concatenate(parts)


def _cup(diameter: float, height: float, wall: float, bottom: float) -> trimesh.Trimesh:
    r = diameter / 2.0
    profile = [
        (0.0, 0.0),
        (r, 0.0),
        (r, height),
        (r - wall, height),
        (r - wall, bottom),
        (0.0, bottom),
    ]
    return _revolve(profile)


def build_mesh(ref: Reference) -> trimesh.Trimesh:
    """The procedural mesh for one reference row, standing on z = 0."""
    mm = [v / 1000.0 for v in ref.size_mm]
    if ref.shape == "cylinder":
        d, h = mm
        mesh = trimesh.creation.cylinder(radius=d / 2.0, height=h, sections=48)
        mesh.apply_translation([0, 0, h / 2.0])
    elif ref.shape == "box":
        mesh = trimesh.creation.box(extents=[mm[1], mm[0], mm[2]])  # 89 wide, 38 deep, 175 tall
        mesh.apply_translation([0, 0, mm[2] / 2.0])
    elif ref.shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=mm[0] / 2.0)
        mesh.apply_translation([0, 0, mm[0] / 2.0])
    elif ref.shape == "bottle":
        tall = max(mm)
        wide, deep = sorted(mm)[1], sorted(mm)[0]
        neck = 0.35 if ref.object_id.startswith("006") else 0.3
        mesh = _bottle(wide, deep, tall, neck)
    elif ref.shape == "mug":
        d, h = mm
        body = _cup(d, h, wall=0.005, bottom=0.006)
        mesh = trimesh.util.concatenate([body, _handle(d / 2.0 - 0.003, 0.02, 0.065, 0.035, 0.01)])
    elif ref.shape == "pitcher":
        d, h = mm
        body = _cup(d, h, wall=0.004, bottom=0.005)
        mesh = trimesh.util.concatenate([body, _handle(d / 2.0 - 0.003, 0.06, 0.2, 0.05, 0.015)])
    else:  # pragma: no cover - the table above is the only input
        raise ValueError(ref.shape)
    return mesh


def mesh_sha256(mesh: trimesh.Trimesh) -> str:
    """A stable hash of a mesh's geometry (vertices and faces), for caches and metadata."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def _spec(ref: Reference, mesh: trimesh.Trimesh, source: str, **paths: Path | None) -> ObjectSpec:
    extents = mesh.bounds[1] - mesh.bounds[0]
    return ObjectSpec(
        object_id=ref.object_id,
        name=ref.name,
        mass_kg=ref.mass_g / 1000.0,
        dimensions_m=(float(extents[0]), float(extents[1]), float(extents[2])),
        mesh_source=source,
        mesh_sha256=mesh_sha256(mesh),
        friction_lateral=FRICTION_LATERAL,
        friction_spinning=FRICTION_SPINNING,
        reference=ref,
        mesh=mesh,
        **paths,
    )


def default_catalog() -> list[ObjectSpec]:
    """The 9 objects, procedural, in the paper's order."""
    return [_spec(ref, build_mesh(ref), "procedural") for ref in REFERENCES]


SCAN_NAMES = ("google_16k/textured.obj", "tsdf/textured.obj", "textured.obj")


def _load_scan(ref: Reference, folder: Path) -> ObjectSpec:
    scan = next((folder / n for n in SCAN_NAMES if (folder / n).is_file()), None)
    if scan is None:
        raise AffordlakeError(f"{folder}: no {' / '.join(SCAN_NAMES)} for {ref.object_id}")
    mesh = trimesh.load(scan, force="mesh", process=False)
    mesh = trimesh.Trimesh(vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces))
    collision = sorted(folder.glob("collision*.obj"))
    spec = _spec(
        ref, mesh, "ycb", mesh_path=scan, collision_path=collision[0] if collision else None
    )
    return spec


def load_catalog(ycb_dir: Path | None = None) -> list[ObjectSpec]:
    """The catalog; with ``ycb_dir``, objects that have a folder there use the real scan."""
    catalog = default_catalog()
    if ycb_dir is None:
        return catalog
    ycb_dir = Path(ycb_dir)
    if not ycb_dir.is_dir():
        raise AffordlakeError(f"--ycb-dir {ycb_dir}: no such folder")
    out = []
    for spec in catalog:
        folder = ycb_dir / spec.object_id
        out.append(_load_scan(spec.reference, folder) if folder.is_dir() else spec)
    if all(s.mesh_source == "procedural" for s in out):
        raise AffordlakeError(
            f"--ycb-dir {ycb_dir}: no folder named by a YCB id ({OBJECT_IDS[0]}, ...)"
        )
    return out


def select(catalog: list[ObjectSpec], objects: list[str] | None) -> list[ObjectSpec]:
    """The specs for ``objects`` (None: all), in catalog order; unknown ids are an error."""
    if objects is None:
        return list(catalog)
    by_id = {s.object_id: s for s in catalog}
    unknown = [o for o in objects if o not in by_id]
    if unknown:
        raise AffordlakeError(f"unknown object id {unknown[0]!r} (known: {', '.join(by_id)})")
    wanted = set(objects)
    return [s for s in catalog if s.object_id in wanted]
