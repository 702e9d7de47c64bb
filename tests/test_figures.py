"""The figures show what the claim rests on: drawn from synthetic runs (no simulation), so that
each assertion is about the drawing."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from aeromanip.viz import figures as F

T = np.arange(0.0, 20.0, 0.01)
OBJ = np.array([0.0, -0.4, 0.9])
GRAB = {
    "name": "grab",
    "arm": {"times": [0.0], "theta_deg": [[-80.0, 164.0]], "reach_start": 9.0, "reach_duration": 3.0},
    "object": {"enabled": True, "position": OBJ.tolist(), "grasp_tolerance": 0.03, "grasp_window": 1.0},
}
SWEEP = {"name": "arm-sweep", "arm": {"times": [0.0, 2.0, 8.0], "theta_deg": [[0, 0], [0, 0], [-90, 0]]},
         "object": {"enabled": False, "position": [0, 0, 0], "grasp_tolerance": 0.03, "grasp_window": 0.0}}


def _run(miss: float, grasp_at: float | None, scenario: dict, n_rotors: int = 6) -> dict:
    """A run whose end effector arrives at the reach's end ``miss`` metres beside the object
    and then drifts onto it (as the PD's does), grasping at ``grasp_at`` if given."""
    n = len(T)
    s = np.clip((T - 9.0) / 3.0, 0.0, 1.0)
    offset = np.where(T < 12.0, miss, miss * np.exp(-(T - 12.0)))  # settles onto the object later
    ee = np.column_stack([np.zeros(n), OBJ[1] + offset + 0.5 * (1 - s), OBJ[2] + 0.3 * (1 - s)])
    grasped = (T >= grasp_at).astype(np.int8) if grasp_at is not None else np.zeros(n, np.int8)
    theta = np.column_stack([np.radians(-90.0 * np.clip((T - 2) / 6, 0, 1)), np.zeros(n)])
    J = np.zeros((n, 3, 3))
    J[:, 0, 0], J[:, 1, 1], J[:, 2, 2] = 0.2, 0.2 + 0.1 * np.sin(-theta[:, 0]), 0.4
    ref = np.column_stack([np.zeros(n), np.zeros(n), np.minimum(1.0, 0.25 + T / 4)])
    thrust = np.tile(np.linspace(5.5, 6.5, n_rotors), (n, 1))
    thrust[:, 3] = thrust[:, 0]  # a symmetric pair: equal thrusts, as on the hexacopter
    return {
        "time": T, "end_effector": ee, "grasped": grasped, "theta": theta, "J_tot": J,
        "euler": np.zeros((n, 3)), "position": ref + 0.01, "position_reference": ref,
        "rotor_thrust": thrust, "joint_torque": np.zeros((n, 2)),
        "attrs": {"scenario": scenario["name"],
                  **({"object_position_m": OBJ.tolist()} if scenario["object"]["enabled"] else {})},
        "scenario": scenario,
    }


@pytest.fixture(scope="module")
def grab() -> dict:
    return {"pd": _run(0.09, None, GRAB), "backstepping": _run(0.0005, 12.0, GRAB)}


def test_events_come_from_the_scenario_and_the_grasp_flag(grab) -> None:
    ev = F.events(grab["backstepping"])
    assert ev == {"reach_start": 9.0, "reach_end": 12.0, "window_end": 13.0, "grasp": 12.0}
    assert "grasp" not in F.events(grab["pd"])
    sweep = F.events(_run(0.0, None, SWEEP))
    assert sweep == {"arm_start": 2.0, "arm_end": 8.0}
    assert F.events({"time": T}) == {}  # a run without its scenario: no marks, no error


def test_fig5_marks_the_miss_where_it_is_measured(grab) -> None:
    fig = F.fig5_end_effector(grab)
    assert isinstance(fig, Figure)
    pd_ax, bs_ax, err_ax = (next(a for a in fig.axes if a.get_title().startswith(p)) for p in ("(a)", "(b)", ""))
    labels = [t.get_text() for t in pd_ax.get_legend().get_texts()]
    # the PD's end effector at the end of the reach, 9 cm beside the object, though its path
    # later ends on it (drawn faded, after the grasp window)
    assert "reach ends: 9.0 cm from the object" in labels
    assert "after the grasp window" in labels and "grasp tolerance 3 cm" in labels
    assert any(t.startswith("grasp at 12.00 s") for t in (x.get_text() for x in bs_ax.get_legend().get_texts()))
    # the error panel: distance against time for both laws, the window, the tolerance
    assert err_ax.get_ylabel() == "end effector to object [cm]"
    err_labels = {t.get_text() for t in err_ax.get_legend().get_texts()}
    assert {"quaternion PD", "command-filtered backstepping", "grasp window", "grasp tolerance",
            "reach ends (error measured)", "grasp (command-filtered backstepping)"} <= err_labels
    assert "grasp (quaternion PD)" not in err_labels
    pd_line = next(ln for ln in err_ax.get_lines() if ln.get_label() == "quaternion PD")
    t, d = pd_line.get_data()
    assert d[np.searchsorted(t, 12.0)] == pytest.approx(9.0, abs=0.01)
    assert fig.get_suptitle().startswith("grab:")


def test_fig4_is_one_panel_against_the_arm_angle() -> None:
    runs = {"pd": _run(0.0, None, SWEEP), "backstepping": _run(0.0, None, SWEEP)}
    fig = F.fig4_inertia(runs)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    assert ax.get_xlabel().startswith("theta1 [deg]")
    x, _ = ax.get_lines()[0].get_data()
    assert x.min() == pytest.approx(-90.0) and x.max() == pytest.approx(0.0)
    assert fig.get_suptitle().startswith("arm-sweep:")


def test_fig7_shows_the_reference_and_the_error(grab) -> None:
    fig = F.fig7_position(grab)
    top = next(a for a in fig.axes if a.get_title().startswith("(a)"))
    refs = [ln for ln in top.get_lines() if ln.get_label().endswith("reference")]
    assert len(refs) == 3 and all(ln.get_linewidth() > 3 and ln.get_alpha() < 1 for ln in refs)
    # drawn beneath the position, which goes on top
    lines = top.get_lines()
    assert lines.index(refs[0]) < lines.index(next(ln for ln in lines if ln.get_label() == "x"))
    err = [a for a in fig.axes if a.get_ylabel() == "position error [cm]"]
    assert len(err) == 1
    _, e = err[0].get_lines()[2].get_data()
    assert np.allclose(e, 1.0)  # the synthetic run is 1 cm off on every axis
    vlines = [ln for ln in top.get_lines() if ln.get_linestyle() in ("--", "-.")]
    assert len(vlines) == 2  # reach start and end marked on the time plot


def test_rotor_traces_never_share_an_axes(grab) -> None:
    fig = F.fig_rotors(grab)
    data_axes = [a for a in fig.axes if any(ln.get_linewidth() == 1 and ln.get_xdata()[0] == 0.0
                                            for ln in a.get_lines())]
    assert len(data_axes) == 6 * 2
    for a in data_axes:  # one thrust trace per panel (plus event lines)
        assert sum(len(ln.get_xdata()) > 2 for ln in a.get_lines()) == 1


def test_scenario_figures_names_each_file(grab, tmp_path, monkeypatch) -> None:
    # which figures a scenario gets (writing them is covered by the reproduce tests in test_sim_cli)
    saved: list[str] = []
    monkeypatch.setattr(F, "save_figure", lambda fig, out, name: saved.append(name) or [tmp_path / name])
    F.scenario_figures("grab", grab, tmp_path)
    assert saved == ["fig5_end_effector", "fig6_attitude", "fig7_position", "grab_rotors", "grab_joints"]
    saved.clear()
    F.scenario_figures("arm-sweep", {"pd": _run(0.0, None, SWEEP)}, tmp_path)
    assert saved == ["fig4_inertia", "arm-sweep_attitude", "arm-sweep_rotors", "arm-sweep_joints"]


def test_save_figure_writes_png_and_svg(tmp_path) -> None:
    fig = Figure()
    fig.subplots().plot([0, 1], [0, 1])
    paths = F.save_figure(fig, tmp_path / "new", "x")
    assert [p.name for p in paths] == ["x.png", "x.svg"] and all(p.stat().st_size > 1000 for p in paths)
    assert "<dc:date>" not in paths[1].read_text()  # no date: the same data gives the same file


def test_importing_the_figures_picks_no_backend() -> None:
    code = ("import matplotlib; matplotlib.use('svg'); import sys; "
            "import aeromanip.viz.figures, aeromanip.viz.animate; "
            "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["svg", "False"]
