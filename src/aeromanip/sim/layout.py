"""Memory layout of the simulation loop: settings, metrics, reference, log row and scratch.

Declared once (:class:`~aeromanip.layout.Layout`); :mod:`aeromanip.sim.loop` derives its
``SV_*``, ``M_*``, ``LOG_*`` and ``W_*`` constants from these (the ``R_*`` of the reference
are here, since the controllers, which the loop imports, use them too), io/results.py the HDF5
datasets of a run, docs/layouts.md its tables.
"""

from __future__ import annotations

from aeromanip.control.layout import REFERENCE
from aeromanip.layout import Field, Layout
from aeromanip.model.full_plant import WS_FULL
from aeromanip.model.layout import FIXED, N_RIGID, STATE

SENSOR_NOISE = Layout(
    "sensor_noise",
    "Standard deviations of the sensor noise (the settings' ``noise`` field).",
    [
        Field("position", 1, "m", "position"),
        Field("velocity", 1, "m/s", "velocity"),
        Field("attitude", 1, "rad", "attitude, as a small random rotation"),
        Field("gyro", 1, "rad/s", "body rate"),
        Field("encoder", 1, "rad", "joint angles"),
        Field("encoder_rate", 1, "rad/s", "joint rates"),
    ],
)

SETTINGS = Layout(
    "settings",
    "Run settings vector ``sv`` (filled by sim.run.settings_vector).",
    [
        Field("dt", 1, "s", "physics step"),
        Field("n_steps", 1, "1", "steps to run"),
        Field("log_every", 1, "1", "a log row every this many steps"),
        Field("mode", 1, "1", "MODE_POSITION or MODE_ATTITUDE"),
        Field("tilt_limit", 1, "rad", "divergence: tilt beyond this"),
        Field("box", 1, "m", "divergence: |p| beyond this on any axis"),
        Field("object", 3, "m", "object position, world axes"),
        Field("object_on", 1, "1", "1 if the scenario has an object to grasp"),
        Field("grasp_tol", 1, "m", "the gripper closes within this distance of the object"),
        Field("reach_end", 1, "s", "end of the reach motion"),
        Field("grasp_window", 1, "s", "how long after the reach end the gripper may still close"),
        Field("m_load", 1, "kg", "load mass"),
        Field("knows_load", 1, "1", "1: the controller's model gets the load at the grasp"),
        Field("noise", SENSOR_NOISE.size(), "mixed", "sensor noise sigmas", layout=SENSOR_NOISE),
        Field("wind", 3, "m/s", "mean wind, world axes"),
        Field("gust_sigma", 1, "m/s", "gust standard deviation per axis"),
        Field("gust_tau", 1, "s", "gust time constant"),
        Field("seed", 1, "1", "seed of the noise and gust streams"),
        # derived once per run, so that the per-step code does not recompute them
        Field("gust_a", 1, "1", "exp(-dt / tau): one-step decay of the gusts"),
        Field("gust_b", 1, "m/s", "sigma sqrt(1 - a^2): one-step innovation of the gusts"),
        Field("reach_step", 1, "1", "first step at or after the reach end"),
        Field("grasp_last_step", 1, "1", "last step at which the gripper may close"),
        Field("m_load_belief", 1, "kg", "the load mass the controller's model takes at the grasp"),
        Field("cos_tilt_limit", 1, "1", "cos(tilt_limit): the per-step check compares cosines"),
        # pick and place (scenario [place]): the gripper opens at release_step
        Field("place_on", 1, "1", "1 if the scenario places the load (a release after the grasp)"),
        Field("place_target", 3, "m", "where the load is to be set down, world axes"),
        Field("place_tol", 1, "m", "placed: the end effector within this distance of the target at the release"),
        Field("release_step", 1, "1", "the step at which the gripper opens (if it holds the load)"),
    ],
)

METRICS = Layout(
    "metrics",
    "Metrics vector, accumulated on the fly by the loop (analysis.metrics names them).",
    [
        Field("status", 1, "1", "STATUS_OK or the divergence cause"),
        Field("status_step", 1, "1", "step of the divergence (n_steps if none)"),
        Field("grasped", 1, "1", "1 once the gripper has closed"),
        Field("grasp_time", 1, "s", "time of the grasp, NaN if never"),
        Field("ee_error", 1, "m", "end effector to object at the end of the reach (NaN before)"),
        Field("min_ee_dist", 1, "m", "closest approach over the run"),
        Field("max_tilt", 1, "rad", "largest tilt"),
        Field("sum_sq_pos_err", 1, "m^2", "sum over steps of |p - p_ref|^2"),
        Field("n_pos_err", 1, "1", "steps in that sum"),
        Field("max_pos_err", 1, "m", "largest |p - p_ref|"),
        Field("max_thrust", 1, "N", "largest commanded rotor thrust"),
        Field("n_sat", 1, "1", "attitude updates at which the allocation gave something up"),
        Field("n_att", 1, "1", "attitude updates"),
        Field("max_thrust_act", 1, "N", "largest actual rotor thrust"),
        Field("released", 1, "1", "1 once the gripper has opened and let the load go"),
        Field("release_time", 1, "s", "time of the release, NaN if never"),
        Field("placed", 1, "1", "1 if the release put the load within place_tol of the target"),
        Field("place_error", 1, "m",
              "end effector (the load's grasp point) to the place target at the release, NaN if none"),
        Field("load_mass_estimate", 1, "kg",
              "the controller's load mass estimate (controller.load_mass_estimate) just before the release"),
    ],
)


