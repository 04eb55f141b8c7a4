"""Linear quarter car of the rig, white-velocity ISO 8608 road and ISO 2631-1 W_k in state space.

Wheel coordinates throughout: ``travel s = z_u - z_s`` (positive in bump, the project's wheel
travel), ``tire compression d = z_r - z_u``, body and wheel velocities ``v_s``, ``v_u``. Forces of
the strut act at the wheel through the transmission ratio ``i`` (a strut force F gives ``i F`` at
the wheel; a strut velocity is ``i ds/dt``). The road input is the road velocity ``w = dz_r/dt``
as white noise of intensity ``W`` (``E[w(t) w(t')] = W delta(t - t')``), which is what ISO 8608's
``Gd(n) ~ n^-2`` is in time at a constant speed.

Dynamic wheel load is the tire's elastic force ``k_t d`` over the static load: the damping part
``c_t (w - v_u)`` holds white road velocity and has no finite variance under this road model (in
the rig, whose road is band-limited to 2.83 cycles/m, it adds below 0.1 % to the variance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from hybridsusp_mj.control import RigDescription
from hybridsusp_mj.metrics import WK, WkParameters, _wk_sections
from hybridsusp_mj.rig import Rig
from hybridsusp_mj.roads import ISO8608_N0, ISO8608_WAVINESS, IsoRoad, iso8608_psd, parse_road_spec

__all__ = ["QuarterCar", "LinearPlant", "road_velocity_intensity", "parse_iso_road", "wk_state_space",
           "quarter_car_plant", "add_force", "add_lagged_force", "add_damper_demand", "add_series_actuator"]


@dataclass(frozen=True)
class QuarterCar:
    """Linear 2-DOF quarter car of the rig at design height (SI units, wheel coordinates)."""

    sprung_mass: float
    unsprung_mass: float
    """Effective unsprung mass: the linkage's kinetic energy per wheel-centre velocity squared."""
    wheel_rate: float
    """Primary spring's wheel rate at design height (N/m)."""
    spring_rate: float
    """Primary spring rate at the strut (N/m): a series-actuator extension x gives ``i k x`` at
    the wheel."""
    transmission_ratio: float
    tire_stiffness: float
    tire_damping: float
    static_wheel_load: float
    rod_mass: float
    """The series actuator's moving mass (kg), part of ``sprung_mass``."""
    rod_lever: float
    """Downward rod travel per unit actuator extension, ``cos(theta)`` of the strut axis (-)."""
    damper_current_lag: float
    """The CVD's valve-current lag ``T_el`` (s): a change of its command reaches the force through
    it and then the force lag (report eq. 16)."""
    damper_force_lag: float
    """The CVD's force lag ``T_mech`` (s): its force follows the static law at the present
    velocity through this first-order lag (report eq. 17), also at a fixed current."""

    @classmethod
    def from_rig(cls, rig: Rig) -> "QuarterCar":
        """Masses, wheel rate and ratio from the rig's kinematics at design height."""
        from hybridsusp_mj.kinematics import design_point

        design = design_point(rig)
        return cls(
            sprung_mass=design.sprung_mass,
            unsprung_mass=design.unsprung_mass,
            wheel_rate=design.wheel_rate,
            spring_rate=rig.params.spring_rate,
            transmission_ratio=design.transmission_ratio,
            tire_stiffness=rig.params.tire_stiffness,
            tire_damping=rig.params.tire_damping,
            static_wheel_load=rig.static.tire_force,
            rod_mass=design.rod_mass,
            rod_lever=design.rod_lever,
            damper_current_lag=rig.params.damper_dynamics.T_el,
            damper_force_lag=rig.params.damper_dynamics.T_mech,
        )

    @classmethod
    def from_description(cls, rig: RigDescription) -> "QuarterCar":
        """The same quarter car from what a controller knows of the rig."""
        return cls(
            sprung_mass=rig.sprung_mass,
            unsprung_mass=rig.unsprung_mass,
            wheel_rate=rig.wheel_rate,
            spring_rate=rig.spring_rate,
            transmission_ratio=rig.transmission_ratio,
            tire_stiffness=rig.tire_stiffness,
            tire_damping=rig.tire_damping,
            static_wheel_load=rig.static_wheel_load,
            rod_mass=rig.actuator_rod_mass,
            rod_lever=rig.actuator_rod_lever,
            damper_current_lag=rig.damper_current_lag,
            damper_force_lag=rig.damper_force_lag,
        )

    @property
    def rod_zero_frequency(self) -> float:
        """``sqrt(i k / (m_r cos(theta)))`` (rad/s): where the rod's inertia cancels the spring in
        the series actuator's push on the body (docs/physics.md P45-P47)."""
        return math.sqrt(self.transmission_ratio * self.spring_rate / (self.rod_mass * self.rod_lever))

    @property
    def wheel_hop_frequency(self) -> float:
        """``sqrt(k_t / m_u)`` (rad/s): the invariant point of body acceleration."""
        return math.sqrt(self.tire_stiffness / self.unsprung_mass)


