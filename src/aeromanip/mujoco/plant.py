"""A MuJoCo plant with our state layout, inputs and disturbances, for any vehicle.

:class:`MujocoPlant` compiles the ``MjSpec`` model of :mod:`aeromanip.mujoco.vehicle_model` (any
rotor layout, thrust directions and spins, any serial arm or none) so that it can stand in for
our compiled plants: the state is our ``x`` (``model/layout.py``: ``n_joints`` angles and rates,
one thrust per rotor), the inputs are the commanded rotor thrusts ``f_cmd`` and joint torques
``tau_j``, the disturbance is our ``dist`` (``[force world, torque body, wind world]``,
``model/paper_plant.py``).

How each term of our plant is expressed in MuJoCo (so that nothing is evaluated once per step
where our plant evaluates it per RK4 stage):

* state: the free joint's qpos is ``[p, q]`` and its qvel ``[v world, omega body]`` (MuJoCo's
  convention for free joints, checked by a test), the hinges carry ``theta``; the thrust of a
  rotor with a lag is its actuator's activation, that of a rotor without one the last command
  clipped to the rotor's bounds.
* rotors: ``general`` actuators with site transmission along each rotor's thrust direction
  (force ``f_i d_i`` at ``r_i``, reaction ``s_i c f_i d_i`` through the gear), ``ctrlrange`` = the
  rotor's thrust bounds, and ``filter`` dynamics with time constant ``T``: ``act_dot =
  (clip(f_cmd) - act) / T`` is integrated by MuJoCo's RK4 together with the rest of the state,
  as in our plant.
* joint torques: motors with ``ctrlrange`` = the torque limits (our saturation).
* drag: damping of the free joint's degrees of freedom, ``-c_v v`` on the world-axes translation
  and ``-c_w omega`` on the body-axes rotation (``dof_damping``; MuJoCo's RK4 treats damping
  explicitly, evaluated at every stage). Wind adds the constant ``c_v v_wind``.
* external force (world) and torque (body): ``qfrc_applied`` on the free joint, whose
  translational generalised force is a world force at O_h and whose rotational one a body-axes
  torque, so both are held in the frames our plant holds them in.
* the load: with ``load_attached`` a point mass at the gripper plus ``load.offset``; otherwise
  (load with mass, arm present) a free object welded there at the grasp (:meth:`MujocoPlant.grasp`).

Joint damping, armature and contacts are off. For a comparison use the vehicle
:attr:`MujocoPlant.vehicle` and the parameter vector :attr:`MujocoPlant.par` (built from it, with
the epsilon link inertia that MuJoCo needs, :func:`~aeromanip.mujoco.vehicle_model.mujoco_ready`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from aeromanip.config.schema import Config
from aeromanip.model import layout as L
from aeromanip.model.paper_plant import D_FORCE, D_TORQUE, D_WIND
from aeromanip.model.params import euler_to_quat, params_of_spec
from aeromanip.mujoco.mjcf import end_effector_world, mujoco_config
from aeromanip.mujoco.vehicle_model import build_spec, mujoco_ready
from aeromanip.quat import quat_derivative, rotmat
from aeromanip.vehicle.build import vehicle_spec


class MujocoPlant:
    """The vehicle of ``cfg`` simulated by MuJoCo (module doc).

    ``load_attached``: the load rides at the gripper (plus ``load.offset``) from the start (a rigid point mass);
    otherwise, when the vehicle has an arm and the load has mass, a free ``object`` body waits to
    be grasped (:meth:`grasp`). ``object_pos``: its world position (default: the end effector at
    ``cfg.initial``). ``visual``: add the rendering geoms (no mass, no collisions)."""

    def __init__(self, cfg: Config, load_attached: bool = False, object_pos=None, visual: bool = False) -> None:
        self.cfg = mujoco_config(cfg)
        self.vehicle = mujoco_ready(vehicle_spec(self.cfg))
        self.load_attached = bool(load_attached)
        self.par = params_of_spec(self.vehicle, self.cfg, load_attached=self.load_attached)
        v = self.vehicle
        m_load = float(self.cfg.load.mass) if v.arm is not None else 0.0
        with_object = (not self.load_attached) and m_load > 0.0
        p_obj = None
        if with_object:
            p_obj = end_effector_world(self.cfg) if object_pos is None else np.asarray(object_pos, dtype=float)
        ini = self.cfg.initial
        pose = (ini.position, euler_to_quat(*np.radians(ini.attitude_deg)))
        self.spec = build_spec(
            v,
            self.cfg.environment.gravity,
            self.cfg.simulation.dt,
            load_mass=m_load if self.load_attached else 0.0,
            object_mass=m_load if with_object else 0.0,
            object_pos=p_obj,
            pose=pose,
            visual=visual,
            load_offset=self.cfg.load.offset,
        )
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.n_rotors = v.n_rotors
        self.n_joints = v.n_joints
        self.nx = L.state_size(self.n_rotors, self.n_joints)
        self._x_thd = L.x_thd(self.n_joints)
        self._x_f = L.x_rotor(self.n_joints)
        # rotors with a lag carry their thrust as an activation (the rotor actuators come first)
        self._lagged = np.array([r.time_constant > 0.0 for r in v.rotors], dtype=bool)
        self._act = np.array([m.actuator_actadr[i] for i in range(self.n_rotors) if self._lagged[i]], dtype=int)
        self.lag = bool(self._lagged.any())
        self.dt = m.opt.timestep
        self._c_lin = self.cfg.drag.linear
        root = m.joint("root")
        self._q0 = int(root.qposadr[0])
        self._v0 = int(root.dofadr[0])
        names = [f"joint{k + 1}" for k in range(self.n_joints)]
        self._qj = np.array([m.joint(k).qposadr[0] for k in names], dtype=int)
        self._vj = np.array([m.joint(k).dofadr[0] for k in names], dtype=int)
        self._vehicle_dofs = np.r_[np.arange(self._v0, self._v0 + 6), self._vj].astype(int)
        m.dof_damping[self._v0 : self._v0 + 3] = self.cfg.drag.linear
        m.dof_damping[self._v0 + 3 : self._v0 + 6] = self.cfg.drag.angular
        self._f_min = np.array([r.thrust_min for r in v.rotors], dtype=float)
        self._f_max = np.array([r.thrust_max for r in v.rotors], dtype=float)
        self._f_last = np.zeros(self.n_rotors)  # clipped last command (the thrust state without lag)
        self._gripper = m.site("gripper").id if v.arm is not None else -1
        self._load_point = m.site("load_point").id if v.arm is not None else -1
        self.has_object = with_object
        self.grasped = False
        if self.has_object:
            self._obj_body = m.body("object").id
            obj = m.joint("object_free")
            self._obj_q0 = int(obj.qposadr[0])
            self._obj_v0 = int(obj.dofadr[0])
            self._weld = m.equality("grasp").id
        mujoco.mj_forward(m, self.data)

    @property
    def xml(self) -> str:
        """The model as MJCF (``MjSpec.to_xml``), to inspect or load elsewhere."""
        return self.spec.to_xml()

    # ------------------------------------------------------------------ state

    def set_state(self, x: np.ndarray) -> None:
        """Load our state ``x`` into MuJoCo (a grasped object is carried along)."""
        d = self.data
        q0, v0 = self._q0, self._v0
        d.qpos[q0 : q0 + 3] = x[L.X_P : L.X_P + 3]
        d.qpos[q0 + 3 : q0 + 7] = x[L.X_Q : L.X_Q + 4]
        d.qpos[self._qj] = x[L.X_TH : L.X_TH + self.n_joints]
        d.qvel[v0 : v0 + 3] = x[L.X_V : L.X_V + 3]
        d.qvel[v0 + 3 : v0 + 6] = x[L.X_W : L.X_W + 3]
        d.qvel[self._vj] = x[self._x_thd : self._x_thd + self.n_joints]
        f = x[self._x_f : self._x_f + self.n_rotors]
        d.act[self._act] = f[self._lagged]
        self._f_last[:] = f
        if self.grasped:
            self._snap_object()

    def get_state(self, out: np.ndarray | None = None) -> np.ndarray:
        """Our state vector of the current MuJoCo state."""
        d = self.data
        x = np.empty(self.nx) if out is None else out
        q0, v0 = self._q0, self._v0
        x[L.X_P : L.X_P + 3] = d.qpos[q0 : q0 + 3]
        x[L.X_Q : L.X_Q + 4] = d.qpos[q0 + 3 : q0 + 7]
        x[L.X_TH : L.X_TH + self.n_joints] = d.qpos[self._qj]
        x[L.X_V : L.X_V + 3] = d.qvel[v0 : v0 + 3]
        x[L.X_W : L.X_W + 3] = d.qvel[v0 + 3 : v0 + 6]
        x[self._x_thd : self._x_thd + self.n_joints] = d.qvel[self._vj]
        f = x[self._x_f : self._x_f + self.n_rotors]
        f[:] = self._f_last
        f[self._lagged] = d.act[self._act]
        return x

    @property
    def time(self) -> float:
        return float(self.data.time)

    # ------------------------------------------------------------------ inputs

    def _apply_inputs(self, f_cmd, tau_j, dist) -> None:
        d = self.data
        n = self.n_rotors
        d.ctrl[:n] = f_cmd
        d.ctrl[n : n + self.n_joints] = tau_j
        v0 = self._v0
        qf = d.qfrc_applied
        if dist is None:
            qf[v0 : v0 + 6] = 0.0
        else:
            qf[v0 : v0 + 3] = dist[D_FORCE : D_FORCE + 3]
            qf[v0 : v0 + 3] += self._c_lin * np.asarray(dist[D_WIND : D_WIND + 3])
            qf[v0 + 3 : v0 + 6] = dist[D_TORQUE : D_TORQUE + 3]
        # the thrust of a rotor without lag is the clipped command (a lagged one's is overwritten)
        np.clip(f_cmd, self._f_min, self._f_max, out=self._f_last)

    def step(self, f_cmd, tau_j, dist=None, n_steps: int = 1) -> None:
        """Advance ``n_steps`` MuJoCo RK4 steps of ``dt`` with the inputs held (zero-order hold)."""
        self._apply_inputs(f_cmd, tau_j, dist)
        mujoco.mj_step(self.model, self.data, n_steps)

    def accelerations(self, x, f, tau_j, dist=None, dx: np.ndarray | None = None) -> np.ndarray:
        """Our state derivative ``dx`` at ``x`` from MuJoCo's forward dynamics (``mj_forward``).

        ``f``: commanded rotor thrusts (the actuators' controls), as for our plants."""
        self.set_state(x)
        self._apply_inputs(f, tau_j, dist)
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        out = np.zeros(self.nx) if dx is None else dx
        v0 = self._v0
        out[L.X_P : L.X_P + 3] = x[L.X_V : L.X_V + 3]
        out[L.X_V : L.X_V + 3] = d.qacc[v0 : v0 + 3]
        out[L.X_Q : L.X_Q + 4] = quat_derivative(x[L.X_Q : L.X_Q + 4], x[L.X_W : L.X_W + 3])
        out[L.X_W : L.X_W + 3] = d.qacc[v0 + 3 : v0 + 6]
        out[L.X_TH : L.X_TH + self.n_joints] = x[self._x_thd : self._x_thd + self.n_joints]
        out[self._x_thd : self._x_thd + self.n_joints] = d.qacc[self._vj]
        f_dot = out[self._x_f : self._x_f + self.n_rotors]
        f_dot[:] = 0.0
        f_dot[self._lagged] = d.act_dot[self._act]
        return out

    def generalized(self, x, f, tau_j, dist=None) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's mass matrix and right-hand side in *our* generalised velocity
        ``nu = [u = R^T v, omega, theta_dot]``: ``(M, r)`` with ``M nu_dot = r``, comparable
        with ``full_plant.assemble`` term by term.

        MuJoCo's vehicle velocity is ``nu_mj = T nu`` with ``T = diag(R, I, I)``, so
        ``M = T^T M_mj T`` and, since ``u_dot = R^T v_dot - omega x u``,
        ``r = T^T (qfrc_smooth) - M [omega x u, 0, 0]`` (``qfrc_smooth`` = applied + actuator +
        passive - bias, on the vehicle's eight degrees of freedom)."""
        self.accelerations(x, f, tau_j, dist)
        m, d = self.model, self.data
        full = np.zeros((m.nv, m.nv))
        try:
            mujoco.mj_fullM(m, d, full)  # MuJoCo >= 4: (model, data, dst)
        except TypeError:
            mujoco.mj_fullM(m, full, d.qM)  # MuJoCo 3: (model, dst, qM)
        idx = self._vehicle_dofs
        M_mj = full[np.ix_(idx, idx)]
        F_mj = d.qfrc_smooth[idx]
        R = np.array(rotmat(x[L.X_Q : L.X_Q + 4]))
        T = np.eye(6 + self.n_joints)
        T[0:3, 0:3] = R
        M = T.T @ M_mj @ T
        w = x[L.X_W : L.X_W + 3]
        u = R.T @ x[L.X_V : L.X_V + 3]
        s = np.zeros(6 + self.n_joints)
        s[0:3] = np.cross(w, u)
        return M, T.T @ F_mj - M @ s

    # ------------------------------------------------------------------ grasp

    def gripper_position(self) -> np.ndarray:
        """World position of the end effector (after the last step or forward call)."""
        if self._gripper < 0:
            raise RuntimeError("this vehicle has no arm, hence no gripper")
        return self.data.site_xpos[self._gripper].copy()

    def _snap_object(self) -> None:
        """Put the object where the weld holds it: its CoM on the tip link's ``load_point`` (the
        gripper plus ``load.offset``, gripper axes), in that site's orientation, with its velocity
        (weld satisfied)."""
        m, d = self.model, self.data
        d.qvel[self._obj_v0 : self._obj_v0 + 6] = 0.0
        mujoco.mj_forward(m, d)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[self._load_point])
        vel = np.empty(6)  # [angular, linear], world axes
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self._load_point, vel, 0)
        o, v = self._obj_q0, self._obj_v0
        d.qpos[o : o + 3] = d.site_xpos[self._load_point]
        d.qpos[o + 3 : o + 7] = quat
        d.qvel[v : v + 3] = vel[3:6]
        d.qvel[v + 3 : v + 6] = d.site_xmat[self._load_point].reshape(3, 3).T @ vel[0:3]
        mujoco.mj_forward(m, d)

    def object_position(self) -> np.ndarray:
        """World position of the object's CoM (its grasp point plus ``load.offset``, object axes)."""
        if not self.has_object:
            raise RuntimeError("this model has no object (load attached, load mass 0, or no arm)")
        return self.data.xpos[self._obj_body].copy()

    def grasp(self) -> None:
        """Close the gripper: the object is moved onto the gripper (with its velocity), the weld
        is activated, and the object's gravity compensation is switched off, so that from now on
        the vehicle carries it; ``par[P_M_LOAD]`` is set as in our simulation's grasp event."""
        if not self.has_object:
            raise RuntimeError("this model has no object (load attached, load mass 0, or no arm)")
        self._snap_object()
        self.data.eq_active[self._weld] = 1
        self.model.body_gravcomp[self._obj_body] = 0.0
        self.par[L.P_M_LOAD] = self.cfg.load.mass
        self.grasped = True
        mujoco.mj_forward(self.model, self.data)

    def release(self) -> None:
        """Open the gripper: the weld is deactivated and the object falls."""
        if self.has_object:
            self.data.eq_active[self._weld] = 0
            self.par[L.P_M_LOAD] = 0.0
            self.grasped = False
