"""The README's table of backstepping-adaptive learning a load it is not told of (issue 12).

    python examples/adaptive_unknown_load.py              # the load table
    python examples/adaptive_unknown_load.py --ablation   # what each part of the mass law buys

``grab`` and ``pick-and-place`` with the default sensor noise and wind, the load's mass hidden from
the controller (``control.knows_load = false``: it is told when the gripper closes, not how much
it holds). The paper arm's 4 N m joints hold at most about 0.63 kg in the grab pose, so the
1.0 kg row flies joints of 8 N m (plant and model alike). Prints a Markdown table: the estimate
3 s after the grasp, the largest relative error from then on, the first time after the grasp
from which the estimate stays within 5 %, and on ``pick-and-place`` whether the load was placed,
the place error and the estimate just before the release. The last rows hold the load 3 cm
beyond the end effector along link 2 and 2 cm across it (``load.offset``, equally hidden: the
controller starts from 0) and add the offset estimate along link 2 just before the release.

``--ablation``: the 0.6 kg grab (centred, then off the end effector) with parts of the law
switched off: the offset's adaptation (``gamma_load_moment`` 1e-12, its estimate then stays at
the start value 0) and the composite thrust channel (``thrust_rate`` 0).
"""

from __future__ import annotations

import sys

import numpy as np

from aeromanip.analysis.metrics import metrics_dict
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.run import simulate_settings

LOADS_KG = (0.1, 0.3, 0.6, 1.0)
OFFSET_M = (0.0, 0.03, 0.02)  # the last rows' CoM offset from the end effector, tip link's frame
OFFSET_LOADS_KG = (0.1, 0.6)
STRONG_JOINTS_ABOVE_KG = 0.63  # the paper arm's 4 N m joints hold up to about this in the grab pose


ABLATIONS = (
    ("the full law", ()),
    ("offset not adapted", ("control.adaptive.gamma_load_moment=1e-12",)),
    ("no thrust channel", ("control.adaptive.thrust_rate=0",)),
    ("neither", ("control.adaptive.gamma_load_moment=1e-12", "control.adaptive.thrust_rate=0")),
)


def _run(scenario: str, m_load: float, offset=None, law=()):
    extra = ["arm.torque_limit=[8.0, 8.0]"] if m_load > STRONG_JOINTS_ABOVE_KG else []
    held = [] if offset is None else [f"load.offset={list(offset)}"]
    sc, plant, _ = resolve_run(scenario, overrides=[f"load.mass={m_load}", *held, *extra])
    _, belief, _ = resolve_run(scenario, overrides=["control.knows_load=false", *extra, *law])
    ri = assemble_run(plant, sc, "backstepping-adaptive", controller_cfg=belief)
    pl = ri.plan
    tr = simulate_settings(ri.setup, ri.sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
    return tr, metrics_dict(tr.metrics, tr.dt)


def _settle(t: np.ndarray, rel: np.ndarray, tg: float) -> float:
    """Seconds after the grasp from which |estimate / truth - 1| stays at most 5 % (in the grab)."""
    outside = np.flatnonzero((t >= tg) & (rel > 0.05))
    if not outside.size:
        return 0.0
    return float(t[outside[-1] + 1] - tg) if outside[-1] + 1 < t.size else float("nan")  # nan: never


def _offset_before_release(tr) -> str:
    """The offset estimate along link 2 (tip frame y, mm) at the last log row before the release."""
    released = tr["released"] != 0
    if not released.any():
        return "n/a"
    return f"{1e3 * tr['load_offset_estimate'][np.argmax(released) - 1, 1]:.1f}"


def _grab_row(m: float, offset, law=()) -> tuple[float, float, float]:
    """On ``grab``: the estimate at grasp + 3 s, the largest relative error from then on, and the
    time after the grasp from which it stays within 5 %."""
    tr, _ = _run("grab", m, offset, law)
    t, m_hat = tr["t"], tr["load_mass_estimate"]
    tg = float(t[np.argmax(tr["grasped"] != 0)])
    rel = np.abs(m_hat / m - 1.0)
    return float(m_hat[np.searchsorted(t, tg + 3.0)]), float(rel[t >= tg + 3.0].max()), _settle(t, rel, tg)


def ablation() -> int:
    print("| 0.6 kg, CoM offset (mm, tip frame) | law | estimate at grasp + 3 s (kg) | largest error from then on | "
          "within 5 % from (s after the grasp) |")
    print("|---|---|---:|---:|---:|")
    for offset in (None, OFFSET_M):
        where = "0" if offset is None else "(" + ", ".join(f"{1e3 * v:.0f}" for v in offset) + ")"
        for name, law in ABLATIONS:
            at3, worst, settle = _grab_row(0.6, offset, law)
            print(f"| {where} | {name} | {at3:.4f} | {100 * worst:.2f} % | "
                  f"{'never' if np.isnan(settle) else f'{settle:.2f}'} |")
    return 0


def main() -> int:
    if "--ablation" in sys.argv[1:]:
        return ablation()
    print("| load (kg) | CoM offset (mm, tip frame) | joint limit (N m) | estimate at grasp + 3 s (kg) | "
          "largest error from then on | within 5 % from (s after the grasp) | pick-and-place: placed | "
          "place error (mm) | estimate before the release (kg) | offset along link 2 before the release (mm) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    cases = [(m, None) for m in LOADS_KG] + [(m, OFFSET_M) for m in OFFSET_LOADS_KG]
    for m, offset in cases:
        at3, worst, settle = _grab_row(m, offset)
        ptr, pm = _run("pick-and-place", m, offset)
        place = f"{1e3 * pm['place_error_m']:.1f}" if pm["place_error_m"] is not None else "n/a"
        est = f"{pm['load_mass_estimate_kg']:.4f}" if pm["load_mass_estimate_kg"] is not None else "n/a"
        where = "0" if offset is None else "(" + ", ".join(f"{1e3 * v:.0f}" for v in offset) + ")"
        along = "-" if offset is None else _offset_before_release(ptr)
        print(f"| {m:.1f} | {where} | {8.0 if m > STRONG_JOINTS_ABOVE_KG else 4.0:.0f} | "
              f"{at3:.4f} | {100 * worst:.2f} % | "
              f"{settle:.2f} | {'yes' if pm['placed'] else 'no'} | {place} | {est} | {along} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
