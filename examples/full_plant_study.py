"""How much does the paper's simplified plant matter? Controllers on the exact multibody plant.

Prints two markdown tables (issue 5):

1. the grab scenario (position loop on, sensor noise on, seed 0) with the reach done fast
   (0.6 s) or slowly (3 s): attitude error against the desired attitude during the reach and
   2 s after it (max, RMS), end-effector error at the end of the reach, grasp;
2. the arm swung from stretched out to hanging and back (0.6 s or 3 s per swing) while the
   attitude is held level (no position loop): the attitude error the arm's reaction causes.

    python examples/full_plant_study.py [--plant full]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from aeromanip.config.loader import load_config
from aeromanip.control.attitude import attitude_error
from aeromanip.model.properties import mass_properties
from aeromanip.runner import run_scenario
from aeromanip.scenarios.loader import load_scenario
from aeromanip.sim.run import closed_loop, hold_attitude, run

CONTROLLERS = ("pd", "backstepping", "backstepping-ff")


def error_deg(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    e = np.array([attitude_error(a, b) for a, b in zip(q, qd, strict=True)])
    return np.degrees(2 * np.arcsin(np.clip(np.linalg.norm(e[:, 1:], axis=1), 0.0, 1.0)))


def grab_table(plant: str) -> str:
    base = load_scenario("grab")
    rows = ["| reach | controller | max attitude error [deg] | RMS [deg] | end-effector error [cm] | grasped |",
            "|---|---|---|---|---|---|"]
    for dur in (0.6, 3.0):
        sc = dataclasses.replace(base, arm=dataclasses.replace(base.arm, reach_duration=dur))
        for c in CONTROLLERS:
            r = run_scenario(sc, c, plant=plant)
            tr = r.trajectory
            t = tr["t"]
            err = error_deg(tr.view("x").q, tr["q_d"])
            win = (t >= base.arm.reach_start) & (t <= base.arm.reach_start + dur + 2.0)
            m = r.metrics
            rows.append(f"| {dur:g} s | {c} | {err[win].max():.2f} | {np.sqrt((err[win] ** 2).mean()):.2f} | "
                        f"{100 * m['ee_error_m']:.2f} | {'yes' if m['grasped'] else 'no'} |")
    return "\n".join(rows)


def sweep_table(plant: str) -> str:
    cfg = load_config(overrides=["initial.theta_deg=[0,0]", "initial.position=[0,0,1]"])
    rows = ["| swing | controller | max attitude error [deg] | RMS [deg] |", "|---|---|---|---|"]
    for T in (0.6, 3.0):
        for c in CONTROLLERS:
            s = closed_loop(cfg, c)
            weight = mass_properties(cfg, np.zeros(2)).m_tot * cfg.environment.gravity
            hold_attitude(s, np.array([1.0, 0.0, 0.0, 0.0]), weight)
            arm_t = np.array([0.0, 0.5, 0.5 + T, 0.5 + 2 * T])
            arm_wp = np.radians([[0, 0], [0, 0], [-90, 0], [0, 0]])
            tr = run(s, 1.5 + 2 * T, np.array([0.0]), np.zeros((1, 4)), arm_t, arm_wp, mode="attitude", log_every=1,
                     plant=plant)
            q = tr.view("x").q
            ang = np.degrees(2 * np.arcsin(np.clip(np.linalg.norm(q[:, 1:], axis=1), 0, 1)))
            rows.append(f"| {T:g} s | {c} | {ang.max():.2f} | {np.sqrt((ang ** 2).mean()):.2f} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", default="full")
    args = ap.parse_args()
    print(f"grab on the {args.plant} plant (seed 0, noise on)\n")
    print(grab_table(args.plant))
    print(f"\narm swing with the attitude held level, {args.plant} plant (no noise)\n")
    print(sweep_table(args.plant))


if __name__ == "__main__":
    main()
