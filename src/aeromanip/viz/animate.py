"""Animation of vehicle, arm and object (side view, world Y-Z plane), controllers side by side.

Drawn from result files: the body is the rotor span through O_h along body y, the arm is the
polyline pivot -> joint origins -> end effector from the chain's forward kinematics at the logged
joint angles (any arm; Eq. 10 corrected for the paper's) and attitude, projected on the world y-z
plane; the object is a cross until
grasped and then rides at the end effector. GIF always (Pillow, which matplotlib depends on); MP4
as well when ``ffmpeg`` is on the PATH.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from aeromanip.analysis.derived import arm_points
from aeromanip.viz.figures import LABEL, ORDER


def _quat_to_R(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _arm_chain(cfg_doc: dict) -> np.ndarray:
    """The packed chain of a result's resolved configuration (config.toml as a document)."""
    from aeromanip.config.loader import config_from_document
    from aeromanip.model.chain import pack_chain
    from aeromanip.vehicle.build import vehicle_spec

    return pack_chain(vehicle_spec(config_from_document(cfg_doc)).arm)


def _polyline(ts: dict, chain: np.ndarray) -> np.ndarray:
    """Per logged row the arm's points in body axes (N, k, 3); a joint origin that coincides
    with the point before it (the paper's first joint sits on the pivot) is drawn once."""
    pts = arm_points(np.asarray(ts["theta"]).reshape(len(ts["time"]), -1), chain)
    if pts.shape[1] == 0:
        return pts
    keep = [0] + [k for k in range(1, pts.shape[1]) if np.max(np.abs(pts[:, k] - pts[:, k - 1])) > 1e-12]
    return pts[:, keep]


def _geometry(ts: dict, i: int, arm: np.ndarray, d: float):
    p = ts["position"][i]
    R = _quat_to_R(ts["quaternion"][i])
    body = np.array([[0.0, -d, 0.0], [0.0, d, 0.0]])
    world = lambda v: p + R @ v  # noqa: E731
    links = np.array([world(v) for v in arm[i]]) if arm.shape[1] else np.array([world(np.zeros(3))])
    return np.array([world(b) for b in body]), links


def animate(
    runs: dict, cfg_doc: dict, out: Path, fps: int = 10, speed: float = 2.0, max_frames: int = 240, dpi: int = 72
) -> list[Path]:
    """Write ``<out>.gif`` (and ``<out>.mp4`` with ffmpeg); ``runs`` maps controller -> time series,
    ``speed`` is simulated seconds per wall-clock second of the animation."""
    ctrls = [c for c in ORDER if c in runs] + [c for c in runs if c not in ORDER]
    chain = _arm_chain(cfg_doc)
    d = cfg_doc["rotors"]["radius"]
    t = runs[ctrls[0]]["time"]
    dt_log = float(t[1] - t[0]) if len(t) > 1 else 0.01
    step = max(1, int(round(speed / (fps * dt_log))))
    frames = list(range(0, len(t), step))[:max_frames]
    # an Agg canvas of its own (blitting needs one), leaving the session's pyplot backend alone
    fig = Figure(figsize=(5.0 * len(ctrls), 4.4))
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(ctrls), squeeze=False)
    # the same ranges in every panel, so that the vehicles' motions compare at a glance
    ys = np.concatenate([np.concatenate([runs[c]["position"][:, 1], runs[c]["end_effector"][:, 1]]) for c in ctrls])
    zs = np.concatenate([np.concatenate([runs[c]["position"][:, 2], runs[c]["end_effector"][:, 2]]) for c in ctrls])
    pad = d + 0.15
    artists = []
    for j, c in enumerate(ctrls):
        ts = runs[c]
        ax = axes[0, j]
        ax.set_title(f"({chr(97 + j)}) {LABEL.get(c, c)}")
        ax.set_xlim(ys.min() - pad, ys.max() + pad)
        ax.set_ylim(min(zs.min(), 0.0) - 0.1, zs.max() + 0.3)
        ax.set_aspect("equal")
        ax.set_xlabel("y [m]")
        ax.set_ylabel("z [m]")
        ax.grid(alpha=0.3)
        (body,) = ax.plot([], [], "k-", lw=4, solid_capstyle="round")
        (links,) = ax.plot([], [], "o-", color="tab:orange", lw=2.5, ms=4)
        (path,) = ax.plot([], [], "-", color="tab:blue", lw=0.8, alpha=0.6)
        obj = ts["attrs"].get("object_position_m")
        (objm,) = ax.plot([], [], "rs", ms=7)
        text = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=9)
        artists.append((ts, body, links, path, objm, text, obj, _polyline(ts, chain)))

    for _, *arts, _obj, _arm in artists:
        for a in arts:
            a.set_animated(True)
    fig.tight_layout()
    # draw the static parts (axes, ticks, grid) once; each frame restores them and draws only the
    # moving artists (blitting): about 5 ms a frame instead of 150 ms for a full redraw
    fig.set_dpi(dpi)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for i in frames:
        canvas.restore_region(background)
        for ts, body, links, path, objm, text, obj, arm in artists:
            k = min(i, len(ts["time"]) - 1)
            b, lk = _geometry(ts, k, arm, d)
            body.set_data(b[:, 1], b[:, 2])
            links.set_data(lk[:, 1], lk[:, 2])
            path.set_data(ts["end_effector"][: k + 1, 1], ts["end_effector"][: k + 1, 2])
            if obj is not None:
                pos = lk[-1] if ts["grasped"][k] else np.asarray(obj)
                objm.set_data([pos[1]], [pos[2]])
            text.set_text(f"t = {ts['time'][k]:5.2f} s" + ("   grasped" if ts["grasped"][k] else ""))
            for a in (path, body, links, objm, text):
                a.axes.draw_artist(a)
        images.append(np.asarray(canvas.buffer_rgba())[:, :, :3].copy())
    return write_frames(images, Path(out), fps)


def write_frames(images: list[np.ndarray], out: Path, fps: int) -> list[Path]:
    """RGB frames (H x W x 3 uint8) to ``<out>.gif``, and ``<out>.mp4`` when ffmpeg exists."""
    out.parent.mkdir(parents=True, exist_ok=True)
    gif = out.with_suffix(".gif")
    pil = [Image.fromarray(im).convert("P", palette=Image.Palette.ADAPTIVE, colors=64) for im in images]
    pil[0].save(gif, save_all=True, append_images=pil[1:], duration=int(1000 / fps), loop=0, optimize=False)
    paths = [gif]
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg:
        mp4 = out.with_suffix(".mp4")
        h, w = images[0].shape[:2]
        cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
               "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", str(mp4)]
        subprocess.run(cmd, input=b"".join(np.ascontiguousarray(im).tobytes() for im in images), check=True)
        paths.append(mp4)
    return paths
