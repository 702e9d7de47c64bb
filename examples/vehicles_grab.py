"""The grab task on every shipped vehicle that has an arm, with each attitude law.

Prints the markdown table the README shows (``python examples/vehicles_grab.py``): the scenario
``grab`` with its per-vehicle table (stowed pose, object where the arm reaches from the hover),
seed 0, sensor noise on, the paper plant.
"""

from __future__ import annotations

from aeromanip.runner import run_scenario
from aeromanip.vehicle.build import vehicle_spec
from aeromanip.vehicle.catalog import load_vehicle_config, shipped_vehicles

CONTROLLERS = ("backstepping", "pd")


def main() -> None:
    print("| vehicle | joints | controller | end-effector error [cm] | grasped | max tilt [deg] | max thrust [N] |")
    print("|---|---|---|---|---|---|---|")
    for name in shipped_vehicles():
        n = vehicle_spec(load_vehicle_config(name)).n_joints
        if n == 0:
            continue
        for controller in CONTROLLERS:
            m = run_scenario("grab", controller, vehicle=name, with_log=False).metrics
            grasped = "yes" if m["grasped"] else "no"
            print(
                f"| {name} | {n} | {controller} | {100 * m['ee_error_m']:.2f} | {grasped} | {m['max_tilt_deg']:.2f} |"
                f" {m['max_rotor_thrust_n']:.2f} |"
            )


if __name__ == "__main__":
    main()
