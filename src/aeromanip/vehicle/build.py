"""From a validated configuration to a :class:`~aeromanip.vehicle.spec.VehicleSpec`, and the
vehicle checks the loader runs (rotor layout, hover, arm chain, one initial angle per joint).

The arm is one of four kinds (:func:`arm_kind`): ``"none"`` (``arm.enabled = false``),
``"urdf"`` (``arm.urdf``), ``"joints"`` (``[[arm.joints]]``) or ``"paper"`` (``arm.link1`` /
``arm.link2``, the default). Every problem is a one-line :class:`~aeromanip.errors.VehicleError`
``field = value: reason``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from aeromanip.config.schema import Arm, ArmJoint, Config
from aeromanip.errors import VehicleError
from aeromanip.vehicle import allocation as alloc
from aeromanip.vehicle.spec import MAX_JOINTS, MAX_ROTORS, ArmSpec, JointSpec, RotorSpec, VehicleSpec

UNIT_TOL = 1e-6  # |norm - 1| allowed for a unit vector (rotor direction, joint axis)
_E3 = (0.0, 0.0, 1.0)


def _fmt(value: Any) -> str:
    from aeromanip.config.loader import _fmt as fmt

    return fmt(value)


def _fail(path: str, value: Any, reason: str) -> VehicleError:
    return VehicleError(f"{path} = {_fmt(value)}: {reason}")


# ---------------------------------------------------------------- the arm


def arm_kind(arm: Arm) -> str:
    """``"none"``, ``"urdf"``, ``"joints"`` or ``"paper"`` (see the module doc)."""
    if arm.enabled is False:
        return "none"
    if arm.urdf:
        return "urdf"
    if arm.joints is not None:
        return "joints"
    return "paper"


def _resolve_joint(j: ArmJoint) -> ArmJoint:
    return dataclasses.replace(
        j,
        link=j.link if j.link is not None else f"{j.name}_link",
        origin_xyz=j.origin_xyz if j.origin_xyz is not None else (0.0, 0.0, 0.0),
        origin_rpy_deg=j.origin_rpy_deg if j.origin_rpy_deg is not None else (0.0, 0.0, 0.0),
        lower_deg=j.lower_deg if j.lower_deg is not None else -math.inf,
        upper_deg=j.upper_deg if j.upper_deg is not None else math.inf,
        com=j.com if j.com is not None else (0.0, 0.0, 0.0),
    )


def _urdf_chain(arm: Arm):
    from aeromanip.vehicle.urdf import read_urdf_chain

    assert arm.urdf
    return read_urdf_chain(arm.urdf, arm.tip_link or None, arm.pivot)


def resolve_arm(arm: Arm) -> Arm:
    """The ``[arm]`` section with ``enabled`` set, an absolute ``urdf``, the joints' defaults
    filled and ``torque_limit`` one per joint (from the joints' own limits when not given)."""
    kind = arm_kind(arm)
    arm = dataclasses.replace(arm, enabled=kind != "none")
    own: tuple[float, ...] | None
    if kind == "urdf":
        arm = dataclasses.replace(arm, urdf=str(Path(arm.urdf or "").resolve()))
        own = tuple(j.torque_limit for j in _urdf_chain(arm).arm.joints)
    elif kind == "joints":
        assert arm.joints is not None
        arm = dataclasses.replace(arm, joints=tuple(_resolve_joint(j) for j in arm.joints))
        if arm.torque_limit is None:
            for k, j in enumerate(arm.joints):
                if j.torque_limit is None:
                    raise VehicleError(
                        f"arm.joints[{k}].torque_limit: missing (give it, or one per joint in arm.torque_limit)"
                    )
        own = tuple(float(j.torque_limit or 0.0) for j in arm.joints)
    elif kind == "none":
        own = ()
    else:
        own = None
    n = len(own) if own is not None else 2
    if arm.torque_limit is None:
        if own is None:
            raise VehicleError("arm.torque_limit: missing (one per joint: 2 for the paper arm)")
        return dataclasses.replace(arm, torque_limit=own)
    if len(arm.torque_limit) != n:
        raise _fail(
            "arm.torque_limit",
            arm.torque_limit,
            f"expected a list of {n} values, got {len(arm.torque_limit)} (one per joint)",
        )
    return arm


def _check_vec_unit(path: str, v, what: str = "a unit vector") -> None:
    nrm = float(np.linalg.norm(v))
    if nrm < UNIT_TOL:
        raise _fail(path, tuple(v), "must not be zero")
    if abs(nrm - 1.0) > UNIT_TOL:
        raise _fail(path, tuple(v), f"must be {what} within {UNIT_TOL:g} (norm {nrm:.9g})")


def _joints_arm(arm: Arm) -> ArmSpec:
    joints = arm.joints or ()
    if not joints:
        raise _fail("arm.joints", (), "needs at least one joint (arm.enabled = false: no arm)")
    if len(joints) > MAX_JOINTS:
        raise _fail("arm.joints", f"<{len(joints)} joints>", f"more than MAX_JOINTS = {MAX_JOINTS}")
    seen: dict[str, int] = {}
    specs = []
    for k, j in enumerate(joints):
        j = _resolve_joint(j)
        p = f"arm.joints[{k}]"
        if j.name in seen:
            raise _fail(f"{p}.name", j.name, f"already the name of arm.joints[{seen[j.name]}]")
        seen[j.name] = k
        _check_vec_unit(f"{p}.axis", j.axis)
        I = np.array(j.inertia)
        if not np.allclose(I, I.T, rtol=0, atol=1e-12):
            raise _fail(f"{p}.inertia", j.inertia, "must be symmetric")
        eig = np.linalg.eigvalsh(I)
        if eig.min() < -1e-12:
            raise _fail(
                f"{p}.inertia", j.inertia, f"must be positive semidefinite (smallest eigenvalue {eig.min():.4g})"
            )
        assert j.lower_deg is not None and j.upper_deg is not None
        if j.lower_deg > j.upper_deg:
            raise _fail(f"{p}.upper_deg", j.upper_deg, f"must be >= lower_deg = {j.lower_deg:g} deg")
        if sum(jj.mass for jj in joints[k:]) <= 0:
            raise _fail(
                f"{p}.mass", j.mass, f"no mass beyond joint '{j.name}' (the arm's mass matrix would be singular)"
            )
        assert arm.torque_limit is not None
        specs.append(
            JointSpec(
                name=j.name,
                origin_xyz=tuple(j.origin_xyz or (0.0, 0.0, 0.0)),
                origin_rpy=tuple(math.radians(a) for a in (j.origin_rpy_deg or (0.0, 0.0, 0.0))),
                axis=tuple(j.axis),
                lower=math.radians(j.lower_deg),
                upper=math.radians(j.upper_deg),
                torque_limit=float(arm.torque_limit[k]),
                link_name=j.link or f"{j.name}_link",
                mass=j.mass,
                com=tuple(j.com or (0.0, 0.0, 0.0)),
                inertia=j.inertia,
            )
        )
    tip = len(specs) - 1
    if arm.tip_link:
        names = [s.link_name for s in specs]
        if arm.tip_link not in names:
            raise _fail("arm.tip_link", arm.tip_link, f"not a link of arm.joints (links: {', '.join(names)})")
        tip = names.index(arm.tip_link)
    return ArmSpec(
        pivot=tuple(arm.pivot),
        joints=tuple(specs),
        tip_link=tip,
        tip_offset=tuple(arm.tip_offset or (0.0, 0.0, 0.0)),
        source="config",
    )


def _with_torque_limits(spec: ArmSpec, limits) -> ArmSpec:
    joints = tuple(dataclasses.replace(j, torque_limit=float(t)) for j, t in zip(spec.joints, limits, strict=True))
    return dataclasses.replace(spec, joints=joints)


def arm_spec(cfg: Config) -> ArmSpec | None:
    """The configuration's arm as a serial chain (``None``: no arm); raises :class:`VehicleError`."""
    arm = resolve_arm(cfg.arm)
    kind = arm_kind(arm)
    if kind == "none":
        return None
    if kind == "paper":
        from aeromanip.vehicle.paper_arm import paper_arm_spec

        return paper_arm_spec(arm)
    if kind == "joints":
        return _joints_arm(arm)
    if arm.tip_offset is not None:
        raise _fail("arm.tip_offset", arm.tip_offset, "only for [[arm.joints]] (a URDF arm's tip is arm.tip_link)")
    return _with_torque_limits(_urdf_chain(arm).arm, arm.torque_limit)


# ---------------------------------------------------------------- rotors


def _rotor_field(cfg: Config) -> str:
    return "rotors.positions" if cfg.rotors.positions is not None else "rotors.angles_deg"


def rotor_positions(cfg: Config) -> np.ndarray:
    """Rotor hub positions (n x 3, m, body axes): ``rotors.positions`` or the circle."""
    r = cfg.rotors
    if r.positions is not None:
        return np.array(r.positions, dtype=float).reshape(-1, 3)
    a = np.radians(np.asarray(r.angles_deg, dtype=float))
    return np.column_stack([r.radius * np.cos(a), r.radius * np.sin(a), np.zeros_like(a)])


def rotor_directions(cfg: Config) -> np.ndarray:
    """Unit thrust directions (n x 3, body axes): ``rotors.directions`` or +z_b for every rotor."""
    if cfg.rotors.directions is not None:
        return np.array(cfg.rotors.directions, dtype=float).reshape(-1, 3)
    return np.tile(np.array(_E3), (rotor_positions(cfg).shape[0], 1))


def rotor_specs(cfg: Config) -> tuple[RotorSpec, ...]:
    """One :class:`RotorSpec` per rotor, bounds from ``rotors.thrust_min`` / ``thrust_max``."""
    r = cfg.rotors
    pos, dirs = rotor_positions(cfg), rotor_directions(cfg)
    return tuple(
        RotorSpec(
            position=tuple(float(v) for v in pos[i]),
            direction=tuple(float(v) for v in dirs[i]),
            spin=int(r.spin[i]),
            thrust_min=r.thrust_min,
            thrust_max=r.thrust_max,
            yaw_moment_coefficient=r.yaw_moment_coefficient,
            time_constant=r.time_constant,
        )
        for i in range(min(pos.shape[0], dirs.shape[0], len(r.spin)))
    )


# ---------------------------------------------------------------- the vehicle


_SPECS: dict[tuple[Config, str, str], VehicleSpec] = {}
_SPECS_MAX = 64


def vehicle_spec(cfg: Config, name: str = "vehicle", description: str = "") -> VehicleSpec:
    """The vehicle of a validated configuration. Whatever a URDF fixes to its root link is
    lumped into the body (mass, and inertia about O_h by the parallel-axis theorem).

    Kept per configuration (both are frozen): one run asks for it about eight times (plan,
    parameters, gains), 0.3 ms each. A URDF arm is read again each time (its file may change)."""
    if arm_kind(cfg.arm) == "urdf":
        return _vehicle_spec(cfg, name, description)
    key = (cfg, name, description)
    try:
        return _SPECS[key]
    except KeyError:
        pass
    except TypeError:  # an unhashable field (a list where a tuple belongs): no cache
        return _vehicle_spec(cfg, name, description)
    if len(_SPECS) >= _SPECS_MAX:
        _SPECS.clear()
    spec = _SPECS[key] = _vehicle_spec(cfg, name, description)
    return spec


def _vehicle_spec(cfg: Config, name: str, description: str) -> VehicleSpec:
    arm = resolve_arm(cfg.arm)
    cfg = dataclasses.replace(cfg, arm=arm)
    mass = cfg.body.mass
    J = np.array(cfg.body.inertia, dtype=float)
    extra: dict[str, Any] = {}
    spec = arm_spec(cfg)
    if arm_kind(arm) == "urdf":
        chain = _urdf_chain(arm)
        if chain.root_mass > 0:
            c = np.array(arm.pivot) + np.array(chain.root_com)
            J = J + np.array(chain.root_inertia) + chain.root_mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
            mass += chain.root_mass
        extra.update(urdf=arm.urdf, root_link=chain.root_link, root_link_mass=chain.root_mass)
    return VehicleSpec(
        name=name,
        body_mass=float(mass),
        body_inertia=tuple(tuple(float(v) for v in row) for row in J),
        rotors=rotor_specs(cfg),
        arm=spec,
        description=description,
        extra=extra,
    )


def arm_mass(v: VehicleSpec) -> float:
    """Total mass of the arm's links (kg), 0 without an arm."""
    return 0.0 if v.arm is None else float(sum(j.mass for j in v.arm.joints))


def allocation(v: VehicleSpec) -> np.ndarray:
    """The 6 x n allocation ``B`` of a vehicle (:mod:`aeromanip.vehicle.allocation`)."""
    return alloc.allocation_of(v.rotors)


def _check_rotors(cfg: Config) -> None:
    r = cfg.rotors
    field = _rotor_field(cfg)
    value = r.positions if r.positions is not None else r.angles_deg
    n = len(value)
    if not 4 <= n <= MAX_ROTORS:
        raise _fail(field, value, f"need 4 to {MAX_ROTORS} rotors for thrust, roll, pitch and yaw")
    if len(r.spin) != n:
        raise _fail("rotors.spin", r.spin, f"needs one sign per rotor ({n} in {field})")
    if r.directions is not None:
        if len(r.directions) != n:
            raise _fail("rotors.directions", r.directions, f"needs one direction per rotor ({n} in {field})")
        for i, d in enumerate(r.directions):
            _check_vec_unit(f"rotors.directions[{i}]", d)
    if r.thrust_max <= r.thrust_min:
        raise _fail("rotors.thrust_max", r.thrust_max, f"must exceed rotors.thrust_min = {r.thrust_min} N")
    B = alloc.wrench_matrix(rotor_positions(cfg), rotor_directions(cfg), r.spin, r.yaw_moment_coefficient)
    problem = alloc.layout_problem(B)
    if problem is not None:
        dirs = ", rotors.directions" if r.directions is not None else ""
        raise _fail(
            field,
            value,
            f"layout (with rotors.spin{dirs} and yaw_moment_coefficient) cannot produce independent "
            f"thrust, roll, pitch and yaw ({problem})",
        )


def _check_hover(cfg: Config, v: VehicleSpec) -> None:
    r = cfg.rotors
    g = cfg.environment.gravity
    if g <= 0:
        return
    n = v.n_rotors
    lo, hi = r.thrust_min, r.thrust_max
    m_empty = v.body_mass + arm_mass(v)
    w_full = (m_empty + cfg.load.mass) * g
    w_empty = m_empty * g
    B = allocation(v)
    if np.allclose(B[0:3], np.array(_E3)[:, None], rtol=0, atol=1e-12):  # all rotors push along +z_b
        if n * hi <= w_full:
            raise _fail(
                "rotors.thrust_max",
                hi,
                f"{n} rotors x {hi:g} N = {n * hi:.4g} N cannot hold the vehicle's weight with its load "
                f"({w_full:.4g} N) in hover",
            )
        if n * lo >= w_empty:
            raise _fail(
                "rotors.thrust_min",
                lo,
                f"{n} rotors x {lo:g} N = {n * lo:.4g} N exceeds the vehicle's weight ({w_empty:.4g} N): "
                "it cannot hover",
            )
    for weight, what in ((w_full, "the vehicle's weight with its load"), (w_empty, "the vehicle's weight")):
        if alloc.hover_reachable(B, weight, lo, hi)[0]:
            continue
        if alloc.hover_reachable(B, weight, 0.0, hi)[0]:
            raise _fail(
                "rotors.thrust_min",
                lo,
                f"level hover at {what} ({weight:.4g} N, no torque) needs a rotor below it: it cannot hover",
            )
        raise _fail(
            "rotors.thrust_max",
            hi,
            f"level hover at {what} ({weight:.4g} N, no torque) is out of reach within [{lo:g}, {hi:g}] N per rotor",
        )


def validate_vehicle(cfg: Config) -> VehicleSpec:
    """Check the vehicle of ``cfg`` (rotor layout, arm chain, hover within the thrust bounds, one
    initial joint angle and rate per joint) and return it; raises :class:`VehicleError`."""
    _check_rotors(cfg)
    v = vehicle_spec(cfg)
    n = v.n_joints
    ini = cfg.initial
    for path, value in (("initial.theta_deg", ini.theta_deg), ("initial.theta_rate_deg", ini.theta_rate_deg)):
        if len(value) != n:
            raise _fail(path, value, f"expected a list of {n} values, got {len(value)} (one per joint)")
    _check_hover(cfg, v)
    return v
