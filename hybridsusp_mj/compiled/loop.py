"""The run loop of every :class:`~hybridsusp_mj.simulator.Simulator`: one numba kernel.

:func:`advance` is the physics step, the only one (``Simulator.step`` is one step of it)::

    every control period from the run's start: health check, record a row
    mj_step1
    at a control tick (step count a multiple of it): measure, control, apply the commands
    elements prepare -> actuator ctrl / biasprm, mj_step2, elements commit, ram <- road

The Suspension's measurement, estimator, built-in controller and elements run inside the kernel
(``c.suspension``). What is written in Python is handed to Python at its stage: a Python
controller's commands (:data:`NEED_COMMANDS`), a Python control tick (:data:`NEED_TICK`),
Python force elements and the energy ledger (:data:`NEED_FORCES`, :data:`NEED_COMMIT`), rows of
Python signal sources (:data:`NEED_ROW`); the next call resumes where the kernel stopped. It
also returns when the window it was given is done, or when something is wrong (a status code
and, in ``info``, what the simulator needs to raise its error).
"""

from __future__ import annotations

import logging
import math

import numba
import numpy as np

from hybridsusp_mj.compiled import kernels_cached
from hybridsusp_mj.compiled.mujoco_c import call_model_data
from hybridsusp_mj.compiled.pyfloat import py_max, py_min
from hybridsusp_mj.control import MEASUREMENT_RECORD
from hybridsusp_mj.controllers.builtin import controller_update
from hybridsusp_mj.controllers.records import BUILTIN_PARAMS, BUILTIN_STATE
from hybridsusp_mj.damper.law import ELEMENT as DAMPER_ELEMENT
from hybridsusp_mj.damper.law import MAP as DAMPER_MAP
from hybridsusp_mj.damper.law import STATE as DAMPER_STATE
from hybridsusp_mj.damper.law import (
    damper_commit,
    damper_prepare,
    damper_set_command,
    inverse_currents,
)
from hybridsusp_mj.damper.law import state_finite as damper_state_finite
from hybridsusp_mj.estimation import (
    KALMAN_STATE,
    LEAKY_INTEGRATOR_PARAMS,
    LEAKY_INTEGRATOR_STATE,
    kalman_update,
    leaky_integrator_update,
)
from hybridsusp_mj.hydraulics.cylinder import CONSTANTS as CYLINDER_CONSTANTS
from hybridsusp_mj.hydraulics.cylinder import STATE as CYLINDER_STATE
from hybridsusp_mj.hydraulics.cylinder import (
    cylinder_commit,
    cylinder_prepare,
    cylinder_set_u,
    cylinder_valve_flow,
)
from hybridsusp_mj.hydraulics.cylinder import state_finite as cylinder_state_finite
from hybridsusp_mj.hydraulics.position_control import (
    CONSTANTS as POSITION_CONTROL_CONSTANTS,
)
from hybridsusp_mj.hydraulics.position_control import STATE as POSITION_CONTROL_STATE
from hybridsusp_mj.hydraulics.position_control import position_controller_update
from hybridsusp_mj.hydraulics.servo import CONSTANTS as SERVO_CONSTANTS
from hybridsusp_mj.hydraulics.servo import STATE as SERVO_STATE
from hybridsusp_mj.hydraulics.servo import servo_step
from hybridsusp_mj.records import new_record

# -- status codes ------------------------------------------------------------------------------
DONE = 0
NEED_COMMANDS = 1
UNHEALTHY = 2
BAD_FORCE = 3
BAD_COMMAND = 4
BAD_VOLTAGE = 5
ROAD_MISMATCH = 6
NEED_TICK = 7  # a Python control tick (``Simulator(control_tick=...)``)
NEED_FORCES = 8  # Python force elements prepare (and the energy ledger's step start)
NEED_COMMIT = 9  # Python force elements commit (and the energy ledger's step)
NEED_ROW = 10  # a control period's row and element checks in Python

# -- where a step stopped (``p.phase``) -----------------------------------------------
PH_START = 0
PH_COMMANDS = 1  # mj_step1 done, measured: waiting for a Python controller's commands
PH_ROW_DONE = 2  # health checked and row recorded: mj_step1 next
PH_TICK_DONE = 3  # the control tick done: the elements prepare next
PH_FORCES_DONE = 4  # every element prepared: mj_step2 next

