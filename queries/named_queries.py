"""The named queries: the ``*.sql`` files of this folder and what their headers declare.

A query is a plain DuckDB SQL file a user can read, copy and change. Its
leading ``--`` comment block is its documentation; three tags in it are read
by the runner:

    -- name: one-line summary              (first line)
    -- @param NAME TYPE = DEFAULT : what it does
    -- @matrix COLUMN                       (long (a, b, COLUMN) output; --wide pivots it)

Parameters are DuckDB prepared-statement named parameters (``$NAME`` in the
SQL); TYPE is one of INTEGER, DOUBLE, BOOLEAN, VARCHAR. A query may also use
the contract's values (``CONTRACT_PARAMS``, e.g. ``$sex_values``): they are
bound from ``schemas/`` on every run and are not settable.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

from affordlake.errors import AffordlakeError
from affordlake.schemas.demographics import ROBOT_FAMILIARITY, SEX
from affordlake.schemas.quality_policy import QUALITY_POLICIES

# Values the stages agree on, bound by name wherever a query uses them.
CONTRACT_PARAMS: dict[str, object] = {
    "sex_values": list(SEX),
    "robot_familiarity_values": list(ROBOT_FAMILIARITY),
}

# Parameters whose values a contract names: a value outside them is refused before the SQL runs.
CHOICES: dict[str, tuple[str, ...]] = {"quality_policy": QUALITY_POLICIES}

PARAM_TYPES = ("INTEGER", "DOUBLE", "BOOLEAN", "VARCHAR")
# The figures plots.py draws, each from the query of its name.
FIGURES = ("label_frequencies", "cooccurrence", "cp_matrix", "hierarchy")

_PARAM = re.compile(r"^@param\s+(\w+)\s+(\w+)\s*=\s*(.+?)\s*:\s*(.*)$")
_MATRIX = re.compile(r"^@matrix\s+(\w+)\s*$")
_USE = re.compile(r"\$(\w+)")


@dataclass(frozen=True)
class Param:
    name: str
    type: str
    default: object
    description: str

    def coerce(self, value: object, query: str) -> object:
        """``value`` as this parameter's Python type; CLI strings are parsed."""
        bad = AffordlakeError(
            f"query {query}: parameter {self.name}={value!r} is not {self.type.lower()}"
        )
        if self.type == "VARCHAR":
            if not isinstance(value, str):
                raise bad
            allowed = CHOICES.get(self.name)
            if allowed is not None and value not in allowed:
                raise AffordlakeError(
                    f"query {query}: parameter {self.name}={value!r} is not one of"
                    f" {', '.join(allowed)}"
                )
            return value
        if self.type == "BOOLEAN":
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text in ("true", "1", "yes", "on"):
                return True
            if text in ("false", "0", "no", "off"):
                return False
            raise bad
        if isinstance(value, bool):
            raise bad
        try:
            if self.type == "INTEGER":
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                return int(value)
            number = float(value)
        except (TypeError, ValueError):
            raise bad from None
        if number != number:  # NaN
            raise bad
        return number


@dataclass(frozen=True)
class Query:
    name: str
    summary: str
    doc: str
    sql: str
    params: tuple[Param, ...]
    matrix_value: str | None
    contract: tuple[str, ...] = ()  # the CONTRACT_PARAMS it uses

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        known = ", ".join(p.name for p in self.params) or "none"
        raise AffordlakeError(f"query {self.name} has no parameter {name!r} (parameters: {known})")

    def bind(self, values: dict[str, object] | None) -> dict[str, object]:
        """Defaults overridden by ``values``, each coerced to its type."""
        bound = {p.name: p.default for p in self.params}
        for key, value in (values or {}).items():
            bound[key] = self.param(key).coerce(value, self.name)
        return bound | {name: CONTRACT_PARAMS[name] for name in self.contract}


def _parse_default(type_: str, text: str, where: str) -> object:
    if type_ == "VARCHAR":
        if len(text) >= 2 and text[0] == text[-1] == "'":
            return text[1:-1].replace("''", "'")
        raise ValueError(f"{where}: VARCHAR default must be quoted: {text}")
    return Param("default", type_, None, "").coerce(text, where)


def parse(name: str, sql: str) -> Query:
    """A query from its file's text; a malformed header is a bug, so it raises ValueError."""
    header: list[str] = []
    for line in sql.splitlines():
        if not line.startswith("--"):
            break
        header.append(line[2:].strip())
    if not header or not header[0].startswith(f"{name}:"):
        raise ValueError(f"{name}.sql: the first line must be '-- {name}: <summary>'")
    params: list[Param] = []
    matrix = None
    doc: list[str] = []
    for line in header:
        if m := _PARAM.match(line):
            pname, ptype, default, description = m.groups()
            if ptype not in PARAM_TYPES:
                raise ValueError(f"{name}.sql: parameter {pname} has unknown type {ptype}")
            params.append(
                Param(pname, ptype, _parse_default(ptype, default, f"{name}.sql"), description)
            )
        elif m := _MATRIX.match(line):
            matrix = m.group(1)
        elif line.startswith("@"):
            raise ValueError(f"{name}.sql: unknown header tag {line}")
        else:
            doc.append(line)
    body = "\n".join(line.split("--", 1)[0] for line in sql.splitlines())
    used = set(_USE.findall(body))
    contract = tuple(sorted(used & CONTRACT_PARAMS.keys()))
    used -= CONTRACT_PARAMS.keys()
    declared = {p.name for p in params}
    if used != declared:
        raise ValueError(
            f"{name}.sql: parameters used {sorted(used)} differ from declared {sorted(declared)}"
        )
    return Query(
        name=name,
        summary=header[0][len(name) + 1 :].strip(),
        doc="\n".join(doc).strip(),
        sql=sql,
        params=tuple(params),
        matrix_value=matrix,
        contract=contract,
    )


@cache
def _all() -> dict[str, Query]:
    folder = resources.files("affordlake.queries")
    found = {}
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".sql") and not entry.name.startswith("_"):  # _*: shared parts
            name = entry.name[: -len(".sql")]
            found[name] = parse(name, entry.read_text(encoding="utf-8"))
    return found


def list_queries() -> list[Query]:
    """Every named query, by name."""
    return list(_all().values())


def get_query(name: str) -> Query:
    try:
        return _all()[name]
    except KeyError:
        known = ", ".join(_all())
        raise AffordlakeError(f"unknown query {name!r} (queries: {known})") from None
