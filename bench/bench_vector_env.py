"""Speed of the compiled vector env, fixed action: physics steps/s and env-steps/s (medians).

Side by side on the same machine: the compiled vector env (one prange call per step), Gymnasium's
``SyncVectorEnv`` over the single env (a Python loop over envs; a smaller N, it is slow), and
RotorPy's Gymnasium environment (``QuadrotorEnv``, torch-batched, one RK4 step per env step at
its 100 Hz) when a Python with rotorpy is given (``--rotorpy-python``; rotorpy lives in its own
venv so the project's stays lean). Each figure is the median of ``--repeats`` timed runs after a
warm-up; ``uptime``'s load is printed since the machine may be shared.

    PYTHONPATH=src python bench/bench_vector_env.py --num-envs 1024 --rotorpy-python /work/venv-rotorpy/bin/python
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time

import numba
import numpy as np


def _median_rate(step, n_steps: int, repeats: int) -> float:
    """Median over ``repeats`` of env steps (calls of ``step``) per second."""
    step()  # warm-up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_steps):
            step()
        rates.append(n_steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench_compiled(task: str, action: str, n_envs: int, n_steps: int, repeats: int, threads: int) -> dict:
    from aeromanip.envs import AeromanipVectorEnv, kernels

    numba.set_num_threads(threads)
    venv = AeromanipVectorEnv(n_envs, task, action=action)
    venv.reset(seed=0)
    a = np.zeros(venv.action_space.shape, dtype=np.float32)
    if action == "rotor":
        a[:] = venv.setup.rows["est"][kernels.E_A_HOVER : kernels.E_A_HOVER + venv.setup.n_rot]  # hover thrusts
    rate = _median_rate(lambda: venv.step(a), n_steps, repeats)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    engine = f"aeromanip vector env (prange, {threads} thread{'s' if threads > 1 else ''})"
    return {"engine": engine, "task": task, "action": action, "num_envs": n_envs,
            "env_steps_per_s": rate * n_envs, "physics_steps_per_s": rate * n_envs * venv.setup.period}


def bench_sync(task: str, action: str, n_envs: int, n_steps: int, repeats: int) -> dict:
    import gymnasium as gym

    import aeromanip.envs  # noqa: F401

    env_id = {"hover": "aeromanip/Hover-v0", "grab": "aeromanip/Grab-v0"}[task]
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="sync", action=action)
    venv.reset(seed=0)
    a = np.zeros(venv.action_space.shape, dtype=np.float32)
    period = venv.envs[0].unwrapped.setup.period
    rate = _median_rate(lambda: venv.step(a), n_steps, repeats)
    return {"engine": "gymnasium SyncVectorEnv over the single env", "task": task, "action": action,
            "num_envs": n_envs, "env_steps_per_s": rate * n_envs, "physics_steps_per_s": rate * n_envs * period}


ROTORPY = r"""
import json, statistics, sys, time
import numpy as np, torch
from rotorpy.learning.quadrotor_environments import QuadrotorEnv
from rotorpy.vehicles.crazyflie_params import quad_params
n, n_steps, repeats = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
torch.set_num_threads(int(sys.argv[4]))
w0 = float(np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"])))
init = {"x": torch.zeros(n, 3).double(), "v": torch.zeros(n, 3).double(),
        "q": torch.tensor([0, 0, 0, 1]).repeat(n, 1).double(), "w": torch.zeros(n, 3).double(),
        "wind": torch.zeros(n, 3).double(), "rotor_speeds": torch.full((n, 4), w0).double()}
env = QuadrotorEnv(n, initial_states=init, control_mode="cmd_motor_speeds", max_time=1e6,
                   reset_options={"initial_states": "deterministic", "pos_bound": 0, "vel_bound": 0,
                                  "params": "fixed", "randomization_ranges": {}})
env.reset()
a = np.zeros((n, 4), dtype=np.float32)
env.step(a)
rates = []
for _ in range(repeats):
    t0 = time.perf_counter()
    for _ in range(n_steps):
        env.step(a)
    rates.append(n_steps / (time.perf_counter() - t0))
r = statistics.median(rates)
print(json.dumps({"engine": "RotorPy QuadrotorEnv (torch batched, rk4 at 100 Hz)", "task": "hover (quadrotor)",
                  "action": "cmd_motor_speeds", "num_envs": n, "env_steps_per_s": r * n,
                  "physics_steps_per_s": r * n}))
"""


def bench_rotorpy(python: str, n_envs: int, n_steps: int, repeats: int, threads: int) -> dict:
    out = subprocess.run([python, "-c", ROTORPY, str(n_envs), str(n_steps), str(repeats), str(threads)],
                         capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        tail = (out.stderr or out.stdout).strip().splitlines()[-1:]
        return {"engine": "RotorPy QuadrotorEnv", "error": tail[0] if tail else f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=20, help="env steps per timed run (compiled)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sync-envs", type=int, default=64, help="N for SyncVectorEnv (it is slow)")
    ap.add_argument("--sync-steps", type=int, default=20)
    ap.add_argument("--task", default="hover", choices=["hover", "grab"])
    ap.add_argument("--rotorpy-python", default=None, help="a Python with rotorpy installed")
    ap.add_argument("--rotorpy-envs", type=int, default=1024)
    ap.add_argument("--rotorpy-steps", type=int, default=20)
    args = ap.parse_args()
    print(f"numba threads: {numba.get_num_threads()}, cores: {os.cpu_count()}")
    print("load before:", os.getloadavg())
    n_threads = numba.get_num_threads()
    rows = [bench_compiled(args.task, act, args.num_envs, args.steps, args.repeats, n_threads)
            for act in ("attitude", "rotor")]
    if n_threads > 1:  # the prange's scaling
        rows.append(bench_compiled(args.task, "attitude", args.num_envs, args.steps, args.repeats, 1))
    rows.append(bench_sync(args.task, "attitude", args.sync_envs, args.sync_steps, args.repeats))
    if args.rotorpy_python:
        rows.append(bench_rotorpy(args.rotorpy_python, args.rotorpy_envs, args.rotorpy_steps, args.repeats,
                                  numba.get_num_threads()))
    print("load after:", os.getloadavg())
    print("| engine | task | action | N | env-steps/s | physics steps/s |\n|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['engine']} | - | - | - | failed: {r['error']} | - |")
        else:
            print(f"| {r['engine']} | {r['task']} | {r['action']} | {r['num_envs']} | {r['env_steps_per_s']:,.0f} | "
                  f"{r['physics_steps_per_s']:,.0f} |")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
