"""Suspension configurations of the report's Fig. 1 on the same rig, and the plumbing between a
controller's commands and the rig's actuators.

=============  ==================  ==========================  ==============================
configuration  damper (CVD)        series actuator             parallel force actuator
=============  ==================  ==========================  ==============================
passive        fixed current       locked (locking valve)      -
semi_active    controlled          locked                      -
slow_active    fixed current       controlled                  -
hybrid         controlled          controlled                  -
fully_active   fixed current       locked                      ideal, 25 Hz lag, force limit
=============  ==================  ==========================  ==============================

The series actuator runs either as the report's nonlinear hydraulics with its position controller
(``actuator_mode="hydraulic"``) or as the report's closed-loop model eq. 14-15 imposed on the joint
(``"servo"``, cheap for long runs).

Velocity estimator (what controllers get as ``body_vel`` and ``wheel_vel``,
``SuspensionSettings.estimator``): ``"kalman"`` (default) is the steady-state Kalman filter of
:mod:`hybridsusp_mj.estimation` on the linear quarter car, fed with the body and wheel
accelerometers, the wheel travel and the known inputs (the fully active force as applied, the
measured series-actuator displacement); ``"integrator"`` integrates each accelerometer through
a first-order high-pass at 0.2 Hz (a leaky integrator). Both are what a rig without absolute
velocity sensors can do; ``true_states=True`` hands the controller MuJoCo's velocities instead.

Sensor noise (``SuspensionSettings.sensor_noise``): white Gaussian noise with the given standard
deviations (SI units) is added, at every control tick, to the measured signals ``body_acc``,
``wheel_acc``, ``wheel_travel``, ``strut_vel``, ``actuator_pos`` and ``cylinder_pressure`` before
anything on the control side sees them: the controller, the estimator, the damper's inverse map
and the actuator's position controller. The noise comes from
``numpy.random.Generator(PCG64(noise_seed))``, drawn in that fixed signal order, so runs are
reproducible and checkpoints carry the generator state. The recorded signals stay noise-free.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from hybridsusp_mj.compiled.loop import SUSPENSION_STATE
from hybridsusp_mj.compiled.program import suspension_program
from hybridsusp_mj.control import (
    Controller,
    ControllerError,
    RigDescription,
    controller_label,
    load_controller,
    reset_controller,
)
from hybridsusp_mj.controller_guard import CallGuard
from hybridsusp_mj.damper import ContinuouslyVariableDamper, ParametricDamperMap
from hybridsusp_mj.estimation import DEFAULT_DAMPING, KalmanEstimator, LeakyIntegrator
from hybridsusp_mj.hydraulics import (
    ActuatorControlParams,
    ActuatorPositionController,
    ClosedLoopActuatorModel,
    HydraulicCylinder,
)
from hybridsusp_mj.kinematics import design_point, travel_limits
from hybridsusp_mj.records import new_record
from hybridsusp_mj.rig import Rig

__all__ = ["CONFIGURATIONS", "SuspensionSettings", "Suspension"]

CONFIGURATIONS = {
    "passive": "passive",
    "semi_active": "skyhook",
    "slow_active": "actuator-skyhook",
    "hybrid": "hybrid-skyhook",
    "fully_active": "active-skyhook",
}
"""Configuration name -> its default controller."""

ESTIMATOR_CUTOFF_HZ = 0.2
"""Corner frequency of the leaky-integrator velocity estimator (``estimator="integrator"``)."""

ESTIMATORS = ("kalman", "integrator")

NOISY_SIGNALS = ("body_acc", "wheel_acc", "wheel_travel", "strut_vel", "actuator_pos", "cylinder_pressure")
"""Measured signals that ``SuspensionSettings.sensor_noise`` may perturb, in drawing order."""
NOISE_LIMITS = {"body_acc": 100.0, "wheel_acc": 1000.0, "wheel_travel": 0.1, "strut_vel": 10.0, "actuator_pos": 0.1,
                "cylinder_pressure": 1e7}
"""Largest standard deviation (SI) of each signal's noise: ten times the signal's own range on a
rough road; past it the estimator's design overflows (a sigma's square)."""
CONTROL_PERIODS = (1e-5, 0.1)
"""Control periods (s) a suspension runs at: from the finest physics step to 10 Hz."""


@dataclass(frozen=True)
class SuspensionSettings:
    """Choices that define a configuration's hardware (SI units; sources in docs/physics.md section 12)."""

    configuration: str = "hybrid"
    actuator_mode: str = "hydraulic"
    """"hydraulic" (report model + controller) or "servo" (report eq. 14-15)."""
    actuator_bandwidth_hz: float = 5.0
    """Reference low-pass of the actuator controller (report default 5 Hz, 1..20 Hz)."""
    passive_current: float = 0.6
    """Damper current (A) of a damper that is not controlled; assumption."""
    active_bandwidth_hz: float = 25.0
    """Fully active force actuator bandwidth (report: > 20 Hz)."""
    active_force_limit: float = 4000.0
    """Fully active force limit at the strut (N), assumption."""
    true_states: bool = False
    """Hand the controller MuJoCo's true body and wheel velocities instead of estimates."""
    estimator: str = "kalman"
    """Velocity estimator: "kalman" (:mod:`hybridsusp_mj.estimation`) or "integrator" (0.2 Hz
    leaky integration of the accelerometers)."""
    estimator_damping: float = DEFAULT_DAMPING
    """Linear damping at the wheel (N s/m) of the Kalman filter's model."""
    sensor_noise: dict[str, float] | None = None
    """Standard deviations (SI units: m/s^2, m/s^2, m, m/s, m, Pa) of white noise added to the
    measured signals of :data:`NOISY_SIGNALS`; None or missing keys: noise-free."""
    noise_seed: int = 0
    """Seed of the sensor-noise generator."""

    def __post_init__(self) -> None:
        if self.configuration not in CONFIGURATIONS:
            raise ValueError(
                f"unknown configuration {self.configuration!r}; one of {', '.join(CONFIGURATIONS)}"
            )
        if self.actuator_mode not in ("hydraulic", "servo"):
            raise ValueError(f"actuator_mode must be 'hydraulic' or 'servo', got {self.actuator_mode!r}")
        if not 1.0 <= self.actuator_bandwidth_hz <= 20.0:
            raise ValueError(f"actuator_bandwidth_hz must lie in 1..20 Hz, got {self.actuator_bandwidth_hz}")
        if not 0.0 <= self.passive_current <= 1.6:
            raise ValueError(f"passive_current must lie in 0..1.6 A, got {self.passive_current}")
        if not (self.active_bandwidth_hz >= 20.0 and math.isfinite(self.active_bandwidth_hz)):
            raise ValueError(f"active_bandwidth_hz must be >= 20 Hz, got {self.active_bandwidth_hz}")
        if not (self.active_force_limit > 0 and math.isfinite(self.active_force_limit)):
            raise ValueError(f"active_force_limit must be > 0 N, got {self.active_force_limit}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {self.estimator!r}")
        if not (isinstance(self.estimator_damping, (int, float)) and math.isfinite(self.estimator_damping)
                and self.estimator_damping >= 0):
            raise ValueError(f"estimator_damping must be a finite number >= 0 N s/m, got {self.estimator_damping!r}")
        if not isinstance(self.true_states, bool):
            raise ValueError(f"true_states must be True or False, got {self.true_states!r}")
        if self.sensor_noise is not None:
            if not isinstance(self.sensor_noise, dict):
                raise ValueError(f"sensor_noise must be a dict of standard deviations, got {self.sensor_noise!r}")
            for key, sigma in self.sensor_noise.items():
                if key not in NOISY_SIGNALS:
                    raise ValueError(
                        f"sensor_noise: unknown signal {key!r}; one of {', '.join(NOISY_SIGNALS)}"
                    )
                if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not (
                    math.isfinite(sigma) and sigma >= 0
                ):
                    raise ValueError(f"sensor_noise[{key!r}] must be a finite standard deviation >= 0, got {sigma!r}")
                if sigma > NOISE_LIMITS[key]:
                    raise ValueError(f"sensor_noise[{key!r}] must lie in 0..{NOISE_LIMITS[key]:g} (SI units, "
                                     f"NOISE_LIMITS), got {sigma!r}")
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"noise_seed must be an integer >= 0, got {self.noise_seed!r}")

    @property
    def damper_controlled(self) -> bool:
        return self.configuration in ("semi_active", "hybrid")

    @property
    def actuator_controlled(self) -> bool:
        return self.configuration in ("slow_active", "hybrid")


