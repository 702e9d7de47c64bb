"""Shared campaign specs for the tests: small and fast (a 3 s grab-like task, few runs)."""

from __future__ import annotations

from pathlib import Path

# A short grab: hover at 1 m from the start, reach at 0.5 s for 1 s, grasp window 0.5 s, end at 3 s.
SHORT_GRAB = """
name = "short-grab"
description = "a 3 s reach and grasp for fast tests"
duration = 3.0
config = ["initial.position=[0.0, 0.0, 1.0]"]

[reference]
times = [0.0]
position = [[0.0, 0.0, 1.0]]
yaw_deg = [0.0]

[arm]
times = [0.0]
theta_deg = [[-80.0, 164.0]]
reach_start = 0.5
reach_duration = 1.0
elbow = "positive"

[object]
enabled = true
position = [0.0, 0.45, 0.74019237886]
grasp_tolerance = 0.03
grasp_window = 0.5
"""


def write_spec(folder: Path, body: str, runs: int = 6, chunk_size: int = 2, controllers=("backstepping", "pd"),
               extra: str = "", seed: int = 7) -> Path:
    """A campaign file in ``folder`` over the short grab with ``body`` appended (varies etc.)."""
    folder = Path(folder)
    (folder / "short-grab.toml").write_text(SHORT_GRAB, encoding="utf-8")
    ctrl = ", ".join(f'"{c}"' for c in controllers)
    text = (f'name = "test"\nscenario = "short-grab.toml"\ncontrollers = [{ctrl}]\nruns = {runs}\n'
            f"seed = {seed}\nchunk_size = {chunk_size}\n{extra}\n{body}\n")
    p = folder / "spec.toml"
    p.write_text(text, encoding="utf-8")
    return p


MISMATCH = """
[[vary]]
field = "body.mass"
dist = "normal"
mean = 0.0
std = 0.1
clip = [-0.2, 0.2]
mode = "relative"

[[vary]]
field = "load.mass"
dist = "uniform"
low = 0.1
high = 0.5

[[vary]]
field = "arm.link2.com"
dist = "uniform"
low = 0.1
high = 0.2
target = "both"

[[vary]]
field = "control.knows_load"
dist = "choice"
values = [true, false]

[[vary]]
field = "scenario.object.position[1]"
dist = "uniform"
low = -0.03
high = 0.03
mode = "offset"

[[vary]]
field = "wind.gust_sigma"
dist = "uniform"
low = 0.0
high = 0.5
"""
