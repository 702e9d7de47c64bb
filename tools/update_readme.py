"""Regenerate the result tables in README.md from real runs, so that none of its numbers go stale.

Each generated block in README.md sits between two markers::

    <!-- generated: NAME -->
    ...
    <!-- end generated: NAME -->

and :data:`GENERATORS` says which command produces it. ``python tools/update_readme.py`` reruns
every generator and rewrites the blocks in place; ``--only NAME`` reruns some; ``--check`` rewrites
nothing and exits 1 when a block differs from what its command prints now (the blocks are
deterministic: fixed seeds, and the campaign's draws come from its spec's seed). The performance
table is not generated here: timings depend on the machine and its load, so it names the
benchmark and the load of the run that gave each number.

Takes a few minutes (the reproduction, every vehicle's grab, the full-plant study, the example
campaign with its 500 runs per controller, the attribution runs, the adaptive law's unknown loads).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"


def _run(cmd: list[str]) -> str:
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"update_readme: {' '.join(cmd)} failed (exit {proc.returncode}): {proc.stderr.strip()[-500:]}")
    return proc.stdout


def _tables(text: str) -> list[str]:
    """The Markdown tables in ``text``, each as one string of its ``|`` lines."""
    tables, cur = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            tables.append("\n".join(cur))
            cur = []
    if cur:
        tables.append("\n".join(cur))
    return tables


def _aeromanip() -> list[str]:
    return [sys.executable, "-m", "aeromanip"]


def reproduce() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        _run([*_aeromanip(), "reproduce", "--out", f"{tmp}/results"])
        return _tables((Path(tmp) / "results" / "summary.md").read_text(encoding="utf-8"))[0]


def vehicles() -> str:
    return _tables(_run([sys.executable, "examples/vehicles_grab.py"]))[0]


def full_plant() -> str:
    out = _run([sys.executable, "examples/full_plant_study.py"])
    return "\n\n".join(_tables(out))


def _attribution(*args: str) -> Callable[[], str]:
    return lambda: _tables(_run([sys.executable, "-m", "aeromanip.attribution", *args]))[0]


def campaign() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        out = f"{tmp}/grab"
        _run([*_aeromanip(), "campaign", "run", "examples/campaigns/grab-robustness.toml", "--out", out])
        # the report's success table and paired lines (examples/campaign_readme_table.py)
        code = ("import sys; sys.path.insert(0, 'examples'); from campaign_readme_table import table; "
                "print(table(sys.argv[1]))")
        return _run([sys.executable, "-c", code, out])


GENERATORS: dict[str, Callable[[], str]] = {
    "reproduce": reproduce,
    "vehicles": vehicles,
    "full-plant": full_plant,
    "attribution": _attribution(),
    "attribution-place": _attribution("--scenario", "pick-and-place"),
    "attribution-place-hidden": _attribution("--scenario", "pick-and-place", "--set", "control.knows_load=false"),
    "campaign": campaign,
    "adaptive-load": lambda: _tables(_run([sys.executable, "examples/adaptive_unknown_load.py"]))[0],
    "adaptive-ablation": lambda: _tables(_run([sys.executable, "examples/adaptive_unknown_load.py", "--ablation"]))[0],
}


def _block(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- generated: {re.escape(name)} -->\n)(.*?)(\n<!-- end generated: {re.escape(name)} -->)", re.S
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", choices=sorted(GENERATORS), help="regenerate only these blocks")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block is stale")
    args = ap.parse_args(argv)
    text = README.read_text(encoding="utf-8")
    stale = []
    for name in args.only or list(GENERATORS):
        pattern = _block(name)
        if not pattern.search(text):
            sys.exit(f"update_readme: README.md has no block '<!-- generated: {name} -->'")
        new = GENERATORS[name]().strip()
        old = pattern.search(text).group(2).strip()
        if old != new:
            stale.append(name)
            text = pattern.sub(lambda m, new=new: m.group(1) + new + m.group(3), text)
        print(f"{name}: {'changed' if old != new else 'unchanged'}", flush=True)
    if args.check:
        return 1 if stale else 0
    README.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
