"""The compiled run loop: :meth:`Simulator.run` with a :class:`Suspension` as one numba kernel.

:func:`advance` repeats, operation for operation, what the Python backend does each physics
step (see :mod:`hybridsusp_mj.simulator`)::

    every control period from the run's start: health check, record a row
    mj_step1
    at a control tick (step count a multiple of it): measure, control, apply the commands
    elements prepare -> actuator ctrl / biasprm, mj_step2, elements commit, ram <- road

It returns to Python when the window it was given is done, when a Python controller has to be
called (:data:`NEED_COMMANDS`, then it resumes where it stopped), or when something is wrong
(a status code and, in ``info``, what :mod:`hybridsusp_mj.compiled.backend` needs to raise the
Python backend's own error).
"""

from __future__ import annotations

import math

import numba

from hybridsusp_mj.compiled.damper import (
    damper_commit,
    damper_inverse_currents,
    damper_prepare,
    damper_set_command,
)
from hybridsusp_mj.compiled.hydraulics import (
    cylinder_commit,
    cylinder_prepare,
    cylinder_set_u,
    cylinder_valve_flow,
    position_controller_update,
)
from hybridsusp_mj.compiled.mujoco_c import call_model_data
from hybridsusp_mj.compiled.pyfloat import py_max, py_min
from hybridsusp_mj.controllers.builtin import controller_update
from hybridsusp_mj.estimation import kalman_update, leaky_integrator_update

# -- status codes ------------------------------------------------------------------------------
DONE = 0
NEED_COMMANDS = 1
UNHEALTHY = 2
BAD_FORCE = 3
BAD_COMMAND = 4
BAD_VOLTAGE = 5
ROAD_MISMATCH = 6

# -- integer configuration (``icfg``) ----------------------------------------------------------
I_STEP1, I_STEP2, I_MODEL, I_DATA = 0, 1, 2, 3
I_EVERY = 4
I_HAS_CYLINDER, I_DAMPER_CONTROLLED, I_ACTUATOR_CONTROLLED, I_FULLY_ACTIVE = 5, 6, 7, 8
I_ESTIMATOR = 9  # 0 Kalman, 1 leaky integrator
I_TRUE_STATES = 10
I_CONTROLLER = 11  # built-in controller kind, or -1: a Python controller
I_RECORD = 12
I_RAM_Q, I_RAM_V = 13, 14
I_S_BODY_ACC, I_S_WHEEL_ACC, I_S_WHEEL_POS, I_S_ACT_POS, I_S_STRUT_LEN, I_S_STRUT_VEL, I_S_TIRE = range(15, 22)
I_S_BODY_VEL, I_S_WHEEL_VEL = 22, 23
I_STRUT_V, I_ACT_Q, I_ACT_V = 24, 25, 26
I_DAMPER_ACT, I_CYLINDER_ACT, I_ACTIVE_ACT = 27, 28, 29
I_LOCK, I_LOCK_QADR = 30, 31
I_SIZE = 32

# -- float configuration (``fcfg``) ------------------------------------------------------------
F_H, F_GRAVITY, F_DESIGN_WHEEL = 0, 1, 2
F_X0, F_STROKE, F_P_STATIC = 3, 4, 5
F_A_ACTIVE, F_ACTIVE_LIMIT = 6, 7
F_RAM_MASS, F_KINETIC_LIMIT, F_EQUALITY_LIMIT = 8, 9, 10
F_P_SUPPLY = 11
F_LOCK_QPOS0 = 12
F_SIZE = 13

# -- tick state (``tick``): the Suspension's own states and the kernel's place ------------------
T_ACTIVE, T_X_REF, T_U = 0, 1, 2
T_RAM_V = 3
T_TIME = 4  # MuJoCo's time, accumulated as mj_step does (time += h)
T_LOCK_VIOLATION = 5  # the actuator lock's efc_pos at the last mj_step1
T_SIZE = 6

# -- progress (``progress``, int64) -----------------------------------------------------------
P_STEP = 0  # the simulator's step count
P_ROW = 1  # rows written into ``rows``
P_NOISE = 2  # noise rows used
P_PHASE = 3  # 1: waiting for a Python controller's commands (mj_step1 done, measured)
P_SKIP_FIRST = 4  # 1: the first tick's health check and row were done in Python (a resumed run)
P_DONE = 5  # physics steps done in this call
P_RUN_START = 6  # step count at the start of the run: rows are taken every control period from it
P_SIZE = 7

