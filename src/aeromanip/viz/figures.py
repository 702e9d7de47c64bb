"""The paper's figures, PD and backstepping side by side, from result files (matplotlib).

Each function takes loaded time series (``io.results.load_timeseries``) keyed by controller and
writes PNG and SVG. Panels are ordered as in the paper: (a) PD, (b) backstepping.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ORDER = ("pd", "backstepping")
LABEL = {"pd": "quaternion PD", "backstepping": "command-filtered backstepping"}


def _save(fig, out: Path, name: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        p = out / f"{name}.{ext}"
        fig.savefig(p, dpi=130, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None)
        paths.append(p)
    plt.close(fig)
    return paths


def _panels(runs: dict, title: str, nrows: int = 1, height: float = 3.6):
    ctrls = [c for c in ORDER if c in runs] + [c for c in runs if c not in ORDER]
    fig, axes = plt.subplots(
        nrows, len(ctrls), figsize=(5.2 * len(ctrls), height * nrows), squeeze=False, sharey="row", layout="constrained"
    )
    fig.suptitle(title)
    for j, c in enumerate(ctrls):
        axes[0, j].set_title(f"({chr(97 + j)}) {LABEL.get(c, c)}")
    return fig, axes, ctrls


def fig4_inertia(runs: dict, out: Path) -> list[Path]:
    """Fig. 4: Jxx, Jyy, Jzz of J_tot while the arm sweeps (arm-sweep scenario)."""
    fig, axes, ctrls = _panels(runs, "Fig. 4 - inertia J_tot(theta) about O_h during the arm sweep")
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        for i, name in enumerate(("J_xx", "J_yy", "J_zz")):
            ax.plot(ts["time"], ts["J_tot"][:, i, i], label=name)
        ax.plot(ts["time"], ts["J_tot"][:, 1, 2], "--", label="J_yz")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("inertia [kg m^2]")
    axes[0, -1].legend(loc="best")
    return _save(fig, out, "fig4_inertia")


def fig5_end_effector(runs: dict, out: Path) -> list[Path]:
    """Fig. 5: end-effector path in the world Y-Z plane with the object (grab scenario)."""
    fig, axes, ctrls = _panels(runs, "Fig. 5 - end-effector path (world Y-Z) and the object", height=4.2)
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        ee = ts["end_effector"]
        ax.plot(ee[:, 1], ee[:, 2], lw=1.2, label="end effector")
        ax.plot(ee[0, 1], ee[0, 2], "o", ms=4, color="gray", label="start")
        obj = ts["attrs"].get("object_position_m")
        if obj is not None:
            ax.plot(obj[1], obj[2], "rx", ms=10, mew=2, label="object")
        g = np.flatnonzero(ts["grasped"])
        if g.size:
            ax.plot(ee[g[0], 1], ee[g[0], 2], "g*", ms=12, label=f"grasp at {ts['time'][g[0]]:.2f} s")
        ax.set_xlabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0, 0].set_ylabel("z [m]")
    return _save(fig, out, "fig5_end_effector")


def fig6_attitude(runs: dict, out: Path) -> list[Path]:
    """Fig. 6: roll, pitch, yaw (deg)."""
    fig, axes, ctrls = _panels(runs, "Fig. 6 - attitude (Euler angles for display)")
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        for i, name in enumerate(("roll", "pitch", "yaw")):
            ax.plot(ts["time"], np.degrees(ts["euler"][:, i]), label=name)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("angle [deg]")
    axes[0, -1].legend(loc="best")
    return _save(fig, out, "fig6_attitude")


def fig7_position(runs: dict, out: Path) -> list[Path]:
    """Fig. 7: position of O_h (solid) against the reference (dashed)."""
    fig, axes, ctrls = _panels(runs, "Fig. 7 - position of O_h (solid) and reference (dashed)")
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        for i, name in enumerate("xyz"):
            (line,) = ax.plot(ts["time"], ts["position"][:, i], label=name)
            ax.plot(ts["time"], ts["position_reference"][:, i], "--", color=line.get_color(), lw=1)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("position [m]")
    axes[0, -1].legend(loc="best")
    return _save(fig, out, "fig7_position")


def fig_rotors(runs: dict, out: Path, name: str = "rotors") -> list[Path]:
    """Rotor thrusts (actual) with the thrust bounds."""
    fig, axes, ctrls = _panels(runs, "rotor thrusts")
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        f = ts["rotor_thrust"]
        for i in range(f.shape[1]):
            ax.plot(ts["time"], f[:, i], lw=1, label=f"rotor {i + 1}")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("thrust [N]")
    axes[0, -1].legend(loc="best", fontsize=7, ncol=2)
    return _save(fig, out, name)


def fig_joints(runs: dict, out: Path, name: str = "joints") -> list[Path]:
    """Joint angles (deg) and commanded joint torques (N m)."""
    fig, axes, ctrls = _panels(runs, "arm joints", nrows=2, height=3.0)
    for j, c in enumerate(ctrls):
        ts = runs[c]
        theta = np.asarray(ts["theta"]).reshape(len(ts["time"]), -1)
        tau = np.asarray(ts["joint_torque"]).reshape(len(ts["time"]), -1)
        for i in range(theta.shape[1]):  # one line per joint, any arm
            axes[0, j].plot(ts["time"], np.degrees(theta[:, i]), label=f"theta{i + 1}")
            axes[1, j].plot(ts["time"], tau[:, i], label=f"tau{i + 1}")
        axes[1, j].set_xlabel("time [s]")
        for r in range(2):
            axes[r, j].grid(alpha=0.3)
    axes[0, 0].set_ylabel("angle [deg]")
    axes[1, 0].set_ylabel("torque [N m]")
    axes[0, -1].legend(loc="best")
    axes[1, -1].legend(loc="best")
    return _save(fig, out, name)


def scenario_figures(scenario: str, runs: dict, out: Path) -> list[Path]:
    """The figures that belong to a scenario (arm-sweep: Fig. 4; grab: Figs. 5-7), plus rotors
    and joints for every scenario."""
    paths: list[Path] = []
    if scenario == "arm-sweep":
        paths += fig4_inertia(runs, out)
    if any(r["attrs"].get("object_position_m") is not None for r in runs.values()):
        paths += fig5_end_effector(runs, out)
    if scenario != "arm-sweep":
        paths += fig6_attitude(runs, out)
        paths += fig7_position(runs, out)
    paths += fig_rotors(runs, out, f"{scenario}_rotors")
    paths += fig_joints(runs, out, f"{scenario}_joints")
    return paths
