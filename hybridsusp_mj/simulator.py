"""The simulator: owns MjModel/MjData, prescribes the road ram, injects Python force elements,
runs a controller at its control period, records named signals, and stops on divergence.

One physics step (no global ``mjcb_*`` callbacks, so simulators are independent)::

    mj_step1                     positions, velocities, passive forces, pos/vel sensors at t
    controller (every n steps)   reads measurements at t, sets element inputs
    elements.prepare             force and implicit damping -> actuator ctrl / biasprm[2]
    mj_step2                     actuation, constraints, implicitfast integration to t + h
    elements.commit              internal states advanced with the new joint state
    ram qpos/qvel <- road(t + h) the prescribed ram, also where mj_step2 moved it

The element's damping enters through its MuJoCo actuator's affine bias (``biasprm[2] = -D``),
which ``implicitfast`` differentiates and integrates implicitly in the same ``mj_step2`` that
computes the force, so a stiff Python force stays stable at the default step.

Robustness:

* Divergence: at every control tick the state is checked (NaN/Inf in ``qpos/qvel/qacc`` or in an
  element's state, loop-closure violation, kinetic energy of the rig beyond
  :data:`KINETIC_ENERGY_LIMIT`). :class:`SimulationDiverged` names the time, the element and the
  values, and carries the partial :class:`Recording` (also kept as ``Simulator.last_recording``).
* Checkpoints: :meth:`Simulator.get_checkpoint` / :meth:`Simulator.set_checkpoint` save and
  restore MuJoCo's full physics state, the model/data fields the simulator mutates, the elements'
  and the controller's states; a resumed run repeats the uninterrupted one bit for bit.
* Energy ledger (``record_energy=True`` or :meth:`Simulator.start_energy_ledger`, off by default):
  the work of every force accumulated exactly per physics step; :meth:`Simulator.energy_balance`.
* Streaming: ``Simulator.run(duration, sink=NpyChunkSink(folder))`` writes the recorded signals
  in chunks of rows to ``.npz`` files, so memory stays flat however long the run.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from hybridsusp_mj.energy import EnergyAccounting, EnergyLedger
from hybridsusp_mj.forces import JointForceElement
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
    "BACKENDS",
    "EnergyLedger",
]

ELEMENT_ACTUATORS = {"actuator": "cylinder", "strut": "damper"}
"""MuJoCo force actuator that carries the force of an element on each joint."""

EQUALITY_VIOLATION_LIMIT = 1e-3
"""Loop-closure violation (m) beyond which a run is stopped as diverged."""

KINETIC_ENERGY_LIMIT = 5e4
"""Kinetic energy (J) of the rig without the prescribed ram beyond which a run is stopped as
diverged: the 500 kg body at 14 m/s, about ten times what the roughest road and the hardest
drop put in (a few kJ); a numerically exploding state passes it within a few steps."""

CHECKPOINT_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
"""What a checkpoint takes with ``mj_getState``: ``mjSTATE_FULLPHYSICS`` (time, qpos, qvel, act,
history, plugin and plastic state) plus the solver warm start (without it a resumed run differs
at the 1e-12 level), ctrl, eq_active and the applied forces."""

BACKENDS = ("auto", "compiled", "python")
"""How :meth:`Simulator.run` steps: ``"compiled"`` (:mod:`hybridsusp_mj.compiled`: one numba
kernel, bit-identical to the Python backend, for a Suspension's supported configurations; an
error where unsupported), ``"python"`` (the readable reference loop), ``"auto"`` (compiled
where supported, else Python)."""

ROAD_CHUNK = 1024
"""Physics steps of road input sampled at once with the vectorised :class:`Road` methods."""


_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)

_INSTABILITY_WARNINGS = tuple(int(w) for w in (
    mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL))


_W0, _W1, _W2, _W3 = _INSTABILITY_WARNINGS


class RoadInput(Protocol):
    """Vertical ram plate displacement (m) and velocity (m/s) as functions of time."""

    def displacement(self, t: float) -> float: ...

    def velocity(self, t: float) -> float: ...


@dataclass
class Recording:
    """Signals recorded at every control tick: ``signals[name]`` is a float array over ``time``."""

    time: np.ndarray
    signals: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; recorded: {', '.join(sorted(self.signals))}") from None


class SimulationDiverged(RuntimeError):
    """Raised when the state stops being finite or physical; the message says when and where.

    ``time`` (s), ``element`` (joint, element or quantity) and ``values`` say what failed;
    ``recording`` holds the signals recorded up to the failure (set by :meth:`Simulator.run`).
    """

    def __init__(self, message: str, *, time: float = math.nan, element: str = "",
                 values: Any = None, recording: Recording | None = None) -> None:
        super().__init__(message)
        self.time = time
        self.element = element
        self.values = values
        self.recording = recording


class RecordingSink(Protocol):
    """Receives recorded rows in chunks: ``write(time, signals)`` then ``close()``."""

    def write(self, time: np.ndarray, signals: dict[str, np.ndarray]) -> None: ...

    def close(self) -> None: ...


class NpyChunkSink:
    """Writes each chunk of recorded rows as ``folder/chunk_000000.npz`` (uncompressed numpy, one
    array per signal plus ``time``); :meth:`load` concatenates them back into a Recording."""

    def __init__(self, folder: Path | str, chunk_rows: int = 10_000) -> None:
        if not (isinstance(chunk_rows, int) and chunk_rows >= 1):
            raise ValueError(f"chunk_rows must be an integer >= 1, got {chunk_rows!r}")
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chunk_rows = chunk_rows
        self.chunks = 0
        self.rows = 0

    def write(self, time: np.ndarray, signals: dict[str, np.ndarray]) -> None:
        if time.size == 0:
            return
        np.savez(self.folder / f"chunk_{self.chunks:06d}.npz", time=time, **signals)
        self.chunks += 1
        self.rows += time.size

    def close(self) -> None:
        pass

    def files(self) -> list[Path]:
        return sorted(self.folder.glob("chunk_*.npz"))

    def load(self) -> Recording:
        """All chunks written so far as one Recording (for runs that fit in memory)."""
        times, signals = [], {}
        for path in self.files():
            with np.load(path) as z:
                times.append(z["time"])
                for key in z.files:
                    if key != "time":
                        signals.setdefault(key, []).append(z[key])
        return Recording(
            time=np.concatenate(times) if times else np.empty(0),
            signals={k: np.concatenate(v) for k, v in signals.items()},
        )


class Simulator(EnergyAccounting):
    """Steps one rig with its force elements, road and controller."""

    def __init__(
        self,
        rig: Rig,
        road: RoadInput | None = None,
        elements: Sequence[JointForceElement] = (),
        controller: Callable[[float, "Simulator"], None] | None = None,
        control_period: float = 0.001,
        signal_sources: Sequence[Callable[[], dict[str, float]]] = (),
        record_energy: bool = False,
        backend: str = "auto",
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        self.backend = backend
        self.rig = rig
        # Own copy: the simulator edits actuator bias and lock data in its model each step.
        self.model = copy.deepcopy(rig.model)
        self.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("static").id)
        self.road = road if road is not None else ZeroRoad()
        self.elements = list(elements)
        self.controller = controller
        self.signal_sources = list(signal_sources)
        h = self.model.opt.timestep
        ratio = control_period / h
        if control_period <= 0 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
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
                self.data.ctrl[actuator] = 0.0
        self._element_actuators = [slot[3] for slot in self._element_slots]
        self._lock = int(m.equality("actuator_lock").id)
        self.step_count = 0
        self.last_recording: Recording | None = None
        self._sensor = {m.sensor(i).name: m.sensor(i) for i in range(m.nsensor)}
        self._sensor_adr = {m.sensor(i).name: int(m.sensor_adr[i]) for i in range(m.nsensor)}
        a = self._sensor_adr
        self._adr = tuple(a[n] + k for n, k in (
            ("body_acc", 2), ("wheel_acc", 2), ("wheel_rel_pos", 2), ("actuator_pos", 0),
            ("strut_length", 0), ("strut_vel", 0), ("tire_force", 0)))
        # Cached views on the MuJoCo arrays used each step (the arrays never move).
        self._qpos, self._qvel, self._qacc = d.qpos, d.qvel, d.qacc
        self._ctrl, self._sensordata = d.ctrl, d.sensordata
        self._biasprm = m.actuator_biasprm
        self._energy = d.energy  # (the efc_* arrays are views sized at each access: not cached)
        self._warning_number = d.warning.number  # live view on d.warning[i].number
        self._road_vectorised = isinstance(self.road, Road)
        self._road_buf: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._road_cache: tuple | None = None
        self._pending_row: tuple[int, float, dict[str, float]] | None = None
        self._energy_setup()
        self._warnings0 = self._instability_warnings()
        self._prescribe_ram()
        mujoco.mj_forward(m, self.data)
        self.energy_ledger: EnergyLedger | None = None
        self._stepper: Callable[[], None] | None = None
        if record_energy:
            self.start_energy_ledger()

    # -- state -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def sensor(self, name: str) -> np.ndarray:
        """Current value of a named MJCF sensor."""
        s = self._sensor[name]
        return self.data.sensordata[s.adr[0] : s.adr[0] + s.dim[0]]

    def sensor_measurements(self) -> dict[str, float]:
        """The rig's sensors in SI units (accelerations without gravity), without the signal
        sources (what a controller reads)."""
        s = self._sensordata
        i0, i1, i2, i3, i4, i5, i6 = self._adr
        return {
            "body_acc": s.item(i0) - GRAVITY,
            "wheel_acc": s.item(i1) - GRAVITY,
            "wheel_travel": s.item(i2) - self.rig.design_wheel_height,
            "actuator_pos": s.item(i3),
            "strut_length": s.item(i4),
            "strut_vel": s.item(i5),
            "tire_force": s.item(i6),
            "road": self._qpos.item(self._ram_qpos),
        }

    def sensor_values(self) -> tuple[float, float, float, float, float, float, float, float]:
        """:meth:`sensor_measurements` as a tuple in its key order (``body_acc, wheel_acc,
        wheel_travel, actuator_pos, strut_length, strut_vel, tire_force, road``), without the dict."""
        s = self._sensordata
        i0, i1, i2, i3, i4, i5, i6 = self._adr
        return (s.item(i0) - GRAVITY, s.item(i1) - GRAVITY, s.item(i2) - self.rig.design_wheel_height,
                s.item(i3), s.item(i4), s.item(i5), s.item(i6), self._qpos.item(self._ram_qpos))

    def measurements(self) -> dict[str, float]:
        """What the real rig measures, in SI units (accelerations without gravity), plus the
        signals of the signal sources."""
        out = self.sensor_measurements()
        for source in self.signal_sources:
            out.update(source())
        return out

    # -- stepping ----------------------------------------------------------------------------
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
        z = np.asarray(self.road.displacement(times), dtype=float)
        v = np.asarray(self.road.velocity(times), dtype=float)
        self._road_buf = (n, times, z, v)
        return self._road_buf

    def _road_lists(self, buf: tuple[int, np.ndarray, np.ndarray, np.ndarray]) -> tuple:
        """``buf``'s times, displacements and velocities as lists of floats (cheaper to index
        than the arrays, same values), kept until the buffer changes."""
        lists = self._road_cache
        if lists is None or lists[0] is not buf:
            lists = self._road_cache = (buf, buf[1].tolist(), buf[2].tolist(), buf[3].tolist())
        return lists

    def _prescribe_ram(self) -> None:
        t = float(self.data.time)
        if self._road_vectorised:
            buf = self._road_buf
            if buf is None:
                lists = self._road_lists(self._road_chunk())
                k = 0
            else:
                lists = self._road_lists(buf)
                k = self.step_count - buf[0]
                if not (0 <= k < ROAD_CHUNK and lists[1][k] == t):
                    lists = self._road_lists(self._road_chunk())
                    k = 0
            z, v = lists[2][k], lists[3][k]
        else:
            z, v = self.road.displacement(t), self.road.velocity(t)
        self._qpos[self._ram_qpos] = z
        self._qvel[self._ram_dof] = v
        self._ram_v = float(v)

    def step(self) -> None:
        """Advance one physics step."""
        stepper = self._stepper
        if stepper is None:
            stepper = self._stepper = self._make_stepper()
        stepper()

    def _bad_force(self, element, t: float, f: float, damping: float, qadr: int, dadr: int) -> None:
        qpos, qvel = self._qpos, self._qvel
        name = f"{type(element).__name__} on joint {element.joint!r}"
        raise SimulationDiverged(
            f"t={t:.4f} s: {name} returned force {f} N, damping {damping} N s/m "
            f"at q={qpos.item(qadr):.6g}, qd={qvel.item(dadr):.6g}",
            time=float(t), element=name, values={"force": f, "damping": damping},
        )

    def _make_stepper(self) -> Callable[[], None]:
        """The physics step as a closure over everything it looks up (built once, on the first
        :meth:`step`, when the elements and controller are in place)."""
        m, d = self.model, self.data
        h = self._h
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        controller = self.controller
        every = self.control_every
        qpos, qvel, ctrl = self._qpos, self._qvel, self._ctrl
        bias = self._biasprm
        ncol = bias.shape[1]
        flat = bias.reshape(-1)  # a view: MuJoCo's arrays are contiguous
        isfinite = math.isfinite
        slots = [(e.prepare, e.commit, qadr, dadr, act, act * ncol + 2, e)
                 for e, qadr, dadr, act in self._element_slots]
        prepares = [(p, qadr, dadr, act, b, e) for p, _, qadr, dadr, act, b, e in slots]
        commits = [(c, qadr, dadr) for _, c, qadr, dadr, _, _, _ in slots]
        qi, vi = qpos.item, qvel.item
        vectorised_road = self._road_vectorised
        prescribe_ram = self._prescribe_ram
        ram_q, ram_v = self._ram_qpos, self._ram_dof
        road_chunk, road_lists = self._road_chunk, self._road_lists
        chunk = ROAD_CHUNK
        ledger_step = self._ledger_step

        def step() -> None:
            step1(m, d)
            n = self.step_count
            if controller is not None and n % every == 0:
                controller(d.time, self)
            t = d.time
            for prepare, qadr, dadr, act, b, element in prepares:
                force = prepare(t, h, qi(qadr), vi(dadr))
                f, damping = force.force, force.damping
                if not (isfinite(f) and isfinite(damping)):
                    self._bad_force(element, t, f, damping, qadr, dadr)
                ctrl[act] = f
                flat[b] = -damping
            ledger = self.energy_ledger
            if ledger is not None:
                q0, v0 = qpos.copy(), qvel.copy()
            step2(m, d)
            for commit, qadr, dadr in commits:
                commit(t, h, qi(qadr), vi(dadr))
            n += 1
            self.step_count = n
            # mj_step2 also integrated the ram under the tire force; put it back on the road so
            # the state (and what is measured and checkpointed) at t + h has the prescribed ram.
            if not vectorised_road:
                prescribe_ram()
                if ledger is not None:
                    ledger_step(ledger, q0, v0)
                return
            # _prescribe_ram, inlined for the chunked road
            t = d.time
            buf = self._road_buf
            if buf is None:
                lists = road_lists(road_chunk())
                k = 0
            else:
                lists = road_lists(buf)
                k = n - buf[0]
                if not (0 <= k < chunk and lists[1][k] == t):
                    lists = road_lists(road_chunk())
                    k = 0
            v = lists[3][k]
            qpos[ram_q] = lists[2][k]
            qvel[ram_v] = v
            self._ram_v = v
            if ledger is not None:
                ledger_step(ledger, q0, v0)

        return step

    def _fast_health(self) -> bool:
        """Cheap test of the whole state; :meth:`check_health` finds and names the culprit.

        Run at every control tick, on plain floats (a few small numpy reductions cost more than
        the whole test): the MuJoCo instability warnings unchanged, ``qpos + qvel + qacc`` and
        every element's state finite (a sum is not finite when a term is not), no loop-closure
        violation beyond :data:`EQUALITY_VIOLATION_LIMIT`, kinetic energy within
        :data:`KINETIC_ENERGY_LIMIT`."""
        w = self._warning_number
        if (w.item(_W0), w.item(_W1), w.item(_W2), w.item(_W3)) != self._warnings0:
            return False
        if not math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist()) + sum(self._qacc.tolist())):
            return False
        for element in self.elements:
            if not math.isfinite(sum(element.get_state())):
                return False
        d = self.data
        ne = d.ne
        if ne and max(map(abs, d.efc_pos[:ne].tolist())) > EQUALITY_VIOLATION_LIMIT:
            return False
        v = self._ram_v
        return self._energy.item(1) - 0.5 * self._ram_mass * v * v <= KINETIC_ENERGY_LIMIT

    def _instability_warnings(self) -> tuple[int, ...]:
        w = self._warning_number
        return tuple(int(w[i]) for i in _INSTABILITY_WARNINGS)

    def kinetic_energy(self) -> float:
        """Kinetic energy (J) of the rig without the prescribed ram, from MuJoCo's last
        ``mj_energyVel`` (at the start of the last step, with the ram at its prescribed
        velocity)."""
        v = self._ram_v
        return float(self.data.energy[1]) - 0.5 * self._ram_mass * v * v

    def check_health(self) -> None:
        """Raise :class:`SimulationDiverged` if the state is not finite or a loop opens."""
        d = self.data
        t = float(d.time)
        counts = self._instability_warnings()
        if counts != self._warnings0:
            new = [i for i, a, b in zip(_INSTABILITY_WARNINGS, counts, self._warnings0) if a != b]
            names = [mujoco.mjtWarning(i).name for i in new]
            where = ", ".join(f"{n} ({self._warning_subject(i)})" for n, i in zip(names, new))
            t = self.step_count * self._h  # MuJoCo's reset set data.time back to 0
            raise SimulationDiverged(
                f"t={t:.4f} s: MuJoCo reported {where}: a non-finite or huge value; MuJoCo reset "
                f"the state",
                time=t, element="MuJoCo", values=dict(zip(names, counts)),
            )
        for name, values in (("qpos", d.qpos), ("qvel", d.qvel), ("qacc", d.qacc)):
            if not np.all(np.isfinite(values)):
                bad = int(np.flatnonzero(~np.isfinite(values))[0])
                joint = self._dof_joint(bad)
                raise SimulationDiverged(
                    f"t={t:.4f} s: {name} of joint {joint!r} is {values[bad]} "
                    f"({name} = {np.array2string(values, precision=4)})",
                    time=t, element=joint, values={name: values.copy()},
                )
        for element, *_ in self._element_slots:
            name = f"{type(element).__name__} on joint {element.joint!r}"
            state = element.get_state()
            if not all(math.isfinite(v) for v in state):
                raise SimulationDiverged(
                    f"t={t:.4f} s: {name} state is not finite: {state}",
                    time=t, element=name, values={"state": state},
                )
            for key, value in element.signals().items():
                if not math.isfinite(value):
                    raise SimulationDiverged(
                        f"t={t:.4f} s: {name} signal {key!r} is {value}",
                        time=t, element=name, values={key: value},
                    )
        violation = self.equality_violation()
        if violation > EQUALITY_VIOLATION_LIMIT:
            raise SimulationDiverged(
                f"t={t:.4f} s: loop-closure violation {violation * 1e3:.2f} mm exceeds "
                f"{EQUALITY_VIOLATION_LIMIT * 1e3:.1f} mm (step too large or forces too stiff)",
                time=t, element="equality constraints", values={"violation": violation},
            )
        kin = self.kinetic_energy()
        if not kin <= KINETIC_ENERGY_LIMIT:
            fastest = int(np.argmax(np.abs(np.delete(d.qvel, self._ram_dof))))
            fastest += fastest >= self._ram_dof
            joint = self._dof_joint(fastest)
            raise SimulationDiverged(
                f"t={t:.4f} s: kinetic energy {kin:.4g} J exceeds {KINETIC_ENERGY_LIMIT:.4g} J "
                f"(energy growth; fastest joint {joint!r} at {d.qvel[fastest]:.4g})",
                time=t, element=joint, values={"kinetic_energy": kin, "qvel": d.qvel.copy()},
            )

    def equality_violation(self) -> float:
        """Largest loop-closure position error (m) of the equality constraints now."""
        d = self.data
        rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        pos = d.efc_pos[: d.nefc][rows]
        return float(np.max(np.abs(pos))) if pos.size else 0.0

    def _warning_subject(self, warning: int) -> str:
        """What an instability warning's ``lastinfo`` points at: a joint (qpos, qvel, qacc
        index) or an actuator (ctrl index)."""
        info = int(self.data.warning[warning].lastinfo)
        m = self.model
        if warning == int(mujoco.mjtWarning.mjWARN_BADCTRL):
            return f"actuator {m.actuator(info).name!r}" if 0 <= info < m.nu else f"ctrl #{info}"
        if warning == int(mujoco.mjtWarning.mjWARN_BADQPOS):
            joints = [j for j in range(m.njnt) if m.jnt_qposadr[j] <= info]
            return f"joint {m.joint(max(joints, key=lambda j: m.jnt_qposadr[j])).name!r}" if joints else f"qpos #{info}"
        return f"joint {self._dof_joint(info)!r}"

    def _dof_joint(self, index: int) -> str:
        if index >= self.model.nv:
            return f"#{index}"
        return self.model.joint(self.model.dof_jntid[index]).name

    # -- checkpoints -------------------------------------------------------------------------
    def get_checkpoint(self) -> dict[str, Any]:
        """Everything a fresh simulator of the same scenario needs to continue this run exactly:
        MuJoCo's full physics state, the model/data fields the simulator mutates, the sensor
        values and derived data of the last step, the elements' and the controller's states."""
        m, d = self.model, self.data
        spec = CHECKPOINT_STATE
        physics = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, physics, spec)
        self.check_health()
        controller = None
        if self.controller is not None and hasattr(self.controller, "get_state"):
            controller = copy.deepcopy(self.controller.get_state())
        return {
            "step_count": self.step_count,
            "physics": physics,
            "ctrl": d.ctrl.copy(),
            "eq_active": d.eq_active.copy(),
            "qacc": d.qacc.copy(),
            "sensordata": d.sensordata.copy(),
            "energy": d.energy.copy(),
            "biasprm": m.actuator_biasprm[self._element_actuators, 2].copy(),
            "eq_data": m.eq_data[self._lock].copy(),
            "elements": [tuple(e.get_state()) for e in self.elements],
            "controller": controller,
            "road_buf": copy.deepcopy(self._road_buf),
            "ram_v": self._ram_v,
            "row": (float(d.time), self._row()),
            "ledger": self.energy_ledger.copy() if self.energy_ledger is not None else None,
        }

    def set_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Restore a :meth:`get_checkpoint` of a simulator built from the same scenario."""
        m, d = self.model, self.data
        spec = CHECKPOINT_STATE
        physics = np.asarray(checkpoint["physics"], dtype=float)
        if physics.size != mujoco.mj_stateSize(m, spec):
            raise ValueError("checkpoint was taken from a different model")
        mujoco.mj_setState(m, d, physics, spec)
        d.ctrl[:] = checkpoint["ctrl"]
        d.eq_active[:] = checkpoint["eq_active"]
        d.qacc[:] = checkpoint["qacc"]
        d.sensordata[:] = checkpoint["sensordata"]
        d.energy[:] = checkpoint["energy"]
        m.actuator_biasprm[self._element_actuators, 2] = checkpoint["biasprm"]
        m.eq_data[self._lock] = checkpoint["eq_data"]
        if len(checkpoint["elements"]) != len(self.elements):
            raise ValueError("checkpoint has a different number of force elements")
        for element, state in zip(self.elements, checkpoint["elements"]):
            element.set_state(state)
        if checkpoint["controller"] is not None:
            if not hasattr(self.controller, "set_state"):
                raise ValueError("checkpoint has a controller state but this controller cannot take it")
            self.controller.set_state(copy.deepcopy(checkpoint["controller"]))
        self.step_count = int(checkpoint["step_count"])
        self._road_buf = copy.deepcopy(checkpoint["road_buf"])
        self._ram_v = float(checkpoint["ram_v"])
        if checkpoint.get("ledger") is not None:
            self.energy_ledger = checkpoint["ledger"].copy()
        t, row = checkpoint["row"]
        self._pending_row = (self.step_count, t, dict(row))

    # -- running -----------------------------------------------------------------------------
    def compiled_plan(self):
        """The compiled backend's plan for this simulator (:class:`hybridsusp_mj.compiled.backend.
        CompiledRun`), or a line saying why :meth:`run` takes the Python loop."""
        if self.backend == "python":
            return "backend 'python' chosen"
        from hybridsusp_mj.compiled.backend import plan

        return plan(self)

    def _row(self) -> dict[str, float]:
        return self.measurements()

    def run(self, duration: float, record: bool = True, sink: RecordingSink | None = None) -> Recording:
        """Simulate ``duration`` seconds; returns the signals sampled at each control tick.

        With ``sink`` the rows go to ``sink.write`` in chunks (``sink.chunk_rows``, default
        10000) and the returned Recording is empty. On divergence the
        :class:`SimulationDiverged` carries the rows recorded so far (``exc.recording``; with a
        sink they are flushed first), also kept as :attr:`last_recording`.
        """
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a finite number > 0 s, got {duration!r}")
        compiled = self.compiled_plan()
        if not isinstance(compiled, str):
            return compiled.run(duration, record, sink)
        if self.backend == "compiled":
            raise ValueError(f"backend 'compiled' cannot run this simulator: {compiled}")
        n_steps = int(round(duration / self.timestep))
        n_ticks = -(-n_steps // self.control_every)
        if sink is not None:
            record = True
            n_buf = max(1, min(n_ticks, int(getattr(sink, "chunk_rows", 10_000))))
        else:
            n_buf = n_ticks
        times = np.empty(n_buf if record else 0)
        columns: dict[str, np.ndarray] = {}
        tick = 0
        every = self.control_every
        fast_health = self._fast_health
        step = self.step
        row_of = self._row
        # The columns in the key order of the last row: a row with the same keys in the same
        # order (every row, in practice) is written by position.
        row_keys: tuple[str, ...] = ()
        row_columns: list[np.ndarray] = []

        def flush() -> None:
            nonlocal tick
            sink.write(times[:tick].copy(), {k: v[:tick].copy() for k, v in columns.items()})
            tick = 0

        def partial() -> Recording:
            if sink is not None:
                flush()
                return Recording(time=times[:0], signals={k: v[:0] for k, v in columns.items()})
            return Recording(time=times[:tick], signals={k: v[:tick] for k, v in columns.items()})

        try:
            for i in range(n_steps):
                if i % every == 0:
                    pending = self._pending_row
                    resumed = pending is not None and pending[0] == self.step_count
                    self._pending_row = None
                    if not resumed and not fast_health():
                        self.check_health()
                        raise SimulationDiverged(
                            f"t={self.time:.4f} s: state not finite (sum of qpos/qvel/qacc)",
                            time=self.time, element="state",
                        )
                    if record:
                        if sink is not None and tick == n_buf:
                            flush()
                        if resumed:
                            t, row = pending[1], pending[2]
                        else:
                            t, row = float(self.data.time), row_of()
                        times[tick] = t
                        keys = tuple(row)
                        if keys == row_keys:
                            for column, value in zip(row_columns, row.values()):
                                column[tick] = value
                        else:
                            for key, value in row.items():
                                column = columns.get(key)
                                if column is None:
                                    column = columns[key] = np.full(n_buf, np.nan)
                                column[tick] = value
                            row_keys = keys
                            row_columns = [columns[key] for key in keys]
                        tick += 1
                step()
            if not fast_health():
                self.check_health()
                raise SimulationDiverged(f"t={self.time:.4f} s: state not finite", time=self.time, element="state")
        except SimulationDiverged as exc:
            exc.recording = partial()
            self.last_recording = exc.recording
            if sink is not None:
                sink.close()
            raise
        if sink is not None:
            flush()
            sink.close()
            result = Recording(time=times[:0], signals={k: v[:0] for k, v in columns.items()})
        else:
            result = Recording(time=times[:tick] if record else times[:0], signals=columns if record else {})
        self.last_recording = result
        return result


