"""MkDocs hook: pages that are generated when the site is built, so they cannot go stale.

A page holds a marker and the hook puts the generated text in its place:

    <!-- aeromanip:cli -->        every command's --help, from the parser the CLI runs
    <!-- aeromanip:datasets -->   the datasets of a run's timeseries.h5, from the log-row layout
"""

from __future__ import annotations

import argparse
import os

from aeromanip.cli.main import build_parser
from aeromanip.sim.layout import LOG_ROW


def _commands(parser: argparse.ArgumentParser, prefix: str) -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(prefix, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _commands(sub, f"{prefix} {name}")
    return out


def cli_markdown() -> str:
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal width: fix it for the page
    parts = []
    for name, parser in _commands(build_parser(), "aeromanip"):
        level = "##" if name.count(" ") <= 1 else "###"
        parts += [f"{level} `{name}`", "", "```text", parser.format_help().rstrip(), "```", ""]
    return "\n".join(parts)


def datasets_markdown() -> str:
    rows = ["| dataset | unit | meaning |", "|---|---|---|"]
    for f in LOG_ROW:
        fields = [g for g in f.layout if g.dataset] if f.layout is not None else ([f] if f.dataset else [])
        rows += [f"| `{g.dataset}` | {g.unit} | {g.doc} |" for g in fields]
    return "\n".join(rows)


def on_page_markdown(markdown: str, **kwargs) -> str:
    if "<!-- aeromanip:cli -->" in markdown:
        markdown = markdown.replace("<!-- aeromanip:cli -->", cli_markdown())
    if "<!-- aeromanip:datasets -->" in markdown:
        markdown = markdown.replace("<!-- aeromanip:datasets -->", datasets_markdown())
    return markdown
