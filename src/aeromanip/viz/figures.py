"""The paper's figures, PD and backstepping side by side, from result files (matplotlib).

Each figure function takes loaded runs keyed by controller (``{"pd": ts, "backstepping": ts}``,
each ``ts`` from :func:`load_run` or ``io.results.load_timeseries``) and returns a
:class:`matplotlib.figure.Figure`; :func:`save_figure` writes it as PNG and SVG, and
:func:`scenario_figures` draws and saves every figure of a scenario. Panels are ordered as in the
paper: (a) PD, (b) backstepping.

The figures are built on :class:`~matplotlib.figure.Figure` directly, not through pyplot, so this
module picks no backend: saving works anywhere, and in a notebook a returned figure is shown by
the notebook's own backend. Time plots mark the scenario's events (reach start and end, the
grasp window and the grasp) when the run's ``scenario`` is known (``load_run`` reads it from the
run folder's ``scenario.json``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

ORDER = ("pd", "backstepping")
LABEL = {"pd": "quaternion PD", "backstepping": "command-filtered backstepping"}

Run = Mapping[str, Any]  # one run's time series (datasets, "attrs", optionally "scenario")
Runs = Mapping[str, Run]  # controller -> run


def load_run(folder: str | Path) -> dict[str, Any]:
    """A run folder's time series (``io.results.load_timeseries``) plus its ``scenario`` (the
    run's ``scenario.json`` as a dict, when the folder has one): what the figures need to mark
    the reach and the grasp window."""
    from aeromanip.io.results import load_timeseries

    ts = load_timeseries(Path(folder))
    sc = Path(folder) / "scenario.json"
    if sc.is_file():
        ts["scenario"] = json.loads(sc.read_text(encoding="utf-8"))
    return ts


def save_figure(fig: Figure, out: str | Path, name: str) -> list[Path]:
    """Write ``fig`` as ``out/name.png`` and ``out/name.svg`` (the SVG without a date, so that
    the same data gives the same file); returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        p = out / f"{name}.{ext}"
        fig.savefig(p, dpi=130, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None)
        paths.append(p)
    return paths


# ------------------------------------------------------------------ events and common layout


def _controllers(runs: Runs) -> list[str]:
    return [c for c in ORDER if c in runs] + [c for c in runs if c not in ORDER]


def _scenario_name(runs: Runs) -> str:
    for ts in runs.values():
        name = ts.get("attrs", {}).get("scenario")
        if name:
            return str(name)
        if ts.get("scenario"):
            return str(ts["scenario"].get("name", ""))
    return ""


def events(ts: Run) -> dict[str, float]:
    """The run's event times [s]: ``reach_start``, ``reach_end`` and ``window_end`` (the end of
    the grasp window) from its scenario when it has a reach, ``arm_start`` and ``arm_end`` (the
    first and last change of the arm's waypoints) when it has none, and ``grasp`` from the
    logged grasp flag."""
    out: dict[str, float] = {}
    sc = ts.get("scenario") or {}
    arm = sc.get("arm") or {}
    if arm.get("reach_start") is not None and arm.get("reach_duration") is not None:
        out["reach_start"] = float(arm["reach_start"])
        out["reach_end"] = out["reach_start"] + float(arm["reach_duration"])
        window = (sc.get("object") or {}).get("grasp_window")
        if window is not None:
            out["window_end"] = out["reach_end"] + float(window)
    elif arm.get("times") and arm.get("theta_deg"):
        times, wps = arm["times"], [np.asarray(w, dtype=float) for w in arm["theta_deg"]]
        moving = [i for i in range(1, len(times)) if not np.array_equal(wps[i], wps[i - 1])]
        if moving:
            out["arm_start"], out["arm_end"] = float(times[moving[0] - 1]), float(times[moving[-1]])
    if "grasped" in ts:
        g = np.flatnonzero(np.asarray(ts["grasped"]))
        if g.size:
            out["grasp"] = float(ts["time"][g[0]])
    return out


_EVENT_STYLE: dict[str, dict[str, Any]] = {
    "reach_start": dict(color="0.35", ls="--", lw=0.9, label="reach starts"),
    "reach_end": dict(color="0.2", ls="-.", lw=1.0, zorder=3, label="reach ends (error measured)"),
    "arm_start": dict(color="0.35", ls="--", lw=0.9, label="arm starts moving"),
    "arm_end": dict(color="0.35", ls="-.", lw=0.9, label="arm stops"),
    "grasp": dict(color="tab:green", ls="-", lw=1.2, label="grasp"),
}


