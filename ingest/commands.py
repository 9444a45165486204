"""CLI subcommands of this part (registered by affordlake.cli; no heavy imports here)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this part's subcommands."""