def parse_iso_road(spec: str) -> IsoRoad:
    """An ISO 8608 road from a spec such as ``iso:C:20``; any other road is a ValueError."""
    road = parse_road_spec(spec)
    if not isinstance(road, IsoRoad):
        raise ValueError(f"bounds need an ISO 8608 random road (iso:CLASS:SPEED), got {spec!r}")
    return road


def road_velocity_intensity(road_class: str, speed: float) -> float:
    """Intensity ``W`` (m^2/s) of the white road velocity of an ISO 8608 class mean at ``speed``.

    ``Gd(n) = Gd(n0) (n/n0)^-2`` in time is ``G(f) = Gd(n0) n0^2 V / f^2``; the road velocity then
    has the flat one-sided PSD ``(2 pi n0)^2 Gd(n0) V``, which is ``2 W``.
    """
    if ISO8608_WAVINESS != 2.0:
        raise ValueError("white road velocity needs the ISO 8608 waviness 2")
    return 0.5 * (2 * math.pi * ISO8608_N0) ** 2 * float(iso8608_psd(ISO8608_N0, road_class)) * speed


def _section(b: list[float], a: list[float]) -> control.StateSpace:
    """One second-order section ``(b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)`` in a scaled
    controllable form: both states and the input carry the section's natural frequency, so its
    entries are of order ``omega`` and the gain of order one."""
    b2, b1, b0 = b
    _, a1, a0 = a
    omega = math.sqrt(a0)
    return control.ss(
        [[0.0, omega], [-omega, -a1]],
        [[0.0], [omega]],
        [[(b0 - b2 * a0) / omega**2, (b1 - b2 * a1) / omega]],
        [[b2]],
    )


def wk_state_space(params: WkParameters = WK) -> control.StateSpace:
    """ISO 2631-1 W_k (band limits included) as a cascade of its four second-order sections
    (8 states); strictly proper, since the 100 Hz band-limiting low-pass is."""
    sections = [_section(b, a) for b, a, _ in _wk_sections(params)]
    return control.series(*sections)


@dataclass
class LinearPlant:
    """``x' = A x + B_road w + B_control u`` with named outputs ``y = C x + D u`` (one row each).

    ``strut_force`` is ``dx'/dF`` for a force F along the strut pushing body and wheel apart:
    how an actuator, a damper or the series actuator's spring force enters (body, wheel and the
    W_k input, which is the body acceleration). ``body_acc_input`` is ``dx'/da_s``, how the body
    acceleration drives the W_k states: ``A`` and ``B_control`` hold it times the body
    acceleration's row, so a controller that measures ``a_s`` can run those states itself."""

    A: np.ndarray
    B_road: np.ndarray
    B_control: np.ndarray
    strut_force: np.ndarray
    body_acc_per_strut_force: float
    body_acc_input: np.ndarray
    body_force: np.ndarray
    """``dx'/dF`` for a vertical force F on the body alone (the series actuator rod's reaction)."""
    body_acc_per_body_force: float
    states: list[str]
    C: dict[str, np.ndarray] = field(default_factory=dict)
    D: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def inputs(self) -> int:
        return self.B_control.shape[1]

    def output(self, name: str, c: np.ndarray, d: np.ndarray | None = None) -> None:
        """Add (or replace) output ``name``."""
        self.C[name] = np.asarray(c, dtype=float)
        self.D[name] = np.zeros(self.inputs) if d is None else np.asarray(d, dtype=float)

    def add_state(self, name: str) -> int:
        """One more state, with no dynamics until the caller fills its rows; its index."""
        self.A = np.pad(self.A, ((0, 1), (0, 1)))
        self.B_road = np.pad(self.B_road, (0, 1))
        self.B_control = np.pad(self.B_control, ((0, 1), (0, 0)))
        self.strut_force = np.pad(self.strut_force, (0, 1))
        self.body_force = np.pad(self.body_force, (0, 1))
        self.body_acc_input = np.pad(self.body_acc_input, (0, 1))
        self.C = {key: np.pad(row, (0, 1)) for key, row in self.C.items()}
        self.states.append(name)
        return len(self.states) - 1

    def add_input(self) -> int:
        """One more control input, with no effect until the caller fills its column; its index."""
        self.B_control = np.pad(self.B_control, ((0, 0), (0, 1)))
        self.D = {key: np.pad(row, (0, 1)) for key, row in self.D.items()}
        return self.inputs - 1

    def strut_force_from_state(self, state: int, gain: float) -> None:
        """Let ``gain * x[state]`` act as a strut force."""
        self.A[:, state] += gain * self.strut_force
        self.C["body_acc"][state] += gain * self.body_acc_per_strut_force

    def strut_force_from_input(self, column: int, gain: float = 1.0) -> None:
        """Let ``gain * u[column]`` act as a strut force."""
        self.B_control[:, column] += gain * self.strut_force
        self.D["body_acc"][column] += gain * self.body_acc_per_strut_force

    def body_force_from(self, state_row: np.ndarray, input_row: np.ndarray) -> None:
        """Let ``state_row @ x + input_row @ u`` act as a vertical force on the body alone."""
        self.A += np.outer(self.body_force, state_row)
        self.B_control += np.outer(self.body_force, input_row)
        self.C["body_acc"] = self.C["body_acc"] + self.body_acc_per_body_force * np.asarray(state_row)
        self.D["body_acc"] = self.D["body_acc"] + self.body_acc_per_body_force * np.asarray(input_row)


