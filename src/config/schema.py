"""The config schema: every key's type and range, declared once in a comment next to its default.

A key is declared by the first YAML layer that sets it (``default.yaml``, ``envs/<env>.yaml``,
``algs/<alg>.yaml``), with a comment of the form::

    gamma: 0.99              # float [0, 1] | discount factor
    hidden_dim: 64           # int [1, inf) | GRU units
    target_update_mode: hard # {hard, soft} | hard: copy every interval; soft: Polyak τ per update
    partition: null          # list? | action indices per agent; null: one dimension per agent
    env_args:                # dict | passed to the env adapter (children declared below)

Types: ``int``, ``float`` (an int is accepted), ``bool``, ``str``, ``strs`` (a name or a list of
names), ``list``, ``groups`` (``shared``, ``individual`` or lists of agent indices), ``parts`` (a
name, an int or a list, e.g. of lists of indices: the adapter checks the contents), ``dict`` (a
mapping whose children are declared below it), ``map`` (a free mapping, e.g. kwargs for an
upstream constructor) and ``{a, b}`` (one of these strings). ``?`` after the type admits null. The
range is an interval: ``[lo, hi]``, ``(lo, hi)``, with ``inf``.

Later layers (and ``with`` overrides) only change values; a key that no earlier layer declared
must carry a spec, so a misspelled key in a user's own YAML is an error, not a silent new key.
``python -m decomarl config_tables --write`` regenerates the key tables in docs/config.md from
these comments (a test checks they are current).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

DIRECTIVES = ("extends",)  # loader keys, not config keys: ``extends: facmac`` merges algs/facmac.yaml first
TYPES = ("int", "float", "bool", "str", "strs", "list", "groups", "parts", "dict", "map")
_SPEC = re.compile(r"^(?P<type>[a-z]+|\{[^}]*\})(?P<null>\?)?\s*"
                   r"(?P<range>[\[(]\s*[^,\])]+\s*,\s*[^\])]+\s*[\])])?\s*\|\s*(?P<doc>.*)$")
_LINE = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][A-Za-z0-9_]*)\s*:(?P<rest>.*)$")


class SchemaError(ValueError):
    """A malformed spec comment in a YAML file; one line naming the file, line and key."""


@dataclass(frozen=True)
class Range:
    lo: float
    hi: float
    lo_open: bool
    hi_open: bool

    def contains(self, x: float) -> bool:
        if math.isnan(x):
            return False
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def __str__(self) -> str:
        def num(v: float) -> str:
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return str(int(v)) if float(v).is_integer() else f"{v:g}"
        return f"{'(' if self.lo_open else '['}{num(self.lo)}, {num(self.hi)}{')' if self.hi_open else ']'}"


@dataclass(frozen=True)
class KeySpec:
    """One key's declaration: type, optional range, whether null is allowed, and its doc."""

    key: str  # dotted, e.g. env_args.n_pistons
    type: str
    nullable: bool = False
    range: Range | None = None
    choices: tuple[str, ...] = ()
    doc: str = ""
    file: str = ""
    line: int = 0

    def describe(self) -> str:
        t = "{" + ", ".join(self.choices) + "}" if self.choices else self.type
        return t + ("?" if self.nullable else "") + (f" {self.range}" if self.range else "")

    def check(self, value: Any) -> None:
        """Raise ``ValueError`` (one line naming the key) if ``value`` breaks this spec."""
        bad = f"{self.key}: expected {self.describe()}, got {type(value).__name__} {value!r}"
        if value is None:
            if not self.nullable:
                raise ValueError(bad)
            return
        t = self.type
        if self.choices:
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{self.key}: must be one of {', '.join(map(repr, self.choices))}, got {value!r}")
            return
        ok = {
            "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
            "float": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
            "bool": lambda v: isinstance(v, bool),
            "str": lambda v: isinstance(v, str),
            "strs": lambda v: isinstance(v, str) or (isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v)),
            "list": lambda v: isinstance(v, (list, tuple)),
            "groups": _groups_ok,
            "parts": lambda v: isinstance(v, (str, list, tuple)) or (isinstance(v, int) and not isinstance(v, bool)),
            "dict": lambda v: isinstance(v, Mapping),
            "map": lambda v: isinstance(v, Mapping),
        }[t](value)
        if not ok:
            raise ValueError(bad)
        if self.range is not None and not self.range.contains(float(value)):
            raise ValueError(f"{self.key}: must be in {self.range}, got {value!r}")


def _groups_ok(v: Any) -> bool:
    if v in ("shared", "individual"):
        return True
    return isinstance(v, (list, tuple)) and all(
        isinstance(g, (list, tuple)) and all(isinstance(a, int) and not isinstance(a, bool) and a >= 0 for a in g)
        for g in v)


