"""LQR design on the linear quarter car and the kernels of the LQR built-ins (classes
:class:`~hybridsusp_mj.controllers.builtin.ActiveLQR` and
:class:`~hybridsusp_mj.controllers.builtin.HybridLQR`).

Design (pure functions): :func:`lqr_design_model` gives the plant and the cost, :func:`lqr_gain`
the state-feedback gain from python-control's ``lqr`` (continuous-time ARE with the cross term),
:func:`wk_state_space` and :func:`wk_filter` the W_k weighting filter the ``"wk"`` cost uses.

States ``x = [z_s - z_u, v_s, z_u - z_r, v_u]`` (suspension stroke, body velocity, tire deflection,
wheel velocity) and, with ``weighting="wk"``, the filter states; the input is the force at the
wheel ``u`` (> 0 lifts the body and pushes the wheel down); the road velocity is the unknown
disturbance. The cost weighs body acceleration (1, or W_k-weighted plus ``q_acc_raw`` raw),
stroke (``q_deflection``) and dynamic tire force relative to the static wheel load
(``q_tire``). In the rig the states come from measurements: stroke = -wheel travel, velocities
from the estimator, tire deflection from the dynamic wheel load ``m_s a_s + m_u a_u``, the
filter states from running the filter (exact zero-order hold at the control period) on the
measured body acceleration.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.linalg import expm

from hybridsusp_mj.compiled.pyfloat import py_max, py_min
from hybridsusp_mj.control import RigDescription

__all__ = [
    "active_lqr_update",
    "hybrid_lqr_update",
    "lqr_design_model",
    "lqr_gain",
    "wheel_force",
    "wk_filter",
    "wk_state_space",
]


def wk_state_space(order: int = 4):
    """State-space realisation ``(A, B, C, D)`` of a low-order approximation of ISO 2631-1 W_k.

    ``order=4``: the acceleration-velocity transition H_t and the upward step H_s (exact), without
    the 0.4 Hz band-limiting high-pass H_h and the 100 Hz low-pass H_l. ``order=6`` adds H_h.
    Measured magnitude error against :func:`hybridsusp_mj.metrics.wk_analog_response` over
    0.5-20 Hz (tested): order 4 at most 19 % (18.7 % at 0.5 Hz, where H_h is missing; 1.3 % from
    1 Hz, 0.1 % from 2 Hz), order 6 at most 0.1 % (H_l only). Sections are cascaded in controllable
    canonical form, input first.
    """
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


def wk_filter(order: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, b_d)`` of the W_k filter's states (:func:`wk_state_space`) by exact zero-order hold
    at ``dt``: ``x_f <- A_d x_f + b_d a_s``."""
    af, bf, _, _ = wk_state_space(order)
    nf = af.shape[0]
    m = expm(np.block([[af, bf], [np.zeros((1, nf + 1))]]) * dt)
    return m[:nf, :nf], m[:nf, nf]


