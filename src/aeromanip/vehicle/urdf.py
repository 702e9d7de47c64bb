"""Read an arm from a URDF file into an :class:`~aeromanip.vehicle.spec.ArmSpec`.

The chain runs from the URDF's root link to ``tip_link``. ``revolute`` and ``continuous`` joints
become :class:`JointSpec` entries; a ``fixed`` joint merges its child link into its parent
(transforms composed; mass, centre of mass and inertia lumped exactly with the parallel-axis
theorem), so links fixed to the tip (a gripper, a camera) and fixed side branches are kept. The
inertial ``origin`` is applied: a link's CoM is its xyz, its inertia ``R I R^T`` with ``R`` of its
rpy, in the link frame. Joint ``limit`` gives lower / upper (continuous: unlimited) and the
torque limit ``effort`` (required, > 0).

The root link's frame is the body frame moved to ``pivot`` (axes parallel). Whatever is fixed to
the root link does not move with any joint: :func:`read_urdf_chain` returns its lumped mass
properties so the caller can add them to the body (:func:`read_urdf` drops them).

Not supported, refused with a one-line :class:`~aeromanip.errors.VehicleError` naming the file,
the element and the reason: prismatic, floating and planar joints on the path, movable joints off
the root-tip path (branches), closed loops (a link with two parents), more than ``MAX_JOINTS``
movable joints.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromanip.errors import VehicleError
from aeromanip.vehicle.spec import MAX_JOINTS, ArmSpec, JointSpec, Mat3, Vec3

MOVABLE = ("revolute", "continuous")
UNSUPPORTED = ("prismatic", "floating", "planar")
AXIS_TOL = 1e-6


def rpy_matrix(rpy) -> np.ndarray:
    """URDF rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` of fixed-axis roll, pitch, yaw (rad)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(R: np.ndarray) -> Vec3:
    """Roll, pitch, yaw (rad) of a rotation matrix, the inverse of :func:`rpy_matrix`."""
    s = -float(R[2, 0])
    if abs(s) >= 1.0 - 1e-12:  # gimbal lock: put all the turn about z into yaw
        pitch = math.copysign(math.pi / 2, s)
        return (0.0, pitch, math.atan2(-float(R[0, 1]), float(R[1, 1])))
    return (math.atan2(float(R[2, 1]), float(R[2, 2])), math.asin(s), math.atan2(float(R[1, 0]), float(R[0, 0])))


def _vec(a) -> Vec3:
    return (float(a[0]), float(a[1]), float(a[2]))


def _mat(M) -> Mat3:
    return (_vec(M[0]), _vec(M[1]), _vec(M[2]))


@dataclass(frozen=True)
class UrdfArm:
    """An arm read from URDF and the lumped mass properties of what is fixed to its root link."""

    arm: ArmSpec
    root_link: str
    root_mass: float  # kg
    root_com: Vec3  # m, in the root frame (body axes, relative to the pivot)
    root_inertia: Mat3  # kg m^2 about root_com, body axes


@dataclass
class _Inertial:
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # about the CoM, link axes


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    elem: ET.Element


class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, reason: str) -> VehicleError:
        return VehicleError(f"urdf '{self.path}': {where}: {reason}" if where else f"urdf '{self.path}': {reason}")

    def floats(self, elem: ET.Element, attr: str, n: int, default: str | None, where: str) -> np.ndarray:
        raw = elem.get(attr, default)
        if raw is None:
            raise self.fail(where, f"missing attribute {attr}")
        try:
            vals = [float(v) for v in raw.split()]
        except ValueError:
            raise self.fail(where, f"{attr}='{raw}': expected {n} numbers") from None
        if len(vals) != n:
            raise self.fail(where, f"{attr}='{raw}': expected {n} numbers")
        if not all(math.isfinite(v) for v in vals):
            raise self.fail(where, f"{attr}='{raw}': must be finite")
        return np.array(vals)

    def origin(self, parent: ET.Element, where: str) -> tuple[np.ndarray, np.ndarray]:
        o = parent.find("origin")
        if o is None:
            return np.zeros(3), np.zeros(3)
        w = f"{where} <origin>"
        return self.floats(o, "xyz", 3, "0 0 0", w), self.floats(o, "rpy", 3, "0 0 0", w)

    def inertial(self, link: ET.Element) -> _Inertial:
        where = f"<link name='{link.get('name')}'>"
        el = link.find("inertial")
        if el is None:
            return _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
        m_el = el.find("mass")
        mass = 0.0 if m_el is None else float(self.floats(m_el, "value", 1, None, f"{where} <mass>")[0])
        if mass < 0:
            raise self.fail(f"{where} <mass value='{m_el.get('value')}'>", "negative mass")
        xyz, rpy = self.origin(el, f"{where} <inertial>")
        I = np.zeros((3, 3))
        i_el = el.find("inertia")
        if i_el is not None:
            w = f"{where} <inertia>"
            g = {k: float(self.floats(i_el, k, 1, "0", w)[0]) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            I = np.array(
                [[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]]
            )
            eig = np.linalg.eigvalsh(I)
            if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
                raise self.fail(w, f"not positive semidefinite (smallest eigenvalue {eig.min():.4g} kg m^2)")
        R = rpy_matrix(rpy)
        return _Inertial(mass, xyz, R @ I @ R.T)


def _lump(parts: list[tuple[_Inertial, np.ndarray, np.ndarray]]) -> _Inertial:
    """Mass properties of rigidly joined parts; each ``(inertial, R, p)`` places a part's frame in
    the common frame (rotation ``R``, origin ``p``)."""
    m = sum(pi.mass for pi, _, _ in parts)
    if m <= 0:
        return _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    coms = [(pi, R @ pi.com + p, R) for pi, R, p in parts]
    c = sum(pi.mass * ci for pi, ci, _ in coms) / m
    J = np.zeros((3, 3))
    for pi, ci, R in coms:
        d = ci - c
        J += R @ pi.inertia @ R.T + pi.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return _Inertial(m, c, J)


def read_urdf_chain(path: str | Path, tip_link: str | None = None, pivot: Vec3 = (0.0, 0.0, 0.0)) -> UrdfArm:
    """The serial chain from the root link of URDF file ``path`` to ``tip_link`` (default: the
    only leaf link) as an :class:`UrdfArm`; raises :class:`VehicleError` on bad input."""
    p = Path(path)
    rd = _Reader(p)
    from aeromanip.safeio import path_stat, read_text

    st = path_stat(p, "URDF file", VehicleError)  # a path too long to look up is one line, not OSError
    if st is None or not p.is_file():
        raise rd.fail("", "not found" if st is None else "is not a file")

    text = read_text(p, "URDF file", error=VehicleError)  # a regular file of bounded size
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise rd.fail("", f"not valid XML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise rd.fail("", f"cannot read: {exc}") from None
    if root.tag != "robot":
        raise rd.fail("", f"no <robot> element (the document's root is <{root.tag}>)")

    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise rd.fail("<link>", "missing attribute name")
        if name in links:
            raise rd.fail(f"<link name='{name}'>", "defined twice")
        links[name] = el
    if not links:
        raise rd.fail("<robot>", "has no <link>")
    joints: list[_Joint] = []
    parent_of: dict[str, _Joint] = {}
    for el in root.findall("joint"):
        name = el.get("name") or ""
        jtype = el.get("type") or ""
        where = f"<joint name='{name}' type='{jtype}'>"
        pe, ce = el.find("parent"), el.find("child")
        if pe is None or ce is None or not pe.get("link") or not ce.get("link"):
            raise rd.fail(where, "needs <parent link=...> and <child link=...>")
        parent, child = pe.get("link") or "", ce.get("link") or ""
        for ln in (parent, child):
            if ln not in links:
                raise rd.fail(where, f"refers to link '{ln}', which is not defined")
        xyz, rpy = rd.origin(el, where)
        ax_el = el.find("axis")
        axis = np.array([1.0, 0.0, 0.0]) if ax_el is None else rd.floats(ax_el, "xyz", 3, "1 0 0", f"{where} <axis>")
        j = _Joint(name, jtype, parent, child, xyz, rpy, axis, el)
        if child in parent_of:
            raise rd.fail(
                f"<link name='{child}'>",
                f"has two parents (joints '{parent_of[child].name}' and '{name}'): closed loops are not supported",
            )
        parent_of[child] = j
        joints.append(j)

    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        listed = ", ".join(roots) if roots else "none: every link has a parent"
        raise rd.fail("<robot>", f"no unique root link (candidates: {listed})")
    root_name = roots[0]
    children: dict[str, list[_Joint]] = {n: [] for n in links}
    for j in joints:
        children[j.parent].append(j)

    if tip_link is None or tip_link == "":
        leaves = [n for n in links if not children[n]]
        if len(leaves) != 1:
            raise rd.fail("<robot>", f"several leaf links ({', '.join(leaves)}): name the tip link (arm.tip_link)")
        tip_link = leaves[0]
    if tip_link not in links:
        raise rd.fail("<robot>", f"tip link '{tip_link}' not found (links: {', '.join(links)})")

    # the path root -> tip, as joints
    path_joints: list[_Joint] = []
    node = tip_link
    while node != root_name:
        j = parent_of[node]
        path_joints.append(j)
        node = j.parent
    path_joints.reverse()
    on_path = {j.name for j in path_joints}
    for j in joints:
        where = f"<joint name='{j.name}' type='{j.type}'>"
        if j.type not in MOVABLE + UNSUPPORTED + ("fixed",):
            raise rd.fail(where, "unknown joint type")
        if j.name in on_path and j.type in UNSUPPORTED:
            raise rd.fail(where, "unsupported on the arm's path (only revolute, continuous and fixed joints)")
        if j.name not in on_path and j.type != "fixed":
            raise rd.fail(
                where, f"movable joint off the path from '{root_name}' to '{tip_link}' (branches are not supported)"
            )
    movable = [j for j in path_joints if j.type in MOVABLE]
    if not movable:
        raise rd.fail("<robot>", f"no revolute or continuous joint between '{root_name}' and '{tip_link}'")
    if len(movable) > MAX_JOINTS:
        raise rd.fail("<robot>", f"{len(movable)} movable joints on the path, more than MAX_JOINTS = {MAX_JOINTS}")

    # group links into rigid bodies: a body starts at the root and at each movable joint's child;
    # every link gets its pose (R, p) in its body's frame
    body_of: dict[str, int] = {root_name: 0}
    pose: dict[str, tuple[np.ndarray, np.ndarray]] = {root_name: (np.eye(3), np.zeros(3))}
    starts = {j.child: k + 1 for k, j in enumerate(movable)}
    stack = [root_name]
    order = []
    while stack:
        ln = stack.pop()
        order.append(ln)
        for j in children[ln]:
            if j.child in starts:
                body_of[j.child] = starts[j.child]
                pose[j.child] = (np.eye(3), np.zeros(3))
            else:  # fixed joint: the child link is part of its parent's body
                R0, p0 = pose[ln]
                body_of[j.child] = body_of[ln]
                pose[j.child] = (R0 @ rpy_matrix(j.rpy), R0 @ j.xyz + p0)
            stack.append(j.child)
    inertials = {ln: rd.inertial(links[ln]) for ln in links}
    bodies = [_lump([(inertials[ln], *pose[ln]) for ln in order if body_of[ln] == b]) for b in range(len(movable) + 1)]

    beyond = 0.0
    masses_beyond = []
    for b in reversed(bodies[1:]):
        beyond += b.mass
        masses_beyond.append(beyond)
    masses_beyond.reverse()

    specs = []
    for k, j in enumerate(movable):
        where = f"<joint name='{j.name}' type='{j.type}'>"
        nrm = float(np.linalg.norm(j.axis))
        if nrm < AXIS_TOL:
            raise rd.fail(f"{where} <axis>", "zero axis")
        if abs(nrm - 1.0) > AXIS_TOL:
            raise rd.fail(f"{where} <axis>", f"not a unit vector (norm {nrm:.6g})")
        if masses_beyond[k] <= 0:
            raise rd.fail(where, "no mass beyond it (the arm's mass matrix would be singular)")
        lim = j.elem.find("limit")
        if lim is None:
            raise rd.fail(where, "missing <limit effort=...> (the joint's torque limit)")
        effort = float(rd.floats(lim, "effort", 1, None, f"{where} <limit>")[0])
        if effort <= 0:
            raise rd.fail(f"{where} <limit effort='{lim.get('effort')}'>", "effort must be > 0 N m")
        if j.type == "continuous":
            lower, upper = -math.inf, math.inf
        else:
            lower = float(rd.floats(lim, "lower", 1, "0", f"{where} <limit>")[0])
            upper = float(rd.floats(lim, "upper", 1, "0", f"{where} <limit>")[0])
            if lower > upper:
                raise rd.fail(f"{where} <limit>", f"lower {lower:g} > upper {upper:g}")
        # the joint frame in the parent body's frame: the parent link's pose, then the origin
        Rp, pp = pose[j.parent]
        R = Rp @ rpy_matrix(j.rpy)
        b = bodies[k + 1]
        specs.append(
            JointSpec(
                name=j.name,
                origin_xyz=_vec(Rp @ j.xyz + pp),
                origin_rpy=matrix_rpy(R),
                axis=_vec(j.axis),
                lower=lower,
                upper=upper,
                torque_limit=effort,
                link_name=j.child,
                mass=b.mass,
                com=_vec(b.com),
                inertia=_mat(0.5 * (b.inertia + b.inertia.T)),
            )
        )
    _, pt = pose[tip_link]
    arm = ArmSpec(pivot=_vec(pivot), joints=tuple(specs), tip_link=len(specs) - 1, tip_offset=_vec(pt), source=str(p))
    r0 = bodies[0]
    return UrdfArm(arm, root_name, r0.mass, _vec(r0.com), _mat(r0.inertia))


def read_urdf(path: str | Path, tip_link: str | None = None, pivot: Vec3 = (0.0, 0.0, 0.0)) -> ArmSpec:
    """The arm of URDF file ``path`` from its root link to ``tip_link`` (see the module doc)."""
    return read_urdf_chain(path, tip_link, pivot).arm
