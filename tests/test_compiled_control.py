"""The numba kernels of the Kalman estimator and of the built-in controllers
(hybridsusp_mj.compiled.control) against the Python classes.

Every comparison is bit for bit (same IEEE double, sign of zero included; NaN where NaN), not
approximate: the Kalman kernel reproduces the summation order of NumPy's BLAS product
``F @ z``, the controller kernel each class's ``update`` operation for operation.
"""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest
from hybridsusp_mj.controllers.builtin import (
    ActiveLQR,
    ActiveSkyhook,
    ActuatorSkyhook,
    GroundhookDamper,
    HybridLQR,
    HybridSkyhook,
    Passive,
    SkyhookDamper,
)

from hybridsusp_mj.compiled.control import (
    CONTROLLER_KINDS,
    ERR_ACTIVE_FORCE,
    ERR_ACTUATOR_REFERENCE,
    ERR_DAMPER_FORCE,
    N_COMMANDS,
    N_MEASUREMENTS,
    Y_BODY_VEL,
    Y_DAMPER_CURRENT_C,
    Y_DAMPER_CURRENT_R,
    Y_WHEEL_TRAVEL,
    command_error,
    commands_from_out,
    controller_update,
    measurements_array,
    pack_controller,
    unpack_controller,
)
from hybridsusp_mj.configurations import Suspension
from hybridsusp_mj.control import Commands, Measurements

NOISE = {"body_acc": 0.05, "wheel_acc": 0.5, "wheel_travel": 5e-4}


def bits(v: float) -> bytes:
    v = float(v)
    return b"nan" if math.isnan(v) else struct.pack("<d", v)


@pytest.fixture(scope="module")
def description(rig):
    return Suspension(rig).description


@pytest.fixture(scope="module")
def other_description(description):
    """A non-default rig: another ratio, rates, limits, masses and control period."""
    return dataclasses.replace(
        description, sprung_mass=350.5, unsprung_mass=41.25, wheel_rate=51234.5, tire_stiffness=310000.0,
        transmission_ratio=0.8713, static_wheel_load=3812.75, actuator_operating_point=0.031,
        actuator_stroke=0.0701, travel_limits=(-0.0612, 0.0533), control_period=0.0005,
    )


# ================================================================================================
# Controllers
# ================================================================================================
CONTROLLERS = {
    "passive": lambda: Passive(),
    "skyhook": lambda: SkyhookDamper(),
    "skyhook_custom": lambda: SkyhookDamper(c_sky=5200.5, c_ground=730.25),
    "skyhook_ints": lambda: SkyhookDamper(c_sky=3000, c_ground=-17),
    "groundhook": lambda: GroundhookDamper(),
    "groundhook_custom": lambda: GroundhookDamper(c_sky=120.0, c_ground=4100.0),
    "actuator_skyhook": lambda: ActuatorSkyhook(),
    "actuator_skyhook_custom": lambda: ActuatorSkyhook(c_sky=9000.0, k_comp=0.8, margin=0.002),
    "actuator_skyhook_ints": lambda: ActuatorSkyhook(c_sky=7000, k_comp=1, margin=0),
    "hybrid_skyhook": lambda: HybridSkyhook(),
    "hybrid_skyhook_custom": lambda: HybridSkyhook(
        c_sky=3000.0, k_comp=0.3, margin=0.006, c_sky_damper=1800.0, c_ground=4000.0, c_ground_comfort=300.0,
        travel_threshold=0.4, load_threshold=0.3),
    "hybrid_skyhook_late": lambda: HybridSkyhook(travel_threshold=0.9, load_threshold=0.8, c_ground_comfort=500),
    "active_skyhook": lambda: ActiveSkyhook(),
    "active_skyhook_custom": lambda: ActiveSkyhook(c_sky=2500.0, c_ground=-300.0),
}