def quarter_car_plant(car: QuarterCar, damping: float) -> LinearPlant:
    """The quarter car with a linear strut damper ``damping`` (N s/m) through the CVD's force lag
    (``car.damper_force_lag``: state ``damper_force``, the force resisting extension over the
    static wheel load, ``F_d' = (c v - F_d) / T_mech`` at strut extension velocity ``v``; output
    ``damper_force`` in N; a lag of 0 is the textbook damper acting at once) and W_k on the body
    acceleration (4 + 8 states, one more with a lagged damper; no control input yet).
    ``damping`` 0 is no damper."""
    m_s, m_u, i = car.sprung_mass, car.unsprung_mass, car.transmission_ratio
    k = car.wheel_rate
    k_t, c_t = car.tire_stiffness, car.tire_damping
    lagged = damping > 0 and car.damper_force_lag > 0
    c = 0.0 if lagged else damping * i**2
    # x = [s, v_s, d, v_u]: m_s a_s = k s + c s' + i F, m_u a_u = k_t d + c_t (w - v_u) - k s - c s' - i F
    quarter = np.array([
        [0.0, -1.0, 0.0, 1.0],
        [k / m_s, -c / m_s, 0.0, c / m_s],
        [0.0, 0.0, 0.0, -1.0],
        [-k / m_u, c / m_u, k_t / m_u, -(c + c_t) / m_u],
    ])
    wk = wk_state_space()
    n_w = wk.nstates
    n = 4 + n_w
    wk_input = np.concatenate([np.zeros(4), wk.B[:, 0]])
    body_acc = np.concatenate([quarter[1], np.zeros(n_w)])
    A = np.zeros((n, n))
    A[:4, :4] = quarter
    A[4:, 4:] = wk.A
    A += np.outer(wk_input, body_acc)
    strut_force = i * (np.eye(n)[1] / m_s - np.eye(n)[3] / m_u + wk_input / m_s)
    plant = LinearPlant(
        A=A,
        B_road=np.concatenate([[0.0, 0.0, 1.0, c_t / m_u], np.zeros(n_w)]),
        B_control=np.zeros((n, 0)),
        strut_force=strut_force,
        body_acc_per_strut_force=i / m_s,
        body_acc_input=wk_input,
        body_force=np.eye(n)[1] / m_s + wk_input / m_s,
        body_acc_per_body_force=1.0 / m_s,
        states=["travel", "body_vel", "tire_compression", "wheel_vel"] + [f"wk{j}" for j in range(n_w)],
    )
    plant.output("a_w", np.concatenate([np.zeros(4), wk.C[0]]))
    plant.output("body_acc", body_acc)
    plant.output("wheel_load", np.eye(n)[2] * k_t / car.static_wheel_load)
    plant.output("travel", np.eye(n)[0])
    plant.output("strut_vel", np.concatenate([-i * quarter[0], np.zeros(n_w)]))
    if lagged:  # the state in units of the static wheel load, of the order of the others
        f = plant.add_state("damper_force")
        scale = car.static_wheel_load
        plant.A[f] += damping * plant.C["strut_vel"] / (car.damper_force_lag * scale)
        plant.A[f, f] = -1.0 / car.damper_force_lag
        plant.strut_force_from_state(f, -scale)
        plant.output("damper_force", scale * np.eye(len(plant.states))[f])
    return plant


