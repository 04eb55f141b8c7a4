"""A scenario: which scene, road, duration and rig overrides to run; and running it into a result
folder (signals, metrics, the scenario as run, plots).

A result folder is written under ``<out_root>/<scene>-<timestamp>.partial`` and renamed to its
final name only when complete, so an interrupted run leaves a folder clearly marked partial.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from hybridsusp_mj.atomic_files import atomic_path, make_folder, write_marker, write_text_atomic
from hybridsusp_mj.control import controller_label
from hybridsusp_mj.resources import scene_path
from hybridsusp_mj.rig import Rig, RigParams, build_rig
from hybridsusp_mj.roads import FadeIn, Road, parse_road_spec
from hybridsusp_mj.simulator import Recording, SimulationDiverged, Simulator
from hybridsusp_mj.suspension import Suspension, SuspensionSettings

if TYPE_CHECKING:
    from hybridsusp_mj.control import RigDescription
    from hybridsusp_mj.render import VideoSettings

__all__ = ["Scenario", "RunResult", "run_scenario", "ride_metrics", "metrics_discard_used", "write_signals",
           "scenario_title"]


ROAD_FADE_IN = 0.5
"""Seconds over which a road fades in from the rig's rest position (no jolt at t = 0)."""

SETTLING_DISCARD = 1.0
"""Initial transient (s) the metrics leave out on a road that is not an event road."""

MAX_RUN_STEPS = 20_000_000
"""Most physics steps one run may ask for (10^4 s at the 0.5 ms step; its recording at the
1 ms control period then takes some GiB): checked before anything is built."""

ROAD_NYQUIST_SHARE = 0.2
"""Highest road frequency, as a share of the physics step's Nyquist rate 1/(2 h): at least ten
steps per period of the road's content (sine, sweep, noise)."""


def scene_configuration(rig: Rig) -> str:
    """The suspension configuration a scene declares in its ``<custom><text name="configuration">``."""
    model = rig.model
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, "configuration")
    if tid < 0:
        return "passive"
    start = model.text_adr[tid]
    raw = model.text_data[start : start + model.text_size[tid] - 1]
    return bytes(raw).decode() if not isinstance(raw, str) else raw


