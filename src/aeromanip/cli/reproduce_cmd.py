"""``aeromanip reproduce``, ``aeromanip plot`` and ``aeromanip animate``."""

from __future__ import annotations

import argparse
import contextlib
import stat
import sys
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path

from aeromanip.cli import add_vehicle_argument, seed_type
from aeromanip.errors import AeromanipError, ResultsError
from aeromanip.io.results import MARKER, read_run_meta
from aeromanip.safeio import path_stat, show_path


def register(sub: argparse._SubParsersAction, add_config: Callable[[argparse.ArgumentParser], None]) -> None:
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's simulations: figures, animation, metrics",
        description="Run the paper's simulations (arm-sweep and grab, PD and backstepping) and write the "
        "runs, Figs. 4-7, an animation, metrics.json and a summary table into one folder.",
        epilog="examples:\n  aeromanip reproduce\n  aeromanip reproduce --out results-seed3 --seed 3\n"
        "  aeromanip reproduce --set arm.pivot=[0,0,-0.08] --out results-pivot\n"
        "  aeromanip reproduce --plant full --out results-full\n"
        "  aeromanip reproduce --vehicle hexa-tilted --out results-tilted",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    p.add_argument("--seed", type=seed_type, default=None, help="seed of sensor noise and gusts")
    p.add_argument("--plant", default="paper", help="paper (Eq. 5-6, default), full (exact multibody) or mujoco")
    p.add_argument("--no-animation", action="store_true", help="skip the animation")
    add_vehicle_argument(p)
    add_config(p)
    p.set_defaults(run=run_reproduce)

    p = sub.add_parser(
        "plot",
        help="redraw the figures of a result folder",
        description="Redraw the figures from the files of a reproduce folder or of one run folder.",
        epilog="examples:\n  aeromanip plot results\n  aeromanip plot results/runs/grab-pd",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("result", type=Path, help="a reproduce folder or a run folder")
    p.set_defaults(run=run_plot)

    p = sub.add_parser(
        "animate",
        help="redraw the animation of a result folder",
        description="Draw the animation (GIF; MP4 when ffmpeg exists) from a reproduce folder or a run folder.",
        epilog="examples:\n  aeromanip animate results\n  aeromanip animate results/runs/grab-backstepping\n"
        "  aeromanip animate results --renderer mujoco",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("result", type=Path, help="a reproduce folder or a run folder")
    p.add_argument(
        "--renderer",
        choices=("matplotlib", "mujoco"),
        default="matplotlib",
        help="matplotlib side view (default) or MuJoCo's offscreen 3-D renderer (falls back to matplotlib)",
    )
    p.set_defaults(run=run_animate)


def run_reproduce(args: argparse.Namespace) -> int:
    from aeromanip.reproduce import reproduce, summary_table  # matplotlib: only for the commands that draw

    metrics = reproduce(
        args.out, args.config, args.overrides, args.seed, not args.no_animation, plant=args.plant, vehicle=args.vehicle
    )
    print(summary_table(metrics), end="")
    return 0


def _single(folder: Path) -> tuple[dict, dict]:
    meta = read_run_meta(folder)
    scenario, controller = meta["scenario"], meta["controller"]
    from aeromanip.viz.figures import load_run  # the time series and the scenario, for the event marks

    return {"scenario": scenario, "controller": controller}, {controller: load_run(folder)}


def _check(folder: Path) -> None:
    st = path_stat(folder, "result", ResultsError)
    if st is None or not stat.S_ISDIR(st.st_mode):
        raise ResultsError(f"result '{show_path(folder)}': {'not found' if st is None else 'is not a folder'}")
    if path_stat(folder / MARKER, "result", ResultsError) is None:
        raise ResultsError(f"result '{show_path(folder)}': not an aeromanip result folder (no {MARKER})")


@contextlib.contextmanager
def _drawing(folder: Path) -> Iterator[None]:
    """Drawing from files that passed :func:`aeromanip.io.results.load_timeseries`'s checks can
    still meet data no run writes (a dataset of the wrong width, an edited configuration); that
    is a damaged result folder, named in one line, not a traceback from deep inside matplotlib.
    Whatever the failed drawing wrote (a first figure, an empty figures/ folder) is removed."""
    made = [folder / "figures", folder / "animation"]
    before = {str(p) for d in made if d.is_dir() for p in [d, *d.rglob("*")]}
    try:
        yield
    except BaseException:
        new = [p for d in made if d.is_dir() for p in [d, *d.rglob("*")] if str(p) not in before]
        for p in sorted(new, key=lambda q: len(q.parts), reverse=True):  # files before their folders
            with contextlib.suppress(OSError):
                p.rmdir() if p.is_dir() else p.unlink()
        raise


@contextlib.contextmanager
def _one_line(folder: Path) -> Iterator[None]:
    try:
        yield
    except ResultsError:
        raise
    except AeromanipError as exc:  # the run's stored configuration does not load: name the folder
        raise ResultsError(f"result '{show_path(folder)}': its configuration does not load: {exc}") from None
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        raise ResultsError(f"result '{show_path(folder)}': its files do not hold a run aeromanip can draw "
                           f"({type(exc).__name__}: {str(exc)[:120]})") from None


def run_plot(args: argparse.Namespace) -> int:
    from aeromanip.reproduce import draw_collection
    from aeromanip.viz.figures import scenario_figures

    _check(args.result)
    with _drawing(args.result), _one_line(args.result):
        if (args.result / "runs").is_dir():
            paths = draw_collection(args.result, with_animation=False)
            if not paths:
                raise ResultsError(f"result '{show_path(args.result)}': runs/ holds no run folders")
        else:
            meta, runs = _single(args.result)
            paths = scenario_figures(meta["scenario"], runs, args.result / "figures")
    for p in paths:
        print(p)
    return 0


def run_animate(args: argparse.Namespace) -> int:
    from aeromanip.reproduce import load_collection
    from aeromanip.viz.animate import animate

    _check(args.result)
    with _drawing(args.result), _one_line(args.result):
        if (args.result / "runs").is_dir():
            coll = load_collection(args.result)
            if not coll:
                raise ResultsError(f"result '{show_path(args.result)}': runs/ holds no run folders")
            name = "grab" if "grab" in coll else next(iter(coll))
            runs = coll[name]
        else:
            meta, runs = _single(args.result)
            name = meta["scenario"]
        cfg_doc = tomllib.loads(next(iter(runs.values()))["attrs"]["config_toml"])  # checked on load
        out = args.result / "animation" / name
        if args.renderer == "mujoco":
            from aeromanip.viz.mujoco_render import RenderingUnavailableError, render

            try:
                paths = render(runs, cfg_doc, out.with_name(f"{name}-mujoco"))
            except RenderingUnavailableError as exc:
                sys.stderr.write(f"aeromanip animate: MuJoCo rendering unavailable here: {exc}; "
                                 "writing the matplotlib animation instead\n")
                paths = animate(runs, cfg_doc, out)
        else:
            paths = animate(runs, cfg_doc, out)
    for p in paths:
        print(p)
    return 0