@dataclass(frozen=True)
class AcceptedCommands:
    """Which :class:`~hybridsusp_mj.control.Commands` a configuration has hardware for."""

    actuator_reference: bool
    damper_force: bool
    """Also ``damper_currents``."""
    active_force: bool

    @classmethod
    def of(cls, settings: SuspensionSettings) -> "AcceptedCommands":
        return cls(settings.actuator_controlled, settings.damper_controlled, settings.configuration == "fully_active")


COMMAND_HARDWARE = {
    "actuator_reference": ("actuator_reference", "the controlled series actuator (slow_active, hybrid)"),
    "damper_force": ("damper_force", "the controlled damper (semi_active, hybrid)"),
    "damper_currents": ("damper_force", "the controlled damper (semi_active, hybrid)"),
    "active_force": ("active_force", "the parallel force actuator (fully_active)"),
}
"""Command -> the :class:`AcceptedCommands` flag that allows it, and the hardware it needs."""


class Suspension:
    """A configuration's force elements, estimators and controller, run at each control tick by
    the simulator's loop (:meth:`compiled_program`: they all are kernels on their own records)."""

    def __init__(
        self,
        rig: Rig,
        settings: SuspensionSettings = SuspensionSettings(),
        controller: Controller | str | None = None,
        control_period: float = 0.001,
        controller_params: dict | None = None,
    ) -> None:
        low, high = CONTROL_PERIODS
        if isinstance(control_period, bool) or not isinstance(control_period, (int, float)) or not (
                low <= control_period <= high):
            raise ValueError(f"control_period must lie in {low:g}..{high:g} s, got {control_period!r}")
        self.rig = rig
        self.settings = settings
        self.control_period = control_period
        p = rig.params
        self.damper = ContinuouslyVariableDamper(ParametricDamperMap(p.damper), p.damper_dynamics)
        self.damper.set_command(settings.passive_current, settings.passive_current)
        self.elements = [self.damper]
        self.cylinder: HydraulicCylinder | None = None
        self.position_controller: ActuatorPositionController | None = None
        self.servo: ClosedLoopActuatorModel | None = None
        x0 = p.actuator_operating_point
        if settings.actuator_controlled and settings.actuator_mode == "hydraulic":
            load = rig.static.cylinder_pressure * p.hydraulics.A
            self.cylinder = HydraulicCylinder.equilibrium(x0, load, p.hydraulics)
            self.elements.append(self.cylinder)
            control = ActuatorControlParams.from_hydraulics(
                p.hydraulics, bandwidth_hz=settings.actuator_bandwidth_hz
            )
            self.position_controller = ActuatorPositionController(control, dt=control_period)
            self.position_controller.reset(x0)
        elif settings.actuator_controlled:
            self.servo = ClosedLoopActuatorModel(bandwidth_hz=settings.actuator_bandwidth_hz)
            self.servo.reset(x0)
        name = controller if controller is not None else CONFIGURATIONS[settings.configuration]
        if isinstance(name, str):
            self.controller = load_controller(name, **(controller_params or {}))
        else:
            self.controller = name
        self.accepts = AcceptedCommands.of(settings)
        """The commands this configuration has hardware for; a controller commanding others is an
        error (its declared ``outputs`` are checked here, the commands of a controller called
        from Python at each tick)."""
        self.check_commands(getattr(self.controller, "outputs", ()))
        self.description = self._describe()
        self.guard = (CallGuard(label=controller_label(self.controller))
                      if getattr(self.controller, "wall_clock_guard", True) else None)
        """The wall-clock guard of a Python controller's calls (:mod:`hybridsusp_mj.controller_guard`);
        None for a controller that declares ``wall_clock_guard = False`` (one whose ``update``
        hands the tick to other code, as the Gymnasium environment's does)."""
        reset_controller(self.controller, self.description, self.guard)
        self.integrator = LeakyIntegrator(ESTIMATOR_CUTOFF_HZ, control_period)
        self.estimator: KalmanEstimator | None = None
        if settings.estimator == "kalman":
            try:
                self.estimator = KalmanEstimator(
                    self.description, damping=settings.estimator_damping, sensor_noise=settings.sensor_noise
                )
            except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # scipy's Riccati solver's words
                raise ValueError(
                    f"the Kalman estimator has no design for this rig (sprung {self.description.sprung_mass:g} kg, "
                    f"unsprung {self.description.unsprung_mass:g} kg, tire {self.description.tire_stiffness:g} N/m), "
                    f"control_period {control_period:g} s and sensor_noise {settings.sensor_noise or {}} ({exc}); "
                    "estimator='integrator' needs none") from None
        noise = settings.sensor_noise or {}
        self._noise = [(k, float(noise[k])) for k in NOISY_SIGNALS if noise.get(k, 0.0) > 0]
        self._noise_sigma = np.array([sigma for _, sigma in self._noise])
        self._rng = np.random.Generator(np.random.PCG64(settings.noise_seed))
        self._a_active = math.exp(-2 * math.pi * settings.active_bandwidth_hz * control_period)
        self.tick_state = new_record(SUSPENSION_STATE, (0.0, x0, 0.0))
        """What the control tick keeps (:data:`~hybridsusp_mj.compiled.loop.SUSPENSION_STATE`):
        the fully active force after its lag, the actuator reference, the valve voltage."""
        # Per-tick constants (settings and rig parameters are frozen).
        self._x0 = x0
        self._stroke = p.hydraulics.stroke
        self._p_static = rig.static.cylinder_pressure
        self._noise_index = [NOISY_SIGNALS.index(k) for k, _ in self._noise]
        self._sim = None

    def check_commands(self, names) -> None:
        """ControllerError if the controller commands something this configuration lacks."""
        missing = [n for n in names if not getattr(self.accepts, COMMAND_HARDWARE[n][0])]
        if missing:
            needs = "; ".join(dict.fromkeys(f"{n} needs {COMMAND_HARDWARE[n][1]}" for n in missing))
            raise ControllerError(f"controller {controller_label(self.controller)} commands "
                                  f"{', '.join(missing)}, which the {self.settings.configuration} "
                                  f"configuration does not have: {needs}")

    def _describe(self) -> RigDescription:
        rig = self.rig
        design = design_point(rig)
        return RigDescription(
            sprung_mass=design.sprung_mass,
            unsprung_mass=design.unsprung_mass,
            wheel_rate=design.wheel_rate,
            tire_stiffness=rig.params.tire_stiffness,
            transmission_ratio=design.transmission_ratio,
            static_wheel_load=rig.static.tire_force,
            actuator_operating_point=rig.params.actuator_operating_point,
            actuator_stroke=rig.params.hydraulics.stroke,
            travel_limits=travel_limits(rig),
            control_period=self.control_period,
            damper_current_max=self.damper.map.i_max,
            active_force_limit=self.settings.active_force_limit,
            spring_rate=rig.params.spring_rate,
            tire_damping=rig.params.tire_damping,
            passive_current=self.settings.passive_current,
            active_bandwidth_hz=self.settings.active_bandwidth_hz,
            actuator_bandwidth_hz=self.settings.actuator_bandwidth_hz,
            actuator_mode=self.settings.actuator_mode,
            actuator_rod_mass=design.rod_mass,
            actuator_rod_lever=design.rod_lever,
            damper_current_lag=rig.params.damper_dynamics.T_el,
            damper_force_lag=rig.params.damper_dynamics.T_mech,
        )

    def compiled_program(self, sim):
        """The run loop's compiled program of this suspension on ``sim``, or one line saying why
        it has none (:func:`hybridsusp_mj.compiled.program.suspension_program`)."""
        return suspension_program(self, sim)

    def attach(self, sim) -> None:
        """Set the actuator lock for this configuration on the simulator's model and data
        (the simulator calls this when it is built with the suspension)."""
        lock = sim.model.equality("actuator_lock").id
        sim.data.eq_active[lock] = 0 if self.cylinder is not None else 1
        self._sim = sim
        self._lock = lock

    def estimates(self) -> dict[str, float]:
        """The velocity estimator's current estimates (SI units): body and wheel velocity from
        the selected estimator; with the Kalman filter also the suspension stroke
        ``z_s - z_u``, the dynamic tire deflection ``z_u - z_r`` and the dynamic wheel load."""
        if self.estimator is None:
            return {"body_vel": self.integrator.body_vel, "wheel_vel": self.integrator.wheel_vel}
        e = self.estimator
        return {
            "body_vel": e.body_vel,
            "wheel_vel": e.wheel_vel,
            "deflection": e.deflection,
            "tire_deflection": e.tire_deflection,
            "dynamic_tire_force": e.dynamic_tire_force,
        }

    def signals(self) -> dict[str, float]:
        """Its recorded signals now (SI units), as the run loop records them."""
        out = self._sim.suspension_signals()
        if self.servo is not None:
            out.update(self.servo_signals())
        return out

    def servo_signals(self) -> dict[str, float]:
        """The eq. 14 servo's force (N): the actuator lock's constraint force of the last step."""
        d = self._sim.data
        n = d.nefc
        return {"servo_force": float(d.efc_force[:n][d.efc_id[:n] == self._lock].sum()) if n else 0.0}

    def get_state(self) -> dict:
        state = {
            "damper": self.damper.get_state(),
            "estimator": self.integrator.get_state(),
            "kalman": self.estimator.get_state() if self.estimator is not None else None,
            "noise_rng": copy.deepcopy(self._rng.bit_generator.state),
            "tick": self.tick_state.item(),
        }
        if self.cylinder is not None:
            state["cylinder"] = self.cylinder.get_state()
            state["position_controller"] = self.position_controller.get_state()
        if self.servo is not None:
            state["servo"] = self.servo.get_state()
        state["controller"] = self._controller_state()
        return state

    def _controller_state(self):
        c = self.controller
        if hasattr(c, "get_state") and hasattr(c, "set_state"):
            return ("get_state", copy.deepcopy(c.get_state()))
        # No state interface: its attributes, deep-copied; the rig
        # description is rebuilt identically by reset().
        return ("vars", copy.deepcopy({k: v for k, v in vars(c).items() if k != "rig"}))

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` (suspension built the same way: configuration, controller)."""
        self.damper.set_state(state["damper"])
        self.integrator.set_state(state["estimator"])
        if (state.get("kalman") is not None) != (self.estimator is not None):
            raise ValueError("suspension state is from a different velocity estimator")
        if self.estimator is not None:
            self.estimator.set_state(state["kalman"])
        if "noise_rng" in state:
            self._rng.bit_generator.state = copy.deepcopy(state["noise_rng"])
        self.tick_state[0] = state["tick"]
        if ("cylinder" in state) != (self.cylinder is not None) or ("servo" in state) != (self.servo is not None):
            raise ValueError("suspension state is from a different actuator configuration")
        if self.cylinder is not None:
            self.cylinder.set_state(state["cylinder"])
            self.position_controller.set_state(state["position_controller"])
        if self.servo is not None:
            self.servo.set_state(state["servo"])
        kind, value = state.get("controller", (None, None))
        if kind == "get_state":
            self.controller.set_state(copy.deepcopy(value))
        elif kind == "vars":
            vars(self.controller).update(copy.deepcopy(value))

