"""Offscreen MuJoCo rendering of a logged run (``aeromanip animate --renderer mujoco``).

The logged states are replayed in the MJCF model of the run's own configuration and drawn by
MuJoCo's renderer through EGL (``MUJOCO_GL=egl`` unless the user chose another backend), side by
side for the controllers, then written as a GIF (MP4 too with ffmpeg). Where no OpenGL context
can be made, :class:`RenderingUnavailableError` says why and the caller falls back to matplotlib.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from aeromanip.viz.animate import write_frames
from aeromanip.viz.figures import ORDER


class RenderingUnavailableError(RuntimeError):
    """MuJoCo cannot render here (no mujoco package, no OpenGL/EGL)."""


def render(runs: dict, cfg_doc: dict, out: Path, fps: int = 10, speed: float = 2.0, size=(360, 320)) -> list[Path]:
    """Write ``<out>.gif`` (and ``.mp4`` with ffmpeg) of the runs (controller -> time series)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco

        from aeromanip.config.loader import config_from_document
        from aeromanip.mujoco.plant import MujocoPlant
    except Exception as exc:  # ImportError, or an OpenGL loader failing at import
        raise RenderingUnavailableError(f"mujoco cannot be imported ({type(exc).__name__}: {exc})") from None
    cfg = config_from_document(cfg_doc)
    ctrls = [c for c in ORDER if c in runs] + [c for c in runs if c not in ORDER]
    w, h = size
    panels = []
    for c in ctrls:
        ts = runs[c]
        obj = ts["attrs"].get("object_position_m")
        plant = MujocoPlant(cfg, object_pos=None if obj is None else np.asarray(obj), visual=True)
        light = plant.model.vis.headlight
        light.ambient[:] = 0.45
        light.diffuse[:] = 0.7
        try:
            renderer = mujoco.Renderer(plant.model, h, w)
        except Exception as exc:
            raise RenderingUnavailableError(f"no OpenGL context for MuJoCo ({type(exc).__name__}: {exc})") from None
        cam = mujoco.MjvCamera()
        cam.azimuth, cam.elevation, cam.distance = 180.0, -10.0, 2.6  # side view along -x_w: +y to the right
        panels.append((ts, plant, renderer, cam))
    t = panels[0][0]["time"]
    dt_log = float(t[1] - t[0]) if len(t) > 1 else 0.01
    step = max(1, int(round(speed / (fps * dt_log))))
    frames = []
    for i in range(0, len(t), step):
        row = []
        for ts, plant, renderer, cam in panels:
            k = min(i, len(ts["time"]) - 1)
            x = np.concatenate(
                [ts["position"][k], ts["velocity"][k], ts["quaternion"][k], ts["rate"][k], ts["theta"][k],
                 ts["theta_rate"][k], ts["rotor_thrust"][k]]
            )
            if ts["grasped"][k] and plant.has_object and not plant.grasped:
                plant.set_state(x)
                plant.grasp()
            plant.set_state(x)
            mujoco.mj_forward(plant.model, plant.data)
            cam.lookat[:] = ts["position"][k]
            renderer.update_scene(plant.data, camera=cam)
            row.append(renderer.render())
        frames.append(np.concatenate(row, axis=1))
    for _, _, renderer, _ in panels:
        renderer.close()
    return write_frames(frames, Path(out), fps)