ESTIMATOR_KALMAN, ESTIMATOR_INTEGRATOR = 0, 1

CONFIG = np.dtype([
    # MuJoCo's C step functions and this simulator's mjModel / mjData (addresses)
    ("step1", "i8"), ("step2", "i8"), ("model_address", "i8"), ("data_address", "i8"),
    ("control_every", "i8"),  # physics steps per control period
    ("record", "i8"),  # 1: rows are recorded
    ("suspension", "i8"),  # 1: the Suspension's measurement, control and elements run here
    ("python_tick", "i8"), ("python_step", "i8"), ("python_row", "i8"),  # 1: that stage is Python's
    # the suspension's hardware and choices
    ("has_cylinder", "i8"), ("damper_controlled", "i8"), ("actuator_controlled", "i8"),
    ("fully_active", "i8"), ("estimator", "i8"), ("true_states", "i8"),
    ("controller_kind", "i8"),  # built-in controller kind, or -1: a Python controller
    # model addresses: sensordata, qpos, dof, actuator and equality indices
    ("adr_body_acc", "i8"), ("adr_wheel_acc", "i8"), ("adr_wheel_travel", "i8"), ("adr_actuator_pos", "i8"),
    ("adr_strut_length", "i8"), ("adr_strut_vel", "i8"), ("adr_tire_force", "i8"),
    ("adr_body_vel", "i8"), ("adr_wheel_vel", "i8"),
    ("ram_qpos", "i8"), ("ram_dof", "i8"), ("strut_dof", "i8"), ("actuator_qpos", "i8"), ("actuator_dof", "i8"),
    ("damper_actuator", "i8"), ("cylinder_actuator", "i8"), ("active_actuator", "i8"),
    ("lock", "i8"), ("lock_qpos", "i8"),
    # constants (SI units)
    ("h", "f8"), ("gravity", "f8"), ("design_wheel_height", "f8"), ("ram_mass", "f8"),
    ("kinetic_energy_limit", "f8"), ("equality_violation_limit", "f8"), ("lock_qpos0", "f8"),
    ("actuator_operating_point", "f8"), ("actuator_stroke", "f8"), ("static_pressure", "f8"),
    ("active_lag_decay", "f8"),  # per control period, of the fully active force's first-order lag
    ("active_force_limit", "f8"), ("supply_pressure", "f8"),
])
"""The loop's configuration for one run: the engine's part (set by the simulator) and the
suspension's (set by its program)."""

SUSPENSION_STATE = np.dtype([
    ("active_force", "f8"),  # the fully active force after its lag (N)
    ("actuator_reference", "f8"),  # the series actuator's position reference (m)
    ("valve_voltage", "f8"),  # the position controller's last output (V)
])
"""The suspension's own tick state (the Suspension owns the record)."""

STATE = np.dtype([
    ("ram_vel", "f8"),  # the prescribed ram velocity (m/s)
    ("time", "f8"),  # MuJoCo's time, accumulated as mj_step does (time += h)
    ("lock_violation", "f8"),  # the actuator lock's efc_pos at the last mj_step1 (m)
    # the body's and the wheel's velocity sensors at the last row (m/s) and the physics steps
    # since: a row's accelerations are the mean accelerations since the last row
    ("row_body_vel", "f8"), ("row_wheel_vel", "f8"), ("row_steps", "i8"),
])
"""The engine's loop state that lives between runs (the simulator owns the record)."""

PROGRESS = np.dtype([
    ("step", "i8"),  # the simulator's step count
    ("row", "i8"),  # rows written into ``rows``
    ("noise_row", "i8"),  # noise rows used
    ("phase", "i8"),  # where the current step stopped: PH_*
    ("skip_first", "i8"),  # 1: the first period's check and row came from a checkpoint
    ("done", "i8"),  # physics steps done in this call
    ("run_start", "i8"),  # step count at the run's start: rows every control period from it
])
"""Where a run is (one per run)."""


MEASUREMENTS = MEASUREMENT_RECORD
"""What the controller is given at a tick (:class:`hybridsusp_mj.control.Measurements`), noise
and estimates included; the commands come back in a ``control.COMMAND_RECORD``."""

