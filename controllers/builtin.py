"""Built-in suspension controllers (see :mod:`hybridsusp_mj.control` for the interface).

Sign conventions: ``F_d > 0`` resists strut extension; with transmission ratio ``i`` it acts on
the body as ``-i F_d`` (downwards) and on the wheel as ``+i F_d``. A parallel active force
``F_a > 0`` extends the strut and lifts the body by ``i F_a``. Extending the series actuator by
``dx`` compresses the spring and lifts the body by about ``i k dx``.
"""

from __future__ import annotations

from dataclasses import dataclass

from hybridsusp_mj.control import Commands, Measurements, RigDescription

__all__ = [
    "Passive", "SkyhookDamper", "GroundhookDamper", "ActuatorSkyhook", "HybridSkyhook", "ActiveSkyhook",
    "ActiveLQR", "HybridLQR", "wk_state_space",
]


class _Base:
    rig: RigDescription

    def reset(self, rig: RigDescription) -> None:
        self.rig = rig

    def _damper_force(self, c_sky: float, c_ground: float, y: Measurements) -> float:
        """Skyhook/groundhook mix as a strut damper force demand (N)."""
        i = self.rig.transmission_ratio
        return (c_sky * y.body_vel - c_ground * y.wheel_vel) / i


class Passive(_Base):
    """No control: damper at its passive current, actuator held at its operating point."""

    def update(self, t: float, y: Measurements) -> Commands:
        return Commands()


@dataclass
class SkyhookDamper(_Base):
    """Semi-active skyhook: demand ``c_sky`` times body velocity, through the inverse map."""

    c_sky: float = 4000.0
    """Skyhook damping at the wheel (N s/m)."""
    c_ground: float = 0.0

    def update(self, t: float, y: Measurements) -> Commands:
        return Commands(damper_force=self._damper_force(self.c_sky, self.c_ground, y))


@dataclass
class GroundhookDamper(SkyhookDamper):
    """Semi-active groundhook: damping of the wheel's absolute velocity (wheel-load control)."""

    c_sky: float = 0.0
    c_ground: float = 3000.0


@dataclass
class ActuatorSkyhook(_Base):
    """Slow active body control through the series actuator, within its bandwidth and stroke.

    The reference extends the actuator to (a) cancel the spring-force change from wheel travel
    (``k_comp`` of it, which makes the spring look softer to the body at low frequency) and
    (b) produce a skyhook force ``-c_sky v_body``.
    """

    c_sky: float = 6000.0
    k_comp: float = 0.5
    margin: float = 0.004
    """Distance (m) kept from the end stops."""

    def actuator_reference(self, y: Measurements, weight: float = 1.0) -> float:
        r = self.rig
        i = r.transmission_ratio
        spring_rate = r.wheel_rate / i**2
        dx = -self.k_comp * i * y.wheel_travel - self.c_sky * y.body_vel / (i * spring_rate)
        lo = self.margin
        hi = r.actuator_stroke - self.margin
        return min(max(r.actuator_operating_point + weight * dx, lo), hi)

    def update(self, t: float, y: Measurements) -> Commands:
        return Commands(actuator_reference=self.actuator_reference(y))


@dataclass
class HybridSkyhook(ActuatorSkyhook):
    """Hybrid: the actuator does the low-frequency body control, the damper the rest, and both
    shift from comfort to safety as the wheel travel or the dynamic wheel load approach limits
    (an adaptive blend in the spirit of the seed's references [4, 5])."""

    c_sky_damper: float = 2500.0
    c_ground: float = 2500.0
    """Groundhook damping of the wheel in the safety mode (N s/m at the wheel)."""
    c_ground_comfort: float = 0.0
    """Groundhook damping kept in the comfort mode, against wheel hop (N s/m at the wheel)."""
    travel_threshold: float = 0.6
    """Share of the travel to the stops where the shift to safety begins."""
    load_threshold: float = 0.5
    """Share of the static wheel load (dynamic part) where the shift to safety begins."""

    def reset(self, rig: RigDescription) -> None:
        super().reset(rig)
        self.safety = 0.0

    def update(self, t: float, y: Measurements) -> Commands:
        r = self.rig
        lo, hi = r.travel_limits
        travel_use = y.wheel_travel / hi if y.wheel_travel > 0 else y.wheel_travel / lo
        load_estimate = abs(r.sprung_mass * y.body_acc + r.unsprung_mass * y.wheel_acc) / r.static_wheel_load
        demand = max(
            (travel_use - self.travel_threshold) / (1.0 - self.travel_threshold),
            (load_estimate - self.load_threshold) / (1.0 - self.load_threshold),
        )
        target = min(max(demand, 0.0), 1.0)
        # Fast attack, slow release (0.5 s), so the blend does not chatter.
        release = r.control_period / 0.5
        self.safety = target if target > self.safety else self.safety + (target - self.safety) * release
        w = self.safety
        ground = self.c_ground_comfort + w * (self.c_ground - self.c_ground_comfort)
        force = self._damper_force((1 - w) * self.c_sky_damper, ground, y)
        return Commands(actuator_reference=self.actuator_reference(y, 1.0 - w), damper_force=force)


