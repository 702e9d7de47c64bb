"""``aeromanip reproduce``: the paper's simulations (Section V) with both controllers.

Runs ``arm-sweep`` and ``grab`` with ``pd`` and ``backstepping``, and writes into one folder::

    runs/<scenario>-<controller>/   a result folder per run (io/results.py)
    figures/                        Figs. 4-7 and rotor / joint plots, PNG and SVG
    animation/grab.gif              vehicle, arm and object, side by side (MP4 too with ffmpeg)
    metrics.json                    {scenario: {controller: metrics}}
    summary.md                      the metrics table against the paper's numbers
    meta.json                       version, seed, command line

The whole folder is written under a temporary name and renamed into place at the end.
"""

from __future__ import annotations

import json
import sys
import time
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path

from aeromanip import __version__
from aeromanip.config.loader import ConfigError
from aeromanip.io.results import MARKER, atomic_folder, read_run_meta, write_run_files
from aeromanip.runner import resolve, run_scenario
from aeromanip.scenarios.loader import plan
from aeromanip.sim.plants import PLANT_NAMES
from aeromanip.vehicle.catalog import choose_vehicle
from aeromanip.viz.animate import animate
from aeromanip.viz.figures import load_run, scenario_figures

SCENARIOS = ("arm-sweep", "grab")
CONTROLLERS = ("pd", "backstepping")
PAPER = {("grab", "backstepping"): "about 1 cm, grasps", ("grab", "pd"): "about 18 cm, misses"}


def _to_stderr(line: str) -> None:
    sys.stderr.write(line + "\n")


def _cm(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.2f}"


def summary_table(metrics: dict) -> str:
    """Markdown table of the runs' metrics with the paper's end-effector result beside them."""
    head = (
        "| scenario | controller | end-effector error [cm] | grasped | max tilt [deg] | RMS / max position error [cm] "
        "| max rotor thrust [N] | saturated | diverged | paper |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for sc, per in metrics.items():
        for c, m in per.items():
            diverged = f"at {m['diverged_at_s']:.2f} s: {m['diverged_reason']}" if m["diverged"] else "no"
            cells = [
                sc,
                c,
                _cm(m["ee_error_m"]),
                "yes" if m["grasped"] else "no",
                f"{m['max_tilt_deg']:.2f}",
                f"{_cm(m['rms_position_error_m'])} / {_cm(m['max_position_error_m'])}",
                f"{m['max_rotor_thrust_n']:.2f}",
                f"{100 * m['saturated_fraction']:.1f} %",
                diverged,
                PAPER.get((sc, c), "-"),
            ]
            rows.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def load_collection(folder: Path) -> dict[str, dict[str, dict]]:
    """{scenario: {controller: time series}} of the run folders under ``folder/runs``."""
    runs_dir = Path(folder) / "runs"
    if not runs_dir.is_dir():
        raise ConfigError(f"result '{folder}': no runs/ folder (not an aeromanip reproduce result)")
    out: dict[str, dict[str, dict]] = {}
    for d in sorted(runs_dir.iterdir()):
        if (d / MARKER).exists():
            meta = read_run_meta(d)  # checked: the scenario names files
            out.setdefault(meta["scenario"], {})[meta["controller"]] = load_run(d)
    return out


def draw_collection(folder: Path, with_animation: bool = True) -> list[Path]:
    """Figures (and the grab animation) of a reproduce folder, from its files."""
    folder = Path(folder)
    coll = load_collection(folder)
    paths: list[Path] = []
    for sc, runs in coll.items():
        paths += scenario_figures(sc, runs, folder / "figures")
    if with_animation and "grab" in coll:
        cfg_doc = tomllib.loads(next(iter(coll["grab"].values()))["attrs"]["config_toml"])
        paths += animate(coll["grab"], cfg_doc, folder / "animation" / "grab")
    return paths


def reproduce(
    out: Path,
    config: str | None = None,
    overrides: Sequence[str] = (),
    seed: int | None = None,
    with_animation: bool = True,
    progress: Callable[[str], None] = _to_stderr,
    plant: str = "paper",
    vehicle: str | None = None,
) -> dict:
    """Run the paper's simulations on ``plant`` with ``vehicle`` (None: the paper's) and write
    everything into ``out``; returns the metrics."""
    t_start = time.perf_counter()
    choice = choose_vehicle(vehicle)
    for sc in SCENARIOS:  # every input error before any work or output (a reach the arm cannot hold too)
        plan(*resolve(sc, config, overrides, vehicle))
    if plant not in PLANT_NAMES:
        raise ConfigError(f"plant '{plant}': unknown (known: {', '.join(PLANT_NAMES)})")
    metrics: dict[str, dict[str, dict]] = {}
    total = len(SCENARIOS) * len(CONTROLLERS)
    with atomic_folder(Path(out)) as tmp:
        i = 0
        for sc in SCENARIOS:
            for c in CONTROLLERS:
                i += 1
                t0 = time.perf_counter()
                progress(f"[{i}/{total}] {sc} with {c} ...")
                r = run_scenario(sc, c, config, overrides, seed, plant=plant, vehicle=vehicle)
                run_dir = tmp / "runs" / f"{sc}-{c}"
                run_dir.mkdir(parents=True)
                write_run_files(r, run_dir)
                metrics.setdefault(sc, {})[c] = r.metrics
                progress(f"      done in {time.perf_counter() - t0:.2f} s")
        progress("drawing figures" + (" and the animation ..." if with_animation else " ..."))
        t0 = time.perf_counter()
        draw_collection(tmp, with_animation)
        progress(f"      done in {time.perf_counter() - t0:.2f} s")
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        table = summary_table(metrics)
        (tmp / "summary.md").write_text("# aeromanip reproduce\n\n" + table, encoding="utf-8")
        meta = {"version": __version__, "seed": seed, "plant": plant, "command": " ".join(sys.argv), "config": config,
                "overrides": list(overrides), "vehicle": choice.as_json()}
        (tmp / MARKER).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    progress(f"wrote {out} in {time.perf_counter() - t_start:.1f} s")
    return metrics