# measurements (``y``, Measurements field order); the commands are a COMMAND_RECORD
Y_SIZE = 10

N_SENSOR_SIGNALS = 8
N_SUSPENSION_SIGNALS = 7
N_CYLINDER_SIGNALS = 4

INFO_SIZE = 4




@numba.njit(cache=True)
def _healthy(icfg, fcfg, tick, qpos, qvel, qacc, warnings, warnings0, energy, site_xpos,
             connects, eq_active, ds, cs):
    """:meth:`Simulator._fast_health` on the kernel's data."""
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
    for k in range(6):
        total += ds[k]
    if icfg[I_HAS_CYLINDER]:
        for k in range(8):
            total += cs[k]
    if not math.isfinite(total):
        return False
    limit = fcfg[F_EQUALITY_LIMIT]
    # Loop-closure violation of the active equalities at the last mj_step1 (MuJoCo's efc_pos):
    # the site connects' offset per axis and the actuator lock (kept by advance).
    for k in range(connects.shape[0]):
        if eq_active[connects[k, 0]]:
            a, b = connects[k, 1], connects[k, 2]
            for j in range(3):
                if abs(site_xpos[a, j] - site_xpos[b, j]) > limit:
                    return False
    if eq_active[icfg[I_LOCK]] and abs(tick[T_LOCK_VIOLATION]) > limit:
        return False
    v = tick[T_RAM_V]
    return energy[1] - 0.5 * fcfg[F_RAM_MASS] * v * v <= fcfg[F_KINETIC_LIMIT]


@numba.njit(cache=True)
def _measure(icfg, fcfg, tick, sensordata, qpos, noise, noise_index, noise_row, y, ds, cs,
             kalman_transition, kalman_state, integrator_params, integrator_state):
    """``Suspension._measure``: the noisy measurements, the estimators advanced, into ``y``."""
    g = fcfg[F_GRAVITY]
    body_acc = sensordata[icfg[I_S_BODY_ACC]] - g
    wheel_acc = sensordata[icfg[I_S_WHEEL_ACC]] - g
    wheel_travel = sensordata[icfg[I_S_WHEEL_POS]] - fcfg[F_DESIGN_WHEEL]
    actuator_pos = sensordata[icfg[I_S_ACT_POS]]
    strut_vel = sensordata[icfg[I_S_STRUT_VEL]]
    cylinder_pressure = cs[0] if icfg[I_HAS_CYLINDER] else fcfg[F_P_STATIC]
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
    kalman = icfg[I_ESTIMATOR] == 0
    if kalman:
        u1 = actuator_pos - fcfg[F_X0] if icfg[I_ACTUATOR_CONTROLLED] else 0.0
        kalman_update(kalman_transition, kalman_state, body_acc, wheel_acc, wheel_travel, tick[T_ACTIVE], u1)
    if icfg[I_TRUE_STATES]:
        body_vel = sensordata[icfg[I_S_BODY_VEL]]
        wheel_vel = sensordata[icfg[I_S_WHEEL_VEL]]
    elif kalman:
        body_vel = kalman_state[0].body_vel
        wheel_vel = kalman_state[0].wheel_vel
    else:
        body_vel = integrator_state[0].body_vel
        wheel_vel = integrator_state[0].wheel_vel
    y[0] = body_acc
    y[1] = wheel_acc
    y[2] = wheel_travel
    y[3] = strut_vel
    y[4] = actuator_pos
    y[5] = cylinder_pressure
    y[6] = ds[0]
    y[7] = ds[1]
    y[8] = body_vel
    y[9] = wheel_vel


