"""From the ``[control]`` configuration to the controller's gain vector (the numpy edge)."""

from __future__ import annotations

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.control import layout as C
from aeromanip.control.attitude import pd_gains
from aeromanip.control.filters import second_order_transition
from aeromanip.model.properties import mass_properties


def update_period(rate_hz: float, dt: float) -> float:
    """The update period (s) as a whole number of physics steps ``dt`` (s)."""
    return max(1, round(1.0 / (rate_hz * dt))) * dt


def build_cpar(cfg: Config, controller: str | None = None) -> np.ndarray:
    """Gain vector (control/layout.py) for ``cfg``; ``controller`` overrides ``control.controller``.

    The PD's gains are derived from the backstepping gains (``pd_gains``) with ``J0`` = J_tot at
    the initial arm pose, so both laws have the same linearised closed-loop poles about hover."""
    c = cfg.control
    name = c.controller if controller is None else controller
    if name not in C.CONTROLLER_KINDS:
        raise ValueError(f"unknown controller '{name}' (known: {', '.join(C.CONTROLLER_KINDS)})")
    dt = cfg.simulation.dt
    dt_att = update_period(c.attitude_rate, dt)
    dt_pos = update_period(c.position_rate, dt)
    a = c.attitude
    J0 = mass_properties(cfg, np.radians(cfg.initial.theta_deg)).J_tot
    Kp, Kd = pd_gains(np.array(a.k1), np.array(a.k2), J0)
    cpar = np.zeros(C.N_CPAR)
    cpar[C.C_KIND] = C.CONTROLLER_KINDS[name]
    cpar[C.C_KP_POS : C.C_KP_POS + 3] = c.position.kp
    cpar[C.C_KD_POS : C.C_KD_POS + 3] = c.position.kd
    cpar[C.C_KI_POS : C.C_KI_POS + 3] = c.position.ki
    cpar[C.C_I_LIM : C.C_I_LIM + 3] = c.position.integral_limit
    cpar[C.C_TILT_MAX] = np.radians(c.position.tilt_max_deg)
    cpar[C.C_AZ_MIN] = c.position.min_vertical_accel
    cpar[C.C_K1 : C.C_K1 + 3] = a.k1
    cpar[C.C_K2 : C.C_K2 + 3] = a.k2
    cpar[C.C_KP_ATT : C.C_KP_ATT + 9] = Kp.ravel()
    cpar[C.C_KD_ATT : C.C_KD_ATT + 9] = Kd.ravel()
    cpar[C.C_WN_RATE] = a.rate_filter_wn
    cpar[C.C_XI_RATE] = a.rate_filter_xi
    cpar[C.C_PHI_RATE : C.C_PHI_RATE + 4] = second_order_transition(a.rate_filter_wn, a.rate_filter_xi, dt_att).ravel()
    cpar[C.C_WN_QUAT] = a.quat_filter_wn
    cpar[C.C_XI_QUAT] = a.quat_filter_xi
    cpar[C.C_KP_ARM] = c.arm.kp
    cpar[C.C_KD_ARM] = c.arm.kd
    cpar[C.C_USE_JDOT] = a.use_jdot
    cpar[C.C_USE_TAU_ARM_FF] = a.use_tau_arm_ff
    cpar[C.C_USE_RATE_FILTER] = a.use_rate_filter
    cpar[C.C_USE_QUAT_FILTER] = a.use_quat_filter
    cpar[C.C_DT_ATT] = dt_att
    cpar[C.C_DT_POS] = dt_pos
    return cpar