def mark_events(ax: Axes, ts: Run, label: bool = True) -> None:
    """Vertical lines at the run's events, and the grasp window shaded."""
    ev = events(ts)
    if "reach_end" in ev and "window_end" in ev:
        ax.axvspan(ev["reach_end"], ev["window_end"], color="tab:green", alpha=0.08,
                   label="grasp window" if label else None)
    for name, style in _EVENT_STYLE.items():
        if name in ev:
            kw = dict(style)
            if not label:
                kw.pop("label")
            ax.axvline(ev[name], **kw)


def _panels(runs: Runs, title: str, nrows: int = 1, height: float = 3.6,
            sharey: bool | Literal["none", "all", "row", "col"] = "row") -> tuple[Figure, np.ndarray, list[str]]:
    ctrls = _controllers(runs)
    fig = Figure(figsize=(5.2 * len(ctrls), height * nrows), layout="constrained")
    axes = fig.subplots(nrows, len(ctrls), squeeze=False, sharey=sharey, sharex=True)
    name = _scenario_name(runs)
    fig.suptitle(f"{name}: {title}" if name else title)
    for j, c in enumerate(ctrls):
        axes[0, j].set_title(f"({chr(97 + j)}) {LABEL.get(c, c)}")
    return fig, axes, ctrls


# ------------------------------------------------------------------ the paper's figures


def fig4_inertia(runs: Runs, out: str | Path | None = None) -> Figure:
    """Fig. 4: the diagonal of J_tot (and J_yz) against the arm angle, one panel.

    J_tot depends on the arm's pose only, so one run shows it (the backstepping one when there,
    whose arm follows its reference most closely); the abscissa is the joint that moves most."""
    c = next(k for k in ("backstepping", *runs) if k in runs)
    ts = runs[c]
    theta = np.degrees(np.asarray(ts["theta"]).reshape(len(ts["time"]), -1))
    k = int(np.argmax(np.ptp(theta, axis=0))) if theta.shape[1] else 0
    J = np.asarray(ts["J_tot"])
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    name = _scenario_name(runs)
    fig.suptitle(f"{name}: Fig. 4 - inertia about O_h against the arm angle" if name
                 else "Fig. 4 - inertia about O_h against the arm angle")
    x = theta[:, k] if theta.shape[1] else np.asarray(ts["time"])
    for i, label in enumerate(("J_xx", "J_yy", "J_zz")):
        ax.plot(x, J[:, i, i], label=label)
    ax.plot(x, J[:, 1, 2], "--", label="J_yz")
    ax.set_xlabel(f"theta{k + 1} [deg] (0: stretched out along +y_b, -90: hanging down)")
    ax.set_ylabel("inertia [kg m^2]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    if out is not None:
        save_figure(fig, out, "fig4_inertia")
    return fig


def fig5_end_effector(runs: Runs, out: str | Path | None = None) -> Figure:
    """Fig. 5: the end effector's path in the world Y-Z plane with the object (top), marked where
    the reach ends (where the error is measured) and where the grasp window closes, over the
    gripper's tolerance circle; below, the distance to the object against time, both laws, with
    the grasp window and the tolerance."""
    ctrls = _controllers(runs)
    fig = Figure(figsize=(5.2 * len(ctrls), 8.0), layout="constrained")
    grid = fig.add_gridspec(2, len(ctrls), height_ratios=(1.25, 1.0))
    name = _scenario_name(runs)
    fig.suptitle(f"{name}: Fig. 5 - end effector and object" if name else "Fig. 5 - end effector and object")
    err_ax = fig.add_subplot(grid[1, :])
    # equal ranges in both path panels (set by hand: shared axes refuse an equal aspect)
    pts = [np.asarray(runs[c]["end_effector"])[:, 1:] for c in ctrls]
    lo, hi = np.min([p.min(axis=0) for p in pts], axis=0), np.max([p.max(axis=0) for p in pts], axis=0)
    mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.1, 0.05)
    path_axes: list[Axes] = []
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = fig.add_subplot(grid[0, j])
        path_axes.append(ax)
        ax.set_title(f"({chr(97 + j)}) {LABEL.get(c, c)}")
        t = np.asarray(ts["time"])
        ee = np.asarray(ts["end_effector"])
        ev = events(ts)
        obj = ts.get("attrs", {}).get("object_position_m")
        tol = ((ts.get("scenario") or {}).get("object") or {}).get("grasp_tolerance")
        # the path until the grasp window closes is the one that counts; after it, faded
        cut = int(np.searchsorted(t, ev["window_end"], side="right")) if "window_end" in ev else len(t)
        (line,) = ax.plot(ee[:cut, 1], ee[:cut, 2], lw=1.2, label="end effector")
        if cut < len(t):
            ax.plot(ee[cut - 1:, 1], ee[cut - 1:, 2], lw=0.8, color=line.get_color(), alpha=0.3,
                    label="after the grasp window")
        ax.plot(ee[0, 1], ee[0, 2], "o", ms=4, color="gray", label="start")
        if obj is not None:
            obj = np.asarray(obj, dtype=float)
            ax.plot(obj[1], obj[2], "rx", ms=10, mew=2, label="object")
            if tol is not None:
                circle = np.linspace(0.0, 2.0 * np.pi, 100)
                ax.plot(obj[1] + tol * np.cos(circle), obj[2] + tol * np.sin(circle), ":", color="tab:red",
                        lw=1, label=f"grasp tolerance {100 * tol:.0f} cm")
        if "reach_end" in ev:
            i = min(int(np.searchsorted(t, ev["reach_end"])), len(t) - 1)
            miss = f": {100 * np.linalg.norm(ee[i] - obj):.1f} cm from the object" if obj is not None else ""
            ax.plot(ee[i, 1], ee[i, 2], "D", ms=7, mfc="none", mew=1.5, color="k", label=f"reach ends{miss}")
        if "grasp" in ev:
            k = int(np.searchsorted(t, ev["grasp"]))
            ax.plot(ee[k, 1], ee[k, 2], "*", ms=13, color="tab:green", label=f"grasp at {ev['grasp']:.2f} s")
        ax.set_xlabel("y [m]")
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
        if obj is not None:
            d = np.linalg.norm(ee - obj, axis=1)
            err_ax.plot(t, 100 * d, color=f"C{j}", label=LABEL.get(c, c))
    path_axes[0].set_ylabel("z [m]")
    ts0 = runs[ctrls[0]]
    # the scenario's events (the same in every run); each run's grasp, named by its law
    mark_events(err_ax, {k: v for k, v in ts0.items() if k != "grasped"})
    for j, c in enumerate(ctrls):
        g = events(runs[c]).get("grasp")
        if g is not None:
            err_ax.axvline(g, color=f"C{j}", lw=1.2, ls=":", label=f"grasp ({LABEL.get(c, c)})")
    tol = ((ts0.get("scenario") or {}).get("object") or {}).get("grasp_tolerance")
    if tol is not None:
        err_ax.axhline(100 * tol, color="tab:red", ls=":", lw=1, label="grasp tolerance")
    ev0 = events(ts0)
    if "reach_start" in ev0:  # the part that decides the grasp, not the climb before it
        err_ax.set_xlim(max(0.0, ev0["reach_start"] - 1.0), ev0.get("window_end", ev0["reach_end"]) + 2.0)
        err_ax.set_ylim(0.0, None)
    err_ax.set_xlabel("time [s]")
    err_ax.set_ylabel("end effector to object [cm]")
    err_ax.grid(alpha=0.3)
    err_ax.legend(loc="best", fontsize=8)
    if out is not None:
        save_figure(fig, out, "fig5_end_effector")
    return fig


