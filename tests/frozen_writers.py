"""Episode writers of earlier versions, kept verbatim in tests/data: what a file's bytes were."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

DATA = Path(__file__).with_name("data")


def frozen_writer(name: str) -> ModuleType:
    """``tests/data/<name>.py`` loaded as a module (they are not a package)."""
    spec = importlib.util.spec_from_file_location(name, DATA / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
