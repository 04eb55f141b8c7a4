"""State estimation for the quarter-car rig: a steady-state discrete Kalman filter.

Model (linear quarter car about the static equilibrium, all quantities at the wheel)::

    x = [z_s - z_u, v_s, z_u - z_r, v_u, f_s, f_u]   suspension stroke, body velocity, dynamic
                                                     tire deflection, wheel velocity, unmodelled
                                                     forces on body and wheel
    m_s v_s' = -k (z_s - z_u) - c (v_s - v_u) + F_u + f_s
    m_u v_u' = +k (z_s - z_u) + c (v_s - v_u) - k_t (z_u - z_r) - F_u + f_u
    (z_u - z_r)' = v_u - w                       w = road velocity, white process noise
    f' = -f / tau + white noise                  (f_s and f_u alike)

``k`` is the wheel rate, ``k_t`` the tire stiffness, ``m_s``/``m_u`` the sprung/unsprung mass
(all from :class:`~hybridsusp_mj.control.RigDescription`), ``c`` a linear damping estimate at the
wheel. The known inputs ``u = [F_a, x_r - x_r0]`` enter through the force at the wheel
``F_u = i F_a + (k / i) (x_r - x_r0)``: the ideal parallel force of the fully active
configuration ``F_a`` (strut, > 0 extends) acts on the body as ``i F_a``; extending the series
actuator by ``dx`` compresses the primary spring (rate ``k / i^2`` at the strut) and lifts the
body by ``i (k / i^2) dx``.

Why the two force states: the accelerations are measured, and in the plain 4-state model they
would be static functions of the state whose model error (the nonlinear, controlled damper, the
actuator rod friction, the slack coil, tire lift-off, the wheel's effective mass) the filter
cannot tell from a state error; the first-order Gauss-Markov forces ``f_s``, ``f_u``
(time constant ``tau = 0.1 s``) absorb it, so the filter integrates what the accelerometers say
and uses the model (tire deflection driven by a white road velocity, stroke measured) to hold
the velocities' low-frequency content. Measured on iso:C:20 (passive rig, 8 s): with the plain
4-state model the velocity errors were 3-6 times *larger* than the leaky integrator's; with the
force states they are 37x (body) and 3x (wheel) smaller (tests/test_estimation.py).

Measurements ``y = [a_s, a_u, wheel_travel]`` (accelerations without g, wheel travel positive in
bump, so ``wheel_travel = -(z_s - z_u)``); the accelerations are the model's own right-hand
sides, ``y = C x + D u + noise``.

Discretisation: exact zero-order hold at the control period (``A_d = expm(A T)``, ``B_d`` from the
augmented matrix exponential), discrete process noise by Van Loan's method.

Process noise: the road velocity of an ISO 8608 road is white: the spatial slope PSD
``(2 pi n)^2 G_d(n) = (2 pi n0)^2 G_d(n0)`` is flat for waviness 2, so at speed ``V`` the road
velocity has the two-sided intensity ``q_w = 2 pi^2 n0^2 G_d(n0) V``. Class C (geometric mean
``G_d(n0) = 256e-6 m^3``, ``n0 = 0.1`` cycles/m) at 20 m/s gives ``q_w = 1.01e-3 m^2/s``
(:data:`ROAD_VELOCITY_INTENSITY_C20`). The unmodelled forces are driven by white noise of
intensity ``force_noise_intensity`` (N^2/s, :data:`DEFAULT_FORCE_NOISE`).

Measurement noise: the sensor standard deviations ``R = diag(sigma^2)``;
:data:`NOMINAL_SENSOR_NOISE` when a rig's sensors are noise-free (the filter needs ``R > 0``).

The gain is the steady-state Kalman gain ``K = P C^T (C P C^T + R)^-1`` with ``P`` the a-priori
covariance of the discrete algebraic Riccati equation (:func:`design_kalman`, a pure function of
the model, the control period and the noise intensities). Each tick (:func:`kalman_update`)::

    x_pred = A_d x + B_d u_prev          (u_prev: the input that acted over the last period)
    x      = x_pred + K (y - C x_pred - D u)

as one product ``x = F z`` of the ``6 x 13`` matrix ``F = [(I - K C) A_d, (I - K C) B_d, K, -K D]``
with ``z = [x, u_prev, y, u]``, summed left to right. The estimator's state is a record
(:data:`KALMAN_STATE`) that the compiled run loop advances in place.

The leaky integrator (:class:`LeakyIntegrator`, :func:`leaky_integrator_update`) is the simple
alternative: each accelerometer integrated through a first-order high-pass,
``v <- exp(-2 pi f_c T) v + T a``.

Default linear damping (:data:`DEFAULT_DAMPING`, 4.3 kN s/m at the wheel): the passive damper at
0.6 A linearised as the mean of its rebound and compression slopes at small speed
(:func:`hybridsusp_mj.analysis.compare.passive_linearisation`: 4284 N s/m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.linalg import expm, solve_discrete_are

from hybridsusp_mj.control import RigDescription
from hybridsusp_mj.records import new_record

__all__ = [
    "DEFAULT_DAMPING",
    "ROAD_VELOCITY_INTENSITY_C20",
    "NOMINAL_SENSOR_NOISE",
    "KALMAN_STATE",
    "LEAKY_INTEGRATOR_PARAMS",
    "LEAKY_INTEGRATOR_STATE",
    "road_velocity_intensity",
    "QuarterCarModel",
    "discretise",
    "KalmanDesign",
    "design_kalman",
    "kalman_update",
    "KalmanEstimator",
    "leaky_integrator_update",
    "LeakyIntegrator",
]

DEFAULT_DAMPING = 4300.0
"""Linear damping at the wheel (N s/m): passive CVD at 0.6 A, mean of its small-speed slopes
times i^2 (4284 N s/m, :func:`hybridsusp_mj.analysis.compare.passive_linearisation`)."""

ISO_N0 = 0.1
"""ISO 8608 reference spatial frequency (cycles/m)."""


def road_velocity_intensity(gd_n0: float = 256e-6, speed: float = 20.0) -> float:
    """Two-sided intensity (m^2/s) of the white road velocity of an ISO 8608 road with
    ``G_d(n0) = gd_n0`` (m^3, waviness 2) driven at ``speed`` (m/s): ``2 pi^2 n0^2 G_d(n0) V``."""
    return 2.0 * math.pi**2 * ISO_N0**2 * gd_n0 * speed


ROAD_VELOCITY_INTENSITY_C20 = road_velocity_intensity(256e-6, 20.0)
"""Class C (G_d(n0) = 256e-6 m^3) at 20 m/s: 1.01e-3 m^2/s."""

NOMINAL_SENSOR_NOISE = {"body_acc": 0.02, "wheel_acc": 0.2, "wheel_travel": 2e-4}
"""Standard deviations (SI) the filter assumes for noise-free sensors: a good MEMS body
accelerometer (0.02 m/s^2), a wheel accelerometer in a harsher place (0.2 m/s^2), a travel
potentiometer (0.2 mm)."""

DEFAULT_FORCE_NOISE = 1.0e6
"""Intensity (N^2/s) of the white noise driving the unmodelled forces ``f_s``, ``f_u`` (stationary
std ``sqrt(q tau / 2)`` = 224 N at tau = 0.1 s). Chosen from a sweep on iso:C:20 8 s (RMS velocity
errors, body / wheel, m/s): passive 1e5: 0.00055 / 0.028, 1e6: 0.00066 / 0.0071, 1e7: 0.0012 /
0.0059; hybrid 1e5: 0.0028 / 0.064, 1e6: 0.0028 / 0.010, 1e7: 0.0027 / 0.0096 (leaky
integrator: passive 0.024 / 0.022, hybrid 0.018 / 0.023)."""

DEFAULT_FORCE_TIME_CONSTANT = 0.1
"""Correlation time (s) of the unmodelled forces (Gauss-Markov; a pure random walk makes the
Riccati equation marginal)."""


@dataclass(frozen=True)
class QuarterCarModel:
    """Continuous linear quarter car ``x' = A x + B u + G w``, ``y = C x + D u`` (module docstring)."""

    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @classmethod
    def from_rig(
        cls, rig: RigDescription, damping: float = DEFAULT_DAMPING,
        force_time_constant: float = DEFAULT_FORCE_TIME_CONSTANT
    ) -> "QuarterCarModel":
        ms, mu = rig.sprung_mass, rig.unsprung_mass
        k, kt, c, i = rig.wheel_rate, rig.tire_stiffness, damping, rig.transmission_ratio
        a = np.array([
            [0.0, 1.0, 0.0, -1.0],
            [-k / ms, -c / ms, 0.0, c / ms],
            [0.0, 0.0, 0.0, 1.0],
            [k / mu, c / mu, -kt / mu, -c / mu],
        ])
        a = np.pad(a, ((0, 2), (0, 2)))
        a[1, 4] = 1.0 / ms  # unmodelled force on the body
        a[3, 5] = 1.0 / mu  # unmodelled force on the wheel
        a[4, 4] = a[5, 5] = -1.0 / force_time_constant
        f = np.array([i, k / i])  # force at the wheel per unit of [F_a, x_r - x_r0]
        b = np.array([np.zeros(2), f / ms, np.zeros(2), -f / mu, np.zeros(2), np.zeros(2)])
        # Process noise inputs: road velocity, then the rates of the two unmodelled forces.
        g = np.zeros((6, 3))
        g[2, 0] = -1.0
        g[4, 1] = 1.0
        g[5, 2] = 1.0
        cm = np.array([a[1], a[3], [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
        d = np.array([b[1], b[3], np.zeros(2)])
        return cls(a, b, g, cm, d)


def discretise(model: QuarterCarModel, dt: float, process_intensity: np.ndarray):
    """Exact zero-order hold ``(A_d, B_d)`` of ``model`` at ``dt`` and Van Loan's discrete process
    noise ``Q_d`` for the white noise ``w`` of intensity ``diag(process_intensity)``."""
    a, b = model.A, model.B
    gqg = model.G @ np.diag(process_intensity) @ model.G.T
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt)
    ad, bd = e[:n, :n], e[:n, n:]
    van = np.zeros((2 * n, 2 * n))
    van[:n, :n] = -a
    van[:n, n:] = gqg
    van[n:, n:] = a.T
    ev = expm(van * dt)
    qd = ev[n:, n:].T @ ev[:n, n:]
    return ad, bd, 0.5 * (qd + qd.T)


@dataclass(frozen=True)
class KalmanDesign:
    """The steady-state discrete filter of a :class:`QuarterCarModel` (module docstring)."""

    model: QuarterCarModel
    dt: float
    Ad: np.ndarray
    Bd: np.ndarray
    Qd: np.ndarray
    R: np.ndarray
    K: np.ndarray
    """Steady-state Kalman gain (a-posteriori form)."""
    P: np.ndarray
    """A-priori error covariance, the DARE's solution."""

    @property
    def transition(self) -> np.ndarray:
        """``F`` of ``x = F [x, u_prev, y, u]``: one tick of the filter as one product."""
        ikc = np.eye(self.K.shape[0]) - self.K @ self.model.C
        return np.hstack([ikc @ self.Ad, ikc @ self.Bd, self.K, -self.K @ self.model.D])

    @property
    def error_dynamics(self) -> np.ndarray:
        """``(I - K C) A_d``: the a-posteriori estimation error's transition matrix."""
        return (np.eye(self.K.shape[0]) - self.K @ self.model.C) @ self.Ad

    @property
    def posterior_covariance(self) -> np.ndarray:
        """A-posteriori error covariance ``(I - K C) P`` in steady state."""
        return (np.eye(self.K.shape[0]) - self.K @ self.model.C) @ self.P


def design_kalman(model: QuarterCarModel, dt: float, process_intensity, sensor_sigma) -> KalmanDesign:
    """Steady-state Kalman filter of ``model`` sampled at ``dt``: process noise intensities
    ``(road velocity, body force rate, wheel force rate)``, sensor standard deviations
    ``(body_acc, wheel_acc, wheel_travel)``."""
    ad, bd, qd = discretise(model, dt, np.asarray(process_intensity, dtype=float))
    r = np.diag(np.asarray(sensor_sigma, dtype=float) ** 2)
    c = model.C
    p = solve_discrete_are(ad.T, c.T, qd, r)
    k = p @ c.T @ np.linalg.inv(c @ p @ c.T + r)
    return KalmanDesign(model, dt, ad, bd, qd, r, k, p)


KALMAN_STATE = np.dtype([
    ("stroke", "f8"), ("body_vel", "f8"), ("tire_deflection", "f8"), ("wheel_vel", "f8"),
    ("body_force", "f8"), ("wheel_force", "f8"),
    ("last_active_force", "f8"), ("last_actuator_displacement", "f8"),
], align=True)
"""The Kalman estimator's state: the estimate ``x`` (module docstring) and the input ``u_prev``
that acted over the last control period."""


@numba.njit(cache=True)
def _row_product(matrix, row, z):
    """``matrix[row] @ z``, summed left to right."""
    total = 0.0
    for k in range(len(z)):
        total += matrix[row, k] * z[k]
    return total


@numba.njit(cache=True)
def kalman_update(transition, state, body_acc, wheel_acc, wheel_travel, active_force, actuator_displacement):
    """One filter tick on ``state`` (a :data:`KALMAN_STATE` record, in place): the measurements
    ``y`` and the inputs ``u`` acting now (module docstring); ``transition`` is
    :attr:`KalmanDesign.transition`."""
    st = state[0]
    z = (st.stroke, st.body_vel, st.tire_deflection, st.wheel_vel, st.body_force, st.wheel_force,
         st.last_active_force, st.last_actuator_displacement,
         body_acc, wheel_acc, wheel_travel, active_force, actuator_displacement)
    stroke = _row_product(transition, 0, z)
    body_vel = _row_product(transition, 1, z)
    tire_deflection = _row_product(transition, 2, z)
    wheel_vel = _row_product(transition, 3, z)
    body_force = _row_product(transition, 4, z)
    wheel_force = _row_product(transition, 5, z)
    st.stroke = stroke
    st.body_vel = body_vel
    st.tire_deflection = tire_deflection
    st.wheel_vel = wheel_vel
    st.body_force = body_force
    st.wheel_force = wheel_force
    st.last_active_force = active_force
    st.last_actuator_displacement = actuator_displacement


class KalmanEstimator:
    """Steady-state discrete Kalman filter of the quarter car (module docstring).

    ``update(y, u)`` with ``y = (body_acc, wheel_acc, wheel_travel)`` and
    ``u = (F_a, x_r - x_r0)`` (the inputs acting now) advances :attr:`state` (a
    :data:`KALMAN_STATE` record) through :func:`kalman_update` with :attr:`transition`;
    the properties give the estimates in the rig's terms. ``sensor_noise`` (std devs by signal
    name) raises the assumed measurement noise above :data:`NOMINAL_SENSOR_NOISE`. The design's
    ``K``, ``P`` (a-priori covariance), ``Ad``, ``Bd``, ``Qd``, ``R`` are kept as attributes.
    """

    def __init__(
        self,
        rig: RigDescription,
        dt: float | None = None,
        damping: float = DEFAULT_DAMPING,
        road_intensity: float = ROAD_VELOCITY_INTENSITY_C20,
        force_noise_intensity: float = DEFAULT_FORCE_NOISE,
        wheel_force_noise_intensity: float | None = None,
        force_time_constant: float = DEFAULT_FORCE_TIME_CONSTANT,
        sensor_noise: dict[str, float] | None = None,
    ) -> None:
        dt = rig.control_period if dt is None else dt
        for name, value, positive in (
            ("dt", dt, True), ("damping", damping, False), ("road_intensity", road_intensity, True),
            ("force_noise_intensity", force_noise_intensity, True),
            ("force_time_constant", force_time_constant, True),
        ):
            if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
                raise ValueError(f"Kalman estimator {name} must be a finite number {'>' if positive else '>='} 0, "
                                 f"got {value!r}")
        self.rig = rig
        self.dt = dt
        self.model = QuarterCarModel.from_rig(rig, damping, force_time_constant)
        noise = dict(NOMINAL_SENSOR_NOISE)
        for key, sigma in (sensor_noise or {}).items():
            if key in noise and sigma > 0:
                noise[key] = max(float(sigma), noise[key])
        self.sensor_sigma = noise
        wheel_noise = force_noise_intensity if wheel_force_noise_intensity is None else wheel_force_noise_intensity
        self.design = design_kalman(
            self.model, dt, (road_intensity, force_noise_intensity, wheel_noise),
            (noise["body_acc"], noise["wheel_acc"], noise["wheel_travel"]),
        )
        d = self.design
        self.Ad, self.Bd, self.Qd, self.R, self.K, self.P = d.Ad, d.Bd, d.Qd, d.R, d.K, d.P
        self.transition = np.ascontiguousarray(d.transition)
        self.state = new_record(KALMAN_STATE)

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        self.state[0] = 0.0

    def get_state(self) -> tuple[float, ...]:
        """The state estimate and the last input (floats), for checkpoints."""
        return self.state.item()

    def set_state(self, state) -> None:
        values = tuple(float(v) for v in state)
        if len(values) != len(KALMAN_STATE.names):
            raise ValueError(f"Kalman estimator state has {len(KALMAN_STATE.names)} values, got {len(values)}")
        self.state[0] = values

    # -- filter ------------------------------------------------------------------------------
    @property
    def error_dynamics(self) -> np.ndarray:
        """``(I - K C) A_d``: the a-posteriori estimation error's transition matrix."""
        return self.design.error_dynamics

    @property
    def x(self) -> np.ndarray:
        """The state estimate ``[z_s - z_u, v_s, z_u - z_r, v_u, f_s, f_u]`` (a copy)."""
        return np.array(self.state.item()[:6])

    def update(self, y, u=(0.0, 0.0)) -> np.ndarray:
        if len(y) != 3 or len(u) != 2:
            raise ValueError(f"Kalman estimator update needs 3 measurements and 2 inputs, got {len(y)} and {len(u)}")
        body_acc, wheel_acc, wheel_travel = (float(v) for v in y)
        active_force, actuator_displacement = (float(v) for v in u)
        kalman_update(self.transition, self.state, body_acc, wheel_acc, wheel_travel, active_force,
                      actuator_displacement)
        return self.x

    @property
    def body_vel(self) -> float:
        return float(self.state["body_vel"][0])

    @property
    def wheel_vel(self) -> float:
        return float(self.state["wheel_vel"][0])

    @property
    def deflection(self) -> float:
        """Suspension stroke ``z_s - z_u`` (m, > 0 in rebound; minus the wheel travel)."""
        return float(self.state["stroke"][0])

    @property
    def tire_deflection(self) -> float:
        """Dynamic tire deflection ``z_u - z_r`` (m, < 0 compresses the tire)."""
        return float(self.state["tire_deflection"][0])

    @property
    def dynamic_tire_force(self) -> float:
        """Dynamic wheel load ``-k_t (z_u - z_r)`` (N, > 0 presses the tire)."""
        return -self.rig.tire_stiffness * float(self.state["tire_deflection"][0])


LEAKY_INTEGRATOR_PARAMS = np.dtype([("decay", "f8"), ("dt", "f8")], align=True)
"""``decay = exp(-2 pi f_c T)`` per tick and the tick ``dt = T`` (s)."""
LEAKY_INTEGRATOR_STATE = np.dtype([("body_vel", "f8"), ("wheel_vel", "f8")], align=True)


@numba.njit(cache=True)
def leaky_integrator_update(params, state, body_acc, wheel_acc):
    """One tick of the leaky integrators on ``state`` (in place): ``v <- decay v + dt a``."""
    p = params[0]
    st = state[0]
    st.body_vel = p.decay * st.body_vel + p.dt * body_acc
    st.wheel_vel = p.decay * st.wheel_vel + p.dt * wheel_acc


class LeakyIntegrator:
    """Body and wheel velocity from their accelerometers through a first-order high-pass at
    ``cutoff_hz`` (a leaky integrator), sampled every ``dt`` seconds."""

    def __init__(self, cutoff_hz: float, dt: float) -> None:
        self.params = new_record(LEAKY_INTEGRATOR_PARAMS, (math.exp(-2 * math.pi * cutoff_hz * dt), dt))
        self.state = new_record(LEAKY_INTEGRATOR_STATE)

    def update(self, body_acc: float, wheel_acc: float) -> None:
        leaky_integrator_update(self.params, self.state, float(body_acc), float(wheel_acc))

    def get_state(self) -> tuple[float, float]:
        return self.state.item()

    def set_state(self, state) -> None:
        body_vel, wheel_vel = (float(v) for v in state)
        self.state[0] = (body_vel, wheel_vel)

    @property
    def body_vel(self) -> float:
        return float(self.state["body_vel"][0])

    @property
    def wheel_vel(self) -> float:
        return float(self.state["wheel_vel"][0])
