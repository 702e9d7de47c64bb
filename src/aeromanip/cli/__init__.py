"""The ``aeromanip`` command line (:mod:`aeromanip.cli.main`), one module per sub-command."""

from __future__ import annotations

import argparse


def add_vehicle_argument(p: argparse.ArgumentParser) -> None:
    """``--vehicle NAME|FILE``: a shipped vehicle (see ``aeromanip list``) or a vehicle file, merged
    over paper.toml before ``--config`` and ``--set``."""
    p.add_argument(
        "--vehicle",
        default=None,
        metavar="NAME|FILE",
        help="a shipped vehicle (paper, quad, quad-hook, hexa-3dof, hexa-tilted, octo-6dof; see aeromanip list) "
        "or a vehicle .toml file (default: the paper's hexacopter)",
    )


MAX_SEED = 2**53 - 1  # the loop keeps the seed in a double: beyond this, seeds collide


def seed_type(text: str) -> int:
    """An argparse type: a noise seed, an integer in [0, 2^53 - 1] (as ``simulation.seed``)."""
    try:
        value = int(text.strip(), 10) if len(text) <= 40 else None
    except ValueError:
        value = None
    if value is None:
        raise argparse.ArgumentTypeError(f"invalid seed {text[:40]!r}: expected an integer in [0, 2^53 - 1]")
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed {value}: must lie in [0, 2^53 - 1] (as simulation.seed; "
                                         "the loop keeps it in a double, so larger seeds would collide)")
    return value