def parse_spec(comment: str, key: str, file: str = "", line: int = 0) -> KeySpec | None:
    """The spec in a comment, or None if the comment is prose."""
    m = _SPEC.match(comment.strip())
    if not m:
        return None
    t, choices = m["type"], ()
    if t.startswith("{"):
        choices = tuple(c.strip().strip("'\"") for c in t[1:-1].split(","))
        t = "str"
    elif t not in TYPES:
        return None  # prose that happens to start with a word and a '|'
    rng = None
    if m["range"]:
        r = m["range"].strip()
        lo, hi = (s.strip() for s in r[1:-1].split(","))
        try:
            rng = Range(float(lo), float(hi), r[0] == "(", r[-1] == ")")
        except ValueError:
            raise SchemaError(f"{file}:{line}: {key}: bad range {r!r} in its spec comment") from None
        if t not in ("int", "float"):
            raise SchemaError(f"{file}:{line}: {key}: a range needs type int or float, not {t}")
    return KeySpec(key, t, bool(m["null"]), rng, choices, m["doc"].strip(), file, line)


def _split_comment(rest: str) -> tuple[str, str]:
    """``' 0.99   # float ...'`` -> (value text, comment text) with '#' inside quotes kept."""
    quote = ""
    for i, ch in enumerate(rest):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or rest[i - 1].isspace()):
            return rest[:i].strip(), rest[i + 1:]
    return rest.strip(), ""


@dataclass
class FileSpecs:
    """What one YAML file declares: ``specs`` by dotted key; ``keys``: every dotted key it sets."""

    path: str
    specs: dict[str, KeySpec] = field(default_factory=dict)
    keys: list[str] = field(default_factory=list)


def read_specs(path: str) -> FileSpecs:
    """The spec comments of a YAML file (block mappings, one key per line)."""
    out = FileSpecs(path)
    stack: list[tuple[int, str]] = []
    with open(path) as f:
        for n, raw in enumerate(f, 1):
            m = _LINE.match(raw.rstrip("\n"))
            if not m:
                continue
            indent = len(m["indent"])
            while stack and stack[-1][0] >= indent:
                stack.pop()
            key = ".".join([k for _, k in stack] + [m["key"]])
            value, comment = _split_comment(m["rest"])
            out.keys.append(key)
            spec = parse_spec(comment, key, path, n) if comment else None
            if spec is not None:
                out.specs[key] = spec
            if value == "":  # a mapping starts: its children follow, indented
                stack.append((indent, m["key"]))
    return out


class Schema:
    """The specs of one run's layers, first declaration first."""

    def __init__(self) -> None:
        self.specs: dict[str, KeySpec] = {}

    def declare(self, fs: FileSpecs) -> None:
        """Add a declaring layer: every key it sets that is not yet declared must carry a spec, and a
        key may not be declared twice with different types."""
        for key in fs.keys:
            if key in DIRECTIVES:
                continue
            spec = fs.specs.get(key)
            old = self.specs.get(key)
            if old is None:
                if spec is None:
                    if self._free_parent(key):
                        continue
                    raise SchemaError(f"{fs.path}: {key}: unknown config key (a new key needs a spec comment: "
                                      f"`{key.rsplit('.', 1)[-1]}: <value>  # <type> [range] | <description>`)")
                self.specs[key] = spec
            elif spec is not None and spec.describe() != old.describe():
                raise SchemaError(f"{fs.path}:{spec.line}: {key}: declared as {spec.describe()}, but "
                                  f"{old.file}:{old.line} declares it as {old.describe()}")

    def _free_parent(self, key: str) -> bool:
        """Whether ``key`` sits inside a ``map`` (free mapping) key."""
        parts = key.split(".")
        return any(self.specs.get(".".join(parts[:i])) is not None and self.specs[".".join(parts[:i])].type == "map"
                   for i in range(1, len(parts)))

    def known(self, key: str) -> bool:
        return key in self.specs or self._free_parent(key)

    def check(self, cfg: Mapping[str, Any], prefix: str = "", partial: bool = False) -> None:
        """Every key of ``cfg`` declared, of its type and in its range; raises ``ValueError``.
        ``partial``: ``cfg`` is one layer, whose mappings may set only some children."""
        for k, v in cfg.items():
            key = f"{prefix}{k}"
            if key in DIRECTIVES or self._free_parent(key):
                continue
            spec = self.specs.get(key)
            if spec is None:
                raise ValueError(f"{key}: unknown config key")
            spec.check(v)
            if spec.type == "dict" and v is not None:
                self.check(v, prefix=f"{key}.", partial=partial)


def schema_of(paths: Iterable[str]) -> Schema:
    s = Schema()
    for p in paths:
        s.declare(read_specs(p))
    return s