def fig6_attitude(runs: Runs, out: str | Path | None = None, name: str = "fig6_attitude",
                  title: str = "Fig. 6 - attitude (Euler angles for display)") -> Figure:
    """Fig. 6: roll, pitch, yaw (deg), with the scenario's events (``title`` for the same plot
    of a scenario that is not the paper's Fig. 6, such as the arm sweep)."""
    fig, axes, ctrls = _panels(runs, title)
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        for i, label in enumerate(("roll", "pitch", "yaw")):
            ax.plot(ts["time"], np.degrees(ts["euler"][:, i]), label=label)
        mark_events(ax, ts, label=j == len(ctrls) - 1)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("angle [deg]")
    axes[0, -1].legend(loc="best", fontsize=8)
    if out is not None:
        save_figure(fig, out, name)
    return fig


def fig7_position(runs: Runs, out: str | Path | None = None) -> Figure:
    """Fig. 7: position of O_h against the reference (the reference drawn wide and pale beneath,
    so that it shows where the two agree), and below, the position error per axis."""
    fig, axes, ctrls = _panels(runs, "Fig. 7 - position of O_h and its reference", nrows=2, height=3.2)
    for j, c in enumerate(ctrls):
        ts = runs[c]
        t, p, ref = ts["time"], np.asarray(ts["position"]), np.asarray(ts["position_reference"])
        top, bottom = axes[0, j], axes[1, j]
        for i, axis in enumerate("xyz"):
            top.plot(t, ref[:, i], color=f"C{i}", lw=5, alpha=0.25, solid_capstyle="butt",
                     label=f"{axis} reference")
            top.plot(t, p[:, i], color=f"C{i}", lw=1.1, label=axis)
            bottom.plot(t, 100 * (p[:, i] - ref[:, i]), color=f"C{i}", lw=1, label=f"{axis} - {axis}_ref")
        for ax in (top, bottom):  # labelled once, in the last panel, for its legend
            mark_events(ax, ts, label=ax is bottom and j == len(ctrls) - 1)
            ax.grid(alpha=0.3)
        bottom.set_xlabel("time [s]")
    axes[0, 0].set_ylabel("position [m]")
    axes[1, 0].set_ylabel("position error [cm]")
    axes[0, -1].legend(loc="best", fontsize=7, ncol=2)
    axes[1, -1].legend(loc="best", fontsize=7, ncol=2)
    if out is not None:
        save_figure(fig, out, "fig7_position")
    return fig