def add_damper_demand(plant: LinearPlant, car: QuarterCar) -> int:
    """The CVD's controllable part: a new input ``u`` (N) that lowers its force's target to
    ``c v - u`` through the valve-current lag (state ``damper_demand``, ``w' = (u - w) / T_el``,
    over the static wheel load; output ``force`` in N) and then the force lag of
    ``damper_force``: a parallel force the damper realises, the design plant of a controller of
    the real damper. Its column."""
    if "damper_force" not in plant.states:
        raise ValueError("the plant has no lagged damper whose force the demand could set")
    f = plant.states.index("damper_force")
    w = plant.add_state("damper_demand")  # over the static wheel load, as damper_force
    j = plant.add_input()
    scale = car.static_wheel_load
    plant.A[w, w] = -1.0 / car.damper_current_lag
    plant.B_control[w, j] = 1.0 / (car.damper_current_lag * scale)
    plant.A[f, w] = -1.0 / car.damper_force_lag
    plant.output("force", scale * np.eye(len(plant.states))[w])
    return j


def add_force(plant: LinearPlant) -> int:
    """An ideal strut force (N) as a new input; its column."""
    j = plant.add_input()
    plant.strut_force_from_input(j)
    return j


def add_lagged_force(plant: LinearPlant, bandwidth_hz: float) -> int:
    """A strut force actuator ``F' = omega (F* - F)``: state and output ``force`` (N), new input
    ``F*`` (N); its column."""
    omega = 2 * math.pi * bandwidth_hz
    f = plant.add_state("force")
    j = plant.add_input()
    plant.A[f, f] = -omega
    plant.B_control[f, j] = omega
    plant.strut_force_from_state(f, 1.0)
    plant.output("force", np.eye(len(plant.states))[f])
    return j


def add_series_actuator(plant: LinearPlant, car: QuarterCar, A_hy: np.ndarray, B_hy: np.ndarray,
                        c_hy: np.ndarray | None = None) -> int:
    """The series actuator through its closed-loop model ``(A_hy, B_hy)``, input ``x_r*`` (m),
    extension ``x_r = c_hy z`` of its states ``z`` (default: the last; report eq. 14 on
    ``[x1, x_r]``, or an identified loop, :mod:`hybridsusp_mj.linear.actuator`); its column.
    The extension (from the operating point) compresses the spring as bump travel does: a strut
    force ``k x_r``; the rod's inertia reacts on the body with ``m_r cos(theta) x_r''``
    (docs/physics.md P45-P47; the model's relative degree must be at least two, so that ``x_r''`` is
    a function of its states and input). Output ``stroke`` (``x_r``, m)."""
    A_hy, B_hy = np.asarray(A_hy, dtype=float), np.asarray(B_hy, dtype=float)
    order = A_hy.shape[0]
    c_hy = np.eye(order)[-1] if c_hy is None else np.asarray(c_hy, dtype=float)
    names = ["actuator_filter", "actuator_extension"] if order == 2 else [f"actuator_{k}" for k in range(order)]
    states = [plant.add_state(name) for name in names]
    j = plant.add_input()
    plant.A[np.ix_(states, states)] = A_hy
    plant.B_control[states, j] = B_hy
    n = len(plant.states)
    extension = np.zeros(n)
    extension[states] = c_hy
    plant.A += np.outer(plant.strut_force, car.spring_rate * extension)
    plant.C["body_acc"] = plant.C["body_acc"] + car.spring_rate * plant.body_acc_per_strut_force * extension
    plant.output("stroke", extension)
    if abs(c_hy @ B_hy) > 1e-12 * np.abs(c_hy).max() * np.abs(B_hy).max():
        raise ValueError("the actuator model's extension must not follow its input directly")
    state_row, input_row = np.zeros(n), np.zeros(plant.inputs)
    state_row[states] = c_hy @ A_hy @ A_hy
    input_row[j] = c_hy @ A_hy @ B_hy
    reaction = car.rod_mass * car.rod_lever
    plant.body_force_from(reaction * state_row, reaction * input_row)
    return j