@dataclass(frozen=True)
class Scenario:
    """Everything needed to reproduce one run."""

    scene: str = "hybrid"
    road: str = "iso:C:20"
    duration: float | None = None
    """Simulated seconds; None takes the road's own duration."""
    rig: dict[str, Any] = field(default_factory=dict)
    """Overrides of :class:`RigParams` fields by name."""
    configuration: str | None = None
    """Suspension configuration; None takes the scene's own (its ``configuration`` text)."""
    controller: str | None = None
    """Controller name or ``file.py:Class``; None takes the configuration's default."""
    controller_params: dict[str, Any] = field(default_factory=dict)
    """Keyword parameters of the controller (its dataclass fields)."""
    actuator_mode: str = "hydraulic"
    estimator: str = "kalman"
    """Velocity estimator the controller sees: "kalman" or "integrator" (see estimation.py)."""
    sensor_noise: dict[str, float] = field(default_factory=dict)
    """Standard deviation (SI units) of the noise on each measured signal the controller reads."""
    noise_seed: int = 0
    control_period: float = 0.001
    discard: float | None = None
    """Initial transient (s) left out of the metrics; None: the fade-in on an event road (a step,
    bump or pothole starts right after it), :data:`SETTLING_DISCARD` on any other."""

    def __post_init__(self) -> None:
        for name in ("control_period", "discard"):
            value = getattr(self, name)
            if value is None and name == "discard":
                continue
            if not (math.isfinite(value) and value >= 0) or (name == "control_period" and value == 0):
                raise ValueError(f"scenario {name} must be a finite number > 0 s, got {value!r}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"scenario duration must be a finite number > 0 s, got {self.duration!r}")
        if isinstance(self.rig, dict) and "strut_damping" in self.rig:
            raise ValueError("rig parameter strut_damping is the model's linear strut damping, used only where no "
                             "damper model acts on the strut; every scenario runs the CVD there, which replaces it "
                             "(the setting would be ignored)")

    @classmethod
    def from_toml(cls, path: Path, **overrides: Any) -> "Scenario":
        """A scenario from a TOML (or, for ``.json``, JSON) file whose keys are this class's
        fields; ``overrides`` (not None) win over the file, but a ``scene`` must match the file's
        (ValueError: the scene is a required argument, so a mismatch is a mistake, not a choice)."""
        import tomllib

        from hybridsusp_mj.safe_read import read_text

        text = read_text(path, "scenario file")
        try:
            # A result folder's scenario.json re-runs as it is.
            data = json.loads(text) if Path(path).suffix == ".json" else tomllib.loads(text)
        except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
            kind = Path(path).suffix[1:].upper() or "TOML"
            raise ValueError(f"scenario file {path} is not valid {kind}: {exc}") from None
        if not isinstance(data, dict):
            raise ValueError(f"scenario file {path}: expected a table of Scenario fields, got {type(data).__name__}")
        scene = overrides.get("scene")
        if scene is not None and isinstance(data.get("scene"), str) and data["scene"] != scene:
            raise ValueError(f"scenario file {path} has scene {data['scene']!r}, the command line {scene!r}: "
                             "give the same scene (or leave it out of the file)")
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "scenario") -> "Scenario":
        """A scenario from a mapping, with one-line errors for unknown keys and wrong types.

        A point of a ``front.json`` (``hybridsusp front``; it has a ``front`` table) runs as its
        scenario: its Scenario fields are taken and the rest, its results, left out."""
        known = {f.name: f for f in fields(cls)}
        if isinstance(data.get("front"), dict):
            data = {k: v for k, v in data.items() if k in known}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; known: {sorted(known)}")
        expected = {"scene": str, "road": str, "configuration": str, "controller": str, "actuator_mode": str,
                    "rig": dict, "controller_params": dict, "estimator": str, "sensor_noise": dict,
                    "noise_seed": int}
        for key, value in data.items():
            if value is None and key in ("configuration", "controller", "duration", "discard"):
                continue
            kind = expected.get(key)
            if kind is not None and not isinstance(value, kind):
                raise ValueError(f"{source}: {key} must be a {kind.__name__}, got {value!r}")
            if key in ("duration", "control_period", "discard") and not (
                isinstance(value, (int, float)) and not isinstance(value, bool)
            ):
                raise ValueError(f"{source}: {key} must be a number of seconds, got {value!r}")
        return cls(**data)

    def make_road(self) -> Road:
        return parse_road_spec(self.road)

    def make_rig(self) -> Rig:
        return build_rig(RigParams().with_overrides(**self.rig), xml=scene_path(self.scene))

    def make_simulator(self, rig: Rig | None = None, controller: Any = None) -> Simulator:
        """The scenario's simulator; ``rig``: this scenario's rig already built (:meth:`make_rig`,
        reused by callers that build many simulators), ``controller``: a controller object in
        place of :attr:`controller`."""
        rig = rig if rig is not None else self.make_rig()
        road = self.make_road()
        highest = getattr(road, "highest_frequency", None)
        limit = ROAD_NYQUIST_SHARE / (2.0 * rig.params.timestep)
        if highest is not None and highest > limit:
            raise ValueError(f"road {self.road!r} has content up to {highest:g} Hz; the physics step "
                             f"{rig.params.timestep:g} s resolves up to {limit:g} Hz "
                             f"({ROAD_NYQUIST_SHARE:g} of its Nyquist rate)")
        settings = SuspensionSettings(
            configuration=self.configuration or scene_configuration(rig),
            actuator_mode=self.actuator_mode,
            estimator=self.estimator,
            sensor_noise=self.sensor_noise or None,
            noise_seed=self.noise_seed,
        )
        suspension = Suspension(
            rig,
            settings,
            controller=controller if controller is not None else self.controller,
            controller_params=self.controller_params if controller is None else None,
            control_period=self.control_period,
        )
        return Simulator(rig, road=FadeIn(road, ROAD_FADE_IN), suspension=suspension)

    def run_duration(self) -> float:
        """Simulated seconds; ValueError if they ask for more than :data:`MAX_RUN_STEPS` steps."""
        duration = self.duration if self.duration is not None else float(self.make_road().duration)
        timestep = self.rig.get("timestep", RigParams.timestep)
        if isinstance(timestep, (int, float)) and timestep > 0 and duration / timestep > MAX_RUN_STEPS:
            raise ValueError(f"scenario duration {duration:g} s asks for {duration / timestep:.3g} physics steps "
                             f"of {timestep:g} s; the limit is {MAX_RUN_STEPS} steps")
        return duration

    def metrics_discard(self) -> float:
        """Seconds the metrics leave out (:attr:`discard`, or the road's default); a run shorter
        than twice that keeps its second half (:func:`ride_metrics`)."""
        if self.discard is not None:
            return self.discard
        return ROAD_FADE_IN if self.make_road().transient else SETTLING_DISCARD

    def check_discard(self) -> None:
        """ValueError if a given :attr:`discard` leaves nothing of the run for the metrics (a
        user's choice; the defaults of the analyses shrink to fit short runs instead)."""
        duration = self.run_duration()
        if self.discard is not None and self.discard >= duration:
            raise ValueError(f"scenario discard {self.discard:g} s leaves nothing of the {duration:g} s run "
                             "for the metrics")