@dataclass
class ActiveSkyhook(_Base):
    """Fully active reference: ideal parallel force ``(-c_sky v_body + c_ground v_wheel) / i``,
    a skyhook force ``-c_sky v_body`` on the body and a groundhook force ``-c_ground v_wheel``
    on the wheel (which the strut force pushes the other way), within the force limit (applied
    by the rig)."""

    c_sky: float = 6000.0
    c_ground: float = 1000.0

    def update(self, t: float, y: Measurements) -> Commands:
        i = self.rig.transmission_ratio
        return Commands(active_force=(-self.c_sky * y.body_vel + self.c_ground * y.wheel_vel) / i)


def wk_state_space(order: int = 4):
    """State-space realisation ``(A, B, C, D)`` of a low-order approximation of ISO 2631-1 W_k.

    ``order=4``: the acceleration-velocity transition H_t and the upward step H_s (exact), without
    the 0.4 Hz band-limiting high-pass H_h and the 100 Hz low-pass H_l. ``order=6`` adds H_h.
    Measured magnitude error against :func:`hybridsusp_mj.metrics.wk_analog_response` over
    0.5-20 Hz (tested): order 4 at most 19 % (18.7 % at 0.5 Hz, where H_h is missing; 1.3 % from
    1 Hz, 0.1 % from 2 Hz), order 6 at most 0.1 % (H_l only). Sections are cascaded in controllable
    canonical form, input first.
    """
    import numpy as np
    from scipy.signal import tf2ss

    from hybridsusp_mj.metrics import WK, _wk_sections

    h_h, _h_l, h_t, h_s = _wk_sections(WK)
    if order == 4:
        sections = [h_t, h_s]
    elif order == 6:
        sections = [h_h, h_t, h_s]
    else:
        raise ValueError(f"wk_order must be 4 or 6, got {order!r}")
    a = np.zeros((0, 0)); b = np.zeros((0, 1)); c = np.zeros((1, 0)); d = np.ones((1, 1))
    for num, den, _ in sections:
        a2, b2, c2, d2 = tf2ss(np.trim_zeros(np.asarray(num, float), "f"), den)
        n = a.shape[0]
        a = np.block([[a, np.zeros((n, 2))], [b2 @ c, a2]])
        b = np.vstack([b, b2 @ d])
        c = np.hstack([d2 @ c, c2])
        d = d2 @ d
    return a, b, c, d