@numba.njit(cache=True)
def _apply(icfg, fcfg, tick, ctrl, y, commands, info, dp, ds, cp, cs, pcp, pcs):
    """``Suspension.__call__`` after the controller: its commands to the damper, the series
    actuator's position controller and the parallel force. Returns a status code."""
    c = commands[0]
    # Commands' own checks, in its order
    for k, (given, value) in enumerate(((c.has_actuator_reference, c.actuator_reference),
                                        (c.has_damper_force, c.damper_force),
                                        (c.has_active_force, c.active_force))):
        if given and not math.isfinite(value):
            info[0] = k
            info[1] = value
            return BAD_COMMAND
    if icfg[I_DAMPER_CONTROLLED]:
        if c.has_damper_currents:
            i_c, i_r = c.damper_current_c, c.damper_current_r
            if not (math.isfinite(i_c) and math.isfinite(i_r)):
                info[0] = 3
                info[1] = i_c
                info[2] = i_r
                return BAD_COMMAND
            damper_set_command(dp, ds, i_c, i_r)
        elif c.has_damper_force:
            i_c, i_r = damper_inverse_currents(dp, c.damper_force, y[3])
            damper_set_command(dp, ds, i_c, i_r)
    if icfg[I_ACTUATOR_CONTROLLED]:
        ref = c.actuator_reference if c.has_actuator_reference else fcfg[F_X0]
        x_ref = py_min(py_max(ref, 0.0), fcfg[F_STROKE])
        tick[T_X_REF] = x_ref
        u = position_controller_update(pcp, pcs, x_ref, y[4], y[5])
        tick[T_U] = u
        if math.isnan(u):
            return BAD_VOLTAGE
        cylinder_set_u(cp, cs, u)
    if icfg[I_FULLY_ACTIVE]:
        limit = fcfg[F_ACTIVE_LIMIT]
        force = c.active_force if c.has_active_force and c.active_force != 0.0 else 0.0
        demand = py_min(py_max(force, -limit), limit)
        a = fcfg[F_A_ACTIVE]
        tick[T_ACTIVE] = a * tick[T_ACTIVE] + (1 - a) * demand
        ctrl[icfg[I_ACTIVE_ACT]] = tick[T_ACTIVE]
    return DONE


@numba.njit(cache=True)
def _record(icfg, fcfg, tick, sensordata, qpos, rows, row, dp, ds, cp, cs):
    """One row: ``Simulator.sensor_measurements()`` then ``Suspension.signals()``."""
    g = fcfg[F_GRAVITY]
    rows[0, row] = sensordata[icfg[I_S_BODY_ACC]] - g
    rows[1, row] = sensordata[icfg[I_S_WHEEL_ACC]] - g
    rows[2, row] = sensordata[icfg[I_S_WHEEL_POS]] - fcfg[F_DESIGN_WHEEL]
    rows[3, row] = sensordata[icfg[I_S_ACT_POS]]
    rows[4, row] = sensordata[icfg[I_S_STRUT_LEN]]
    strut_vel = sensordata[icfg[I_S_STRUT_VEL]]
    rows[5, row] = strut_vel
    rows[6, row] = sensordata[icfg[I_S_TIRE]]
    rows[7, row] = qpos[icfg[I_RAM_Q]]
    f_d, v = ds[2], ds[3]
    rows[8, row] = f_d
    rows[9, row] = ds[0]
    rows[10, row] = ds[1]
    rows[11, row] = f_d * v
    rows[12, row] = tick[T_X_REF]
    active = tick[T_ACTIVE]
    rows[13, row] = active
    rows[14, row] = active * strut_vel
    if icfg[I_HAS_CYLINDER]:
        q_v = cylinder_valve_flow(cp, cs)
        rows[15, row] = cs[0]
        rows[16, row] = cs[5]
        rows[17, row] = fcfg[F_P_SUPPLY] * py_max(q_v, 0.0)
        rows[18, row] = q_v


