"""docs/configuration.md, generated from the configuration and scenario schemas (never edited by hand).

    python -m aeromanip.config_docs            # rewrite docs/configuration.md
    python -m aeromanip.config_docs --check    # exit 1 if the committed page is out of date

Every row comes from a field's metadata in :mod:`aeromanip.config.schema` or
:mod:`aeromanip.scenarios.schema` (unit, doc, check, length, choices) and, for the vehicle, its
value in the packaged ``paper.toml``; so the page cannot drift from what the loader checks.
"""

from __future__ import annotations

import argparse
import dataclasses
import tomllib
import types
import typing
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import Any

from aeromanip.config.schema import Config
from aeromanip.scenarios.schema import Scenario

PAGE = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"

# what each scalar check of the loader admits (config/loader.py applies them)
_BOUNDS = {
    "positive": "> 0",
    "nonnegative": "≥ 0",
    "sign": "-1 or +1",
    "extended": "any, ±inf allowed",
}


def _dataclass_in(tp: Any) -> type | None:
    """The dataclass a field holds (a section, or a list of tables), if any."""
    if dataclasses.is_dataclass(tp):
        return tp if isinstance(tp, type) else None
    for arg in typing.get_args(tp):
        found = _dataclass_in(arg)
        if found is not None:
            return found
    return None


def _is_list_of_tables(tp: Any) -> bool:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return any(_is_list_of_tables(a) for a in typing.get_args(tp))
    return origin is tuple and _dataclass_in(tp) is not None


def _bound(f: dataclasses.Field, tp: Any) -> str:
    meta = f.metadata
    parts = []
    if meta.get("choices"):
        parts.append("one of " + ", ".join(f"`{c}`" for c in meta["choices"]))
    if meta.get("check"):
        parts.append(_BOUNDS[meta["check"]])
    elif any(a in (float, int) for a in _leaf_types(tp)) and bool not in _leaf_types(tp):
        parts.append("finite")
    if meta.get("length"):
        rows = "Mat3" in str(f.type)
        parts.append(f"{meta['length']} rows of {meta['length']}" if rows else f"{meta['length']} entries")
    return "; ".join(parts) or "-"


def _leaf_types(tp: Any) -> set[Any]:
    args = typing.get_args(tp)
    if not args:
        return {tp}
    return set().union(*(_leaf_types(a) for a in args if a is not Ellipsis))


def _toml_value(doc: dict[str, Any] | None, path: tuple[str, ...]) -> Any:
    node: Any = doc
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def _format_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f'`"{value}"`'
    return "`" + repr(value).replace("'", '"') + "`"


def _rows(cls: type, prefix: str, values: dict[str, Any] | None) -> Iterator[tuple[str, list[str]]]:
    """(section heading, table rows) for ``cls`` and, after it, each nested section."""
    hints = typing.get_type_hints(cls)
    rows: list[str] = []
    nested: list[tuple[str, type, str]] = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        sub = _dataclass_in(tp)
        key = f"{prefix}.{f.name}" if prefix else f.name
        if sub is not None:
            table = f"{key}[]" if _is_list_of_tables(tp) else key
            nested.append((table, sub, f.metadata.get("doc", "")))
            if _is_list_of_tables(tp):  # also a key of its own: optional, replaces others
                rows.append(_row(f, key, tp, values, f"array of tables, see `[[{key}]]`"))
            continue
        rows.append(_row(f, key, tp, values, None))
    if rows:
        yield prefix, rows
    for table, sub, _doc in nested:
        yield from _rows(sub, table, values)


def _row(f: dataclasses.Field, key: str, tp: Any, values: dict[str, Any] | None, type_text: str | None) -> str:
    meta = f.metadata
    optional = f.default is None
    doc = meta.get("doc", "") + (" *(optional)*" if optional else "")
    shown = type_text or f"`{_type_name(f.type)}`"
    cells = [f"`{key.split('.')[-1]}`", shown, meta.get("unit", "") or "-", _bound(f, tp), doc]
    if values is not None:
        cells.append(_format_value(_toml_value(values, tuple(key.split(".")))))
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _type_name(annotation: Any) -> str:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    return text.replace(" | None", "")


def _table(cls: type, values: dict[str, Any] | None, heading_level: str) -> list[str]:
    out: list[str] = []
    header = ["key", "type", "unit", "bound", "meaning"] + (["paper.toml"] if values is not None else [])
    for section, rows in _rows(cls, "", values):
        title = f"[[{section[:-2]}]]" if section.endswith("[]") else (f"[{section}]" if section else "top level")
        out += ["", f"{heading_level} `{title}`" if section else f"{heading_level} {title}", ""]
        out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        out += rows
    return out


def render() -> str:
    """The whole page."""
    paper = tomllib.loads(resources.files("aeromanip.data").joinpath("paper.toml").read_text(encoding="utf-8"))
    out = [
        "# Configuration reference",
        "",
        "<!-- generated by `python -m aeromanip.config_docs` from the schemas; do not edit -->",
        "",
        "Every key of a vehicle configuration and of a scenario, from the schema the loader validates",
        "against (`aeromanip.config.schema`, `aeromanip.scenarios.schema`). A value outside its bound,",
        "an unknown key, a wrong type or length is refused with one line naming the key, the value and",
        "the reason. Numbers must be finite unless the bound says otherwise. `Vec3` is a list of 3",
        "numbers, `Mat3` a list of 3 such rows. *Optional* keys may be left out; their meaning says the",
        "default. The loader also checks relations between keys that no single row shows: a symmetric",
        "positive-definite body inertia, link inertias that satisfy the triangle inequality, a rotor",
        "layout that can hover with the load, controller and log rates that divide the physics rate.",
        "",
        "Set a key in a TOML file (`--config FILE`, merged over the packaged `paper.toml`) or on the",
        "command line (`--set section.key=value`, a TOML value). The last column is the packaged",
        "value; an empty cell means the key is not set there.",
        "",
        "## Vehicle configuration",
    ]
    out += _table(Config, paper, "###")
    out += [
        "",
        "## Scenario",
        "",
        "A scenario file (`aeromanip run FILE.toml`, or a shipped name from `aeromanip list`) has these",
        "keys. It may also hold `[vehicles.NAME]` tables merged over it when it runs on vehicle `NAME`.",
    ]
    out += _table(Scenario, None, "###")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate docs/configuration.md from the schemas.")
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 when the page differs")
    ap.add_argument("--out", type=Path, default=PAGE)
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        same = args.out.exists() and args.out.read_text(encoding="utf-8") == text
        print(f"{args.out}: {'up to date' if same else 'out of date, run python -m aeromanip.config_docs'}")
        return 0 if same else 1
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
