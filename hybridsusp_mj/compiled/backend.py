"""Running a :class:`~hybridsusp_mj.simulator.Simulator` on the compiled loop.

:func:`plan` says whether a simulator can run compiled (and why not), :meth:`CompiledRun.run`
is :meth:`Simulator.run` on :func:`hybridsusp_mj.compiled.loop.advance`: the same rows, the
same sink chunks, the same errors (raised by the simulator's own code on the synchronised
state), the same trajectory to the bit. After every kernel call the Python objects get their
states back, so checkpoints, ``signals()`` and a later Python-backend run carry on unchanged.

What runs compiled: a :class:`~hybridsusp_mj.configurations.Suspension` attached to the
simulator as its controller, elements and signal source, with the parametric damper map, the
hydraulic series actuator (or none), either velocity estimator, on a vectorised
:class:`~hybridsusp_mj.roads.Road`, without the energy ledger. Built-in controllers run inside
the kernel; any other controller is called from Python once per control tick. The eq. 14
servo mode, tabulated damper maps, energy ledgers and extra signal sources stay on the Python
backend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hybridsusp_mj.compiled import loop
from hybridsusp_mj.compiled.damper import pack_damper, unpack_damper
from hybridsusp_mj.compiled.hydraulics import (
    pack_cylinder,
    pack_position_controller,
    unpack_cylinder,
    unpack_position_controller,
)
from hybridsusp_mj.compiled.mujoco_c import step_functions
from hybridsusp_mj.control import COMMAND_RECORD, Commands, Measurements
from hybridsusp_mj.controllers.builtin import compiled_kind
from hybridsusp_mj.controllers.records import BUILTIN_PARAMS, BUILTIN_STATE
from hybridsusp_mj.estimation import KALMAN_STATE, KalmanEstimator, LeakyIntegrator
from hybridsusp_mj.records import new_record
from hybridsusp_mj.rig import GRAVITY

__all__ = ["CYLINDER_SIGNALS", "SIGNALS", "CompiledRun", "plan"]

SIGNALS = (
    "body_acc", "wheel_acc", "wheel_travel", "actuator_pos", "strut_length", "strut_vel", "tire_force", "road",
    "damper_force", "damper_current_c", "damper_current_r", "damper_power", "actuator_reference",
    "active_force", "active_power",
)
"""Recorded signals, in the Python backend's key order (sensor measurements, then
``Suspension.signals()``)."""
CYLINDER_SIGNALS = ("cylinder_pressure", "valve_voltage", "hydraulic_power", "valve_flow")

_COMMAND_NAMES = ("actuator_reference", "damper_force", "active_force")
_EMPTY = np.zeros(0)


@dataclass
class CompiledRun:
    """A simulator's kernel inputs (built by :func:`plan`); :meth:`run` steps it."""

    sim: object
    suspension: object
    icfg: np.ndarray
    fcfg: np.ndarray
    tick: np.ndarray
    connects: np.ndarray
    """(equality id, site 1, site 2) of the loop-closure connects."""
    warnings0: np.ndarray
    """(MuJoCo warning index, count when the simulator was built) of the instability warnings."""
    damper: tuple[np.ndarray, np.ndarray]
    cylinder: tuple[np.ndarray, np.ndarray]
    position_controller: tuple[np.ndarray, np.ndarray]
    kalman: tuple[np.ndarray, np.ndarray]
    """The Kalman estimator's own transition matrix and state record (unused placeholders
    without one)."""
    integrator: tuple[np.ndarray, np.ndarray]
    """The leaky integrator's own params and state records."""
    controller_kind: int
    controller: tuple[np.ndarray, np.ndarray]
    """A built-in controller's own params and state records (unused placeholders for a
    controller called from Python)."""
    noise_index: np.ndarray
    noise_sigma: np.ndarray

    @property
    def signals(self) -> tuple[str, ...]:
        return SIGNALS + (CYLINDER_SIGNALS if self.icfg[loop.I_HAS_CYLINDER] else ())

    # -- states between the Python objects and the kernel's arrays ----------------------------
    def _load(self) -> None:
        """The Suspension's and simulator's own states into the kernel's tick state (the
        elements, estimator and controllers were packed from their objects by :func:`plan`,
        which :meth:`Simulator.run` builds afresh for every run)."""
        sim, sus = self.sim, self.suspension
        t = self.tick
        t[loop.T_ACTIVE], t[loop.T_X_REF], t[loop.T_U] = sus._active, sus._x_ref, sus._u
        t[loop.T_RAM_V] = sim._ram_v
        t[loop.T_TIME] = float(sim.data.time)
        d = sim.data
        rows = (d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (d.efc_id[: d.nefc] == sim._lock)
        t[loop.T_LOCK_VIOLATION] = float(d.efc_pos[: d.nefc][rows][0]) if rows.any() else 0.0

    def _store(self, progress: np.ndarray) -> None:
        """The kernel's states back into the Python objects."""
        sim, sus = self.sim, self.suspension
        unpack_damper(sus.damper, self.damper[1])
        if sus.cylinder is not None:
            unpack_cylinder(sus.cylinder, self.cylinder[1])
            unpack_position_controller(sus.position_controller, self.position_controller[1])
        t = self.tick
        sus._active, sus._x_ref, sus._u = float(t[loop.T_ACTIVE]), float(t[loop.T_X_REF]), float(t[loop.T_U])
        sim._ram_v = float(t[loop.T_RAM_V])
        sim.step_count = int(progress[loop.P_STEP])

    # -- running ------------------------------------------------------------------------------
    def run(self, duration: float, record: bool = True, sink=None):
        """:meth:`Simulator.run` (same arguments, result and errors) on the compiled loop."""
        from hybridsusp_mj.simulator import Recording, SimulationDiverged

        sim = self.sim
        n_steps = round(duration / sim.timestep)
        every = sim.control_every
        n_ticks = -(-n_steps // every)
        if sink is not None:
            record = True
            n_buf = max(1, min(n_ticks, int(getattr(sink, "chunk_rows", 10_000))))
        else:
            n_buf = n_ticks
        names = self.signals
        times = np.empty(n_buf if record else 0)
        rows = np.full((len(names), n_buf if record else 0), np.nan)
        self.icfg[loop.I_RECORD] = int(record)
        self._load()
        progress = np.zeros(loop.P_SIZE, dtype=np.int64)
        progress[loop.P_STEP] = progress[loop.P_RUN_START] = start = sim.step_count
        y = np.zeros(loop.Y_SIZE)
        commands = new_record(COMMAND_RECORD)
        info = np.zeros(loop.INFO_SIZE)
        d, m = sim.data, sim.model
        views = (d.qpos, d.qvel, d.qacc, d.ctrl, d.sensordata, m.actuator_biasprm, d.energy,
                 d.warning.number, self.warnings0, d.site_xpos, self.connects, d.eq_active, m.eq_data)
        rng = self.suspension._rng

        def columns(count: int) -> dict[str, np.ndarray]:
            return {name: rows[j, :count].copy() for j, name in enumerate(names)}

        def flush() -> None:
            sink.write(times[: progress[loop.P_ROW]].copy(), columns(progress[loop.P_ROW]))
            progress[loop.P_ROW] = 0

        flushed_ahead = False  # the buffer went to the sink before its next row was checked

        def partial() -> Recording:
            if sink is not None:
                if not (flushed_ahead and progress[loop.P_ROW] == 0):
                    flush()
                return Recording(time=times[:0], signals=columns(0))
            count = int(progress[loop.P_ROW])
            return Recording(time=times[:count], signals={n: rows[j, :count] for j, n in enumerate(names)})

        end = sim.step_count + n_steps
        try:
            pending = sim._pending_row
            if n_steps > 0:
                sim._pending_row = None
            if pending is not None and pending[0] == sim.step_count and n_steps > 0:
                # a resumed run: its first row (and health check) come from the checkpoint
                progress[loop.P_SKIP_FIRST] = 1
                if record:
                    times[0] = pending[1]
                    for j, name in enumerate(names):
                        rows[j, 0] = pending[2].get(name, np.nan)
                    progress[loop.P_ROW] = 1
            while progress[loop.P_STEP] < end:
                n = int(progress[loop.P_STEP])
                road = self._road_window(n)
                steps = min(end - n, road[0] + road[1].size - 1 - n)
                if record:
                    first_row = start + -(-(n - start) // every) * every
                    if progress[loop.P_ROW] == n_buf and first_row < n + steps:
                        flush()  # (only with a sink: without, n_buf holds every row of the run)
                        flushed_ahead = True
                    free = n_buf - int(progress[loop.P_ROW])
                    steps = min(steps, first_row + free * every - n)
                first_tick = -(-n // every) * every
                noise = self._noise(rng, max(0, -(-(n + steps - first_tick) // every)))
                progress[loop.P_NOISE] = 0
                try:
                    status = self._advance(steps, progress, y, commands, info, views, road, noise, times, rows)
                finally:  # also when a Python controller raised: the objects stay consistent
                    self._store(progress)
                if progress[loop.P_ROW] > 0:
                    flushed_ahead = False
                if status != loop.DONE:
                    self._raise(status, info, y)
            if not sim._fast_health():
                sim.check_health()
                raise SimulationDiverged(f"t={sim.time:.4f} s: state not finite", time=sim.time, element="state")
        except SimulationDiverged as exc:
            exc.recording = partial()
            sim.last_recording = exc.recording
            if sink is not None:
                sink.close()
            raise
        if sink is not None:
            flush()
            sink.close()
            result = Recording(time=times[:0], signals=columns(0))
        elif record:
            result = Recording(time=times[: progress[loop.P_ROW]],
                               signals={n: rows[j, : progress[loop.P_ROW]] for j, n in enumerate(names)})
        else:
            result = Recording(time=times[:0], signals={})
        sim.last_recording = result
        return result

    def _advance(self, steps, progress, y, commands, info, views, road, noise, times, rows) -> int:
        """One window of the kernel; a Python controller is called at each tick it asks for."""
        road_start, road_time, road_z, road_v = road
        left = steps
        while True:
            status = loop.advance(
                left, self.icfg, self.fcfg, self.tick, progress, y, commands, info, *views,
                road_start, road_time, road_z, road_v, noise, self.noise_index, times, rows,
                *self.damper, *self.cylinder, *self.position_controller, *self.kalman, *self.integrator,
                *self.controller,
            )
            left -= int(progress[loop.P_DONE])
            progress[loop.P_DONE] = 0
            if status != loop.NEED_COMMANDS:
                return status
            self._python_controller(y, commands)

    def _python_controller(self, y: np.ndarray, commands: np.ndarray) -> None:
        b = y.tolist()
        measured = Measurements(b[0], b[1], b[2], b[3], b[4], b[5], (b[6], b[7]), b[8], b[9])
        cmd: Commands = self.suspension.controller.update(float(self.tick[loop.T_TIME]), measured)
        currents = cmd.damper_currents if self.suspension.settings.damper_controlled else None
        commands[0] = (
            _value(cmd.actuator_reference), _value(cmd.damper_force),
            *(currents if currents is not None else (0.0, 0.0)), _value(cmd.active_force),
            cmd.actuator_reference is not None, cmd.damper_force is not None, currents is not None,
            cmd.active_force is not None,
        )

    def _road_window(self, n: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The simulator's road buffer covering the ram after step ``n`` (a new one, as the
        Python backend would make it, when the current one ends)."""
        sim = self.sim
        buf = sim._road_buf
        if buf is None or not 0 <= n + 1 - buf[0] < buf[1].size:
            buf = sim._road_chunk((n + 1, float(self.tick[loop.T_TIME]) + sim._h))
        return buf

    def _noise(self, rng: np.random.Generator, ticks: int) -> np.ndarray:
        """The sensor noise of the next ``ticks`` control ticks, drawn as the Python backend
        draws it (one ``standard_normal(k)`` per tick, same generator)."""
        k = self.noise_sigma.size
        if k == 0 or ticks == 0:
            return np.zeros((max(ticks, 1), 0))
        return rng.standard_normal((ticks, k)) * self.noise_sigma

    def _raise(self, status: int, info: np.ndarray, y: np.ndarray) -> None:
        """The Python backend's error for a kernel status, on the synchronised state."""
        from hybridsusp_mj.simulator import SimulationDiverged

        sim = self.sim
        if status == loop.UNHEALTHY:
            sim.check_health()
            raise SimulationDiverged(
                f"t={sim.time:.4f} s: state not finite (sum of qpos/qvel/qacc)", time=sim.time, element="state")
        if status == loop.BAD_FORCE:
            element, qadr, dadr = [(e, q, v) for e, q, v, _ in sim._element_slots][int(info[0])]
            sim._bad_force(element, float(self.tick[loop.T_TIME]), float(info[1]), float(info[2]), qadr, dadr)
        if status == loop.BAD_COMMAND:
            k = int(info[0])
            if 0 <= k < len(_COMMAND_NAMES):
                raise ValueError(f"controller command {_COMMAND_NAMES[k]} is {float(info[1])}")
            if k == 3:
                raise ValueError(f"valve current commands must be finite, got {[float(info[1]), float(info[2])]}")
            raise RuntimeError(f"compiled loop: unknown command error {k}")
        if status == loop.BAD_VOLTAGE:
            raise ValueError("u must not be NaN")
        raise RuntimeError(f"compiled loop: road buffer out of step at entry {int(info[0])} (status {status})")


def _value(command: float | None) -> float:
    return 0.0 if command is None else command


def plan(sim) -> CompiledRun | str:
    """The simulator's kernel inputs, or why it cannot run compiled (one line)."""
    from hybridsusp_mj.configurations import NOISY_SIGNALS, Suspension
    from hybridsusp_mj.simulator import (
        _INSTABILITY_WARNINGS,
        EQUALITY_VIOLATION_LIMIT,
        KINETIC_ENERGY_LIMIT,
        Simulator,
    )

    sus = sim.controller
    if type(sim) is not Simulator:
        return f"a {type(sim).__name__} (only Simulator itself runs compiled)"
    if type(sus) is not Suspension or getattr(sus, "_sim", None) is not sim:
        return "the controller is not a Suspension attached to this simulator"
    patched = sorted(set(vars(sus)) & {"_measure", "__call__", "signals", "_describe"})
    if patched:
        return f"the Suspension's {', '.join(patched)} replaced on the instance"
    if sim.energy_ledger is not None:
        return "the energy ledger runs on the Python backend"
    if sim.elements != sus.elements or sim.signal_sources != [sus.signals]:
        return "elements or signal sources other than the Suspension's own"
    if not sim._road_vectorised:
        return f"the road ({type(sim.road).__name__}) is not a vectorised Road"
    if sus.servo is not None:
        return "the eq. 14 servo actuator mode runs on the Python backend"
    if sus.damper.joint != "strut" or (sus.cylinder is not None and sus.cylinder.joint != "actuator"):
        return "force elements on other joints than the strut and the series actuator"
    h = sim._h
    damper = pack_damper(sus.damper, h)
    if damper is None:
        return f"the damper map ({type(sus.damper.map).__name__}) has no kernel"
    m = sim.model
    connects, lock_qadr = [], -1
    for i in range(m.neq):
        kind = m.eq_type[i]
        if kind == mujoco.mjtEq.mjEQ_CONNECT and m.eq_objtype[i] == mujoco.mjtObj.mjOBJ_SITE:
            connects.append((i, m.eq_obj1id[i], m.eq_obj2id[i]))
        elif i == sim._lock and kind == mujoco.mjtEq.mjEQ_JOINT and m.eq_obj2id[i] < 0:
            lock_qadr = int(m.jnt_qposadr[m.eq_obj1id[i]])
        else:
            return f"equality {m.equality(i).name!r} is of a kind the kernel does not check"
    s = sim._sensor_adr
    settings = sus.settings
    pc = sus.position_controller
    estimator = sus.estimator
    if estimator is not None and type(estimator) is not KalmanEstimator:
        return f"the estimator ({type(estimator).__name__}) is not a KalmanEstimator"
    if type(sus.integrator) is not LeakyIntegrator:
        return f"the velocity integrator ({type(sus.integrator).__name__}) is not a LeakyIntegrator"
    if estimator is not None:
        kalman = (estimator.transition, estimator.state)
    else:
        kalman = (np.zeros((0, 0)), new_record(KALMAN_STATE))
    kind = compiled_kind(sus.controller)
    if kind >= 0:
        controller = (sus.controller.params, sus.controller.state)
    else:
        controller = (new_record(BUILTIN_PARAMS), new_record(BUILTIN_STATE))
    icfg = np.zeros(loop.I_SIZE, dtype=np.int64)
    step1, step2 = step_functions()
    icfg[[loop.I_STEP1, loop.I_STEP2, loop.I_MODEL, loop.I_DATA]] = step1, step2, m._address, sim.data._address
    icfg[loop.I_EVERY] = sim.control_every
    icfg[loop.I_HAS_CYLINDER] = sus.cylinder is not None
    icfg[loop.I_DAMPER_CONTROLLED] = settings.damper_controlled
    icfg[loop.I_ACTUATOR_CONTROLLED] = settings.actuator_controlled
    icfg[loop.I_FULLY_ACTIVE] = settings.configuration == "fully_active"
    icfg[loop.I_ESTIMATOR] = 0 if estimator is not None else 1
    icfg[loop.I_TRUE_STATES] = settings.true_states
    icfg[loop.I_CONTROLLER] = kind
    icfg[loop.I_RAM_Q], icfg[loop.I_RAM_V] = sim._ram_qpos, sim._ram_dof
    for slot, (name, k) in zip(
        range(loop.I_S_BODY_ACC, loop.I_S_WHEEL_VEL + 1),
        (("body_acc", 2), ("wheel_acc", 2), ("wheel_rel_pos", 2), ("actuator_pos", 0), ("strut_length", 0),
         ("strut_vel", 0), ("tire_force", 0), ("body_vel", 2), ("wheel_vel", 2)),
    ):
        icfg[slot] = s[name] + k
    strut, actuator = m.joint("strut"), m.joint("actuator")
    icfg[loop.I_STRUT_V] = strut.dofadr[0]
    icfg[loop.I_ACT_Q], icfg[loop.I_ACT_V] = actuator.qposadr[0], actuator.dofadr[0]
    icfg[loop.I_DAMPER_ACT] = m.actuator("damper").id
    icfg[loop.I_CYLINDER_ACT] = m.actuator("cylinder").id
    icfg[loop.I_ACTIVE_ACT] = m.actuator("active_force").id
    icfg[loop.I_LOCK], icfg[loop.I_LOCK_QADR] = sim._lock, max(lock_qadr, 0)
    fcfg = np.zeros(loop.F_SIZE)
    fcfg[loop.F_H], fcfg[loop.F_GRAVITY], fcfg[loop.F_DESIGN_WHEEL] = h, GRAVITY, sim.rig.design_wheel_height
    fcfg[loop.F_X0], fcfg[loop.F_STROKE], fcfg[loop.F_P_STATIC] = sus._x0, sus._stroke, sus._p_static
    fcfg[loop.F_A_ACTIVE], fcfg[loop.F_ACTIVE_LIMIT] = sus._a_active, settings.active_force_limit
    fcfg[loop.F_RAM_MASS], fcfg[loop.F_KINETIC_LIMIT] = sim._ram_mass, KINETIC_ENERGY_LIMIT
    fcfg[loop.F_EQUALITY_LIMIT] = EQUALITY_VIOLATION_LIMIT
    fcfg[loop.F_P_SUPPLY] = sus.cylinder.params.p_V if sus.cylinder is not None else math.nan
    fcfg[loop.F_LOCK_QPOS0] = m.qpos0[lock_qadr] if lock_qadr >= 0 else 0.0
    cylinder = pack_cylinder(sus.cylinder, h) if sus.cylinder is not None else (_EMPTY, np.zeros(8))
    if cylinder is None:
        return f"a cylinder with {sus.cylinder.substeps} substeps has no kernel"
    return CompiledRun(
        sim=sim,
        suspension=sus,
        icfg=icfg,
        fcfg=fcfg,
        tick=np.zeros(loop.T_SIZE),
        connects=np.array(connects, dtype=np.int64).reshape(-1, 3),
        warnings0=np.array(list(zip(_INSTABILITY_WARNINGS, sim._warnings0)), dtype=np.int32),
        damper=damper,
        cylinder=cylinder,
        position_controller=pack_position_controller(pc) if pc is not None else (_EMPTY, _EMPTY),
        kalman=kalman,
        integrator=(sus.integrator.params, sus.integrator.state),
        controller_kind=kind,
        controller=controller,
        noise_index=np.array([NOISY_SIGNALS.index(k) for k, _ in sus._noise], dtype=np.int64),
        noise_sigma=np.array(sus._noise_sigma, dtype=float),
    )
