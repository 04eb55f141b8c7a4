"""The simulator: owns MjModel/MjData, prescribes the road ram, steps the rig with its
suspension and force elements, records named signals, and stops on divergence.

One physics step, in one loop (:func:`hybridsusp_mj.compiled.loop.advance`, a numba kernel that
calls MuJoCo's C ``mj_step1``/``mj_step2`` on this simulator's own model and data; no global
``mjcb_*`` callbacks, so simulators are independent)::

    mj_step1                     positions, velocities, passive forces, pos/vel sensors at t
    control tick (every n steps) the suspension measures, controls, commands its actuators
    elements prepare             force and implicit damping -> actuator ctrl / biasprm[2]
    mj_step2                     actuation, constraints, implicitfast integration to t + h
    elements commit              internal states advanced with the new joint state
    ram qpos/qvel <- road(t + h) the prescribed ram, also where mj_step2 moved it

A :class:`~hybridsusp_mj.suspension.Suspension` hands the loop its compiled program
(measurement, estimator, built-in controller, damper and cylinder kernels). What is written in
Python - a controller plug-in, a ``control_tick`` callable, extra force elements, signal
sources, the energy ledger - runs at its stage of the same step: the kernel hands it to Python
and resumes. A run that stops inside a step (an error of a Python part) leaves the simulator
refusing to go on until a checkpoint is restored.

The element's damping enters through its MuJoCo actuator's affine bias (``biasprm[2] = -D``),
which ``implicitfast`` differentiates and integrates implicitly in the same ``mj_step2`` that
computes the force, so a stiff force stays stable at the default step.

Robustness:

* Divergence: every control period the state is checked (MuJoCo's instability warnings, NaN/Inf
  in ``qpos/qvel/qacc`` or in an element's state, loop-closure violation, kinetic energy of the
  rig beyond :data:`KINETIC_ENERGY_LIMIT`). :class:`SimulationDiverged` names the time, the
  element and the values, and carries the partial :class:`Recording` (also kept as
  ``Simulator.last_recording``); so does any other exception raised inside the loop (a
  controller's error), as ``exc.recording``.
* Checkpoints: :meth:`Simulator.get_checkpoint` / :meth:`Simulator.set_checkpoint` save and
  restore MuJoCo's full physics state, the model/data fields the simulator mutates, the elements'
  and the suspension's states; a resumed run repeats the uninterrupted one bit for bit.
* Energy ledger (``record_energy=True`` or :meth:`Simulator.start_energy_ledger`, off by default):
  the work of every force accumulated exactly per physics step; :meth:`Simulator.energy_balance`.
* Streaming: ``Simulator.run(duration, sink=NpyChunkSink(folder))`` writes the recorded signals
  in chunks of rows to ``.npz`` files, so memory stays flat however long the run.
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import mujoco
import numpy as np

from hybridsusp_mj.checkpoints import Checkpoints
from hybridsusp_mj.compiled import loop
from hybridsusp_mj.compiled.mujoco_c import step_functions
from hybridsusp_mj.control import COMMAND_RECORD
from hybridsusp_mj.energy import EnergyAccounting, EnergyLedger
from hybridsusp_mj.forces import JointForceElement
from hybridsusp_mj.health import (
    EQUALITY_VIOLATION_LIMIT,
    INSTABILITY_WARNINGS,
    KINETIC_ENERGY_LIMIT,
    HealthChecks,
    SimulationDiverged,
)
from hybridsusp_mj.recording import NpyChunkSink, Recording, RecordingSink, RowBuffer
from hybridsusp_mj.records import new_record
from hybridsusp_mj.rig import GRAVITY, Rig
from hybridsusp_mj.roads import Road, ZeroRoad

__all__ = [
    "Simulator",
    "SimulationDiverged",
    "RoadInput",
    "Recording",
    "RecordingSink",
    "NpyChunkSink",
    "ELEMENT_ACTUATORS",
    "EnergyLedger",
]

ELEMENT_ACTUATORS = {"actuator": "cylinder", "strut": "damper"}
"""MuJoCo force actuator that carries the force of an element on each joint."""

ROAD_CHUNK = 1024
"""Physics steps of road input sampled at once."""

class RoadInput(Protocol):
    """Vertical ram plate displacement (m) and velocity (m/s) as functions of time."""

    def displacement(self, t: float) -> float: ...

    def velocity(self, t: float) -> float: ...
class Simulator(EnergyAccounting, HealthChecks, Checkpoints):
    """Steps one rig with its suspension, force elements and road.

    ``suspension``: an object with ``elements`` (its force elements), ``attach(sim)``,
    ``signals()`` (its recorded signals), ``get_state``/``set_state`` and
    ``compiled_program(sim)`` (its kernel inputs, or a line saying why it has none: then the
    simulator refuses to run). ``elements``, ``control_tick(t, sim)`` and ``signal_sources`` add
    Python parts to any simulator.
    """

    def __init__(
        self,
        rig: Rig,
        road: RoadInput | None = None,
        suspension: Any = None,
        *,
        elements: Sequence[JointForceElement] = (),
        control_tick: Callable[[float, "Simulator"], None] | None = None,
        control_period: float | None = None,
        signal_sources: Sequence[Callable[[], dict[str, float]]] = (),
        record_energy: bool = False,
    ) -> None:
        self.rig = rig
        # Own copy: the simulator edits actuator bias and lock data in its model each step.
        self.model = copy.deepcopy(rig.model)
        self.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("static").id)
        self.road = road if road is not None else ZeroRoad()
        self.suspension = suspension
        self.elements = list(suspension.elements if suspension is not None else ()) + list(elements)
        self.control_tick = control_tick
        self.signal_sources = ([suspension.signals] if suspension is not None else []) + list(signal_sources)
        if control_period is None:
            control_period = getattr(suspension, "control_period", 0.001)
        elif suspension is not None and getattr(suspension, "control_period", control_period) != control_period:
            raise ValueError(f"control period {control_period} s differs from the suspension's "
                             f"{suspension.control_period} s")
        h = self.model.opt.timestep
        ratio = control_period / h
        if not (control_period > 0 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)):
            raise ValueError(
                f"control period {control_period} s must be a positive whole multiple of the "
                f"physics step {h} s"
            )
        self.control_every = int(round(ratio))
        self.control_period = control_period
        m, d = self.model, self.data
        self._h = float(h)
        self._ram_qpos = int(m.joint("ram").qposadr[0])
        self._ram_dof = int(m.joint("ram").dofadr[0])
        self._ram_mass = float(m.body_mass[m.joint("ram").bodyid[0]])
        self._element_slots = []
        for element in self.elements:
            if element.joint not in ELEMENT_ACTUATORS:
                raise ValueError(
                    f"force element on joint {element.joint!r}: elements act on "
                    f"{sorted(ELEMENT_ACTUATORS)}"
                )
            joint = m.joint(element.joint)
            actuator = m.actuator(ELEMENT_ACTUATORS[element.joint]).id
            self._element_slots.append(
                (element, int(joint.qposadr[0]), int(joint.dofadr[0]), int(actuator))
            )
            if element.joint == "strut":
                # The damper model replaces the MJCF's passive linear strut damping.
                m.dof_damping[joint.dofadr[0]] = 0.0
            if element.joint == "actuator":
                d.ctrl[actuator] = 0.0
        self._element_actuators = [slot[3] for slot in self._element_slots]
        self._lock = int(m.equality("actuator_lock").id)
        self.step_count = 0
        self.last_recording: Recording | None = None
        self._sensor = {m.sensor(i).name: m.sensor(i) for i in range(m.nsensor)}
        self._sensor_adr = {m.sensor(i).name: int(m.sensor_adr[i]) for i in range(m.nsensor)}
        self._road_buf: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pending_row: tuple[int, float, dict[str, float]] | None = None
        self._step_plan: tuple | None = None
        self._stopped_mid_step = ""
        """Why the last run stopped inside a physics step (then the simulator refuses to go on)."""
        self._energy_setup()
        self._warnings0 = self._instability_warnings()
        self._loop_state = new_record(loop.STATE)
        """The loop's state between runs (:data:`hybridsusp_mj.compiled.loop.STATE`): the engine
        owns the ram velocity, MuJoCo's time and the lock's violation, the suspension the rest."""
        self._engine_config = self._engine_kernel_config()
        c = self._engine_config[0][0]
        self._sensor_addresses = tuple(int(c[f"adr_{name}"]) for name in loop.SENSOR_SIGNALS[:-1])
        self._velocity_addresses = (int(c["adr_body_vel"]), int(c["adr_wheel_vel"]))
        self._prescribe_ram()
        mujoco.mj_forward(m, d)
        self._loop_state[0]["lock_violation"] = self._lock_violation_now()
        self.energy_ledger: EnergyLedger | None = None
        if suspension is not None:
            suspension.attach(self)
        if record_energy:
            self.start_energy_ledger()

    # -- state -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def _ram_v(self) -> float:
        """The prescribed ram velocity (m/s) now."""
        return float(self._loop_state[0]["ram_vel"])

    def sensor(self, name: str) -> np.ndarray:
        """Current value of a named MJCF sensor."""
        s = self._sensor[name]
        return self.data.sensordata[s.adr[0] : s.adr[0] + s.dim[0]]

    def sensor_values(self) -> tuple[float, float, float, float, float, float, float, float]:
        """What the rig measures now, in SI units (accelerations without gravity, the means since
        the last row as rows record them), in the order of
        :data:`~hybridsusp_mj.compiled.loop.SENSOR_SIGNALS`."""
        s = self.data.sensordata
        i0, i1, i2, i3, i4, i5, i6 = self._sensor_addresses
        st = self._loop_state[0]
        steps, h = int(st["row_steps"]), self._h
        v_body, v_wheel = s.item(self._velocity_addresses[0]), s.item(self._velocity_addresses[1])
        body_acc = loop.mean_acc(v_body, float(st["row_body_vel"]), steps, h, s.item(i0) - GRAVITY)
        wheel_acc = loop.mean_acc(v_wheel, float(st["row_wheel_vel"]), steps, h, s.item(i1) - GRAVITY)
        return (body_acc, wheel_acc, s.item(i2) - self.rig.design_wheel_height,
                s.item(i3), s.item(i4), s.item(i5), s.item(i6), self.data.qpos.item(self._ram_qpos))

    def sensor_measurements(self) -> dict[str, float]:
        """:meth:`sensor_values` by name, without the signal sources (a row's sensor columns)."""
        return dict(zip(loop.SENSOR_SIGNALS, self.sensor_values()))

    def measurements(self) -> dict[str, float]:
        """What the real rig measures plus the signals of the signal sources: one recorded row."""
        out = self.sensor_measurements()
        for source in self.signal_sources:
            out.update(source())
        return out

    # -- the road ----------------------------------------------------------------------------
    def _road_chunk(self, start: tuple[int, float] | None = None) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Road displacement and velocity for :data:`ROAD_CHUNK` steps from ``start`` = (step
        count, time), by default now, at the times MuJoCo will reach (``time += h`` in double
        precision, as ``mj_step`` does); kept as the road buffer."""
        n, t = start if start is not None else (self.step_count, float(self.data.time))
        h = self._h
        times = np.empty(ROAD_CHUNK)
        for i in range(ROAD_CHUNK):
            times[i] = t
            t += h
        road = self.road
        if isinstance(road, Road):  # (C-contiguous float64 of the chunk's length: the loop's entry point expects it)
            z = np.array(np.broadcast_to(road.displacement(times), times.shape), dtype=np.float64, order="C")
            v = np.array(np.broadcast_to(road.velocity(times), times.shape), dtype=np.float64, order="C")
        else:  # a scalar RoadInput
            z = np.array([road.displacement(x) for x in times.tolist()], dtype=float)
            v = np.array([road.velocity(x) for x in times.tolist()], dtype=float)
        self._road_buf = (n, times, z, v)
        return self._road_buf

    def _road_window(self, n: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The road buffer covering the ram after step ``n`` (a new one when it ends)."""
        buf = self._road_buf
        if buf is None or not 0 <= n + 1 - buf[0] < buf[1].size:
            buf = self._road_chunk((n + 1, float(self._loop_state[0]["time"]) + self._h))
        return buf

    def road_changed(self) -> None:
        """The road's values ahead of now changed (a co-simulation input): the next step samples
        it afresh instead of the buffer taken ahead."""
        self._road_buf = None

    def _prescribe_ram(self) -> None:
        """The ram on the road now (at construction)."""
        _, _, z, v = self._road_chunk()
        self.data.qpos[self._ram_qpos] = z[0]
        self.data.qvel[self._ram_dof] = v[0]
        self._loop_state[0]["ram_vel"] = v[0]

    # -- the kernel's view of the engine -------------------------------------------------------
    def _engine_kernel_config(self) -> tuple[np.recarray, np.ndarray, np.ndarray]:
        """The engine's fields of the loop's configuration, the loop-closure connects (equality
        id, site 1, site 2) and the instability-warning baselines (warning, count)."""
        m = self.model
        connects, lock_qadr = [], -1
        for i in range(m.neq):
            kind = m.eq_type[i]
            if kind == mujoco.mjtEq.mjEQ_CONNECT and m.eq_objtype[i] == mujoco.mjtObj.mjOBJ_SITE:
                connects.append((i, m.eq_obj1id[i], m.eq_obj2id[i]))
            elif i == self._lock and kind == mujoco.mjtEq.mjEQ_JOINT and m.eq_obj2id[i] < 0:
                lock_qadr = int(m.jnt_qposadr[m.eq_obj1id[i]])
            else:
                raise ValueError(f"equality {m.equality(i).name!r}: the rig's loop closures are site "
                                 f"connects and the one-joint actuator lock")
        config = new_record(loop.CONFIG)
        c = config[0]
        c["step1"], c["step2"] = step_functions()
        c["model_address"], c["data_address"] = m._address, self.data._address
        c["control_every"] = self.control_every
        c["ram_qpos"], c["ram_dof"] = self._ram_qpos, self._ram_dof
        s = self._sensor_adr
        for field, sensor, k in (
            ("body_acc", "body_acc", 2), ("wheel_acc", "wheel_acc", 2), ("wheel_travel", "wheel_rel_pos", 2),
            ("actuator_pos", "actuator_pos", 0), ("strut_length", "strut_length", 0),
            ("strut_vel", "strut_vel", 0), ("tire_force", "tire_force", 0), ("body_vel", "body_vel", 2),
            ("wheel_vel", "wheel_vel", 2),
        ):
            c[f"adr_{field}"] = s[sensor] + k
        c["lock"], c["lock_qpos"] = self._lock, max(lock_qadr, 0)
        c["h"], c["gravity"], c["design_wheel_height"] = self._h, GRAVITY, self.rig.design_wheel_height
        c["ram_mass"], c["kinetic_energy_limit"] = self._ram_mass, KINETIC_ENERGY_LIMIT
        c["equality_violation_limit"] = EQUALITY_VIOLATION_LIMIT
        c["lock_qpos0"] = m.qpos0[lock_qadr] if lock_qadr >= 0 else 0.0
        warnings0 = np.array(list(zip(INSTABILITY_WARNINGS, self._warnings0)), dtype=np.int32)
        return config, np.array(connects, dtype=np.int64).reshape(-1, 3), warnings0

    def _lock_violation_now(self) -> float:
        """The actuator lock's ``efc_pos`` of the last ``mj_step1``/``mj_forward``."""
        d = self.data
        rows = (d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (d.efc_id[: d.nefc] == self._lock)
        return float(d.efc_pos[: d.nefc][rows][0]) if rows.any() else 0.0

    def _plan(self):
        """This run's loop configuration, the suspension's compiled program (or None without a
        suspension), the Python force elements' slots and the signal sources recorded in Python."""
        config = self._engine_config[0].copy()
        c = config[0]
        program = None
        if self.suspension is not None:
            program = self.suspension.compiled_program(self)
            if isinstance(program, str):
                raise ValueError(f"this suspension cannot run: {program}")
        c["suspension"] = program is not None
        if program is not None:
            program.fill(c)
        own = set(map(id, program.elements)) if program is not None else set()
        python_elements = [slot for slot in self._element_slots if id(slot[0]) not in own]
        extra_sources = (self.signal_sources[1:] + program.python_sources if program is not None
                         else self.signal_sources)
        c["python_tick"] = self.control_tick is not None
        c["python_step"] = bool(python_elements) or self.energy_ledger is not None
        return config, program, python_elements, extra_sources

    def python_parts(self) -> list[str]:
        """What of this simulator runs in Python at its stage of the step (empty: all compiled)."""
        _, program, python_elements, extra_sources = self._plan()
        parts = []
        if program is not None and program.python_controller is not None:
            parts.append(f"the controller {type(self.suspension.controller).__name__}")
        if self.control_tick is not None:
            parts.append("the control tick")
        parts += [f"the force element {type(e).__name__}" for e, *_ in python_elements]
        if self.energy_ledger is not None:
            parts.append("the energy ledger")
        sources = [s for s in extra_sources if s != self.ledger_signals]
        parts += [f"the signal source {getattr(s, '__qualname__', type(s).__name__)}" for s in sources]
        return parts

    # -- stepping ----------------------------------------------------------------------------
    def _current_plan(self) -> tuple[tuple, dict]:
        """:meth:`_plan`, kept while the Python parts and the suspension's objects stay the same,
        and the loop's entry point :meth:`step` found for it."""
        key = (self.control_tick, self.energy_ledger is None, tuple(self.signal_sources))
        cached = self._step_plan
        if cached is None or cached[0] != key or (cached[1][1] is not None and not cached[1][1].is_current()):
            cached = self._step_plan = (key, self._plan(), {})
        return cached[1], cached[2]

    def step(self) -> None:
        """Advance one physics step (one step of the loop :meth:`run` runs)."""
        plan, entry = self._current_plan()
        self._run(1, record=False, sink=None, resume_row=False, plan=plan, entry=entry)

    def run(self, duration: float, record: bool = True, sink: RecordingSink | None = None) -> Recording:
        """Simulate ``duration`` seconds; returns the signals sampled at each control period.

        With ``sink`` the rows go to ``sink.write`` in chunks (``sink.chunk_rows``, default
        10000) and the returned Recording is empty. On divergence the
        :class:`SimulationDiverged` carries the rows recorded so far (``exc.recording``; with a
        sink they are flushed first), also kept as :attr:`last_recording`.
        """
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a finite number > 0 s, got {duration!r}")
        return self._run(int(round(duration / self._h)), record, sink, resume_row=True, plan=self._current_plan()[0])

    def _run(self, n_steps: int, record: bool, sink: RecordingSink | None, resume_row: bool,
             plan: tuple, entry: dict | None = None) -> Recording:
        """``n_steps`` steps of the loop on ``plan``; ``resume_row``: a run (its first row may come
        from a checkpoint, its end state is checked), else :meth:`step` (with the loop's ``entry``
        point it keeps for the plan)."""
        if self._stopped_mid_step:
            raise ValueError(f"this simulator stopped inside a physics step ({self._stopped_mid_step}); restore a "
                             f"checkpoint (set_checkpoint) or build a new one")
        config, program, python_elements, extra_sources = plan
        c = config[0]
        every = self.control_every
        n_ticks = -(-n_steps // every)
        if sink is not None:
            record = True
        capacity = (max(1, min(n_ticks, int(getattr(sink, "chunk_rows", 10_000)))) if sink is not None
                    else n_ticks if record else 0)
        kernel_names = loop.SENSOR_SIGNALS + (program.signals if program is not None else ())
        extra: dict[str, float] = {}
        c["python_row"] = bool(python_elements) or (record and bool(extra_sources))
        if record and c["python_row"]:
            for source in extra_sources:
                extra.update(source())
        names = kernel_names + tuple(k for k in extra if k not in kernel_names)
        buffer = RowBuffer(names if record else (), capacity, sink)
        c["record"] = int(record)
        state = self._loop_state
        st = state[0]
        st["time"] = float(self.data.time)
        progress = new_record(loop.PROGRESS)
        pr = progress[0]
        pr["step"] = pr["run_start"] = start = self.step_count
        y, commands, info = new_record(loop.MEASUREMENTS), new_record(COMMAND_RECORD), np.zeros(loop.INFO_SIZE)
        d, m = self.data, self.model
        _, connects, warnings0 = self._engine_config
        views = (config, state, progress, y, commands, info,
                 d.qpos, d.qvel, d.qacc, d.ctrl, d.sensordata, m.actuator_biasprm, d.energy,
                 d.warning.number, warnings0, d.site_xpos, connects, d.eq_active, m.eq_data)
        arrays = program.arrays if program is not None else loop.NO_SUSPENSION
        noise_index = program.noise_index if program is not None else loop.NO_NOISE_INDEX
        end = start + n_steps
        entry = entry if entry is not None else {}
        advance = entry.get("advance")
        step_start: tuple[float, np.ndarray, np.ndarray] | None = None
        guard = program.watching() if program is not None else contextlib.nullcontext()
        with guard:  # a Python controller's calls end past their timeout
            try:
                pending = self._pending_row
                if resume_row and n_steps > 0:
                    self._pending_row = None
                    if pending is not None and pending[0] == start:
                        # a resumed run: its first row (and health check) come from the checkpoint
                        pr["skip_first"] = 1
                        if record:
                            buffer.times[0] = pending[1]
                            for j, name in enumerate(buffer.names):
                                buffer.rows[j, 0] = pending[2].get(name, np.nan)
                            pr["row"] = 1
                while pr["step"] < end:
                    n = int(pr["step"])
                    road = self._road_window(n)
                    steps = min(end - n, road[0] + road[1].size - 1 - n)
                    if record:
                        first_row = start + -(-(n - start) // every) * every
                        if pr["row"] == capacity and first_row < n + steps:
                            buffer.flush(pr["row"])  # (only with a sink: without, the buffer holds the run)
                            pr["row"] = 0
                            buffer.flushed_ahead = True
                        steps = min(steps, first_row + (capacity - int(pr["row"])) * every - n)
                    first_tick = -(-n // every) * every
                    noise = (program.draw_noise(max(0, -(-(n + steps - first_tick) // every)))
                             if program is not None else loop.NO_NOISE)
                    pr["noise_row"] = 0
                    left = steps
                    args = (*views, *road, noise, noise_index, buffer.times, buffer.rows, *arrays)
                    if advance is None:
                        advance = entry["advance"] = loop.entry_point((left, *args))
                    try:
                        while True:
                            status = advance(left, *args)
                            left -= int(pr["done"])
                            pr["done"] = 0
                            self.step_count = int(pr["step"])
                            if status == loop.DONE:
                                break
                            if status == loop.NEED_COMMANDS:
                                program.python_controller(float(st["time"]), y, commands)
                            elif status == loop.NEED_TICK:
                                self.control_tick(d.time, self)
                            elif status == loop.NEED_FORCES:
                                step_start = self._python_forces(python_elements)
                            elif status == loop.NEED_COMMIT:
                                self._python_commits(python_elements, step_start)
                                if left == 0:
                                    break
                            elif status == loop.NEED_ROW:
                                self._python_row(python_elements, record, extra_sources, buffer, len(kernel_names), pr)
                            else:
                                self._raise(status, info, program)
                    finally:  # also when Python code raised: the step count is where it stopped
                        self.step_count = int(pr["step"])
                    if pr["row"] > 0:
                        buffer.flushed_ahead = False
                if resume_row and n_steps > 0:
                    self.check_health()  # the last state, checked as every control period's
            except Exception as exc:  # divergence, a controller's error: the rows up to it go with it
                if pr["phase"] != loop.PH_START:
                    self._stopped_mid_step = f"{type(exc).__name__} at t={self.time:.4f} s"
                exc.recording = buffer.close(int(pr["row"]))
                self.last_recording = exc.recording
                raise
        result = buffer.close(int(pr["row"]))
        if resume_row:
            self.last_recording = result
        return result

    def suspension_signals(self) -> dict[str, float]:
        """The suspension's recorded signals now (what the loop writes after the sensors)."""
        config, program, _, _ = self._current_plan()[0]
        names = loop.SENSOR_SIGNALS + program.signals
        rows = np.full((len(names), 1), np.nan)
        arrays = program.arrays
        loop.record_row(config, self._loop_state, arrays[0], self.data.sensordata, self.data.qpos, rows, arrays[4],
                        arrays[5],
                        arrays[6])
        return dict(zip(names[len(loop.SENSOR_SIGNALS):], rows[len(loop.SENSOR_SIGNALS):, 0].tolist()))

    def _python_forces(self, slots) -> tuple[float, np.ndarray, np.ndarray]:
        """The Python elements' forces for this step (``NEED_FORCES``); returns the step's start
        (time, qpos, qvel) for their commits and the energy ledger."""
        d = self.data
        t = float(d.time)
        qpos, qvel = d.qpos, d.qvel
        bias = self.model.actuator_biasprm
        for element, qadr, dadr, act in slots:
            force = element.prepare(t, self._h, qpos.item(qadr), qvel.item(dadr))
            f, damping = force.force, force.damping
            if not (math.isfinite(f) and math.isfinite(damping)):
                self._bad_force(element, t, f, damping, qadr, dadr)
            d.ctrl[act] = f
            bias[act, 2] = -damping
        return t, (qpos.copy() if self.energy_ledger is not None else qpos), (
            qvel.copy() if self.energy_ledger is not None else qvel)

    def _python_commits(self, slots, step_start) -> None:
        """The Python elements' commits and the energy ledger's step (``NEED_COMMIT``)."""
        t, q0, v0 = step_start
        qpos, qvel = self.data.qpos, self.data.qvel
        for element, qadr, dadr, _ in slots:
            element.commit(t, self._h, qpos.item(qadr), qvel.item(dadr))
        if self.energy_ledger is not None:
            self._ledger_step(self.energy_ledger, q0, v0)

    def _python_row(self, slots, record, sources, buffer: RowBuffer, first: int, pr) -> None:
        """A control period's Python part (``NEED_ROW``): the Python elements' states checked,
        the signal sources' values into the row the kernel began."""
        for element, *_ in slots:
            if not math.isfinite(sum(element.get_state())):
                self.check_health()
        if not record:
            return
        row = int(pr["row"])
        values: dict[str, float] = {}
        for source in sources:
            values.update(source())
        for key, value in values.items():
            j = buffer.column.get(key)
            if j is None:
                raise ValueError(f"signal source key {key!r} appeared during the run; a source's "
                                 f"keys must be the same at every row")
            if j >= first:
                buffer.rows[j, row] = value
        pr["row"] = row + 1

    def _raise(self, status: int, info: np.ndarray, program) -> None:
        """The error of a kernel status, on the synchronised state."""
        if status == loop.UNHEALTHY:
            self.check_health()
            raise SimulationDiverged(
                f"t={self.time:.4f} s: state not finite (sum of qpos/qvel/qacc)", time=self.time, element="state")
        if status == loop.BAD_FORCE:
            element, qadr, dadr, _ = self._element_slots[int(info[0])]
            self._bad_force(element, float(self._loop_state[0]["time"]), float(info[1]), float(info[2]),
                            qadr, dadr)
        if program is not None:
            program.raise_error(status, info, float(self._loop_state[0]["time"]))
        raise RuntimeError(f"run loop: status {status} (road entry {int(info[0])})")
