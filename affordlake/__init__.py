"""affordlake: labeled robot affordance datasets as a data lake.

The repository keeps one folder per part (``sim_logger/``, ``ingest/``,
``schemas/``, ``queries/``, ``survey/``, ``models/``); setuptools maps each
under this namespace, e.g. ``affordlake.sim_logger``.
"""

__version__ = "0.1.0"
