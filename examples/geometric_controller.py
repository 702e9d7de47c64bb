"""Lee's geometric SE(3) attitude law on the aerial manipulator, written against the public API.

Lee, Leok, McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010:

    e_R     = 1/2 vee(R_d^T R - R^T R_d)
    e_Omega = Omega - R^T R_d Omega_d
    M       = -k_R e_R - k_Omega e_Omega + Omega x J Omega
              - J (hat(Omega) R^T R_d Omega_d - R^T R_d Omega_d_dot)

with J the vehicle's inertia about O_h *at the current arm pose* (``reference.inertia``, the
controller's model, Eq. 11-12 of the paper) and R_d the built-in position loop's desired
attitude (``reference.q_d``; the built-in position loop and arm law run as usual). Omega_d and
Omega_d_dot come from R_d by filtered finite differences (the position loop gives R_d alone).
An aerial manipulator adds one term the quadrotor law does not have: the arm's gravity torque
about O_h, ``reference.arm_torque`` (tau_arm), cancelled as a feed-forward (``ARM_FEEDFORWARD``).

The moment and the position loop's collective thrust go to the built-in allocation as a body
wrench. Run it::

    PYTHONPATH=src python examples/geometric_controller.py [--seed N] [--no-arm-feedforward]

It runs ``grab`` and prints the metrics as JSON on its last line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from aeromanip import Simulator
from aeromanip.simulator import ControllerInfo, Measurement, Reference, Wrench


def rotation(q: np.ndarray) -> np.ndarray:
    """R(q) of a unit quaternion ``[eta, eps]`` (body to world)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of 3-vectors (np.cross costs far more on arrays this small)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class GeometricAttitude:
    """Lee's attitude law (module docstring). ``k_R`` (N m/rad) and ``k_Omega`` (N m s/rad):
    the gains; ``tau_filter`` (s): time constant of the low-pass on the finite-difference
    Omega_d and Omega_d_dot; ``arm_feedforward``: cancel tau_arm."""

    def __init__(self, k_R: float = 40.0, k_Omega: float = 8.0, tau_filter: float = 0.1, arm_feedforward: bool = True):
        self.k_R, self.k_Omega, self.tau_filter, self.arm_feedforward = k_R, k_Omega, tau_filter, arm_feedforward

    def reset(self, info: ControllerInfo) -> None:
        self.dt = info.period  # s, between updates
        self.Rd_prev = None
        self.wd = np.zeros(3)
        self.wd_dot = np.zeros(3)

    def desired_rates(self, Rd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Omega_d (rad/s) and Omega_d_dot (rad/s^2), body-desired axes, from successive R_d."""
        if self.Rd_prev is not None:
            a = self.dt / (self.tau_filter + self.dt)
            w = vee(self.Rd_prev.T @ Rd - Rd.T @ self.Rd_prev) / (2.0 * self.dt)  # small-angle log map
            wd_new = self.wd + a * (w - self.wd)
            self.wd_dot = self.wd_dot + a * ((wd_new - self.wd) / self.dt - self.wd_dot)
            self.wd = wd_new
        self.Rd_prev = Rd
        return self.wd, self.wd_dot

    def update(self, t: float, measurement: Measurement, reference: Reference) -> Wrench:
        R = rotation(measurement.quaternion)
        Rd = rotation(reference.q_d)
        W = measurement.omega
        J = reference.inertia
        Wd, Wd_dot = self.desired_rates(Rd)
        RtRd = R.T @ Rd
        e_R = 0.5 * vee(Rd.T @ R - R.T @ Rd)
        e_W = W - RtRd @ Wd
        M = -self.k_R * e_R - self.k_Omega * e_W + cross(W, J @ W) - J @ (hat(W) @ RtRd @ Wd - RtRd @ Wd_dot)
        if self.arm_feedforward:
            M = M - reference.arm_torque  # the arm's gravity torque about O_h (the paper's Eq. 8)
        return Wrench(force=(0.0, 0.0, reference.f_tot), torque=M, q_track=reference.q_d)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-arm-feedforward", action="store_true")
    args = ap.parse_args()
    law = GeometricAttitude(arm_feedforward=not args.no_arm_feedforward)
    sim = Simulator("grab", law, seed=args.seed)
    metrics = sim.run()
    ee = metrics["ee_error_m"]
    print(f"geometric SE(3) attitude law on grab (seed {args.seed}): grasped {metrics['grasped']}, "
          f"end-effector error {100 * ee:.2f} cm, max tilt {metrics['max_tilt_deg']:.2f} deg, "
          f"status {sim.status.reason}")
    print(json.dumps(metrics))


if __name__ == "__main__":
    main()
