"""Helpers of the hardening and fuzz suites: the CLI in-process and in a subprocess, checks that a
failure is one line with no traceback and leaves nothing behind, and campaigns whose chunks are
made without simulating (so damaging them costs no compile)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from aeromanip.campaign.engine import STATUS_OK, ChunkResult, column_kinds
from aeromanip.campaign.sampling import all_draws, run_seeds
from aeromanip.cli.main import main

SRC = str(Path(__file__).resolve().parents[1] / "src")


def cli(*args: str, timeout: float = 120, env: dict | None = None,
        cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m aeromanip ARGS`` as a user runs it (this tree's sources first on the path)."""
    e = dict(os.environ if env is None else env)
    e["PYTHONPATH"] = SRC + os.pathsep + e.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "aeromanip", *args], capture_output=True, text=True,
                          timeout=timeout, env=e, cwd=cwd)


def snapshot(*folders: Path) -> set[str]:
    """Every path under ``folders`` (what an error must leave as it was)."""
    out: set[str] = set()
    for f in folders:
        if f.exists():
            out |= {str(p) for p in f.rglob("*")}
    return out


def assert_one_line_error(capsys, argv: list[str], needle: str | None = None, rc: int = 2) -> str:
    """``main(argv)`` (in this process: any exception other than the library's one-line errors
    propagates and fails the test, i.e. it would have been a traceback) returns ``rc`` and writes
    exactly one non-empty line naming the error (and ``needle``) on stderr, nothing on stdout."""
    capsys.readouterr()
    try:
        got = main(argv)
    except SystemExit as exc:  # argparse's usage errors (one line too: cli.main._Parser)
        got = exc.code
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert got == rc, f"{argv[:3]}: exit {got}, stderr {err[-500:]!r}"
    assert out == "", out[-300:]
    assert len(lines) == 1, err[-1000:]
    assert "error" in lines[0] and "Traceback" not in err
    if needle is not None:
        assert needle in lines[0], lines[0]
    return lines[0]


def fake_chunk(spec, chunk) -> ChunkResult:
    """A chunk's rows as run_chunk would give their shape (the spec's run ids, seeds and draws;
    made-up metrics), without simulating."""
    kinds = column_kinds(spec)
    n = chunk.n_runs
    draws = all_draws(spec)
    cols: dict[str, np.ndarray] = {}
    for k, kind in kinds.items():
        if k == "run":
            cols[k] = np.arange(chunk.start, chunk.stop, dtype=np.int64)
        elif k == "controller":
            cols[k] = np.array([chunk.controller] * n, dtype=object)
        elif k == "seed":
            cols[k] = run_seeds(spec.seed, spec.runs)[chunk.start : chunk.stop].astype(np.int64)
        elif k in draws:
            cols[k] = draws[k][chunk.start : chunk.stop]
        elif k == "status":
            cols[k] = np.array([STATUS_OK] * n, dtype=object)
        elif k == "reason":
            cols[k] = np.array([""] * n, dtype=object)
        elif kind == "bool":
            cols[k] = (np.arange(chunk.start, chunk.stop) % 2 == 0)
        elif kind == "float":
            cols[k] = 0.01 * (1.0 + np.arange(chunk.start, chunk.stop)) * (1 + spec.controllers.index(chunk.controller))
        elif kind == "int":
            cols[k] = np.zeros(n, dtype=np.int64)
        else:
            cols[k] = np.array([""] * n, dtype=object)
    return ChunkResult(chunk, cols)


SPEC = """name = "fuzz"
scenario = "short.toml"
controllers = ["backstepping", "pd"]
runs = 6
seed = 3
chunk_size = 2

[output]
format = "csv"

[[vary]]
field = "load.mass"
dist = "uniform"
low = 0.1
high = 0.3
"""

SHORT = """name = "short"
description = "a short hover for the hardening tests"
duration = 0.2
config = ["initial.position=[0.0, 0.0, 1.0]"]

[reference]
times = [0.0]
position = [[0.0, 0.0, 1.0]]
yaw_deg = [0.0]

[arm]

[object]
enabled = false
position = [0.0, 0.0, 0.0]
grasp_tolerance = 0.03
grasp_window = 0.5
"""


def write_spec(folder: Path, spec_text: str = SPEC) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "short.toml").write_text(SHORT, encoding="utf-8")
    p = folder / "spec.toml"
    p.write_text(spec_text, encoding="utf-8")
    return p


def fake_campaign(folder: Path, spec_path: Path, complete: bool = True):
    """A campaign folder made by the store with chunks from :func:`fake_chunk` (all, or half)."""
    from aeromanip.campaign.spec import load_spec
    from aeromanip.campaign.store import create

    spec = load_spec(spec_path)
    camp = create(folder, spec)
    chunks = spec.chunks()
    for c in chunks if complete else chunks[: len(chunks) // 2]:
        camp.write_chunk(fake_chunk(spec, c))
    return camp