SENSOR_SIGNALS = ("body_acc", "wheel_acc", "wheel_travel", "actuator_pos", "strut_length", "strut_vel",
                  "tire_force", "road")
"""What the rig measures (SI units, accelerations without gravity), the first columns of every row.
In a row the two accelerations are the mean accelerations since the last row, the velocity
sensors' change over that time (an accelerometer with a boxcar anti-aliasing filter over the
sampling period), so that ride metrics see the accelerations the bodies really had: a single
accelerometer sample folds what the control period's command steps put into the body at 1 kHz
and its harmonics down onto 0 Hz and the W_k band, and MuJoCo's implicit damping makes the
velocity change, not the sampled ``qacc``, the acceleration of the step. A controller reads the
accelerometers' samples at its tick (a mean would delay them by half a period, which its
estimator's model has no term for)."""
SUSPENSION_SIGNALS = ("damper_force", "damper_current_c", "damper_current_r", "damper_power",
                      "actuator_reference", "active_force", "active_power")
"""The Suspension's inputs and powers, the next columns."""
CYLINDER_SIGNALS = ("cylinder_pressure", "valve_voltage", "hydraulic_power", "valve_flow", "rod_power")
"""The hydraulic cylinder's signals, last, where the suspension has one."""

INFO_SIZE = 4




@numba.njit(cache=True)
def closure_violation(site_xpos, connects, eq_active, lock, lock_violation):
    """Largest loop-closure error (m) of the active equalities at the last ``mj_step1``: each
    site connect's offset per axis, and the actuator lock's ``efc_pos`` (``lock_violation``)."""
    worst = 0.0
    for k in range(connects.shape[0]):
        if eq_active[connects[k, 0]]:
            a, b = connects[k, 1], connects[k, 2]
            for j in range(3):
                worst = max(worst, abs(site_xpos[a, j] - site_xpos[b, j]))
    if eq_active[lock]:
        worst = max(worst, abs(lock_violation))
    return worst


@numba.njit(cache=True)
def _healthy(c, s, qpos, qvel, qacc, warnings, warnings0, energy, site_xpos,
             connects, eq_active, ds, cs):
    """The state check of every control period: MuJoCo's instability warnings unchanged,
    ``qpos``, ``qvel``, ``qacc`` and the kernel elements' states finite (a sum is not finite
    when a term is not), no loop-closure violation beyond the limit, the rig's kinetic energy
    (without the prescribed ram) within the limit. :meth:`Simulator.check_health` names the
    culprit when this fails."""
    for k in range(warnings0.shape[0]):
        if warnings[warnings0[k, 0]] != warnings0[k, 1]:
            return False
    total = 0.0
    for k in range(qpos.size):
        total += qpos[k]
    for k in range(qvel.size):
        total += qvel[k]
    for k in range(qacc.size):
        total += qacc[k]
    if c.suspension:
        if not damper_state_finite(ds):
            return False
        if c.has_cylinder and not cylinder_state_finite(cs):
            return False
    if not math.isfinite(total):
        return False
    violation = closure_violation(site_xpos, connects, eq_active, c.lock, s.lock_violation)
    if not violation <= c.equality_violation_limit:
        return False
    v = s.ram_vel
    return energy[1] - 0.5 * c.ram_mass * v * v <= c.kinetic_energy_limit


@numba.njit(cache=True)
def mean_acc(velocity, velocity_before, steps, h, sample):
    """The mean acceleration over ``steps`` physics steps of ``h`` from the velocity change; the
    accelerometer's ``sample`` where no step was taken yet."""
    return (velocity - velocity_before) / (steps * h) if steps > 0 else sample


