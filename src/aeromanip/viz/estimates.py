"""Figure of ``backstepping-adaptive``'s estimates converging (control/adaptive.py).

Top: the load mass estimate (kg) against time with the true load mass and a +-5 % band from the
grasp; then, where the run has ``load_offset_estimate``, the load's CoM offset estimate (m, tip
link's frame); bottom: each link's first-moment error estimate (kg m), with the true values where
given. Drawn from a run's time series (``viz.figures.load_run``: the ``load_mass_estimate``,
``link_moment_estimate``, ``grasped`` and ``time`` datasets, ``load_offset_estimate`` optional)
or any mapping with those keys.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure


def estimate_figure(
    run: Mapping[str, Any], true_load_kg: float | None = None, true_link_moments: Sequence[float] | None = None,
    title: str = "backstepping-adaptive: online estimates", true_load_offset: Sequence[float] | None = None,
) -> Figure:
    """The estimates of one run against time; ``true_load_kg`` (kg), ``true_load_offset`` (m, tip
    link's frame) and ``true_link_moments`` (kg m, one per joint) draw the truth when known.
    Returns the Figure (not shown or saved)."""
    t = np.asarray(run["time"], dtype=float)
    m = np.asarray(run["load_mass_estimate"], dtype=float)
    links = np.asarray(run["link_moment_estimate"], dtype=float).reshape(t.size, -1)
    grasped = np.asarray(run["grasped"]).reshape(-1) != 0
    offset = run.get("load_offset_estimate")
    axes: tuple[Any, ...]
    if offset is not None:
        fig = Figure(figsize=(7.0, 7.0), layout="constrained")
        ax_m, ax_o, ax_l = fig.subplots(3, 1, sharex=True)
        off = np.asarray(offset, dtype=float).reshape(t.size, 3)
        for a, name in enumerate("xyz"):
            ax_o.plot(t, 1e3 * off[:, a], color=f"C{a}", label=f"{name} (tip frame)")
            if true_load_offset is not None:
                ax_o.axhline(1e3 * true_load_offset[a], color=f"C{a}", lw=0.8, ls="--")
        ax_o.set_ylabel("load CoM offset estimate (mm)")
        ax_o.legend(loc="lower right", fontsize=8)
        axes = (ax_m, ax_o, ax_l)
    else:
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
        ax_m, ax_l = fig.subplots(2, 1, sharex=True)
        axes = (ax_m, ax_l)
    ax_m.plot(t, m, color="C0", label="estimate")
    if grasped.any():
        tg = t[np.argmax(grasped)]
        for ax in axes:
            ax.axvline(tg, color="0.5", lw=0.8, ls=":")
        ax_m.annotate("grasp", (tg, 0.0), xytext=(3, 3), textcoords="offset points", fontsize=8, color="0.4")
        if true_load_kg is not None:
            ax_m.axhline(true_load_kg, color="k", lw=0.8, ls="--", label="true")
            ax_m.fill_between([tg, t[-1]], 0.95 * true_load_kg, 1.05 * true_load_kg, color="k", alpha=0.1,
                              label="+-5 %")
            ax_m.axvline(tg + 3.0, color="C3", lw=0.8, ls=":", label="grasp + 3 s")
    ax_m.set_ylabel("load mass estimate (kg)")
    ax_m.legend(loc="lower right", fontsize=8)
    for k in range(links.shape[1]):
        ax_l.plot(t, links[:, k], color=f"C{k}", label=f"link {k + 1}")
        if true_link_moments is not None:
            ax_l.axhline(true_link_moments[k], color=f"C{k}", lw=0.8, ls="--")
    ax_l.set_ylabel("first-moment error (kg m)")
    ax_l.set_xlabel("time (s)")
    ax_l.legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    return fig