def fig_rotors(runs: Runs, out: str | Path | None = None, name: str = "rotors") -> Figure:
    """Rotor thrusts (actual), one row per rotor, so that rotors with equal thrusts (the
    hexacopter's symmetric pairs) do not hide each other, with the scenario's events."""
    n = max(np.asarray(ts["rotor_thrust"]).shape[1] for ts in runs.values())
    fig, axes, ctrls = _panels(runs, "rotor thrusts", nrows=n, height=1.05, sharey=True)
    for j, c in enumerate(ctrls):
        ts = runs[c]
        f = np.asarray(ts["rotor_thrust"])
        for i in range(f.shape[1]):
            ax = axes[i, j]
            ax.plot(ts["time"], f[:, i], lw=1, color=f"C{i}")
            mark_events(ax, ts, label=False)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(f"rotor {i + 1} [N]", fontsize=8)
        axes[-1, j].set_xlabel("time [s]")
    if out is not None:
        save_figure(fig, out, name)
    return fig


def fig_joints(runs: Runs, out: str | Path | None = None, name: str = "joints") -> Figure:
    """Joint angles (deg) and commanded joint torques (N m), with the scenario's events."""
    fig, axes, ctrls = _panels(runs, "arm joints", nrows=2, height=3.0)
    for j, c in enumerate(ctrls):
        ts = runs[c]
        theta = np.asarray(ts["theta"]).reshape(len(ts["time"]), -1)
        tau = np.asarray(ts["joint_torque"]).reshape(len(ts["time"]), -1)
        for i in range(theta.shape[1]):  # one line per joint, any arm
            axes[0, j].plot(ts["time"], np.degrees(theta[:, i]), label=f"theta{i + 1}")
            axes[1, j].plot(ts["time"], tau[:, i], label=f"tau{i + 1}")
        for r in range(2):
            mark_events(axes[r, j], ts, label=False)
            axes[r, j].grid(alpha=0.3)
        axes[1, j].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("angle [deg]")
    axes[1, 0].set_ylabel("torque [N m]")
    axes[0, -1].legend(loc="best", fontsize=8)
    axes[1, -1].legend(loc="best", fontsize=8)
    if out is not None:
        save_figure(fig, out, name)
    return fig


def scenario_figures(scenario: str, runs: Runs, out: str | Path) -> list[Path]:
    """Draw and save the figures that belong to a scenario (arm-sweep: Fig. 4 and its attitude;
    a scenario with an object: Fig. 5; the others: Figs. 6-7), plus rotors and joints for every
    scenario; returns the paths written."""
    figs: list[tuple[Figure, str]] = []
    if scenario == "arm-sweep":
        figs.append((fig4_inertia(runs), "fig4_inertia"))
        figs.append((fig6_attitude(runs, title="attitude while the arm sweeps (Euler angles)"), f"{scenario}_attitude"))
    if any(r.get("attrs", {}).get("object_position_m") is not None for r in runs.values()):
        figs.append((fig5_end_effector(runs), "fig5_end_effector"))
    if scenario != "arm-sweep":
        figs.append((fig6_attitude(runs), "fig6_attitude"))
        figs.append((fig7_position(runs), "fig7_position"))
    figs.append((fig_rotors(runs), f"{scenario}_rotors"))
    figs.append((fig_joints(runs), f"{scenario}_joints"))
    paths: list[Path] = []
    for fig, name in figs:
        paths += save_figure(fig, out, name)
    return paths