@numba.njit(cache=True)
def _measure(c, ss, sensordata, qpos, noise, noise_index, noise_row, y, ds, cs,
             kalman_transition, kalman_state, integrator_params, integrator_state):
    """The control tick's measurements: sensors plus their noise, the estimators advanced, into ``y``."""
    g = c.gravity
    body_acc = sensordata[c.adr_body_acc] - g
    wheel_acc = sensordata[c.adr_wheel_acc] - g
    wheel_travel = sensordata[c.adr_wheel_travel] - c.design_wheel_height
    actuator_pos = sensordata[c.adr_actuator_pos]
    strut_vel = sensordata[c.adr_strut_vel]
    cylinder_pressure = cs[0]["p_c"] if c.has_cylinder else c.static_pressure
    # noise in NOISY_SIGNALS order: body_acc, wheel_acc, wheel_travel, strut_vel, actuator_pos,
    # cylinder_pressure
    for j in range(noise_index.size):
        e = noise[noise_row, j]
        k = noise_index[j]
        if k == 0:
            body_acc = body_acc + e
        elif k == 1:
            wheel_acc = wheel_acc + e
        elif k == 2:
            wheel_travel = wheel_travel + e
        elif k == 3:
            strut_vel = strut_vel + e
        elif k == 4:
            actuator_pos = actuator_pos + e
        else:
            cylinder_pressure = cylinder_pressure + e
    leaky_integrator_update(integrator_params, integrator_state, body_acc, wheel_acc)
    kalman = c.estimator == ESTIMATOR_KALMAN
    if kalman:
        u1 = actuator_pos - c.actuator_operating_point if c.actuator_controlled else 0.0
        kalman_update(kalman_transition, kalman_state, body_acc, wheel_acc, wheel_travel, ss.active_force, u1)
    if c.true_states:
        body_vel = sensordata[c.adr_body_vel]
        wheel_vel = sensordata[c.adr_wheel_vel]
    elif kalman:
        body_vel = kalman_state[0]["body_vel"]
        wheel_vel = kalman_state[0]["wheel_vel"]
    else:
        body_vel = integrator_state[0]["body_vel"]
        wheel_vel = integrator_state[0]["wheel_vel"]
    m = y[0]
    m.body_acc = body_acc
    m.wheel_acc = wheel_acc
    m.wheel_travel = wheel_travel
    m.strut_vel = strut_vel
    m.actuator_pos = actuator_pos
    m.cylinder_pressure = cylinder_pressure
    m.current_c = ds[0]["current_c"]
    m.current_r = ds[0]["current_r"]
    m.body_vel = body_vel
    m.wheel_vel = wheel_vel


@numba.njit(cache=True)
def _apply(c, ss, ctrl, eq_data, y, commands, info, damper_law, damper_table, ds, cp, cs, pcp, pcs, svc, svs):
    """After the controller: its commands to the damper, the series actuator's position
    controller or servo, and the parallel force. Returns a status code."""
    cmd = commands[0]
    # Commands' own checks, in its order
    for k, (given, value) in enumerate(((cmd.has_actuator_reference, cmd.actuator_reference),
                                        (cmd.has_damper_force, cmd.damper_force),
                                        (cmd.has_active_force, cmd.active_force))):
        if given and not math.isfinite(value):
            info[0] = k
            info[1] = value
            return BAD_COMMAND
    if c.damper_controlled:
        if cmd.has_damper_currents:
            i_c, i_r = cmd.damper_current_c, cmd.damper_current_r
            if not (math.isfinite(i_c) and math.isfinite(i_r)):
                info[0] = 3
                info[1] = i_c
                info[2] = i_r
                return BAD_COMMAND
            damper_set_command(damper_law, ds, i_c, i_r)
        elif cmd.has_damper_force:
            i_c, i_r = inverse_currents(damper_law, damper_table, cmd.damper_force, y[0].strut_vel)
            damper_set_command(damper_law, ds, i_c, i_r)
    if c.actuator_controlled:
        ref = cmd.actuator_reference if cmd.has_actuator_reference else c.actuator_operating_point
        x_ref = py_min(py_max(ref, 0.0), c.actuator_stroke)
        ss.actuator_reference = x_ref
        if c.has_cylinder:
            u = position_controller_update(pcp, pcs, x_ref, y[0].actuator_pos, y[0].cylinder_pressure, False, 0.0)
            ss.valve_voltage = u
            if math.isnan(u):
                return BAD_VOLTAGE
            cylinder_set_u(cp, cs, u)
        else:  # the eq. 14 servo imposes its position through the actuator lock
            x, _ = servo_step(svc, svs, x_ref)
            eq_data[c.lock, 0] = x
    if c.fully_active:
        limit = c.active_force_limit
        force = cmd.active_force if cmd.has_active_force and cmd.active_force != 0.0 else 0.0
        demand = py_min(py_max(force, -limit), limit)
        a = c.active_lag_decay
        ss.active_force = a * ss.active_force + (1 - a) * demand
        ctrl[c.active_actuator] = ss.active_force
    return DONE


