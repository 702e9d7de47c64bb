"""An RGB frame of one env: the body (O_h to each rotor), the arm, the object and the reference.

A matplotlib 3D view drawn on an Agg canvas owned by the renderer (no pyplot state, so several
envs can render side by side).
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from aeromanip.analysis.derived import arm_points
from aeromanip.model.layout import X_P, X_Q, X_TH

from .setup import EnvSetup


def _rotmat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class Renderer:
    """Draws frames of one env's vehicle (``size`` in pixels, width and height)."""

    def __init__(self, setup: EnvSetup, size: tuple[int, int] = (480, 480)) -> None:
        self.setup = setup
        self.fig = Figure(figsize=(size[0] / 80, size[1] / 80), dpi=80)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_subplot(projection="3d")

    def frame(self, x: np.ndarray, ref: np.ndarray, grasped: bool) -> np.ndarray:
        s = self.setup
        ax = self.ax
        ax.clear()
        if not np.all(np.isfinite(x)):
            x = np.nan_to_num(x)
        p = x[X_P : X_P + 3]
        R = _rotmat(x[X_Q : X_Q + 4])
        for r in s.rotor_pos:
            seg = np.array([p, p + R @ r])
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="0.2", lw=2)
            ax.scatter(*(p + R @ r), color="tab:blue", s=30)
        ee = p
        if s.n_joints:
            pts = arm_points(x[X_TH : X_TH + s.n_joints][None, :], s.chain)[0]
            w = np.array([p + R @ v for v in pts])
            ax.plot(w[:, 0], w[:, 1], w[:, 2], color="tab:orange", lw=3, marker="o", ms=3)
            ee = w[-1]
        if s.object_position is not None:
            o = ee if grasped else s.object_position
            ax.scatter(*o, color="tab:green", marker="s", s=60)
        ax.scatter(*ref, color="tab:red", marker="x", s=40)
        span = 0.8
        ax.set_xlim(p[0] - span, p[0] + span)
        ax.set_ylim(p[1] - span, p[1] + span)
        ax.set_zlim(max(0.0, p[2] - span), max(0.0, p[2] - span) + 2 * span)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"{s.task} on {s.vehicle}")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        self.fig.clear()