def scenario_title(scenario: Scenario, sim: Simulator) -> str:
    """One line naming what ran: scene, road, configuration, controller (for figure titles)."""
    suspension = sim.suspension
    configuration = suspension.settings.configuration if suspension is not None else "none"
    controller = controller_label(suspension.controller) if suspension is not None and suspension.controller else "none"
    return (f"scene {Path(scenario.scene).stem}, road {scenario.road}, configuration {configuration}, "
            f"controller {controller}, {scenario.actuator_mode} actuator")


@dataclass(frozen=True)
class RunResult:
    folder: Path
    recording: Recording
    metrics: dict[str, float]


def ride_metrics(recording: Recording, rig: Rig, discard: float,
                 description: RigDescription | None = None, fully_active: bool = False) -> dict[str, float]:
    """Ride metrics of a recording (see :class:`hybridsusp_mj.metrics.RideMetrics`); with the
    suspension's ``description`` also the share of time at the series actuator's stroke ends
    and at the parallel force limit, and for a ``fully_active`` one its actuator's supply power
    (:class:`~hybridsusp_mj.power.ActiveActuatorSupply` at the rig's force limit)."""
    from hybridsusp_mj.kinematics import travel_limits
    from hybridsusp_mj.metrics import RideMetrics

    signals: dict[str, Any] = {
        "time": recording.time,
        "body_acc": recording["body_acc"],
        "wheel_load": recording["tire_force"],
        "static_wheel_load": rig.static.tire_force,
        "deflection": recording["wheel_travel"],
        "actuator_stroke": recording["actuator_pos"],
    }
    lo, hi = travel_limits(rig)
    signals["deflection_min"], signals["deflection_max"] = lo + 1e-3, hi - 1e-3
    if description is not None:
        signals["actuator_stroke_min"], signals["actuator_stroke_max"] = 1e-3, description.actuator_stroke - 1e-3
        signals["active_force_limit"] = description.active_force_limit
        if "active_force" in recording.signals:
            signals["active_force"] = recording["active_force"]
        if fully_active:
            from hybridsusp_mj.power import ActiveActuatorSupply

            supply = ActiveActuatorSupply(force_limit=description.active_force_limit)
            signals["active_supply_power"] = supply.supply_power(recording["strut_vel"])
    for name in ("valve_voltage", "hydraulic_power", "damper_power", "active_power", "rod_power"):
        if name in recording.signals:
            signals[name] = recording[name]
    return RideMetrics.from_signals(signals, discard=metrics_discard_used(discard, recording.time)).to_dict()


def metrics_discard_used(discard: float, time: np.ndarray) -> float:
    """The start-up (s) the metrics of a recording over ``time`` leave out: ``discard``, or half
    the recording where that is shorter."""
    return max(0.0, min(discard, 0.5 * float(time[-1] - time[0])))


def write_signals(recording: Recording, folder: Path) -> None:
    """Signals as CSV (one column per signal, SI units) and as compressed numpy, each atomically."""
    names = sorted(recording.signals)
    table = np.column_stack([recording.time] + [recording.signals[n] for n in names])
    header = ",".join(["time"] + names)
    with atomic_path(folder / "signals.csv") as temporary:
        np.savetxt(temporary, table, delimiter=",", header=header, comments="", fmt="%.9g")
    with atomic_path(folder / "signals.npz") as temporary:
        np.savez_compressed(temporary, time=recording.time, **recording.signals)


PROGRESS_CHUNKS = 50
"""A run is simulated in this many pieces so that progress can be reported (splitting a run
does not change its trajectory)."""


def _concatenate(pieces: list[Recording]) -> Recording:
    pieces = [p for p in pieces if p is not None and p.time.size]
    if not pieces:
        return Recording(time=np.empty(0), signals={})
    return Recording(
        time=np.concatenate([p.time for p in pieces]),
        signals={k: np.concatenate([p.signals[k] for p in pieces]) for k in pieces[0].signals},
    )


