"""``aeromanip inspect``: mass properties and hover trim at an arm pose."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable

import numpy as np

from aeromanip.cli import add_vehicle_argument
from aeromanip.config.loader import ConfigError
from aeromanip.model.properties import MassProperties, mass_properties
from aeromanip.vehicle.catalog import choose_vehicle, load_vehicle_config

EXAMPLE = """examples:
  aeromanip inspect --theta 0 0                 arm stretched out along +y_b
  aeromanip inspect --theta -90 0 --grasped     hanging down, carrying the load
  aeromanip inspect --theta 0 0 --json --set arm.link1.mass=0.5
  aeromanip inspect --vehicle octo-6dof --theta 0 80 -140 0 60 0 --grasped
  aeromanip inspect --vehicle quad              no arm: no angles
"""


def _finite_float(text: str) -> float:
    """An argparse type: a finite number (``nan`` and ``inf`` are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite angle in degrees")
    return value


def register(sub: argparse._SubParsersAction, add_config: Callable[[argparse.ArgumentParser], None]) -> None:
    p = sub.add_parser(
        "inspect",
        help="mass properties, arm torque and hover thrust at an arm pose",
        description="Mass properties of the vehicle at an arm pose, in level hover (body axes, SI).",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--theta",
        nargs="+",
        type=_finite_float,
        metavar="T",
        default=None,
        help="joint angles in degrees, one per joint of the vehicle (default: the config's initial pose)",
    )
    p.add_argument("--grasped", action="store_true", help="include the load at the end effector")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    add_vehicle_argument(p)
    add_config(p)
    p.set_defaults(run=run)


def _vec(v: np.ndarray, fmt: str = "{:+.5f}") -> str:
    return "[" + ", ".join(fmt.format(x) for x in v) + "]"


def format_table(mp: MassProperties, thrust_min: float, thrust_max: float) -> str:
    pose = ", ".join(f"{t:g}" for t in np.degrees(mp.theta))
    lines = [
        f"arm pose           theta = ({pose}) deg, load {'attached' if mp.load_attached else 'not attached'}",
        f"m_tot              {mp.m_tot:.4f} kg",
        f"zeta (Eq. 9)       {_vec(mp.zeta)} m   arm CoM w.r.t. O_h, body axes",
        f"vehicle CoM        {_vec(mp.com_total)} m",
        "J_tot (Eq. 11-12)  about O_h, body axes, kg m^2",
    ]
    lines += ["                   " + _vec(row, "{:+.6f}") for row in mp.J_tot]
    lines += [
        f"tau_arm (Eq. 8)    {_vec(mp.tau_arm, '{:+.4f}')} N m in level hover",
        f"hover thrust       {_vec(mp.hover_thrust_per_rotor, '{:.4f}')} N per rotor",
        f"thrust bounds      [{thrust_min:g}, {thrust_max:g}] N; margin {mp.thrust_margin_low:.4f} N below, "
        f"{mp.thrust_margin_high:.4f} N above{'' if mp.hover_feasible else '  (HOVER NOT FEASIBLE: bounds clip it)'}",
        f"end effector       {_vec(mp.end_effector)} m w.r.t. O_h, body axes",
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    choice = choose_vehicle(args.vehicle)
    cfg = load_vehicle_config(args.vehicle, args.config, args.overrides)
    theta_deg = args.theta if args.theta is not None else cfg.initial.theta_deg
    n = len(cfg.initial.theta_deg)
    if len(theta_deg) != n:
        raise ConfigError(
            f"--theta: {len(theta_deg)} angle{'s' if len(theta_deg) != 1 else ''} given, vehicle '{choice.name}' "
            f"has {n} joint{'s' if n != 1 else ''} (one angle in degrees per joint)"
        )
    mp = mass_properties(cfg, np.radians(theta_deg), True if args.grasped else None)
    if args.json:
        print(json.dumps(mp.as_json()))
    else:
        print(format_table(mp, cfg.rotors.thrust_min, cfg.rotors.thrust_max))
    return 0
