"""From the ``[control]`` configuration to the controller's gain vector (the numpy edge)."""

from __future__ import annotations

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.control import layout as C
from aeromanip.control.adaptive import adaptation_roots, reference_inertia
from aeromanip.control.attitude import pd_gains
from aeromanip.control.filters import second_order_transition
from aeromanip.errors import ConfigError
from aeromanip.model.chain import C_N, CHAIN_HEAD, CHAIN_SIZE, CHAIN_STRIDE, CJ_COM
from aeromanip.model.layout import MAX_JOINTS, P_CHAIN, P_M_HEXA
from aeromanip.model.params import build_params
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
    cpar = C.GAINS.zeros()
    g = C.GAINS.view(cpar)
    g.kind = C.CONTROLLER_KINDS[name]
    g.kp_pos = c.position.kp
    g.kd_pos = c.position.kd
    g.ki_pos = c.position.ki
    g.i_lim = c.position.integral_limit
    g.tilt_max = np.radians(c.position.tilt_max_deg)
    g.az_min = c.position.min_vertical_accel
    g.k1 = a.k1
    g.k2 = a.k2
    g.kp_att = Kp.ravel()
    g.kd_att = Kd.ravel()
    g.wn_rate = a.rate_filter_wn
    g.xi_rate = a.rate_filter_xi
    g.phi_rate = second_order_transition(a.rate_filter_wn, a.rate_filter_xi, dt_att).ravel()
    g.wn_quat = a.quat_filter_wn
    g.xi_quat = a.quat_filter_xi
    g.kp_arm = c.arm.kp
    g.kd_arm = c.arm.kd
    g.use_jdot = a.use_jdot
    g.use_tau_arm_ff = a.use_tau_arm_ff
    g.use_rate_filter = a.use_rate_filter
    g.use_quat_filter = a.use_quat_filter
    g.dt_att = dt_att
    g.dt_pos = dt_pos
    if g.kind == C.KIND_BACKSTEPPING_ADAPTIVE:
        ad = c.adaptive
        g.adapt_lambda = adaptation_roots(c.arm.kp, c.arm.kd)[0]
        mpar = build_params(cfg)
        # Gamma per vehicle: the configured gains are per unit of the arm's inertia at the start
        # pose (control/adaptive.py, "Gains per vehicle")
        m_ref = reference_inertia(mpar, np.radians(cfg.initial.theta_deg))
        g.gamma_load = ad.gamma_load / m_ref
        g.gamma_link = ad.gamma_link / m_ref
        g.gamma_load_moment = ad.gamma_load_moment / m_ref
        g.load_mass_max = ad.load_mass_max
        g.load_offset_max = ad.load_offset_max
        g.load_offset_nominal = np.asarray(cfg.load.offset, dtype=float)
        grav = cfg.environment.gravity
        g.thrust_gain = ad.thrust_rate / (grav * grav) if grav > 0.0 else 0.0
        if ad.thrust_filter < dt_att:
            # each stage of Eq. A7's filter is one explicit Euler step per arm update: monotone only
            # for dt_att / tau <= 1 (and unstable beyond 2)
            raise ConfigError(
                f"control.adaptive.thrust_filter: {ad.thrust_filter} s is shorter than the arm update period "
                f"{dt_att} s; it must be at least that"
            )
        g.thrust_filter = ad.thrust_filter
        g.body_mass_error_max = ad.body_mass_error_max
        g.body_mass_nominal = mpar[P_M_HEXA]
        g.link_moment_max = ad.link_moment_max
        # the links' CoMs as the controller's config gives them: the estimates are offsets from these
        # (kept here, not read back from the model, which holds the estimates during a run)
        chain = mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE]
        nj = int(chain[C_N])
        com = np.zeros((MAX_JOINTS, 3))
        for k in range(nj):
            b = CHAIN_HEAD + k * CHAIN_STRIDE + CJ_COM
            com[k] = chain[b : b + 3]
        g.com_nominal = com.ravel()
    return cpar
