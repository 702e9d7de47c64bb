"""The simulation commands as a user runs them (``python -m aeromanip``): run, list, reproduce,
plot, animate, and their one-line errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from aeromanip.io.results import load_timeseries
from sim_helpers import cli, temp_leftovers

RUN_FILES = {"timeseries.h5", "config.toml", "scenario.toml", "scenario.json", "meta.json", "metrics.json"}
FIGS = ("fig4_inertia", "fig5_end_effector", "fig6_attitude", "fig7_position")


def assert_one_line_error(res, *needles: str) -> str:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert "error" in lines[0]
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


# ---------------------------------------------------------------- run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("cli-run") / "grab-bs"
    res = cli("run", "grab", "--controller", "backstepping", "--seed", "1", "--out", str(out))
    return out, res


def test_run_writes_a_result_and_prints_metrics(run_dir) -> None:
    out, res = run_dir
    assert res.returncode == 0, res.stderr
    assert {p.name for p in out.iterdir()} == RUN_FILES
    printed = json.loads(res.stdout)
    assert printed == json.loads((out / "metrics.json").read_text())
    assert printed["grasped"] is True and printed["ee_error_m"] < 0.01 and printed["diverged"] is False
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seed"] == 1 and meta["scenario"] == "grab" and meta["controller"] == "backstepping"
    assert "run grab" in meta["command"]
    assert res.stderr.count("\n") == 1 and "grab / backstepping: ok" in res.stderr
    ts = load_timeseries(out)
    assert ts["time"][-1] == pytest.approx(20.0) and ts["position"][-1] == pytest.approx([0, 0, 1], abs=0.01)
    assert temp_leftovers(out.parent) == []


def test_run_user_scenario_file_and_set(tmp_path: Path) -> None:
    from importlib import resources

    text = resources.files("aeromanip.data.scenarios").joinpath("hover.toml").read_text()
    sc = tmp_path / "my-hover.toml"
    sc.write_text(text.replace("duration = 10.0", "duration = 3.0"))
    out = tmp_path / "o"
    res = cli("run", str(sc), "--controller", "pd", "--set", "wind.mean=[1.0,0.0,0.0]", "--out", str(out))
    assert res.returncode == 0, res.stderr
    ts = load_timeseries(out)
    assert ts["time"][-1] == pytest.approx(3.0)
    assert np.all(ts["wind"] == [1.0, 0.0, 0.0])


def test_run_diverged_exits_1_and_still_writes(tmp_path: Path) -> None:
    out = tmp_path / "div"
    res = cli("run", "grab", "--controller", "pd", "--set", "simulation.tilt_limit_deg=0.05", "--out", str(out))
    assert res.returncode == 1
    assert "DIVERGED at" in res.stderr and "tilt exceeded" in res.stderr
    m = json.loads(res.stdout)
    assert m["diverged"] is True and m["diverged_reason"].startswith("tilt")
    assert {p.name for p in out.iterdir()} == RUN_FILES


def test_list() -> None:
    res = cli("list")
    assert res.returncode == 0 and res.stderr == ""
    words = {line.split()[0] for line in res.stdout.splitlines() if line.startswith("  ")}
    assert {"grab", "arm-sweep", "hover", "backstepping", "pd", "paper"} <= words
    for head in ("scenarios:", "controllers:", "plants:"):
        assert head in res.stdout


# ---------------------------------------------------------------- reproduce, plot, animate


@pytest.fixture(scope="module")
def repro(tmp_path_factory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("cli-repro") / "results"
    res = cli("reproduce", "--out", str(out), "--no-animation")
    return out, res


def test_reproduce_writes_everything(repro) -> None:
    out, res = repro
    assert res.returncode == 0, res.stderr
    runs = {p.name for p in (out / "runs").iterdir()}
    assert runs == {"arm-sweep-pd", "arm-sweep-backstepping", "grab-pd", "grab-backstepping"}
    for r in runs:
        assert {p.name for p in (out / "runs" / r).iterdir()} == RUN_FILES
    for f in FIGS:
        for ext in ("png", "svg"):
            p = out / "figures" / f"{f}.{ext}"
            assert p.is_file() and p.stat().st_size > 1000, p
    with Image.open(out / "figures" / "fig5_end_effector.png") as im:
        assert im.width > 300 and im.height > 200
    assert (out / "figures" / "fig4_inertia.svg").read_text().lstrip().startswith("<?xml")
    assert not (out / "animation").exists()  # --no-animation
    assert temp_leftovers(out.parent) == []


def test_reproduce_metrics_and_table(repro) -> None:
    out, res = repro
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"arm-sweep", "grab"}
    for sc in metrics:
        assert set(metrics[sc]) == {"pd", "backstepping"}
    for sc, c in (("grab", "pd"), ("grab", "backstepping")):
        run_m = json.loads((out / "runs" / f"{sc}-{c}" / "metrics.json").read_text())
        assert metrics[sc][c] == run_m
    g = metrics["grab"]
    assert g["backstepping"]["grasped"] and g["backstepping"]["ee_error_m"] < 0.01
    assert not g["pd"]["grasped"] and g["pd"]["ee_error_m"] > 0.045
    summary = (out / "summary.md").read_text()
    table = res.stdout
    assert table.strip() and table.strip() in summary
    rows = [line for line in table.splitlines() if line.startswith("| grab") or line.startswith("| arm-sweep")]
    assert len(rows) == 4
    bs_row = next(r for r in rows if r.startswith("| grab | backstepping"))
    cells = [c.strip() for c in bs_row.strip("|").split("|")]
    assert float(cells[2]) == pytest.approx(100 * g["backstepping"]["ee_error_m"], abs=0.01)
    assert cells[3] == "yes" and "about 1 cm" in cells[-1]
    meta = json.loads((out / "meta.json").read_text())
    assert "version" in meta and "seed" in meta


def test_plot_redraws_the_figures(repro, tmp_path: Path) -> None:
    src, _ = repro
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    shutil.rmtree(out / "figures")
    res = cli("plot", str(out))
    assert res.returncode == 0, res.stderr
    printed = {Path(p).name for p in res.stdout.split()}
    for f in FIGS:
        for ext in ("png", "svg"):
            assert f"{f}.{ext}" in printed
            assert (out / "figures" / f"{f}.{ext}").stat().st_size > 1000
    # the same data gives the same picture (pixels; SVG ids are salted at random by matplotlib)
    for f in FIGS:
        with Image.open(out / "figures" / f"{f}.png") as a, Image.open(src / "figures" / f"{f}.png") as b:
            assert np.array_equal(np.asarray(a), np.asarray(b)), f


def test_plot_single_run_folder(run_dir) -> None:
    out, _ = run_dir
    res = cli("plot", str(out))
    assert res.returncode == 0, res.stderr
    for f in ("fig5_end_effector", "fig6_attitude", "fig7_position"):
        assert (out / "figures" / f"{f}.png").is_file()
    assert not (out / "figures" / "fig4_inertia.png").exists()  # Fig. 4 belongs to the arm sweep


def test_animate_writes_a_multi_frame_gif(repro, tmp_path: Path) -> None:
    src, _ = repro
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    res = cli("animate", str(out))
    assert res.returncode == 0, res.stderr
    gif = out / "animation" / "grab.gif"
    assert str(gif) in res.stdout
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames > 50  # 20 s at 2x speed, 10 fps: 100 frames
        assert im.width > 400  # PD and backstepping side by side
        im.seek(0)
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB")).copy()
    assert not np.array_equal(first, last)  # it moves


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "args, needles",
    [
        (["run", "nosuch", "--controller", "pd"], ["scenario 'nosuch'", "unknown"]),
        (["run", "grab", "--controller", "lqr"], ["controller 'lqr'", "unknown"]),
        (["run", "grab", "--controller", "pd", "--set", "body.mass=-1"], ["body.mass", "> 0"]),
        (["run", "grab", "--controller", "pd", "--set", "nosuchkey"], ["override 'nosuchkey'"]),
        (["run", "grab", "--controller", "pd", "--set", "body.colour=3"], ["body.colour", "unknown key"]),
        (["run", "grab", "--controller", "pd", "--seed", "x"], ["--seed"]),
        (["run", "grab", "--set", "control.controller=lqr"], ["control.controller", "must be one of"]),
        (["reproduce", "--no-animation", "--set", "body.mass=-1"], ["body.mass", "> 0"]),
        (["reproduce", "--no-animation", "--set", "control.position_rate=7"], ["control.position_rate"]),
    ],
    ids=[
        "unknown-scenario",
        "unknown-controller",
        "bad-value",
        "no-equals",
        "unknown-key",
        "bad-seed",
        "bad-config-controller",
        "reproduce-bad-value",
        "reproduce-bad-rate",
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path: Path, args, needles) -> None:
    out = tmp_path / "out"
    res = cli(*args, "--out", str(out))
    assert_one_line_error(res, *needles)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_unwritable_out_under_a_file(tmp_path: Path, command: str) -> None:
    f = tmp_path / "regular-file"
    f.write_text("x")
    extra = ["grab", "--controller", "pd"] if command == "run" else ["--no-animation"]
    res = cli(command, *extra, "--out", str(f / "sub"))
    assert_one_line_error(res, str(f / "sub"))
    assert [p.name for p in tmp_path.iterdir()] == ["regular-file"] and f.read_text() == "x"


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_unwritable_out_in_proc(command: str) -> None:
    extra = ["grab", "--controller", "pd"] if command == "run" else ["--no-animation"]
    res = cli(command, *extra, "--out", "/proc/forbidden")
    assert_one_line_error(res, "/proc/forbidden")
    assert not Path("/proc/forbidden").exists()


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_out_that_is_a_non_result_folder_is_refused(tmp_path: Path, command: str) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    extra = ["grab", "--controller", "pd"] if command == "run" else ["--no-animation"]
    res = cli(command, *extra, "--out", str(out))
    assert_one_line_error(res, "not an aeromanip result folder")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert temp_leftovers(tmp_path) == []


def _non_results(tmp_path: Path) -> dict[str, Path]:
    empty = tmp_path / "empty"
    empty.mkdir()
    other = tmp_path / "other"
    other.mkdir()
    (other / "data.csv").write_text("1,2\n")
    foreign = tmp_path / "foreign"  # another tool's folder that happens to hold a meta.json
    foreign.mkdir()
    (foreign / "meta.json").write_text('{"name": "camera calibration"}\n')
    afile = tmp_path / "a-file.txt"
    afile.write_text("x")
    return {"missing": tmp_path / "missing", "empty": empty, "other": other, "foreign": foreign, "file": afile}


@pytest.mark.parametrize("command", ["plot", "animate"])
@pytest.mark.parametrize("kind", ["missing", "empty", "other", "foreign", "file"])
def test_plot_and_animate_refuse_non_results(tmp_path: Path, command: str, kind: str) -> None:
    target = _non_results(tmp_path)[kind]
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    res = cli(command, str(target))
    assert_one_line_error(res, str(target))
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before  # no figures/ or animation/ left


def test_animate_reproduce_folder_without_runs(tmp_path: Path) -> None:
    """A reproduce folder whose runs/ is empty (e.g. emptied by hand): one line, not a traceback."""
    d = tmp_path / "res"
    (d / "runs").mkdir(parents=True)
    (d / "meta.json").write_text('{"version": "0.1.0", "seed": null}\n')
    res = cli("animate", str(d))
    assert_one_line_error(res, str(d))


# ---------------------------------------------------------------- help


@pytest.mark.parametrize("command", ["reproduce", "run", "plot", "animate", "list", "inspect"])
def test_help_shows_an_example(command: str) -> None:
    res = cli(command, "--help")
    assert res.returncode == 0 and res.stderr == ""
    assert "example" in res.stdout
    assert f"aeromanip {command}" in res.stdout.split("example", 1)[1]


def test_top_level_help_lists_the_commands() -> None:
    res = cli("--help")
    assert res.returncode == 0
    for c in ("reproduce", "run", "plot", "animate", "list", "inspect"):
        assert c in res.stdout