def measurement_sequence(n: int, seed: int, rig) -> list[tuple[float, ...]]:
    """``n`` measurement tuples (Y_* order): segments of quiet driving, wheel travel near and
    beyond both stops, wheel-load spikes of both signs, random extremes, exact and negative zeros."""
    rng = np.random.default_rng(seed)
    lo, hi = rig.travel_limits
    rows = []
    segment = 150
    kinds = ["quiet", "bump", "quiet", "rebound", "quiet", "load+", "quiet", "load-", "quiet", "random"]
    for k in range(n):
        kind = kinds[(k // segment) % len(kinds)]
        body_acc, wheel_acc = rng.standard_normal(2) * [0.5, 5.0]
        travel = rng.standard_normal() * 0.005
        if kind == "bump":
            travel = hi * rng.uniform(0.3, 1.2)
        elif kind == "rebound":
            travel = lo * rng.uniform(0.3, 1.2)
        elif kind in ("load+", "load-"):
            sign = 1.0 if kind == "load+" else -1.0
            body_acc = sign * rng.uniform(0.0, 12.0)
            wheel_acc = sign * rng.uniform(0.0, 80.0)
        elif kind == "random":
            body_acc, wheel_acc = rng.standard_normal(2) * [20.0, 200.0]
            travel = rng.uniform(2.0 * lo, 2.0 * hi)
        strut_vel, actuator_pos = rng.standard_normal() * 0.5, rng.uniform(0.0, 0.09)
        pressure, i_c, i_r = rng.uniform(1e5, 2e7), rng.uniform(0.0, 1.6), rng.uniform(0.0, 1.6)
        body_vel, wheel_vel = rng.standard_normal(2) * [0.3, 1.0]
        row = [body_acc, wheel_acc, travel, strut_vel, actuator_pos, pressure, i_c, i_r, body_vel, wheel_vel]
        if rng.random() < 0.01:
            row[rng.integers(10)] = 0.0
        if rng.random() < 0.01:
            row[rng.integers(10)] = -0.0
        rows.append(tuple(float(v) for v in row))
    return rows


def to_measurements(row) -> Measurements:
    return Measurements(*row[:6], (row[Y_DAMPER_CURRENT_C], row[Y_DAMPER_CURRENT_R]), *row[8:])


def assert_commands_equal(cmd: Commands, out: np.ndarray) -> None:
    for name, set_i, value_i in (("actuator_reference", 0, 1), ("damper_force", 2, 3), ("active_force", 7, 8)):
        value = getattr(cmd, name)
        if value is None:
            assert out[set_i] == 0.0 and bits(out[value_i]) == bits(0.0), name
        else:
            assert out[set_i] == 1.0 and bits(out[value_i]) == bits(value), (name, value, out[value_i])
    assert cmd.damper_currents is None
    assert out[4] == 0.0 and bits(out[5]) == bits(0.0) and bits(out[6]) == bits(0.0)


def run_both(controller, packed, rows):
    """Step the class and the kernel on the same measurements; both must agree at every tick."""
    kind, params, state = packed
    y = np.empty(N_MEASUREMENTS)
    out = np.empty(N_COMMANDS)
    safeties = []
    for k, row in enumerate(rows):
        t = 0.001 * k
        cmd = controller.update(t, to_measurements(row))
        y[:] = row
        assert controller_update(kind, params, state, t, y, out) == 0
        assert_commands_equal(cmd, out)
        if isinstance(controller, HybridSkyhook):
            assert bits(state[0]) == bits(controller.safety), k
            safeties.append(controller.safety)
    return safeties


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("rig_name", ["default", "other"])
def test_controller_kernel_is_bit_identical(name, rig_name, description, other_description):
    rig = description if rig_name == "default" else other_description
    controller = CONTROLLERS[name]()
    controller.reset(rig)
    packed = pack_controller(controller)
    assert packed is not None
    assert packed[0] == CONTROLLER_KINDS[type(controller)]
    rows = measurement_sequence(3000, seed=len(name) + 31 * (rig_name == "other"), rig=rig)
    safeties = run_both(controller, packed, rows)
    if safeties:
        s = np.array(safeties)
        # Driven into full safety and released again, more than once, by both travel signs and loads.
        assert s.max() == 1.0 and (s < 0.05).sum() > 100
        entries = np.flatnonzero((s[1:] == 1.0) & (s[:-1] < 1.0))
        assert len(entries) >= 4
        assert 0.0 < np.median(s[(s > 0.0) & (s < 1.0)]) < 1.0  # the release blend in between


def test_hybrid_skyhook_release_is_slow_and_attack_fast(description):
    controller = HybridSkyhook()
    controller.reset(description)
    kind, params, state = pack_controller(controller)
    hi = description.travel_limits[1]
    quiet = (0.0, 0.0, 0.0, 0.0, 0.04, 1e6, 0.6, 0.6, 0.1, -0.2)
    bump = (0.0, 0.0, 0.95 * hi, 0.0, 0.04, 1e6, 0.6, 0.6, 0.1, -0.2)
    rows = [quiet] * 5 + [bump] + [quiet] * 500 + [tuple(-v if i == Y_WHEEL_TRAVEL else v for i, v in enumerate(bump))]
    safeties = run_both(controller, (kind, params, state), rows)
    assert safeties[4] == 0.0 and safeties[5] > 0.8
    assert 0.0 < safeties[-2] < safeties[5] and safeties[-1] > 0.8


def test_non_finite_commands_raise_the_same_error(description):
    cases = [
        (SkyhookDamper(), Y_BODY_VEL, math.nan, ERR_DAMPER_FORCE),
        (GroundhookDamper(), 9, math.inf, ERR_DAMPER_FORCE),
        (ActuatorSkyhook(), Y_BODY_VEL, math.nan, ERR_ACTUATOR_REFERENCE),
        (HybridSkyhook(), Y_BODY_VEL, math.nan, ERR_ACTUATOR_REFERENCE),
        (HybridSkyhook(), Y_BODY_VEL, -math.inf, ERR_DAMPER_FORCE),  # the reference clips at the stop
        (HybridSkyhook(), 9, math.inf, ERR_DAMPER_FORCE),
        (HybridSkyhook(), Y_WHEEL_TRAVEL, math.nan, ERR_ACTUATOR_REFERENCE),
        (ActiveSkyhook(), 9, math.nan, ERR_ACTIVE_FORCE),
    ]
    out = np.empty(N_COMMANDS)
    for controller, index, value, code in cases:
        controller.reset(description)
        kind, params, state = pack_controller(controller)
        row = [0.1, -2.0, 0.01, 0.2, 0.04, 1e6, 0.6, 0.6, 0.1, -0.3]
        row[index] = value
        with pytest.raises(ValueError) as raised:
            controller.update(0.0, to_measurements(row))
        assert controller_update(kind, params, state, 0.0, np.array(row), out) == code
        assert str(command_error(code, out)) == str(raised.value)
        if isinstance(controller, HybridSkyhook):
            assert bits(state[0]) == bits(controller.safety)  # NaN after a NaN wheel travel


def test_zero_division_raises_as_in_python(description):
    controller = HybridSkyhook(travel_threshold=1.0)
    controller.reset(description)
    kind, params, state = pack_controller(controller)
    row = (0.1, -2.0, 0.01, 0.2, 0.04, 1e6, 0.6, 0.6, 0.1, -0.3)
    with pytest.raises(ZeroDivisionError):
        controller.update(0.0, to_measurements(row))
    with pytest.raises(ZeroDivisionError):
        controller_update(kind, params, state, 0.0, np.array(row), np.empty(N_COMMANDS))


def test_pack_controller_refuses_what_stays_in_python(description):
    class Softer(SkyhookDamper):
        pass

    class Custom:
        def reset(self, rig):
            self.rig = rig

        def update(self, t, y):
            return Commands(damper_force=0.0)

    for controller in (ActiveLQR(), HybridLQR(), Softer(), Custom(), SkyhookDamper(c_sky=np.float32(4000.0)),
                       ActuatorSkyhook(margin="0.004")):
        controller.reset(description)
        assert pack_controller(controller) is None, type(controller)
    assert pack_controller(object()) is None
    assert set(CONTROLLER_KINDS) == {Passive, SkyhookDamper, GroundhookDamper, ActuatorSkyhook, HybridSkyhook,
                                     ActiveSkyhook}
    assert len(set(CONTROLLER_KINDS.values())) == len(CONTROLLER_KINDS)


def test_controller_pack_unpack_round_trip(description):
    rows = measurement_sequence(1500, seed=5, rig=description)
    python = HybridSkyhook(c_ground_comfort=200.0)
    python.reset(description)
    for k, row in enumerate(rows[:700]):
        python.update(0.001 * k, to_measurements(row))
    # A second controller restored from the first's checkpoint (Suspension._controller_state: vars).
    compiled = HybridSkyhook(c_ground_comfort=200.0)
    compiled.reset(description)
    vars(compiled).update({k: v for k, v in vars(python).items() if k != "rig"})
    kind, params, state = pack_controller(compiled)
    assert state.tolist() == [python.safety]
    y, out = np.empty(N_MEASUREMENTS), np.empty(N_COMMANDS)
    for k, row in enumerate(rows[700:1100], start=700):
        python.update(0.001 * k, to_measurements(row))
        y[:] = row
        controller_update(kind, params, state, 0.001 * k, y, out)
    unpack_controller(compiled, state)
    assert type(compiled.safety) is float and bits(compiled.safety) == bits(python.safety)
    assert {k: v for k, v in vars(compiled).items() if k != "rig"} == {k: v for k, v in vars(python).items() if k != "rig"}
    for k, row in enumerate(rows[1100:], start=1100):
        a = python.update(0.001 * k, to_measurements(row))
        b = compiled.update(0.001 * k, to_measurements(row))
        assert (a.actuator_reference, a.damper_force) == (b.actuator_reference, b.damper_force)
    # Stateless kinds: empty state, unpack is a no-op.
    sky = SkyhookDamper()
    sky.reset(description)
    kind, params, state = pack_controller(sky)
    assert state.shape == (0,) and params.tolist() == [4000.0, 0.0, description.transmission_ratio]
    unpack_controller(sky, state)
    assert vars(sky) == {"c_sky": 4000.0, "c_ground": 0.0, "rig": description}


def test_measurement_and_command_layouts(description):
    row = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)
    assert measurements_array(to_measurements(row)).tolist() == list(row)
    out = np.zeros(N_COMMANDS)
    out[:] = (1.0, 0.05, 0.0, 0.0, 1.0, 0.3, 0.9, 1.0, -120.0)
    cmd = commands_from_out(out)
    assert (cmd.actuator_reference, cmd.damper_force, cmd.damper_currents, cmd.active_force) == (
        0.05, None, (0.3, 0.9), -120.0)
    controller = Passive()
    controller.reset(description)
    kind, params, state = pack_controller(controller)
    out[:] = 5.0
    assert controller_update(kind, params, state, 0.0, np.array(row), out) == 0
    assert out.tolist() == [0.0] * N_COMMANDS