@numba.njit(cache=True)
def _start_row_period(c, s, sensordata, step):
    """A row was taken at physics step ``step``: the next row's mean accelerations count from the
    velocity sensors now, which hold the last mj_step1's state (one step behind), or at step 0
    the simulator's mj_forward of the current one (a step less to count)."""
    s.row_body_vel = sensordata[c.adr_body_vel]
    s.row_wheel_vel = sensordata[c.adr_wheel_vel]
    s.row_steps = -1 if step == 0 else 0


@numba.njit(cache=True)
def _record_sensors(c, s, sensordata, qpos, rows, row):
    """The engine's part of a row: ``Simulator.sensor_measurements()`` (:data:`SENSOR_SIGNALS`)."""
    g = c.gravity
    rows[0, row] = mean_acc(sensordata[c.adr_body_vel], s.row_body_vel, s.row_steps, c.h,
                            sensordata[c.adr_body_acc] - g)
    rows[1, row] = mean_acc(sensordata[c.adr_wheel_vel], s.row_wheel_vel, s.row_steps, c.h,
                            sensordata[c.adr_wheel_acc] - g)
    rows[2, row] = sensordata[c.adr_wheel_travel] - c.design_wheel_height
    rows[3, row] = sensordata[c.adr_actuator_pos]
    rows[4, row] = sensordata[c.adr_strut_length]
    rows[5, row] = sensordata[c.adr_strut_vel]
    rows[6, row] = sensordata[c.adr_tire_force]
    rows[7, row] = qpos[c.ram_qpos]


@numba.njit(cache=True)
def _record_suspension(c, ss, sensordata, rows, row, ds, cp, cs):
    """The Suspension's part of a row (:data:`SUSPENSION_SIGNALS`, then
    :data:`CYLINDER_SIGNALS` with a cylinder), after the sensors."""
    damper = ds[0]
    f_d, v = damper["force"], damper["velocity"]
    rows[8, row] = f_d
    rows[9, row] = damper["current_c"]
    rows[10, row] = damper["current_r"]
    rows[11, row] = f_d * v
    rows[12, row] = ss.actuator_reference
    active = ss.active_force
    rows[13, row] = active
    rows[14, row] = active * sensordata[c.adr_strut_vel]
    if c.has_cylinder:
        q_v = cylinder_valve_flow(cp, cs)
        rows[15, row] = cs[0]["p_c"]
        rows[16, row] = cs[0]["u"]
        rows[17, row] = c.supply_pressure * py_max(q_v, 0.0)
        rows[18, row] = q_v
        rows[19, row] = cp[0]["A"] * cs[0]["p_c"] * cs[0]["dx_r"]


@numba.njit(cache=True)
def record_row(config, state, suspension_state, sensordata, qpos, rows, ds, cp, cs):
    """One row (sensors, then the suspension's signals) into column 0 of ``rows``, outside a run."""
    c = config[0]
    _record_sensors(c, state[0], sensordata, qpos, rows, 0)
    _record_suspension(c, suspension_state[0], sensordata, rows, 0, ds, cp, cs)


@numba.njit(cache=True)
def _actuate(ctrl, biasprm, actuator, force, damping, info, element):
    """An element's step force into its MuJoCo actuator: ``ctrl = force``, ``biasprm[2] =
    -damping`` (integrated implicitly by ``mj_step2``); False (and ``info`` = element, force,
    damping) where either is not finite."""
    if not (math.isfinite(force) and math.isfinite(damping)):
        info[0], info[1], info[2] = element, force, damping
        return False
    ctrl[actuator] = force
    biasprm[actuator, 2] = -damping
    return True


