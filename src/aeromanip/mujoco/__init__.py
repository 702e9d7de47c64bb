"""MuJoCo twin of the vehicle: an MJCF model from the same config and a plant with our state
layout, for independent cross-validation of the floating-base plant and for MuJoCo-based runs.

Needs the optional ``mujoco`` package; importing :mod:`aeromanip.mujoco.mjcf` alone does not.
"""

from __future__ import annotations

from aeromanip.mujoco.mjcf import INERTIA_EPS, inertia_overrides, mjcf_from_config, mujoco_config

__all__ = ["INERTIA_EPS", "MujocoPlant", "inertia_overrides", "mjcf_from_config", "mujoco_config"]


def __getattr__(name: str):
    if name == "MujocoPlant":
        from aeromanip.mujoco.plant import MujocoPlant

        return MujocoPlant
    raise AttributeError(name)