@numba.njit(cache=True)
def advance(n_steps, icfg, fcfg, tick, progress, y, commands, info,
            qpos, qvel, qacc, ctrl, sensordata, biasprm, energy, warnings, warnings0,
            site_xpos, connects, eq_active, eq_data,
            road_start, road_time, road_z, road_v, noise, noise_index, times, rows,
            dp, ds, cp, cs, pcp, pcs, kalman_transition, kalman_state, integrator_params, integrator_state,
            controller_params, controller_state):
    """Run up to ``n_steps`` physics steps (see the module docstring); returns a status code.

    ``road_*`` is the simulator's road buffer: entry ``k`` is the ram at step count
    ``road_start + k``; the caller gives no more steps than it covers. ``times`` and the
    columns ``rows[signal, row]`` receive the recorded rows from ``progress[P_ROW]`` on;
    ``noise`` holds the pre-drawn sensor noise, one row per control tick from
    ``progress[P_NOISE]`` on.
    """
    step1, step2 = icfg[I_STEP1], icfg[I_STEP2]
    m, d = icfg[I_MODEL], icfg[I_DATA]
    every = icfg[I_EVERY]
    controller_kind = icfg[I_CONTROLLER]
    has_cylinder = icfg[I_HAS_CYLINDER]
    h = fcfg[F_H]
    strut_v = icfg[I_STRUT_V]
    act_q, act_v = icfg[I_ACT_Q], icfg[I_ACT_V]
    damper_act, cylinder_act = icfg[I_DAMPER_ACT], icfg[I_CYLINDER_ACT]
    ram_q, ram_v = icfg[I_RAM_Q], icfg[I_RAM_V]
    lock, lock_q, lock_q0 = icfg[I_LOCK], icfg[I_LOCK_QADR], fcfg[F_LOCK_QPOS0]
    done = 0
    while done < n_steps:
        n = progress[P_STEP]
        if progress[P_PHASE] == 1:
            # resumed: the Python controller's commands are in ``commands``
            progress[P_PHASE] = 0
            status = _apply(icfg, fcfg, tick, ctrl, y, commands, info, dp, ds, cp, cs, pcp, pcs)
            if status != DONE:
                return status
        else:
            if (n - progress[P_RUN_START]) % every == 0:
                if progress[P_SKIP_FIRST] == 1:
                    progress[P_SKIP_FIRST] = 0
                else:
                    if not _healthy(icfg, fcfg, tick, qpos, qvel, qacc, warnings, warnings0, energy,
                                    site_xpos, connects, eq_active, ds, cs):
                        return UNHEALTHY
                    if icfg[I_RECORD]:
                        row = progress[P_ROW]
                        times[row] = tick[T_TIME]
                        _record(icfg, fcfg, tick, sensordata, qpos, rows, row, dp, ds, cp, cs)
                        progress[P_ROW] = row + 1
            call_model_data(step1, m, d)
            # the lock's efc_pos of this mj_step1 (a joint equality on one joint)
            tick[T_LOCK_VIOLATION] = qpos[lock_q] - lock_q0 - eq_data[lock, 0]
            if n % every == 0:
                _measure(icfg, fcfg, tick, sensordata, qpos, noise, noise_index, progress[P_NOISE], y,
                         ds, cs, kalman_transition, kalman_state, integrator_params, integrator_state)
                progress[P_NOISE] += 1
                if controller_kind < 0:
                    progress[P_PHASE] = 1
                    return NEED_COMMANDS
                controller_update(controller_kind, controller_params, controller_state, y[0], y[1], y[2], y[8], y[9],
                                  commands)
                status = _apply(icfg, fcfg, tick, ctrl, y, commands, info, dp, ds, cp, cs, pcp, pcs)
                if status != DONE:
                    return status
        # elements, in the simulator's order: the damper on the strut, the cylinder
        f, damping = damper_prepare(dp, ds, h, qvel[strut_v])
        if not (math.isfinite(f) and math.isfinite(damping)):
            info[0], info[1], info[2] = 0, f, damping
            return BAD_FORCE
        ctrl[damper_act] = f
        biasprm[damper_act, 2] = -damping
        if has_cylinder:
            f, damping = cylinder_prepare(cp, cs, qpos[act_q], qvel[act_v])
            if not (math.isfinite(f) and math.isfinite(damping)):
                info[0], info[1], info[2] = 1, f, damping
                return BAD_FORCE
            ctrl[cylinder_act] = f
            biasprm[cylinder_act, 2] = -damping
        call_model_data(step2, m, d)
        damper_commit(dp, ds, h, qvel[strut_v])
        if has_cylinder:
            cylinder_commit(cp, cs, qpos[act_q], qvel[act_v])
        n += 1
        progress[P_STEP] = n
        tick[T_TIME] = tick[T_TIME] + h
        # the ram back on the road at t + h (mj_step2 integrated it under the tire force)
        k = n - road_start
        if road_time[k] != tick[T_TIME]:
            info[0] = k
            return ROAD_MISMATCH
        v = road_v[k]
        qpos[ram_q] = road_z[k]
        qvel[ram_v] = v
        tick[T_RAM_V] = v
        done += 1
        progress[P_DONE] = done
    return DONE
