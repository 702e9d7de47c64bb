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
# # Reading the results
#
# A run folder holds `timeseries.h5` (every logged signal as a dataset with `units` and
# `description` attributes), `config.toml`, `scenario.json`, `meta.json` and `metrics.json`
# ([file formats](../file-formats.md)). This notebook writes one run and reads it back three ways:
# with aeromanip, with h5py, and (as text) with MATLAB.

# %%
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

from aeromanip import load_timeseries

folder = Path(tempfile.mkdtemp(prefix="aeromanip-nb-")) / "grab-bs"
# the command line and run_scenario + write_run write the same folder
subprocess.run([sys.executable, "-m", "aeromanip", "run", "grab", "--controller", "backstepping",
                "--out", str(folder)], check=True, capture_output=True)
sorted(p.name for p in folder.iterdir())

# %%
meta = json.loads((folder / "meta.json").read_text())
{k: meta[k] for k in ("scenario", "controller", "plant", "seed", "version")}

# %% [markdown]
# ## With aeromanip

# %%
ts = load_timeseries(folder)
print(ts["time"].shape, ts["position"].shape, ts["attrs"]["controller"])

# %% [markdown]
# ## With h5py: every dataset with its unit

# %%
with h5py.File(folder / "timeseries.h5") as f:
    for name, d in f.items():
        print(f"{name:24} {str(d.shape):12} {d.attrs['units']:8} {d.attrs['description']}")
    p = f["position"][:]
    t = f["time"][:]
obj = np.asarray(ts["attrs"]["object_position_m"])
print("closest approach of the end effector to the object:",
      f"{100 * np.min(np.linalg.norm(ts['end_effector'] - obj, axis=1)):.2f} cm")

# %% [markdown]
# ## In MATLAB
#
# HDF5 stores arrays row-major and MATLAB reads them column-major, so an `(n, 3)` dataset comes
# out as `3 x n`:
#
# ```matlab
# f = 'grab-bs/timeseries.h5';
# t = h5read(f, '/time');
# p = h5read(f, '/position');                 % 3 x n, metres
# units = h5readatt(f, '/position', 'units');
# h5disp(f)                                   % every dataset and attribute
# plot(t, p(3, :)); xlabel('time [s]'); ylabel(['z [' units ']'])
# ```
