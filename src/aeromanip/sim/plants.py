"""The plants the integrator can step, selected by number.

A plant is chosen by an integer rather than by passing its compiled derivative as a
first-class function: numba's on-disk cache cannot reliably key functions on dispatcher-typed
arguments (a cached entry from another process refers to a dispatcher that no longer exists),
and an integer keeps every compiled signature plain.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import kernel
from aeromanip.model.paper_plant import paper_derivative

PLANT_PAPER = 0
PLANTS = {"paper": PLANT_PAPER}
PLANT_DOCS = {"paper": "the paper's model (Eq. 5-6 corrected): arm as a quasi-static mass distribution"}


@kernel
def plant_derivative(
    plant: int, x: np.ndarray, f_cmd: np.ndarray, tau_j: np.ndarray, dist: np.ndarray, par: np.ndarray, dx: np.ndarray
) -> None:
    """``dx = f(x, u)`` of the selected plant (signature of ``paper_derivative``)."""
    if plant == PLANT_PAPER:
        paper_derivative(x, f_cmd, tau_j, dist, par, dx)
    else:
        for i in range(dx.shape[0]):
            dx[i] = np.nan
