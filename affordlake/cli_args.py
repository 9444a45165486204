"""CLI plumbing every ``commands.py`` shares: ``--lake``, output formats, choices.

Kept free of heavy imports (argparse, pathlib, affordlake.errors), so ``affordlake --help``
stays fast. A subcommand says what it needs with one call each::

    add_lake(p)                 # --lake DIR, must exist
    add_lake(p, create=True)    # --lake DIR, created if missing (simulate)
    add_format(p)               # --format table|csv|json|parquet (a command's result)
    add_summary(p)              # --format text|json and --quiet (a writing command's summary)
    add_report_format(p)        # --format text|json (a report; old --json kept)
    add_quality_policy(p, QUALITY_POLICIES, DEFAULT_QUALITY_POLICY)  # which answers count

and choices come from the constants that define them (``choices=SOURCES``),
never from a copy. ``--format`` is always what a command *prints*; what it
*reads* is ``--input-format``. A renamed option keeps working for one minor
release with ``warn_deprecated``'s one line (README: "Deprecation policy").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path

from affordlake.errors import AffordlakeError

# Output formats of commands that print a table (query, sql, lake snapshots, ...).
FORMATS = ("table", "csv", "json", "parquet")
# Output formats of commands that print a report or a summary of what they wrote.
SUMMARY_FORMATS = ("text", "json")
# The release that removes the options deprecated in this one (README: "Deprecation policy").
DEPRECATED_REMOVED_IN = "0.3.0"


def warn_deprecated(old: str, new: str) -> None:
    """The deprecation policy's one line on stderr: the old spelling still works, say its
    replacement."""
    print(
        f"affordlake: warning: {old} is deprecated (removed in {DEPRECATED_REMOVED_IN}): use {new}",
        file=sys.stderr,
    )


@dataclasses.dataclass(frozen=True)
class MovedValues:
    """``--format`` values that were once another option's (their old spelling): each still
    sets ``dest`` and warns that ``option`` replaces it."""

    option: str
    dest: str
    values: tuple[str, ...]


class _FormatAction(argparse.Action):
    """``--format VALUE``: an output format, or a moved value (deprecated, see MovedValues)."""

    def __init__(self, *args, moved: MovedValues | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.moved = moved

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if self.moved is not None and values in self.moved.values:
            warn_deprecated(f"{option_string} {values}", f"{self.moved.option} {values}")
            setattr(namespace, self.moved.dest, values)
        else:
            setattr(namespace, self.dest, values)


class _DeprecatedConst(argparse.Action):
    """An old flag that stores ``const`` (as ``store_const``) and warns of its replacement."""

    def __init__(self, *args, replacement: str, **kwargs) -> None:
        super().__init__(*args, nargs=0, **kwargs)
        self.replacement = replacement

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        warn_deprecated(option_string, self.replacement)
        setattr(namespace, self.dest, self.const)


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help plus each option's default, where it has one the help does not name."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default in (None, False, argparse.SUPPRESS)
            or default == []
            or not action.option_strings
        ):
            return text
        return text + " (default: %(default)s)"


def walk_parsers(
    parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every parser of the command tree with its subcommand path (the root's is ``()``)."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from walk_parsers(sub, (*path, name))


def subcommands(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    """The subcommand group ``parser.add_subparsers`` made: where a later part adds its own."""
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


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
    parser: argparse.ArgumentParser,
    formats: tuple[str, ...] = FORMATS,
    default: str = "table",
    moved: MovedValues | None = None,
) -> None:
    """``--format``: how a command prints its result (``moved``: old values that now belong
    to another option, still accepted with a warning)."""
    help_text = f"output format (default {default})"
    if moved is not None:
        help_text += f"; deprecated: {'|'.join(moved.values)} here mean {moved.option}"
    parser.add_argument(
        "--format",
        action=_FormatAction,
        moved=moved,
        choices=formats + (moved.values if moved else ()),
        metavar="{" + ",".join(formats) + "}",
        default=default,
        help=help_text,
    )


def add_report_format(parser: argparse.ArgumentParser) -> None:
    """``--format text|json`` for a command that prints a report, and its old ``--json``
    (kept as a deprecated spelling of ``--format json``)."""
    add_format(parser, SUMMARY_FORMATS, default="text")
    parser.add_argument(
        "--json",
        dest="format",
        action=_DeprecatedConst,
        const="json",
        replacement="--format json",
        help="deprecated: use --format json",
    )


def add_quality_policy(
    parser: argparse.ArgumentParser,
    policies: tuple[str, ...],
    default: str | None,
    what: str = "the answers counted",
) -> None:
    """``--quality-policy``: which answers pass the quality checks (the policies are
    schemas/quality_policy.py's, passed in: the ground imports no contract)."""
    parser.add_argument(
        "--quality-policy",
        choices=policies,
        default=default,
        help=f"{what}: paper (Sec. IV-C: the source's flags and the 10-answer cap) or strict"
        " (also drop an answer whose canonical label is not among its ticked labels)"
        + (f" (default {default})" if default else ""),
    )


def add_summary(parser: argparse.ArgumentParser, moved: MovedValues | None = None) -> None:
    """``--format text|json`` and ``--quiet`` for a command that writes: how it reports."""
    add_format(parser, SUMMARY_FORMATS, default="text", moved=moved)
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="print no summary and no progress bar (errors still go to stderr; --format json"
        " still prints)",
    )


def _jsonable(value: object) -> object:
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON")


def print_summary(args: argparse.Namespace, text: str, data: object) -> None:
    """A writing command's summary: ``data`` (a dataclass or mapping) as one JSON object
    under ``--format json``, else ``text`` unless ``--quiet``."""
    if args.format == "json":
        if dataclasses.is_dataclass(data) and not isinstance(data, type):
            data = dataclasses.asdict(data)
        if not isinstance(data, Mapping):
            raise TypeError("a summary is a JSON object")
        print(json.dumps(data, default=_jsonable, sort_keys=True))
    elif not args.quiet:
        print(text)
