"""CLI plumbing every ``commands.py`` shares: ``--lake``, output formats, choices.

Kept free of heavy imports (argparse, pathlib, affordlake.errors), so ``affordlake --help``
stays fast. A subcommand says what it needs with one call each::

    add_lake(p)                 # --lake DIR, must exist
    add_lake(p, create=True)    # --lake DIR, created if missing (simulate)
    add_format(p)               # --format table|csv|json|parquet

and choices come from the constants that define them (``choices=SOURCES``),
never from a copy.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from affordlake.errors import AffordlakeError

# Output formats of commands that print a table (query, sql, lake snapshots, ...).
FORMATS = ("table", "csv", "json", "parquet")


def _existing_lake(text: str) -> Path:
    """A lake folder that exists; else the one-line ``affordlake: error:`` (not argparse's usage)."""
    path = Path(text)
    if not path.is_dir():
        raise AffordlakeError(f"--lake {path}: no such folder")
    return path


def add_lake(
    parser: argparse.ArgumentParser, *, create: bool = False, required: bool = True
) -> None:
    """``--lake DIR``: a lake that must exist, or (``create``) one made if missing."""
    parser.add_argument(
        "--lake",
        required=required,
        type=Path if create else _existing_lake,
        metavar="DIR",
        help="lake folder (created if missing)" if create else "lake folder",
    )


def required_lake(args: argparse.Namespace) -> Path:
    """The ``--lake`` of a command that needs it only sometimes (``query --list`` does not)."""
    if args.lake is None:
        raise AffordlakeError("--lake DIR is required")
    return args.lake


def add_format(
    parser: argparse.ArgumentParser, formats: tuple[str, ...] = FORMATS, default: str = "table"
) -> None:
    """``--format``: how a command prints its result."""
    parser.add_argument(
        "--format",
        choices=formats,
        default=default,
        help=f"output format (default {default})",
    )