# The log keeps its column order (campaign trajectory files store rows with a column map), so
# its run-time widths come early: the compiled writer offsets the channels after them by
# ``nx + n_rotors + n_joints`` (LOG_ROW.after says which sizes precede each field; tests check it).
LOG_ROW = Layout(
    "log_row",
    "One row of a run's log, every ``log_every`` steps (``nx``: state length).",
    [
        Field("t", 1, "s", "simulation time", dataset="time"),
        Field("x", "nx", "mixed", "true state", layout=STATE),
        Field("f_cmd", "n_rotors", "N", "commanded rotor thrusts (after allocation)", dataset="rotor_command"),
        Field("tau_j", "n_joints", "N m", "commanded joint torques", dataset="joint_torque"),
        Field("q_d", 4, "1", "desired attitude tracked by the attitude law", dataset="desired_quaternion"),
        Field("ref", REFERENCE.size(), "mixed", "position loop reference", layout=REFERENCE),
        Field("alloc_flags", 1, "1", "given up: 1 collective, 2 roll/pitch, 4 yaw", dataset="allocation_flags",
              dtype="int16"),
        Field("grasped", 1, "1", "1 once the gripper has closed on the object", dataset="grasped", dtype="int8"),
        Field("ee", 3, "m", "end effector, world axes", dataset="end_effector"),
        Field("wind", 3, "m/s", "air velocity, world axes", dataset="wind"),
        # after the older channels: the column order of stored trajectories stays as it was
        Field("released", 1, "1", "1 once the gripper has let the load go", dataset="released", dtype="int8"),
        Field("load_mass_estimate", 1, "kg", "the controller's load mass estimate (NaN: it estimates none)",
              dataset="load_mass_estimate"),
        Field("link_moment_estimate", "n_joints", "kg m",
              "the controller's link first-moment error estimates (NaN: it estimates none)",
              dataset="link_moment_estimate"),
        Field("load_offset_estimate", 3, "m",
              "the controller's estimate of the load's CoM offset from the end effector, tip link's frame "
              "(0 with the gripper open; NaN: it estimates none)", dataset="load_offset_estimate"),
        Field("body_mass_estimate", 1, "kg", "the controller's estimate of the body's mass (NaN: it estimates none)",
              dataset="body_mass_estimate"),
    ],
    FIXED,
)

# Scratch of the compiled loop. The rotor commands and the measurement get room for the largest
# vehicle (MAX_ROTORS), so that every offset is a compile-time constant and the scratch has one
# length for every vehicle.
WORK = Layout(
    "work",
    "Scratch ``work`` of the compiled loop (zeroed at the start of a run).",
    [
        Field("ref", REFERENCE.size(), "mixed", "position loop reference at the last position update",
              layout=REFERENCE),
        Field("wrench", 6, "N, N m", "[F_body, tau] handed to the allocation"),
        Field("tau_j", "MAX_JOINTS", "N m", "joint torque commands (first n_joints used, held between arm updates)"),
        Field("f_cmd", "MAX_ROTORS", "N", "rotor thrust commands (first n_rot used, held between updates)"),
        Field("tmp", "WS_FULL + 2*MAX_ROTORS", "mixed",
              "controller scratch: the full model's (chain kinematics, (6+n)^2 system, RNEA), then the "
              "allocation's (2 n_rot)"),
        Field("y", "N_RIGID + 2*MAX_JOINTS + MAX_ROTORS", "mixed",
              "measurement: the state plus sensor noise (first nx used)"),
        Field("alloc_flags", 1, "1", "allocation flags of the last attitude update"),
        Field("min_cos_tilt", 1, "1", "smallest cos(tilt) so far (starts at 2, above any cosine)"),
    ],
    {**FIXED, "WS_FULL": WS_FULL, "N_RIGID": N_RIGID},
)

LAYOUTS = (SETTINGS, SENSOR_NOISE, METRICS, REFERENCE, LOG_ROW, WORK)
