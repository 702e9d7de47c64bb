"""The closed loop with MuJoCo as the plant: the same compiled controllers, sensors, events,
metrics and log as :func:`aeromanip.sim.loop.simulate`, with the plant stepped by MuJoCo, for any
vehicle (:class:`~aeromanip.mujoco.plant.MujocoPlant` builds its model with ``MjSpec``: any
rotor layout, n joints or none, the rotor lag, the load at the gripper).

The step is driven from Python (MuJoCo's step is a C call): per physics step one compiled
:func:`~aeromanip.sim.loop.tick_control`, one ``mj_step`` (RK4) and one compiled
:func:`~aeromanip.sim.loop.tick_after`, so everything but the plant is the code the compiled
loop runs. The grasp is a weld constraint activated when the gripper closes (the object's grasp
point is put onto the gripper, within the grasp tolerance of where it was, and the object turned
to the gripper's axes, so a CoM ``load.offset`` from its grasp point swings with it); a vehicle
without an arm has no object to grasp.
"""

from __future__ import annotations

import numpy as np

from aeromanip.model.layout import P_N_ROT
from aeromanip.sim import loop as S
from aeromanip.sim.layout import SETTINGS


def simulate_mujoco(setup, sv: np.ndarray, ref_t, ref_wp, arm_t, arm_wp, log: np.ndarray, metrics: np.ndarray):
    """Run ``setup`` (sim.run.ClosedLoop) on MuJoCo with settings ``sv``; fills ``log`` and
    ``metrics`` like the compiled loop. Needs the ``mujoco`` package."""
    from aeromanip.config.loader import ConfigError

    try:
        from aeromanip.mujoco.plant import MujocoPlant
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ConfigError(f"plant 'mujoco': the mujoco package is not installed ({exc.msg})") from None
    if sv[S.SV_PLACE_ON] != 0.0:  # the MuJoCo plant attaches a load at the grasp but cannot yet let it go
        raise ConfigError("plant 'mujoco': a scenario with a [place] (release) runs on the paper or full plant only")
    settings = SETTINGS.view(sv)
    obj = settings.object.copy() if sv[S.SV_OBJECT_ON] != 0.0 else None
    plant = MujocoPlant(setup.cfg, load_attached=setup.cfg.load.attached, object_pos=obj)
    if plant.nx != setup.x0.size:  # the two descriptions of one vehicle must agree (n joints, rotors)
        raise ConfigError(f"plant 'mujoco': model state of {plant.nx} values, the run's has {setup.x0.size}")
    par = plant.par.copy()  # kinematics for the events; the load joins it at the grasp
    mpar = setup.mpar.copy()
    cst = setup.cst.copy()
    dist = setup.dist.copy()
    x = setup.x0.copy()
    plant.set_state(x)
    n = int(par[P_N_ROT])
    work = np.zeros(S.work_size(n, x.size))
    n_steps = int(sv[S.SV_N_STEPS])
    S.start(x, sv, dist, metrics, work)
    f_cmd, tau_j = S.f_cmd_view(work, n, plant.n_joints)
    args = (par, mpar, setup.cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work)
    for k in range(n_steps + 1):
        if S.tick_control(k, x, *args) and plant.has_object:
            plant.grasp()
        if k == n_steps:
            break
        plant.step(f_cmd, tau_j, dist)
        plant.get_state(x)
        if S.tick_after(k, x, sv, dist, metrics) != S.STATUS_OK:
            break
    S.finish(metrics, n_steps)
    return x