@numba.njit(cache=True)
def advance(n_steps, config, state, progress, y, commands, info,
            qpos, qvel, qacc, ctrl, sensordata, biasprm, energy, warnings, warnings0,
            site_xpos, connects, eq_active, eq_data,
            road_start, road_time, road_z, road_v, noise, noise_index, times, rows,
            suspension_state, damper_law, damper_table, dp, ds, cp, cs, pcp, pcs, svc, svs,
            kalman_transition, kalman_state, integrator_params, integrator_state, controller_params, controller_state):
    """Run up to ``n_steps`` physics steps (see the module docstring); returns a status code.

    ``road_*`` is the simulator's road buffer: entry ``k`` is the ram at step count
    ``road_start + k``; the caller gives no more steps than it covers. ``times`` and the
    columns ``rows[signal, row]`` receive the recorded rows from ``progress.row`` on;
    ``noise`` holds the pre-drawn sensor noise, one row per control tick from
    ``progress.noise_row`` on. A status ``NEED_*`` hands one stage of the step to Python
    (``progress.phase`` says where to resume); the next call carries on from there.
    """
    c, s, p = config[0], state[0], progress[0]
    ss = suspension_state[0]
    step1, step2 = c.step1, c.step2
    m, d = c.model_address, c.data_address
    every = c.control_every
    suspension = c.suspension != 0
    python_tick = c.python_tick != 0
    python_step = c.python_step != 0
    python_row = c.python_row != 0
    controller_kind = c.controller_kind
    has_cylinder = c.has_cylinder
    h = c.h
    strut_v = c.strut_dof
    act_q, act_v = c.actuator_qpos, c.actuator_dof
    damper_act, cylinder_act = c.damper_actuator, c.cylinder_actuator
    ram_q, ram_v = c.ram_qpos, c.ram_dof
    lock, lock_q, lock_q0 = c.lock, c.lock_qpos, c.lock_qpos0
    done = 0
    while done < n_steps:
        n = p.step
        phase = p.phase
        if phase == PH_START:
            if (n - p.run_start) % every == 0:
                if p.skip_first == 1:  # the row the checkpoint holds
                    p.skip_first = 0
                    _start_row_period(c, s, sensordata, n)
                else:
                    if not _healthy(c, s, qpos, qvel, qacc, warnings, warnings0, energy,
                                    site_xpos, connects, eq_active, ds, cs):
                        return UNHEALTHY
                    if c.record:
                        row = p.row
                        times[row] = s.time
                        _record_sensors(c, s, sensordata, qpos, rows, row)
                        if suspension:
                            _record_suspension(c, ss, sensordata, rows, row, ds, cp, cs)
                        if not python_row:
                            p.row = row + 1
                    _start_row_period(c, s, sensordata, n)
                    if python_row:  # Python fills the rest of the row (and counts it)
                        p.phase = PH_ROW_DONE
                        return NEED_ROW
            phase = PH_ROW_DONE
        if phase == PH_ROW_DONE:
            call_model_data(step1, m, d)
            # the lock's efc_pos of this mj_step1 (a joint equality on one joint)
            s.lock_violation = qpos[lock_q] - lock_q0 - eq_data[lock, 0]
            if n % every == 0:
                if suspension:
                    _measure(c, ss, sensordata, qpos, noise, noise_index, p.noise_row, y,
                             ds, cs, kalman_transition, kalman_state, integrator_params, integrator_state)
                    p.noise_row += 1
                    if controller_kind < 0:
                        p.phase = PH_COMMANDS
                        return NEED_COMMANDS
                    controller_update(controller_kind, controller_params, controller_state, y, commands)
                    status = _apply(c, ss, ctrl, eq_data, y, commands, info, damper_law, damper_table, ds, cp, cs,
                                    pcp, pcs, svc, svs)
                    if status != DONE:
                        return status
                if python_tick:  # after the suspension's own tick
                    p.phase = PH_TICK_DONE
                    return NEED_TICK
            phase = PH_TICK_DONE
        elif phase == PH_COMMANDS:
            # resumed: the Python controller's commands are in ``commands``
            status = _apply(c, ss, ctrl, eq_data, y, commands, info, damper_law, damper_table, ds, cp, cs, pcp, pcs,
                            svc, svs)
            p.phase = PH_TICK_DONE
            if status != DONE:
                return status
            if python_tick:
                return NEED_TICK
            phase = PH_TICK_DONE
        if phase == PH_TICK_DONE:
            if suspension:
                # the Suspension's elements, in its order: the damper on the strut, the cylinder
                f, damping = damper_prepare(damper_law, damper_table, dp, ds, h, qvel[strut_v])
                if not _actuate(ctrl, biasprm, damper_act, f, damping, info, 0):
                    return BAD_FORCE
                if has_cylinder:
                    f, damping = cylinder_prepare(cp, cs, qpos[act_q], qvel[act_v])
                    if not _actuate(ctrl, biasprm, cylinder_act, f, damping, info, 1):
                        return BAD_FORCE
            if python_step:
                p.phase = PH_FORCES_DONE
                return NEED_FORCES
        call_model_data(step2, m, d)
        s.row_steps += 1
        if suspension:
            damper_commit(damper_law, damper_table, dp, ds, h, qvel[strut_v])
            if has_cylinder:
                cylinder_commit(cp, cs, qpos[act_q], qvel[act_v])
        n += 1
        p.step = n
        p.phase = PH_START
        s.time = s.time + h
        # the ram back on the road at t + h (mj_step2 integrated it under the tire force)
        k = n - road_start
        if road_time[k] != s.time:
            info[0] = k
            return ROAD_MISMATCH
        v = road_v[k]
        qpos[ram_q] = road_z[k]
        qvel[ram_v] = v
        s.ram_vel = v
        done += 1
        p.done = done
        if python_step:
            return NEED_COMMIT
    return DONE


