"""The generated documentation pages are current, and the bounds they print are the loader's."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from aeromanip import config_docs
from aeromanip.config import schema
from aeromanip.config.loader import ConfigError, load_config


def test_configuration_page_is_current():
    assert config_docs.PAGE.read_text(encoding="utf-8") == config_docs.render(), (
        "docs/configuration.md is out of date: run python -m aeromanip.config_docs")


def test_check_mode_reports_a_stale_page(tmp_path):
    stale = tmp_path / "configuration.md"
    stale.write_text("old\n", encoding="utf-8")
    assert config_docs.main(["--check", "--out", str(stale)]) == 1
    assert config_docs.main(["--out", str(stale)]) == 0
    assert config_docs.main(["--check", "--out", str(stale)]) == 0


def _scalar_float_fields() -> list[tuple[str, str]]:
    """(dotted key, check) of every required scalar float key of the paper vehicle with a bound."""
    found = []

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f"{prefix}{f.name}"
            if dataclasses.is_dataclass(hints[f.name]):
                if key != "arm":  # the paper arm's links are under arm.link1 / arm.link2
                    walk(hints[f.name], key + ".")
                else:
                    walk(schema.Arm, "arm.")
            elif hints[f.name] is float and f.metadata.get("check") in ("positive", "nonnegative") \
                    and f.default is not None:
                found.append((key, f.metadata["check"]))

    walk(schema.Config, "")
    return found


FIELDS = _scalar_float_fields()


def test_the_walk_finds_the_bounded_keys():
    keys = dict(FIELDS)
    assert keys["body.mass"] == "positive" and keys["drag.linear"] == "nonnegative"
    assert len(FIELDS) > 30


@pytest.mark.parametrize(("key", "check"), FIELDS)
def test_printed_bound_is_enforced(key: str, check: str) -> None:
    # the page prints "> 0" or "≥ 0" for these keys: the loader refuses just outside that
    bad = "0.0" if check == "positive" else "-1.0"
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(overrides=[f"{key}={bad}"])
    assert f"| `{key.rsplit('.', 1)[-1]}` |" in config_docs.render()