def _simulate(sim: Simulator, duration: float, progress: Callable[[float], None] | None) -> Recording:
    """Run ``duration`` s in pieces (for progress); on divergence or a controller's error the
    exception's recording holds everything recorded so far."""
    n_steps = int(round(duration / sim.timestep))
    chunks = PROGRESS_CHUNKS if progress is not None else 1
    bounds = np.linspace(0, n_steps, chunks + 1).round().astype(int)
    bounds = bounds - bounds % sim.control_every
    bounds[-1] = n_steps
    pieces: list[Recording] = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b > a:
            try:
                pieces.append(sim.run((b - a) * sim.timestep))
            except Exception as exc:  # the simulator attaches the rows of the failed piece
                exc.recording = _concatenate([*pieces, getattr(exc, "recording", None)])
                raise
        if progress is not None:
            progress(b / n_steps)
    return _concatenate(pieces)


def run_scenario(
    scenario: Scenario,
    out_root: Path | None = Path("results"),
    progress: Callable[[float], None] | None = None,
    video: "VideoSettings | None" = None,
) -> RunResult:
    """Run a scenario; with ``out_root`` also write its result folder. ``progress`` is called
    with the fraction done (0..1) as the run advances. With ``video`` (and ``out_root``) the
    folder also gets ``video.mp4``, rendered from a second, identical simulation."""
    duration = scenario.run_duration()
    discard = scenario.metrics_discard()
    sim = scenario.make_simulator()
    folder = None
    if out_root is not None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        base = f"{Path(scenario.scene).stem}-{stamp}"
        name, counter = base, 1
        while (Path(out_root) / name).exists() or (Path(out_root) / f"{name}.partial").exists():
            counter += 1
            name = f"{base}-{counter}"
        folder = Path(out_root) / name
        partial = folder.with_name(name + ".partial")
        make_folder(partial, exist_ok=False)
    try:
        if folder is not None:
            write_text_atomic(partial / "scenario.json", json.dumps(asdict(scenario), indent=1))
        try:
            recording = _simulate(sim, duration, progress)
        except Exception as exc:  # divergence, a controller's error: keep the signals computed so far
            partial_recording = getattr(exc, "recording", None)
            if folder is not None and partial_recording is not None and partial_recording.time.size:
                with contextlib.suppress(OSError):  # the run's own error is the one to report
                    write_signals(partial_recording, partial)
            raise
        suspension = sim.suspension
        metrics = ride_metrics(recording, sim.rig, discard, suspension.description if suspension is not None else None,
                               fully_active=(suspension is not None
                                             and suspension.settings.configuration == "fully_active"))
        if folder is not None:
            _write_results(scenario, sim, recording, metrics, partial, duration, video)
            partial.rename(folder)
    except BaseException as exc:
        if folder is not None:
            with contextlib.suppress(OSError):  # the run's own error is the one to report
                _mark_partial(partial, exc)
        raise
    return RunResult(folder=folder, recording=recording, metrics=metrics)


def _write_results(scenario: Scenario, sim: Simulator, recording: Recording, metrics: dict[str, float],
                   partial: Path, duration: float, video: "VideoSettings | None") -> None:
    """A finished run's files in its partial folder: signals, metrics, plot and video."""
    from hybridsusp_mj.plots import plot_time_histories

    write_signals(recording, partial)
    write_text_atomic(partial / "metrics.json", json.dumps(metrics, indent=1))
    title = scenario_title(scenario, sim)
    plot_time_histories({Path(scenario.scene).stem: recording}, partial / "time_histories.png", title=title)
    if video is not None:
        from dataclasses import replace

        from hybridsusp_mj.render import render_video

        render_video(scenario.make_simulator(), duration, partial / "video.mp4",
                     replace(video, title=video.title or title))


def _mark_partial(partial: Path, exc: BaseException) -> None:
    """The reason a run stopped beside what it left: ``DIVERGED.txt`` or ``ERROR.txt`` in its
    folder (kept as ``NAME.partial``), and the folder named in the exception's message."""
    reason = "DIVERGED.txt" if isinstance(exc, SimulationDiverged) else "ERROR.txt"
    text = " ".join(str(exc).split()) or type(exc).__name__
    if not isinstance(exc, Exception):
        text = f"interrupted ({type(exc).__name__})"
    write_marker(partial / reason, f"{text}\n")
    if isinstance(exc, Exception):
        exc.args = (f"{exc} (partial results in {partial})",)