@dataclass
class ActiveLQR(_Base):
    """Fully active reference: LQR on the linear quarter car with the ideal parallel force.

    States ``x = [z_s - z_u, v_s, z_u - z_r, v_u]`` (suspension stroke, body velocity, tire
    deflection, wheel velocity); the cost weighs body acceleration (1), stroke
    (``q_deflection``) and dynamic tire force relative to the static wheel load (``q_tire``),
    the usual comfort/safety trade-off; the road velocity is the unknown disturbance. The model
    includes the damping that acts in parallel (``model_damping`` at the wheel: the passive damper
    at 0.6 A, linearised). The states come from measurements: stroke = -wheel travel, velocities
    from the estimator, tire deflection change from the dynamic wheel load ``m_s a_s + m_u a_u``.

    ``weighting="wk"`` weighs the W_k-weighted body acceleration instead (the comfort metric):
    the state is augmented by a realisation of W_k (:func:`wk_state_space`, ``wk_order`` states)
    driven by ``a_s = C x + D u``, and the cost is ``(W_k a_s)^2 + q_acc_raw a_s^2 + ...``. W_k is
    strictly proper, so some raw acceleration (``q_acc_raw`` > 0, the only force penalty) keeps
    the problem regular. The controller runs the same filter (exact zero-order-hold discretisation
    at the control period) on the measured body acceleration ``y.body_acc``, so its states are
    known; the gain is the continuous-time ARE solution (with the cross term), applied at 1 kHz.
    """

    q_deflection: float = 2.0e3
    """Weight on suspension stroke ((m/s^2)^2 per m^2)."""
    q_tire: float = 100.0
    """Weight on dynamic tire force relative to the static wheel load ((m/s^2)^2 per unit;
    1 mm of tire deflection is 0.0047 of that unit, so useful values are 1e1..1e3)."""
    model_damping: float = 0.0
    """Linear damping in parallel with the force (N s/m at the wheel) in the design model."""
    weighting: str = "raw"
    """Acceleration in the cost: "raw" (body acceleration) or "wk" (W_k-weighted)."""
    q_acc_raw: float = 0.1
    """With ``weighting="wk"``: weight on raw body acceleration added to the W_k-weighted one."""
    wk_order: int = 4
    """With ``weighting="wk"``: order of the W_k realisation (4 or 6, see :func:`wk_state_space`)."""

    def design_model(self, rig: RigDescription):
        """Design plant ``(A, B)`` and cost ``(Q, R, N)``; with W_k the state is augmented."""
        import numpy as np

        ms, mu, k, kt = rig.sprung_mass, rig.unsprung_mass, rig.wheel_rate, rig.tire_stiffness
        c_d = self.model_damping
        body = [-k / ms, -c_d / ms, 0.0, c_d / ms]
        a = np.array([[0, 1, 0, -1], body, [0, 0, 0, 1], [k / mu, c_d / mu, -kt / mu, -c_d / mu]])
        b = np.array([[0], [1 / ms], [0], [-1 / mu]])
        # Body acceleration a_s = C x + D u; the other outputs are weighted states.
        c = np.array([body])
        d = np.array([[1 / ms]])
        w_tire = self.q_tire * (kt / rig.static_wheel_load) ** 2
        states = np.diag([self.q_deflection, 0.0, w_tire, 0.0])
        if self.weighting == "raw":
            return a, b, c.T @ c + states, d.T @ d, c.T @ d
        if self.weighting != "wk":
            raise ValueError(f"weighting must be 'raw' or 'wk', got {self.weighting!r}")
        if not self.q_acc_raw > 0:
            raise ValueError(f"q_acc_raw must be > 0 with weighting='wk', got {self.q_acc_raw!r}")
        af, bf, cf, df = wk_state_space(self.wk_order)
        nf = af.shape[0]
        a_aug = np.block([[a, np.zeros((4, nf))], [bf @ c, af]])
        b_aug = np.vstack([b, bf @ d])
        # Weighted output z = W_k a_s and the raw acceleration, both linear in (x_aug, u).
        cz, dz = np.hstack([df @ c, cf]), df @ d
        ca, da = np.hstack([c, np.zeros((1, nf))]), d
        q = cz.T @ cz + self.q_acc_raw * ca.T @ ca
        q[:4, :4] += states
        r = dz.T @ dz + self.q_acc_raw * da.T @ da
        n = cz.T @ dz + self.q_acc_raw * ca.T @ da
        return a_aug, b_aug, q, r, n

    def reset(self, rig: RigDescription) -> None:
        import numpy as np
        from scipy.linalg import expm, solve_continuous_are

        super().reset(rig)
        a, b, q, r, n = self.design_model(rig)
        p = solve_continuous_are(a, b, q, r, s=n)
        self.gain = np.linalg.solve(r, b.T @ p + n.T)[0]
        self._filter = None
        if self.weighting == "wk":
            af, bf, _, _ = wk_state_space(self.wk_order)
            nf = af.shape[0]
            # Exact ZOH discretisation of the W_k filter states at the control period.
            m = expm(np.block([[af, bf], [np.zeros((1, nf + 1))]]) * rig.control_period)
            self._filter = (m[:nf, :nf], m[:nf, nf])
            self._xf = np.zeros(nf)
            self._gain_f = self.gain[4:]

    def wheel_force(self, y: Measurements) -> float:
        """Optimal force at the wheel (N, > 0 lifts the body and pushes the wheel down)."""
        r = self.rig
        # Dynamic wheel load m_s a_s + m_u a_u compresses the tire: z_u - z_r falls by it / k_t.
        tire_deflection = -(r.sprung_mass * y.body_acc + r.unsprung_mass * y.wheel_acc) / r.tire_stiffness
        x = (-y.wheel_travel, y.body_vel, tire_deflection, y.wheel_vel)
        force = -sum(g * xi for g, xi in zip(self.gain, x))
        if self._filter is not None:
            force -= float(self._gain_f @ self._xf)
        return force

    def _advance_filter(self, y: Measurements) -> None:
        """Step the controller's W_k filter by one control period on the measured body acceleration."""
        if self._filter is not None:
            ad, bd = self._filter
            self._xf = ad @ self._xf + bd * y.body_acc

    def update(self, t: float, y: Measurements) -> Commands:
        force = self.wheel_force(y)
        self._advance_filter(y)
        return Commands(active_force=force / self.rig.transmission_ratio)


@dataclass
class HybridLQR(ActiveLQR):
    """Hybrid: the LQR force of a fully active suspension, split by frequency between the two
    actuators of the hybrid strut. Below ``split_hz`` the series actuator realises it (an
    extension ``dx`` changes the wheel force by ``i k dx``); the rest goes to the CVD as a force
    demand through its inverse map (clipped to what a damper can do). The design model has no
    parallel damping: the CVD is the damping."""

    model_damping: float = 0.0
    split_hz: float = 2.0
    """Crossover of the first-order split between actuator (below) and damper (above)."""
    margin: float = 0.004
    """Distance (m) the actuator reference keeps from the end stops."""

    def reset(self, rig: RigDescription) -> None:
        import math

        super().reset(rig)
        self._low = 0.0
        self._a = math.exp(-2.0 * math.pi * self.split_hz * rig.control_period)

    def update(self, t: float, y: Measurements) -> Commands:
        r = self.rig
        i = r.transmission_ratio
        force = self.wheel_force(y)
        self._advance_filter(y)
        self._low = self._a * self._low + (1.0 - self._a) * force
        spring_rate = r.wheel_rate / i**2
        reference = r.actuator_operating_point + self._low / (i * spring_rate)
        reference = min(max(reference, self.margin), r.actuator_stroke - self.margin)
        return Commands(actuator_reference=reference, damper_force=-(force - self._low) / i)
