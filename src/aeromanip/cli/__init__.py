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
