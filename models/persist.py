"""Model files in skops format: no pickle, and loading runs no code we did not name.

skops refuses any type outside its defaults unless the caller trusts it. We
trust exactly the types our own models contain (``TRUSTED``, checked against
the file before loading); a file holding anything else is refused with one
line naming the types.
"""

from __future__ import annotations

from pathlib import Path

from affordlake.atomic import atomic_path
from affordlake.errors import AffordlakeError

# Types skops does not trust by default that affordlake's models hold:
# CalibratedClassifierCV's per-class calibrators, tree structures (random
# forest) and the neighbours' search trees.
TRUSTED = (
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.neighbors._ball_tree.BallTree",
    "sklearn.tree._tree.Tree",
)


def save(obj: object, path: Path) -> None:
    """Write ``obj`` (estimators, dicts and lists of them) atomically."""
    import skops.io as sio

    with atomic_path(Path(path)) as tmp:
        sio.dump(obj, tmp)


def load(path: Path) -> object:
    """Read a skops file, trusting only ``TRUSTED``; anything else is a one-line error."""
    import skops.io as sio

    path = Path(path)
    if not path.is_file():
        raise AffordlakeError(f"{path}: no such model file")
    try:
        untrusted = sio.get_untrusted_types(file=path)
    except Exception as exc:
        raise AffordlakeError(f"{path}: not a readable skops file ({exc})") from None
    refused = sorted(set(untrusted) - set(TRUSTED))
    if refused:
        raise AffordlakeError(
            f"{path}: refusing to load untrusted types {', '.join(refused)}"
            " (affordlake loads only the model types it writes)"
        )
    return sio.load(path, trusted=[t for t in untrusted if t in TRUSTED])
