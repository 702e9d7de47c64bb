# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A campaign and its report
#
# A small Monte Carlo campaign on the grab: the link's centre of mass and the object's position
# drawn per run, both laws on the same draws. `examples/campaigns/grab-robustness.toml` is the
# full-size version ([campaigns](../campaigns.md)); this one has 16 runs per law so that it runs
# in seconds.

# %%
import subprocess
import sys
import tempfile
from pathlib import Path

folder = Path(tempfile.mkdtemp(prefix="aeromanip-nb-"))
spec = folder / "small.toml"
spec.write_text("""
name = "small-grab"
description = "link 2 centre of mass and object position uncertain"
scenario = "grab"
controllers = ["backstepping", "pd"]
runs = 16
seed = 7
chunk_size = 8

[success]
grasp = true
max_tilt_deg = 30.0

[[vary]]
field = "arm.link2.com"
dist = "uniform"
low = 0.13
high = 0.17
target = "plant"

[[vary]]
field = "scenario.object.position[1]"
dist = "normal"
mean = 0.0
std = 0.01
mode = "offset"
""")


def aeromanip(*args: str) -> str:
    res = subprocess.run([sys.executable, "-m", "aeromanip", *args], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr)
    return res.stdout


aeromanip("campaign", "run", str(spec), "--out", str(folder / "campaign"))
print(aeromanip("campaign", "report", str(folder / "campaign"), "--no-figures"))

# %% [markdown]
# The report's files:

# %%
sorted(p.name for p in (folder / "campaign" / "report").iterdir())