def lqr_design_model(rig: RigDescription, q_deflection: float, q_tire: float, model_damping: float = 0.0,
                     weighting: str = "raw", q_acc_raw: float = 0.1, wk_order: int = 4):
    """Design plant ``(A, B)`` and cost ``(Q, R, N)`` of ``J = int x'Qx + u'Ru + 2 x'Nu dt``
    (module docstring); with ``weighting="wk"`` the state is augmented by the W_k filter driven
    by ``a_s = C x + D u``. ``model_damping`` is a linear damper in parallel (N s/m at the wheel)."""
    ms, mu, k, kt = rig.sprung_mass, rig.unsprung_mass, rig.wheel_rate, rig.tire_stiffness
    c_d = model_damping
    body = [-k / ms, -c_d / ms, 0.0, c_d / ms]
    a = np.array([[0, 1, 0, -1], body, [0, 0, 0, 1], [k / mu, c_d / mu, -kt / mu, -c_d / mu]])
    b = np.array([[0], [1 / ms], [0], [-1 / mu]])
    # Body acceleration a_s = C x + D u; the other outputs are weighted states.
    c = np.array([body])
    d = np.array([[1 / ms]])
    w_tire = q_tire * (kt / rig.static_wheel_load) ** 2
    states = np.diag([q_deflection, 0.0, w_tire, 0.0])
    if weighting == "raw":
        return a, b, c.T @ c + states, d.T @ d, c.T @ d
    if weighting != "wk":
        raise ValueError(f"weighting must be 'raw' or 'wk', got {weighting!r}")
    if not q_acc_raw > 0:
        raise ValueError(f"q_acc_raw must be > 0 with weighting='wk', got {q_acc_raw!r}")
    af, bf, cf, df = wk_state_space(wk_order)
    nf = af.shape[0]
    a_aug = np.block([[a, np.zeros((4, nf))], [bf @ c, af]])
    b_aug = np.vstack([b, bf @ d])
    # Weighted output z = W_k a_s and the raw acceleration, both linear in (x_aug, u).
    cz, dz = np.hstack([df @ c, cf]), df @ d
    ca, da = np.hstack([c, np.zeros((1, nf))]), d
    q = cz.T @ cz + q_acc_raw * ca.T @ ca
    q[:4, :4] += states
    r = dz.T @ dz + q_acc_raw * da.T @ da
    n = cz.T @ dz + q_acc_raw * ca.T @ da
    return a_aug, b_aug, q, r, n


def lqr_gain(a, b, q, r, n) -> np.ndarray:
    """The optimal state feedback ``u = -K x`` of :func:`lqr_design_model`'s problem
    (python-control's ``lqr``), as a vector."""
    import control

    gain, _, _ = control.lqr(a, b, q, r, n)
    return np.asarray(gain)[0]


@numba.njit(cache=True)
def wheel_force(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel):
    """The optimal force at the wheel ``-K x`` (N) from the measured states and the filter's."""
    p = params[0]
    st = state[0]
    # The dynamic wheel load m_s a_s + m_u a_u compresses the tire: z_u - z_r falls by it / k_t.
    tire_deflection = -(p.sprung_mass * body_acc + p.unsprung_mass * wheel_acc) / p.tire_stiffness
    x = (-wheel_travel, body_vel, tire_deflection, wheel_vel)
    feedback = 0.0
    for k in range(4):
        feedback += p.gain[k] * x[k]
    filtered = 0.0
    for k in range(p.filter_order):
        filtered += p.gain[4 + k] * st.filter[k]
    return -feedback - filtered


@numba.njit(cache=True)
def _advance_filter(params, state, body_acc):
    """The W_k filter one control period on, driven by the measured body acceleration."""
    p = params[0]
    st = state[0]
    n = p.filter_order
    advanced = np.empty(n)
    for k in range(n):
        total = 0.0
        for j in range(n):
            total += p.filter_transition[k, j] * st.filter[j]
        advanced[k] = total + p.filter_input[k] * body_acc
    for k in range(n):
        st.filter[k] = advanced[k]


@numba.njit(cache=True)
def active_lqr_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands):
    """Fully active LQR: the optimal wheel force as the parallel strut force ``u / i``."""
    force = wheel_force(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel)
    _advance_filter(params, state, body_acc)
    c = commands[0]
    c.active_force = force / params[0].transmission_ratio
    c.has_active_force = True


@numba.njit(cache=True)
def hybrid_lqr_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands):
    """Hybrid LQR: the optimal wheel force split by a first-order low-pass; the slow part to the
    series actuator (an extension ``dx`` changes the wheel force by ``i k dx``), the rest to the
    damper as a force demand."""
    p = params[0]
    st = state[0]
    force = wheel_force(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel)
    _advance_filter(params, state, body_acc)
    a = p.split_decay
    low = a * st.low_force + (1.0 - a) * force
    st.low_force = low
    i = p.transmission_ratio
    reference = p.actuator_operating_point + low / (i * p.spring_rate)
    c = commands[0]
    c.actuator_reference = py_min(py_max(reference, p.margin), p.actuator_stroke - p.margin)
    c.has_actuator_reference = True
    c.damper_force = -(force - low) / i
    c.has_damper_force = True