_ENTRY_POINTS: dict = {}


def _layout(a) -> tuple:
    """What numba's type of an argument depends on, cheaply: an array's dtype, dimensions and
    contiguity, a scalar's Python type."""
    if isinstance(a, np.ndarray):
        flags = a.flags
        return (a.dtype, a.dtype.isalignedstruct, a.ndim, flags.c_contiguous, flags.f_contiguous, flags.writeable,
                flags.aligned)
    return type(a)


def entry_point(args: tuple):
    """:func:`advance` compiled for ``args``' types, as its machine-code entry point: calling it
    skips numba's type dispatch (tens of microseconds for this many record arguments), which
    matters where Python calls the loop every step or tick. Plain :func:`advance` under
    ``NUMBA_DISABLE_JIT``."""
    if numba.config.DISABLE_JIT:
        return advance
    key = tuple(_layout(a) for a in args)
    found = _ENTRY_POINTS.get(key)
    if found is None:
        signature = tuple(numba.typeof(a) for a in args)
        if signature not in advance.overloads:
            if not kernels_cached():
                logging.getLogger("hybridsusp_mj").warning("compiling kernels, first run only (about a minute)")
            advance.compile(signature)
        found = _ENTRY_POINTS[key] = advance.overloads[signature].entry_point
    return found


def _unused(dtype: np.dtype) -> np.ndarray:
    return new_record(dtype)


NO_CYLINDER = (_unused(CYLINDER_CONSTANTS), _unused(CYLINDER_STATE))
NO_POSITION_CONTROLLER = (_unused(POSITION_CONTROL_CONSTANTS), _unused(POSITION_CONTROL_STATE))
NO_SERVO = (_unused(SERVO_CONSTANTS), _unused(SERVO_STATE))
NO_DAMPER = (_unused(DAMPER_MAP), np.zeros(0), _unused(DAMPER_ELEMENT), _unused(DAMPER_STATE))
NO_KALMAN = (np.zeros((0, 0)), _unused(KALMAN_STATE))
NO_CONTROLLER = (_unused(BUILTIN_PARAMS), _unused(BUILTIN_STATE))
NO_SUSPENSION = (_unused(SUSPENSION_STATE), *NO_DAMPER, *NO_CYLINDER, *NO_POSITION_CONTROLLER, *NO_SERVO, *NO_KALMAN,
                 _unused(LEAKY_INTEGRATOR_PARAMS), _unused(LEAKY_INTEGRATOR_STATE), *NO_CONTROLLER)
"""The kernel arrays of a simulator without a compiled suspension program, of the types a
suspension's have (so that the loop compiles once), never read."""
NO_NOISE_INDEX = np.zeros(0, dtype=np.int64)
NO_NOISE = np.zeros((1, 0))

