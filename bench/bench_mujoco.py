"""Benchmark: MuJoCo stepping from Python against our compiled full plant (issue 5).

Prints the median wall time per RK4 step over repeated runs of ``--steps`` steps after warm-up,
for the same vehicle (``--vehicle``, default the paper's; rotor lag as shipped, load not attached,
no object body) and the same constant inputs (arm accelerating, slow tumble):

* ``MujocoPlant.step`` from a Python loop (our plant interface: inputs mapped to ctrl and
  qfrc_applied, then ``mj_step``), with and without ``get_state`` every step;
* bare ``mujoco.mj_step`` from a Python loop (the floor of any Python-driven MuJoCo loop);
* ``mujoco.rollout`` (MuJoCo's C loop, no Python per step);
* our ``rollout_constant(PLANT_FULL, ...)`` (compiled loop) and, for the Python-loop comparison,
  our ``rk4_step(PLANT_FULL, ...)`` called from Python.

Then the closed loop (backstepping) on the full plant and on MuJoCo: the 20 s grab for a vehicle
with an arm, the 10 s hover for one without.

    python bench/bench_mujoco.py [--vehicle NAME] [--repeats 7] [--steps 20000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def median_us(fn, steps: int, repeats: int) -> tuple[float, float, float]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return (statistics.median(times) / steps * 1e6, min(times) / steps * 1e6, max(times) / steps * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--vehicle", default="paper", help="a shipped vehicle name or a vehicle file")
    args = ap.parse_args()
    n_steps, repeats = args.steps, args.repeats

    import mujoco
    from mujoco import rollout as mj_rollout

    from aeromanip.model import layout as L
    from aeromanip.model.paper_plant import N_DIST
    from aeromanip.model.params import initial_state
    from aeromanip.mujoco.plant import MujocoPlant
    from aeromanip.sim.integrator import make_rk4_buffer, rk4_step, rollout_constant
    from aeromanip.sim.plants import PLANT_FULL
    from aeromanip.vehicle.catalog import load_vehicle_config

    cfg = load_vehicle_config(args.vehicle, overrides=["load.mass=0"])  # no object body: the vehicle alone
    pl = MujocoPlant(cfg)
    par = pl.par
    nj = pl.n_joints
    x0 = initial_state(pl.cfg, par)
    x0[L.X_W : L.X_W + 3] = [0.05, -0.03, 0.02]
    f_cmd = x0[L.x_rotor(nj) :].copy() * 1.01
    tau_j = np.array([0.3, -0.2, 0.1, -0.1, 0.05, -0.05, 0.02, -0.02][:nj])
    dist = np.zeros(N_DIST)
    dt = pl.dt
    results = {}

    # MuJoCo through our plant interface
    def mj_plant(with_state: bool):
        def run():
            pl.set_state(x0)
            x = np.empty_like(x0)
            for _ in range(n_steps):
                pl.step(f_cmd, tau_j, dist)
                if with_state:
                    pl.get_state(x)

        return run

    mj_plant(True)()  # warm-up
    results["MujocoPlant.step (Python loop)"] = median_us(mj_plant(False), n_steps, repeats)
    results["MujocoPlant.step + get_state (Python loop)"] = median_us(mj_plant(True), n_steps, repeats)

    # bare mj_step from Python, inputs set once
    m, d = pl.model, pl.data

    def bare():
        pl.set_state(x0)
        pl._apply_inputs(f_cmd, tau_j, dist)
        for _ in range(n_steps):
            mujoco.mj_step(m, d)

    results["mujoco.mj_step (Python loop)"] = median_us(bare, n_steps, repeats)

    # MuJoCo's own C loop
    pl.set_state(x0)
    pl._apply_inputs(f_cmd, tau_j, dist)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    ctrl = np.tile(d.ctrl.copy(), (1, n_steps, 1))
    out = np.empty((1, n_steps, state0.size))
    data = mujoco.MjData(m)
    data.qfrc_applied[:] = d.qfrc_applied

    def c_loop():
        mj_rollout.rollout(m, data, state0[None, :], ctrl, state=out, skip_checks=False)

    c_loop()
    results["mujoco.rollout (C loop, states recorded)"] = median_us(c_loop, n_steps, repeats)

    # ours
    kbuf = make_rk4_buffer(x0.size)
    rollout_constant(PLANT_FULL, x0.copy(), f_cmd, tau_j, dist, par, dt, 100, kbuf)

    def ours_compiled():
        x = x0.copy()
        rollout_constant(PLANT_FULL, x, f_cmd, tau_j, dist, par, dt, n_steps, kbuf)

    results["rollout_constant(PLANT_FULL) (compiled loop)"] = median_us(ours_compiled, n_steps, repeats)

    def ours_python():
        x = x0.copy()
        for _ in range(n_steps):
            rk4_step(PLANT_FULL, x, f_cmd, tau_j, dist, par, dt, kbuf)

    rk4_step(PLANT_FULL, x0.copy(), f_cmd, tau_j, dist, par, dt, kbuf)
    results["rk4_step(PLANT_FULL) (Python loop)"] = median_us(ours_python, n_steps, repeats)

    # the closed loop on each plant: the grab (or hover) with backstepping (compiled ticks + the plant)
    from aeromanip.runner import run_scenario

    scenario = "grab" if nj else "hover"
    closed = {}
    for plant in ("full", "mujoco"):
        warm = run_scenario(scenario, "backstepping", plant=plant, vehicle=args.vehicle)  # warm-up / compile
        sim_s = warm.scenario.duration
        loop_steps = int(round(sim_s / warm.cfg.simulation.dt))
        ts = []
        for _ in range(max(3, repeats // 2)):
            t = time.perf_counter()
            run_scenario(scenario, "backstepping", plant=plant, vehicle=args.vehicle)
            ts.append(time.perf_counter() - t)
        closed[plant] = statistics.median(ts)

    # same trajectory? (a sanity check that the benchmark integrates the same thing)
    pl.set_state(x0)
    pl.step(f_cmd, tau_j, dist, n_steps=1000)
    x = x0.copy()
    rollout_constant(PLANT_FULL, x, f_cmd, tau_j, dist, par, dt, 1000, kbuf)
    gap = np.max(np.abs(pl.get_state() - x))

    print(f"RK4 steps of {args.vehicle} ({pl.n_rotors} rotors, {nj} joints, dt {dt * 1e3:g} ms, rotor lag"
          f" {'on' if pl.lag else 'off'}): {n_steps} steps x {repeats} runs")
    print(f"mujoco {mujoco.__version__}; MuJoCo and ours after 1000 steps: max state difference {gap:.1e}")
    for name, (med, lo, hi) in results.items():
        print(f"  {name:48s} median {med:8.3f} us/step  (min {lo:.3f}, max {hi:.3f})")
    for plant, sec in closed.items():
        print(f"  closed-loop {scenario} ({sim_s:g} s, backstepping) on {plant:6s}: median {sec:.3f} s"
              f" = {sec / loop_steps * 1e6:.1f} us/step")


if __name__ == "__main__":
    main()
