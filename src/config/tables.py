"""The key tables of docs/config.md, generated from the spec comments of the YAML files in
``src/config/`` (``config_schema`` parses them). ``python -m decomarl config_tables --write``
rewrites them between the file's markers; without ``--write`` it exits 1 when they are out of date
(a test runs it).
"""
from __future__ import annotations

import json
import os
import sys
from typing import Any, Mapping

from . import loader
from .schema import FileSpecs, read_specs


def markdown_table(fs: FileSpecs, values: Mapping[str, Any]) -> str:
    """A markdown table of the keys ``fs`` declares: key, default, type and range, description."""
    rows = ["| key | default | type | description |", "|---|---|---|---|"]
    for key, spec in fs.specs.items():
        v = values
        for part in key.split("."):
            v = v.get(part) if isinstance(v, Mapping) else None
        default = "" if spec.type == "dict" else f"`{_yaml_value(v)}`"
        rows.append(f"| `{key}` | {default} | {spec.describe()} | {spec.doc.replace('|', '/')} |")
    return "\n".join(rows)


def _yaml_value(v: Any) -> str:
    """A default as YAML writes it: true, null, '' and flow lists."""
    if isinstance(v, str):
        return v if v else "''"
    return json.dumps(v)


def key_tables() -> str:
    """Every file's key table: default.yaml's, then the profiles', the envs' and the algs'."""
    default = os.path.join(loader.CONFIG_DIR, "default.yaml")
    parts = ["A key is declared by the first layer that sets it; later layers only change values.", "",
             "### `default.yaml`", "", markdown_table(read_specs(default), loader.read_yaml(default)), ""]
    for kind in ("profiles", "envs", "algs"):
        for name in loader.available(kind):
            path = os.path.join(loader.CONFIG_DIR, kind, f"{name}.yaml")
            fs = read_specs(path)
            if fs.specs:
                parts += [f"### `{kind}/{name}.yaml`", "", markdown_table(fs, loader.read_yaml(path)), ""]
    return "\n".join(parts).rstrip("\n")


DOC = os.path.join("docs", "config.md")
BEGIN, END = "<!-- config-keys:begin -->", "<!-- config-keys:end -->"


def rendered(root: str) -> str:
    """docs/config.md as it should read: its own text, the tables between the markers."""
    with open(os.path.join(root, DOC)) as f:
        text = f.read()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{key_tables()}\n{END}{tail}"


def main(argv: list[str]) -> int:
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
    text = rendered(root)
    if "--write" in argv:
        with open(os.path.join(root, DOC), "w") as f:
            f.write(text)
        return 0
    with open(os.path.join(root, DOC)) as f:
        if f.read() != text:
            print(f"config tables out of date in {DOC}; run python -m decomarl config_tables --write", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
