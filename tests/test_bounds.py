"""Linear optimal bounds against mathematics: closed-form H2 results of the quarter car, W_k
against ISO 2631-1's table, the road intensity against ISO 8608's PSD, Lyapunov covariances
against long time simulations, LQ optimality against passive state feedback, and the invariant
point of body acceleration."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import control
import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.signal import cont2discrete
from test_metrics import WK_TABLE

from hybridsusp_mj.analysis.bounds import STROKE_SHARE_NOTED, bounds_table, linear_bounds
from hybridsusp_mj.analysis.clipped import simulate_clipped
from hybridsusp_mj.hydraulics import ClosedLoopActuatorModel
from hybridsusp_mj.linear.design import covariance, cvd_linearisation, lq_gain
from hybridsusp_mj.linear.plants import (
    QuarterCar,
    add_force,
    add_lagged_force,
    add_series_actuator,
    parse_iso_road,
    quarter_car_plant,
    road_velocity_intensity,
    wk_state_space,
)
from hybridsusp_mj.metrics import weighted_acceleration, wk_analog_response
from hybridsusp_mj.rig import build_rig
from hybridsusp_mj.roads import ISO8608_BAND, parse_road_spec
from hybridsusp_mj.simulator import Simulator

INTENSITY = road_velocity_intensity("C", 20.0)


@pytest.fixture(scope="module")
def car(rig) -> QuarterCar:
    return QuarterCar.from_rig(rig)


@pytest.fixture(scope="module")
def stiff_tire_car(car) -> QuarterCar:
    """The rig's quarter car without tire damping: the closed forms and the invariant point
    are exact for it."""
    return dataclasses.replace(car, tire_damping=0.0)


def test_quarter_car_from_rig(car, rig):
    assert car.unsprung_mass == pytest.approx(70.0, abs=1.0)
    assert car.sprung_mass == pytest.approx(498.9, abs=0.1)
    assert car.wheel_rate == pytest.approx(33.2e3, rel=0.01)
    assert car.transmission_ratio == pytest.approx(0.63, abs=0.005)
    assert car.static_wheel_load == rig.static.tire_force


# --- W_k --------------------------------------------------------------------------------------

def test_wk_state_space_matches_the_standards_table():
    wk = wk_state_space()
    assert wk.nstates == 8 and np.all(wk.D == 0)
    f = np.array(list(WK_TABLE))
    table = np.array(list(WK_TABLE.values()))
    got = 1000 * np.abs(control.frequency_response(wk, 2 * np.pi * f).complex.ravel())
    half_digit = 0.5 * 10.0 ** (np.floor(np.log10(table)) - 2)  # the table's 3 significant figures
    # plus 0.1 %: the entries at 1.25 Hz and 16 Hz sit 0.11 % and 0.09 % above their rounding
    assert np.all(np.abs(got - table) <= half_digit + 1e-3 * table)


def test_wk_state_space_is_the_analog_filter_and_well_conditioned():
    wk = wk_state_space()
    f = np.geomspace(0.01, 1000, 400)
    h = control.frequency_response(wk, 2 * np.pi * f).complex.ravel()
    np.testing.assert_allclose(h, wk_analog_response(f), rtol=1e-10)
    # each section's block scaled by its own corner frequency: the condition number is the
    # ratio of the extreme corners (100 Hz / 0.4 Hz) times a small factor, not their 8th power
    assert np.linalg.cond(wk.A) < 10 * 100 / 0.4


# --- road ---------------------------------------------------------------------------------------

def test_road_intensity_is_the_iso_psd_as_white_velocity():
    # class C mean Gd(n0) = 256e-6 m^3 at n0 = 0.1 /m: one-sided velocity PSD (2 pi n0)^2 Gd V = 2 W
    assert INTENSITY == pytest.approx(0.5 * (2 * math.pi * 0.1) ** 2 * 256e-6 * 20.0, rel=1e-12)
    road = parse_iso_road("iso:C:20:seed=3,duration=200")
    t = np.arange(0.0, 200.0, 1e-4)
    band = np.array(ISO8608_BAND) * 20.0
    # the generator's lines carry the class-mean PSD exactly; its spline knots cost < 0.5 %
    assert np.var(road.velocity(t)) == pytest.approx(2 * INTENSITY * (band[1] - band[0]), rel=0.01)


@pytest.mark.parametrize("spec", ["step:0.05", "sine:0.01:2", "iso:Q:20"])
def test_bounds_need_an_iso_road(spec):
    with pytest.raises(ValueError):
        parse_iso_road(spec)


# --- closed forms ---------------------------------------------------------------------------------

@pytest.mark.parametrize("damping", [1500.0, 4000.0, 12000.0])
def test_passive_rms_equal_the_closed_form_h2_results(stiff_tire_car, damping):
    """The 2-DOF quarter car under white road velocity of intensity W (no tire damping), from
    the Lyapunov equation by hand: var(s) = W (m_s+m_u) / (2c), var(a_s) = W (c^2 k_t +
    k^2 (m_s+m_u)) / (2 c m_s^2), var(F_t) = W [c^2 k_t M^2 + k^2 M^3 - 2 k k_t m_s m_u M +
    k_t^2 m_s^2 m_u] / (2 c m_s^2) with M = m_s + m_u (Gobbi and Mastinu's results)."""
    car = dataclasses.replace(stiff_tire_car, damper_force_lag=0.0)  # the textbook damper, acting at once
    rms = covariance(quarter_car_plant(car, damping), INTENSITY)
    m_s, m_u, k, k_t = car.sprung_mass, car.unsprung_mass, car.wheel_rate, car.tire_stiffness
    c, W, M = damping * car.transmission_ratio**2, INTENSITY, car.sprung_mass + car.unsprung_mass
    travel = math.sqrt(W * M / (2 * c))
    body_acc = math.sqrt(W * (c**2 * k_t + k**2 * M) / (2 * c * m_s**2))
    tire = math.sqrt(W * (c**2 * k_t * M**2 + k**2 * M**3 - 2 * k * k_t * m_s * m_u * M + k_t**2 * m_s**2 * m_u)
                     / (2 * c * m_s**2))
    assert rms["travel"] == pytest.approx(travel, rel=1e-9)
    assert rms["body_acc"] == pytest.approx(body_acc, rel=1e-9)
    assert rms["wheel_load"] * car.static_wheel_load == pytest.approx(tire, rel=1e-9)
    assert rms["strut_vel"] > 0


@pytest.mark.parametrize("damping", [1500.0, 7300.0, 20000.0])
def test_the_lagged_damper_is_the_quarter_car_with_its_impedance(car, damping):
    """A strut damper through a first-order force lag is the damping impedance ``c / (1 + s T)``:
    the plant's responses from road velocity to travel, body acceleration and tire force equal
    the 2-DOF quarter car solved with that impedance at each frequency (``m_s s^2 z_s = (k + s
    c(s)) (z_u - z_s)``, ``m_u s^2 z_u = k_t (z_r - z_u) + c_t s (z_r - z_u) - (k + s c(s)) (z_u -
    z_s)``)."""
    plant = quarter_car_plant(car, damping)
    assert "damper_force" in plant.states
    m_s, m_u, k, k_t, c_t = (car.sprung_mass, car.unsprung_mass, car.wheel_rate, car.tire_stiffness,
                             car.tire_damping)
    n = plant.A.shape[0]
    for f in (0.3, 1.2, 4.0, 9.5, 12.0, 25.0, 60.0):
        s_ = 2j * np.pi * f
        z = s_ * damping * car.transmission_ratio**2 / (1 + s_ * car.damper_force_lag)
        link, tire = k + z, k_t + c_t * s_
        M = np.array([[m_s * s_**2 + link, -link], [-link, m_u * s_**2 + link + tire]])
        z_s, z_u = np.linalg.solve(M, [0.0, tire]) / s_  # per unit road velocity
        x = np.linalg.solve(s_ * np.eye(n) - plant.A, plant.B_road)
        assert plant.C["travel"] @ x == pytest.approx(z_u - z_s, rel=1e-9)
        assert plant.C["body_acc"] @ x == pytest.approx(s_**2 * z_s, rel=1e-9)
        assert plant.C["wheel_load"] @ x * car.static_wheel_load == pytest.approx(k_t * (1 / s_ - z_u), rel=1e-9)


def test_low_frequency_share_and_parseval(car):
    """The Lyapunov variance equals the integral of the PSD ``2 W |H|^2`` (Parseval), and the
    share below 0.5 Hz is that integral's part there."""
    plant = quarter_car_plant(car, 6000.0)
    rms = covariance(plant, INTENSITY)
    body = control.ss(plant.A, plant.B_road[:, None], plant.C["body_acc"][None, :], 0.0)
    f = np.concatenate([np.linspace(0.0, 0.5, 4001), np.geomspace(0.5, 2e4, 40001)[1:]])
    psd = 2 * INTENSITY * np.abs(control.frequency_response(body, 2 * np.pi * f).complex.ravel()) ** 2
    assert trapezoid(psd, f) == pytest.approx(rms["body_acc"] ** 2, rel=1e-3)
    low = trapezoid(psd[:4001], f[:4001])
    assert rms["body_acc_low_share"] == pytest.approx(low / rms["body_acc"] ** 2, rel=1e-3)
    assert 0 < rms["body_acc_low_share"] < 0.05


# --- time simulation ------------------------------------------------------------------------------

def _simulated_rms(plant, gain, outputs, seed=0, chains=400, duration=30.0, settle=5.0, dt=5e-4):
    """RMS of outputs over ``chains`` independent runs (piecewise-constant white road velocity
    of variance W / dt per step, as lsim's zero-order hold sees it); mean and standard error."""
    A = plant.A - plant.B_control @ gain
    C = np.array([plant.C[k] - plant.D[k] @ gain for k in outputs])
    Ad, Bd, *_ = cont2discrete((A, plant.B_road[:, None], C, np.zeros((len(outputs), 1))), dt, method="zoh")
    rng = np.random.default_rng(seed)
    x = np.zeros((A.shape[0], chains))
    sums = np.zeros((len(outputs), chains))
    n_settle, n = int(settle / dt), int((settle + duration) / dt)
    scale = math.sqrt(INTENSITY / dt)
    for k in range(n):
        x = Ad @ x + Bd @ (scale * rng.standard_normal((1, chains)))
        if k >= n_settle:
            y = C @ x
            sums += y * y
    per_chain = sums / (n - n_settle)
    mean = per_chain.mean(axis=1)
    se = per_chain.std(axis=1, ddof=1) / math.sqrt(chains)
    return np.sqrt(mean), 0.5 * se / mean


LQ_WEIGHTS = {"a_w": 1.0, "body_acc": 0.1, "wheel_load": 20.0, "travel": 1e4}
"""An LQ cost of the order of linear_bounds' normalised one (outputs in SI units)."""
STROKE_WEIGHT = 1e3
"""Weight of the series actuator's squared extension (SI) in the test laws: with a free parallel
force cancelling the spring, the rod's reaction alone moves the body and the extension would
drift (metres RMS) under the small control weight alone."""


def _concept_plant_and_gain(car, concept):
    """A plant of each concept (CVD-like 6000 N s/m in parallel where it has one) and an LQ law."""
    plant = quarter_car_plant(car, 0.0 if concept == "active_ideal" else 6000.0)
    scales = []
    if concept in ("slow_active", "hybrid_bound"):
        add_series_actuator(plant, car, *ClosedLoopActuatorModel(bandwidth_hz=5.0).matrices())
        scales.append(0.043)
    if concept in ("active_ideal", "hybrid_bound"):
        add_force(plant)
        scales.append(car.static_wheel_load)
    if concept == "active_lag":
        add_lagged_force(plant, 25.0)
        scales.append(car.static_wheel_load)
    if concept == "passive":
        return plant, None
    weights = {**LQ_WEIGHTS, "stroke": STROKE_WEIGHT} if "stroke" in plant.C else LQ_WEIGHTS
    return plant, lq_gain(plant, weights, scales)


@pytest.mark.parametrize("concept", ["passive", "active_ideal", "active_lag", "slow_active", "hybrid_bound"])
def test_lyapunov_covariance_equals_a_long_time_simulation(car, concept):
    plant, gain = _concept_plant_and_gain(car, concept)
    outputs = [k for k in ("a_w", "body_acc", "wheel_load", "travel", "force", "stroke") if k in plant.C]
    expected = covariance(plant, INTENSITY, gain)
    gain = np.zeros((0, plant.A.shape[0])) if gain is None else gain
    simulated, se = _simulated_rms(plant, gain, outputs)
    assert np.all(se < 0.004)  # 12000 s of road: the 2 % below is five standard errors or more
    for name, value in zip(outputs, simulated):
        assert value == pytest.approx(expected[name], rel=0.02), name


def test_clipped_simulation_without_limits_is_the_covariance(car):
    """With a feasible set that holds every force the clipped run is the linear closed loop
    (sampled once per step, a tenth of its fastest time constant: within 2 %), for the law the
    bounds simulate clipped (hybrid-lq's design at the controllers' control weight)."""
    from hybridsusp_mj.linear.design import CONTROLLER_CONTROL_WEIGHT, concept_designs

    designs = concept_designs(car, INTENSITY, 0.6, active_bandwidth_hz=25.0, actuator_bandwidth_hz=5.0,
                              force_limit=4000.0, stroke_limit=0.04295)
    hybrid = designs.concepts["hybrid"].with_control_weight(CONTROLLER_CONTROL_WEIGHT)
    plant, gain = hybrid.plant, hybrid.gain(0.86, 0.28)
    unlimited = simulate_clipped(plant, gain, lambda v: (np.full_like(v, -np.inf), np.full_like(v, np.inf)),
                                 INTENSITY, chains=128, duration=30.0)
    expected = covariance(plant, INTENSITY, gain, low_share=False)
    assert unlimited["damper_clipped_share"] == 0.0
    for name in ("a_w", "body_acc", "wheel_load", "travel", "stroke"):
        assert unlimited[f"{name}_se"] < 0.005
        assert unlimited[name] == pytest.approx(expected[name], rel=0.02), name


def test_a_clipped_law_that_diverges_says_so(car):
    """A law that destabilises the linear model raises instead of returning NaN figures."""
    from hybridsusp_mj.analysis.clipped import ClippedDiverged

    plant, gain = _concept_plant_and_gain(car, "hybrid_bound")
    unstable = np.zeros_like(gain)
    unstable[1] = -1e5 * plant.C["strut_vel"]  # the free force pushing with the strut's motion
    with pytest.raises(ClippedDiverged, match="diverged at t = "):
        simulate_clipped(plant, unstable, lambda v: (np.full_like(v, -np.inf), np.full_like(v, np.inf)),
                         INTENSITY, chains=4, duration=5.0, settle=0.0, dt=5e-4)


def test_clipped_simulation_of_a_plain_damper_is_the_passive_car(car):
    """Series actuator at rest and a feasible set that allows only the linear damper's force:
    the passive quarter car (whose force lags the same)."""
    plant, gain = _concept_plant_and_gain(car, "hybrid_bound")
    gain = np.zeros_like(gain)
    only = lambda v: (6000.0 * v, 6000.0 * v)  # noqa: E731
    run = simulate_clipped(plant, gain, only, INTENSITY, chains=64, duration=20.0)
    expected = covariance(quarter_car_plant(car, 6000.0), INTENSITY, low_share=False)
    assert run["stroke"] < 1e-12
    for name in ("a_w", "body_acc", "wheel_load", "travel"):
        assert run[name] == pytest.approx(expected[name], rel=0.02), name


# --- optimality and the invariant point -----------------------------------------------------------

def _passive_gain(plant, damping):
    """A strut damper as state feedback on the ideal-force input: u = -K x = -c v_ext."""
    return damping * plant.C["strut_vel"][None, :]


@pytest.mark.parametrize("weights", [(1.0, 0.1, 1.0, 1.0), (1.0, 0.0, 30.0, 0.5), (1.0, 0.1, 0.2, 10.0)])
def test_lq_cost_is_never_worse_than_any_passive_damper(car, weights):
    """A passive damper is one state feedback u = -c v_ext, so the LQ optimum of the same cost
    is at most its cost (Riccati optimality), for every damping."""
    plant = quarter_car_plant(car, 0.0)
    add_force(plant)
    names = ("a_w", "body_acc", "wheel_load", "travel")
    scale = {"a_w": 1.0, "body_acc": 1.0, "wheel_load": 0.2, "travel": 0.01}
    w = {k: q / scale[k] ** 2 for k, q in zip(names, weights)}
    r = 1e-6 / car.static_wheel_load**2  # lq_gain's default control weight on u / F_static
    plant.output("force", np.zeros(plant.A.shape[0]), np.ones(1))

    def cost(gain):
        rms = covariance(plant, INTENSITY, gain, low_share=False)
        return sum(w[k] * rms[k] ** 2 for k in names) + r * rms["force"] ** 2

    lq = cost(lq_gain(plant, w, [car.static_wheel_load]))
    for damping in np.geomspace(500.0, 30_000.0, 12):
        assert lq <= cost(_passive_gain(plant, damping)) * (1 + 1e-9)


def test_invariant_point_holds_for_every_suspension_force(stiff_tire_car):
    """At omega = sqrt(k_t/m_u) the body acceleration per road displacement is k_t/m_s whatever
    acts between body and wheel: m_s a_s + m_u a_u = k_t (z_r - z_u) and m_u a_u = -k_t z_u."""
    car = stiff_tire_car
    omega = car.wheel_hop_frequency
    expected = car.tire_stiffness / car.sprung_mass

    def body_acc_per_displacement(plant, gain=None):
        A = plant.A if gain is None else plant.A - plant.B_control @ gain
        C = plant.C["body_acc"] if gain is None else plant.C["body_acc"] - plant.D["body_acc"] @ gain
        sys_ = control.ss(A, plant.B_road[:, None], C[None, :], 0.0)
        return abs(control.frequency_response(sys_, [omega]).complex.ravel()[0]) * omega

    for damping in (0.0, 2000.0, 8000.0, 30000.0):
        assert body_acc_per_displacement(quarter_car_plant(car, damping)) == pytest.approx(expected, rel=1e-9)
    # the series actuator's rod reacts on the body alone (m_s a_s + m_u a_u = k_t d + m_r cos(theta)
    # x_r''): the invariant holds for a massless rod and not for the rig's
    rig_car, car = car, dataclasses.replace(car, rod_mass=0.0)
    weights = LQ_WEIGHTS
    ideal = quarter_car_plant(car, 0.0)
    add_force(ideal)
    lag = quarter_car_plant(car, 6000.0)
    add_lagged_force(lag, 25.0)
    slow = quarter_car_plant(car, 6000.0)
    add_series_actuator(slow, car, *ClosedLoopActuatorModel(bandwidth_hz=5.0).matrices())
    for plant, scale in ((ideal, car.static_wheel_load), (lag, car.static_wheel_load), (slow, 0.043)):
        gain = lq_gain(plant, weights, [scale])
        assert body_acc_per_displacement(plant, gain) == pytest.approx(expected, rel=1e-9)
    with_rod = quarter_car_plant(rig_car, 6000.0)
    add_series_actuator(with_rod, rig_car, *ClosedLoopActuatorModel(bandwidth_hz=5.0).matrices())
    gain = lq_gain(with_rod, weights, [0.043])
    assert abs(body_acc_per_displacement(with_rod, gain) / expected - 1) > 1e-3


# --- statistical linearisation of the CVD ---------------------------------------------------------

class _BilinearDamper:
    """F = c_r v in rebound (v > 0), c_c v in compression."""

    def __init__(self, rebound: float, compression: float) -> None:
        self.rebound, self.compression = rebound, compression

    def force(self, v, i_c, i_r):
        v = np.asarray(v, dtype=float)
        return np.where(v > 0, self.rebound * v, self.compression * v)

    def dforce_dv(self, v, i_c, i_r):
        return self.rebound if v > 0 else self.compression


@pytest.mark.parametrize("rebound, compression", [(5000.0, 5000.0), (9000.0, 3000.0)])
def test_statistical_linearisation_of_a_bilinear_damper(car, rebound, compression):
    """Zero-mean Gaussian v of RMS sigma: E[F v] / E[v^2] = (c_r + c_c) / 2 (each half carries
    half the variance) and E[F] = (c_r - c_c) E[max(v, 0)] = (c_r - c_c) sigma / sqrt(2 pi)."""
    c, mean_force = cvd_linearisation(car, INTENSITY, 0.6, _BilinearDamper(rebound, compression))
    assert c == pytest.approx(0.5 * (rebound + compression), rel=1e-6)
    sigma = covariance(quarter_car_plant(car, c), INTENSITY, low_share=False)["strut_vel"]
    # sigma from the fixed point, which stops at a relative change of 1e-6
    assert mean_force == pytest.approx((rebound - compression) * sigma / math.sqrt(2 * math.pi), rel=1e-5, abs=1e-9)


# --- the rig ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_passive_linear_bound_equals_the_mujoco_rig(rig, car):
    """The rig with its linear strut damper (no CVD) on one full period of an ISO road (a sum
    of sinusoids with the class-mean PSD: its RMS over a period holds no sampling noise) against
    the Lyapunov figures of the linear quarter car under white road velocity: within 3 %. What
    remains is the rig's own: link inertia reacting on the chassis, the road's band limits."""
    road = parse_road_spec("iso:C:20:seed=2,duration=100")
    rec = Simulator(rig, road=road).run(110.0)
    t = rec.time
    keep = (t >= t[0] + 10.0 - 1e-9) & (t < t[0] + 110.0 - 1e-9)
    acc = rec["body_acc"]
    measured = {
        "a_w": np.std(weighted_acceleration(acc, 1.0 / np.mean(np.diff(t)))[keep]),
        "body_acc": np.std(acc[keep]),
        "wheel_load": np.std(rec["tire_force"][keep]) / rig.static.tire_force,
        "travel": np.std(rec["wheel_travel"][keep]),
    }
    joint_damper = dataclasses.replace(car, damper_force_lag=0.0)  # MuJoCo's joint damping acts at once
    expected = covariance(quarter_car_plant(joint_damper, rig.params.strut_damping), INTENSITY, low_share=False)
    for name, value in measured.items():
        assert value == pytest.approx(expected[name], rel=0.03), name


# --- the study ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def study(rig):
    return linear_bounds("iso:C:20", rig=rig)


@pytest.mark.slow
def test_bounds_at_the_passive_reference(study):
    ref = study["reference"]
    concepts = study["concepts"]
    for name in ("active_ideal", "active_lag", "slow_active", "hybrid_bound"):
        assert concepts[name]["kind"] == "bound"
        for point in (concepts[name]["at_reference"], concepts[name]["at_reference_controller_weight"]):
            assert point is not None, name
            if point["wheel_load_binding"]:
                assert point["wheel_load_ratio_rms"] == pytest.approx(ref["wheel_load_ratio_rms"], rel=1e-3)
            assert point["wheel_load_ratio_rms"] <= ref["wheel_load_ratio_rms"]
            assert point["deflection_rms"] <= ref["deflection_rms"]
            assert point["body_acc_rms"] <= ref["body_acc_rms"]
            if (point.get("stroke_limit_share") or 0.0) > STROKE_SHARE_NOTED:
                # the free-force hybrid at the bounds' tiny control weight: its stroke drifts
                # (metres RMS) and the body floats with it; the table marks it a loose bound
                assert name == "hybrid_bound" and point is concepts[name]["at_reference"]
                assert "a loose bound" in bounds_table(study)
                continue
            assert point["body_acc_below_0_5Hz_share"] < 0.01
    assert concepts["hybrid_clipped"]["kind"] == "achieved"
    a_w = {name: concepts[name]["at_reference"]["body_acc_wk_rms"] for name in concepts if name != "hybrid_clipped"}
    # the ideal force beats the lagged one; the hybrid bound (more inputs) never loses to slow
    # active; a larger control weight never helps
    assert a_w["active_ideal"] <= a_w["active_lag"] * (1 + 1e-4)
    assert a_w["hybrid_bound"] <= a_w["slow_active"] * (1 + 1e-4)
    for name in ("active_ideal", "active_lag", "slow_active", "hybrid_bound"):
        assert a_w[name] <= concepts[name]["at_reference_controller_weight"]["body_acc_wk_rms"] * (1 + 1e-4)
    # the bracket: what hybrid policies achieve, at most the free parallel force's bound
    bracket = study["hybrid_bracket"]
    assert bracket["achieved_pct"] >= concepts["slow_active"]["body_acc_wk_improvement_pct"]
    assert bracket["achieved_pct"] <= bracket["bound_pct"]
    # the estimate for this quarter car: an ideal LQ 10-20 % better than passive
    assert 10.0 <= concepts["active_ideal"]["body_acc_wk_improvement_pct"] <= 20.0
    assert concepts["active_lag"]["at_reference"]["force_limit_share"] < 0.01
    # the passive sweep passes through the reference: the passive LQ-free families lie above
    passive = [p for p in concepts["passive"]["front"] if p["deflection_rms"] <= ref["deflection_rms"]]
    assert all(p["body_acc_wk_rms"] >= a_w["active_ideal"] for p in passive)
    for clipped in concepts["hybrid_clipped"]["front"]:
        assert 0 < clipped["damper_clipped_share"] < 1 and \
            clipped["body_acc_wk_rms_se"] < 0.01 * clipped["body_acc_wk_rms"]
        # a simulated policy of the hybrid: never past its bound's front at its wheel load
        assert clipped["body_acc_wk_rms"] >= a_w["hybrid_bound"] or \
            clipped["wheel_load_ratio_rms"] > ref["wheel_load_ratio_rms"]


@pytest.mark.slow
def test_bounds_table_and_plot(study, tmp_path):
    from hybridsusp_mj.analysis.bounds_plot import plot_bounds

    table = bounds_table(study)
    assert all(name in table for name in ("active_ideal", "active_lag", "slow_active", "hybrid_bound"))
    assert "hybrid bracket: achieved" in table
    plot_bounds(study, tmp_path / "bounds.png")
    assert (tmp_path / "bounds.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("xtol", [1e-2, 1e-3, 1e-4])
def test_front_points_meet_the_travel_constraint_whatever_the_root_tolerance(xtol):
    """The travel root is stepped to its feasible side: every point of a front keeps the
    reference's travel or less and lies within the tolerance's reach of it, so a plot that keeps
    the points within the reference's travel drops none (it dropped some, with kinks, when
    brentq's answer fell on the far side).
    Tolerances stop at the default 1e-4: at the bounds' control weight (gains near 1e8,
    closed-loop poles to 3e5 rad/s) a covariance holds about 1e-7 of its value, which a step of
    1e-6 in the log weight no longer clears."""
    from hybridsusp_mj.analysis.bounds_plot import within_travel
    from hybridsusp_mj.linear.design import concept_designs

    car = QuarterCar.from_rig(build_rig())
    designs = concept_designs(car, INTENSITY, 0.6, active_bandwidth_hz=25.0, actuator_bandwidth_hz=5.0,
                              force_limit=4000.0, stroke_limit=0.04295)
    ref = designs.reference
    concept = designs.concepts["slow_active"]
    reference = {"deflection_rms": ref["travel"]}
    for q_t in (0.1, 1.0, 10.0):
        q_s, rms = concept.at_travel(q_t, ref["travel"], xtol=xtol)
        assert within_travel({"deflection_rms": rms["travel"]}, reference)
        # one step of xtol further down in the weight breaks the constraint (it binds)
        assert concept.evaluate(q_t, q_s * math.exp(-2 * xtol))["travel"] > ref["travel"]


def test_cli_bounds_bad_input_is_one_line_and_exit_2(tmp_path):
    for args in (["--road", "step:0.05"], ["--road", "iso:Q:20"], ["--plot", str(tmp_path / "x.jpg")]):
        run = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "bounds", *args],
                             capture_output=True, text=True)
        assert run.returncode == 2, args
        assert run.stderr.startswith("hybridsusp: error:") and run.stderr.count("\n") == 1, run.stderr
