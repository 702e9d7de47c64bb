"""Speed of the compiled vector env, fixed action: physics steps/s and env-steps/s (medians).

Side by side on the same machine: the compiled vector env (one prange call per step) at each of
``--threads``, Gymnasium's ``SyncVectorEnv`` over the single env (a Python loop over envs; a
smaller N, it is slow), and RotorPy's Gymnasium environment (``QuadrotorEnv``, torch-batched, one
RK4 step per env step at its 100 Hz) when a Python with rotorpy is given (``--rotorpy-python``;
rotorpy lives in its own venv so the project's stays lean: ``python3 -m venv VENV &&
VENV/bin/pip install 'rotorpy[batched]' stable-baselines3``; the batched env needs torch,
torchdiffeq, roma and opt-einsum, its learning module imports stable-baselines3). Each figure is the median of
``--repeats`` timed runs after a warm-up; ``uptime``'s load is printed since the machine may be
shared.

``--base TREE``: the compiled rows also for another checkout's sources (e.g. main), each
measurement in a child process (``PYTHONPATH=TREE/src``; two versions of the package cannot share
a process), the two trees' children interleaved over ``--rounds`` rounds so that both see the
same load; the table gives the median over rounds. ``--profile``: where one step's time goes,
the compiled kernel alone against the whole ``step`` (Python: action check, autoreset, infos,
copies) and cProfile's top entries.

    PYTHONPATH=src python bench/bench_vector_env.py --num-envs 1024 --threads 1,2 --base /work/main \
        --rotorpy-python /work/venv-rotorpy/bin/python

Where the time goes (``--profile``, 2026-12-18, load 7-10): the compiled kernel is 98-99 % of a
step at N = 1024 (Python: the action check, autoreset bookkeeping, infos and copies, about 0.1-0.7
ms of a 45-60 ms step). Inside the kernel an env step costs what the compiled loop's own
``stepping.advance`` costs for its 10 physics steps (measured alone on one env: within noise of
each other), so the vector env's speed is the physics core's (the plant, the attitude and arm
laws, the sensor draws), times the threads, less about 10 % for N = 1024 envs' arrays (about
30 kB each) not fitting in cache.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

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


def profile_step(task: str, n_envs: int, n_steps: int, threads: int) -> None:
    """Print the median time of one ``step`` and of its compiled kernel alone, and cProfile's top."""
    import cProfile
    import pstats

    from aeromanip.envs import AeromanipVectorEnv, kernels

    numba.set_num_threads(threads)
    venv = AeromanipVectorEnv(n_envs, task)
    venv.reset(seed=0)
    a = np.zeros(venv.action_space.shape, dtype=np.float32)
    venv.step(a)
    A = np.zeros(venv.action_space.shape)
    active = np.ones(n_envs, dtype=bool)
    v = venv._a

    def kernel() -> None:
        kernels.env_step_batch(
            venv.setup.plant, A, active, v["x"], v["par"], v["mpar"], v["cpar"], v["cst"], v["sv"], v["ref_t"],
            v["ref_wp"], v["arm_t"], v["arm_wp"], v["dist"], venv._log, venv._metrics, venv._work, venv._kbuf, v["est"],
            venv._obs, venv._out)

    t_step, t_kernel = [], []
    for _ in range(n_steps):  # interleaved, so both see the same load
        t0 = time.perf_counter()
        venv.step(a)
        t1 = time.perf_counter()
        kernel()
        t2 = time.perf_counter()
        t_step.append(t1 - t0)
        t_kernel.append(t2 - t1)
    ts, tk = statistics.median(t_step), statistics.median(t_kernel)
    print(f"profile, N={n_envs}, {threads} thread(s): step {ts * 1e3:.2f} ms, kernel alone {tk * 1e3:.2f} ms, "
          f"the rest (Python) {(ts - tk) * 1e3:.3f} ms = {100 * (ts - tk) / ts:.1f} % of the step")
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(n_steps):
        venv.step(a)
    pr.disable()
    pstats.Stats(pr).sort_stats("tottime").print_stats(8)


