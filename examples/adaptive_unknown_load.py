"""The README's table of backstepping-adaptive learning a load it is not told of (issue 12).

    python examples/adaptive_unknown_load.py

``grab`` and ``pick-and-place`` with the default sensor noise and wind, the load's mass hidden from
the controller (``control.knows_load = false``: it is told when the gripper closes, not how much
it holds). The paper arm's 4 N m joints hold at most about 0.63 kg in the grab pose, so the
1.0 kg row flies joints of 8 N m (plant and model alike). Prints a Markdown table: the estimate
3 s after the grasp, the largest relative error from then on, the first time after the grasp
from which the estimate stays within 5 %, and on ``pick-and-place`` whether the load was placed,
the place error and the estimate just before the release.
"""

from __future__ import annotations

import numpy as np

from aeromanip.analysis.metrics import metrics_dict
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.run import simulate_settings

LOADS_KG = (0.1, 0.3, 0.6, 1.0)
STRONG_JOINTS_ABOVE_KG = 0.63  # the paper arm's 4 N m joints hold up to about this in the grab pose


def _run(scenario: str, m_load: float):
    extra = ["arm.torque_limit=[8.0, 8.0]"] if m_load > STRONG_JOINTS_ABOVE_KG else []
    sc, plant, _ = resolve_run(scenario, overrides=[f"load.mass={m_load}", *extra])
    _, belief, _ = resolve_run(scenario, overrides=["control.knows_load=false", *extra])
    ri = assemble_run(plant, sc, "backstepping-adaptive", controller_cfg=belief)
    pl = ri.plan
    tr = simulate_settings(ri.setup, ri.sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
    return tr, metrics_dict(tr.metrics, tr.dt)


def _settle(t: np.ndarray, rel: np.ndarray, tg: float) -> float:
    """Seconds after the grasp from which |estimate / truth - 1| stays at most 5 % (in the grab)."""
    outside = np.flatnonzero((t >= tg) & (rel > 0.05))
    return float(t[outside[-1] + 1] - tg) if outside.size else 0.0


def main() -> int:
    print("| load (kg) | joint limit (N m) | estimate at grasp + 3 s (kg) | largest error from then on | "
          "within 5 % from (s after the grasp) | pick-and-place: placed | place error (mm) | "
          "estimate before the release (kg) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for m in LOADS_KG:
        tr, _ = _run("grab", m)
        t, m_hat = tr["t"], tr["load_mass_estimate"]
        tg = float(t[np.argmax(tr["grasped"] != 0)])
        rel = np.abs(m_hat / m - 1.0)
        after = t >= tg + 3.0
        _, pm = _run("pick-and-place", m)
        place = f"{1e3 * pm['place_error_m']:.1f}" if pm["place_error_m"] is not None else "n/a"
        est = f"{pm['load_mass_estimate_kg']:.4f}" if pm["load_mass_estimate_kg"] is not None else "n/a"
        print(f"| {m:.1f} | {8.0 if m > STRONG_JOINTS_ABOVE_KG else 4.0:.0f} | "
              f"{m_hat[np.searchsorted(t, tg + 3.0)]:.4f} | {100 * rel[after].max():.2f} % | "
              f"{_settle(t, rel, tg):.2f} | {'yes' if pm['placed'] else 'no'} | {place} | {est} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
