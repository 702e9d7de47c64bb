"""The README's figure of backstepping-adaptive's estimates converging (aeromanip.viz.estimates).

    python examples/adaptive_estimate_figure.py [--out docs/figures/adaptive_estimate.png]

The paper's grab with model error the controller is not told of: link 2's CoM at 0.2 m (the
controller assumes l/2 = 0.15 m) and an unknown 0.5 kg load held 3 cm beyond the end effector
along link 2 and 2 cm across it, default sensor noise.
"""

from __future__ import annotations

import argparse

from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.run import simulate_settings
from aeromanip.viz.estimates import estimate_figure

M_LOAD, COM2_TRUE, OFFSET = 0.5, 0.2, (0.0, 0.03, 0.02)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/figures/adaptive_estimate.png")
    a = p.parse_args(argv)
    sc, plant, _ = resolve_run("grab", overrides=[f"load.mass={M_LOAD}", f"arm.link2.com={COM2_TRUE}",
                                                     f"load.offset={list(OFFSET)}"])
    _, belief, _ = resolve_run("grab", overrides=["control.knows_load=false"])
    ri = assemble_run(plant, sc, "backstepping-adaptive", controller_cfg=belief)
    pl = ri.plan
    tr = simulate_settings(ri.setup, ri.sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
    true_links = [0.0, plant.arm.link2.mass * (COM2_TRUE - belief.arm.link2.com)]
    fig = estimate_figure(
        {"time": tr["t"], "load_mass_estimate": tr["load_mass_estimate"],
         "link_moment_estimate": tr["link_moment_estimate"], "grasped": tr["grasped"],
         "load_offset_estimate": tr["load_offset_estimate"]},
        true_load_kg=M_LOAD, true_link_moments=true_links, true_load_offset=OFFSET,
        title=f"grab, link 2 CoM {COM2_TRUE} m (model {belief.arm.link2.com} m), unknown {M_LOAD} kg load "
              f"{1e3 * OFFSET[1]:.0f} mm beyond the end effector",
    )
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