def _child_compiled(tree: Path, task: str, action: str, n_envs: int, n_steps: int, repeats: int, threads: int) -> dict:
    """:func:`bench_compiled` in a child process on ``tree``'s sources."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", task, action, str(n_envs), str(n_steps),
           str(repeats), str(threads)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    if out.returncode != 0:
        raise SystemExit(f"child on {tree} failed: {(out.stderr or out.stdout).strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def compiled_rows(args, threads: list[int]) -> list[dict]:
    """The compiled env's rows: in this process, or (``--base``) medians over interleaved children."""
    if not args.base:
        rows = [bench_compiled(args.task, act, args.num_envs, args.steps, args.repeats, threads[-1])
                for act in ("attitude", "rotor")]
        rows += [bench_compiled(args.task, "attitude", args.num_envs, args.steps, args.repeats, t)
                 for t in threads[:-1]]
        return rows
    trees = {"base": Path(args.base).resolve(), "this": Path(__file__).resolve().parents[1]}
    cases = [(act, t) for t in threads for act in ("attitude", "rotor")]
    rates: dict[tuple, list[dict]] = {}
    for r in range(args.rounds):
        for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
            for act, t in cases:
                row = _child_compiled(tree, args.task, act, args.num_envs, args.steps, args.repeats, t)
                rates.setdefault((name, act, t), []).append(row)
                print(f"  {name} {act} {t} thread(s): {row['physics_steps_per_s']:,.0f} physics steps/s", flush=True)
        print(f"round {r + 1}/{args.rounds} done, load {os.getloadavg()}", flush=True)
    rows = []
    for (name, _act, _t), rs in rates.items():
        row = dict(rs[0])
        row["engine"] = f"{row['engine']} [{name}: {trees[name]}]"
        for key in ("env_steps_per_s", "physics_steps_per_s"):
            row[key] = statistics.median(x[key] for x in rs)
        rows.append(row)
    return rows


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        task, action, n, steps, repeats, threads = sys.argv[2:8]
        print(json.dumps(bench_compiled(task, action, int(n), int(steps), int(repeats), int(threads))))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=20, help="env steps per timed run (compiled)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", default=None, help="comma-separated numba thread counts (default: 1 and all)")
    ap.add_argument("--base", default=None, help="another checkout (e.g. /work/main) measured interleaved")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds with --base")
    ap.add_argument("--profile", action="store_true", help="kernel against Python time of one step, cProfile")
    ap.add_argument("--sync-envs", type=int, default=64, help="N for SyncVectorEnv (it is slow)")
    ap.add_argument("--sync-steps", type=int, default=20)
    ap.add_argument("--no-sync", action="store_true", help="leave out SyncVectorEnv")
    ap.add_argument("--task", default="hover", choices=["hover", "grab"])
    ap.add_argument("--rotorpy-python", default=None, help="a Python with rotorpy installed")
    ap.add_argument("--rotorpy-envs", type=int, default=1024)
    ap.add_argument("--rotorpy-steps", type=int, default=20)
    args = ap.parse_args()
    n_all = numba.config.NUMBA_NUM_THREADS
    threads = sorted({1, n_all}) if args.threads is None else [int(t) for t in args.threads.split(",")]
    print(f"numba threads: {threads}, cores: {os.cpu_count()}")
    print("load before:", os.getloadavg())
    if args.profile:
        for t in threads:
            profile_step(args.task, args.num_envs, max(args.steps, 10), t)
    rows = compiled_rows(args, threads)
    if not args.no_sync:
        rows.append(bench_sync(args.task, "attitude", args.sync_envs, args.sync_steps, args.repeats))
    if args.rotorpy_python:
        rows.append(bench_rotorpy(args.rotorpy_python, args.rotorpy_envs, args.rotorpy_steps, args.repeats,
                                  threads[-1]))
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
