"""Power on one basis (hybridsusp_mj/power.py, the power metrics): the mean positive and net
power of a sinusoidal stroke against their closed forms, the fully active supply model's area
and losses, and the energy balance of rig runs."""

import math

import numpy as np
import pytest

from hybridsusp_mj.hydraulics.params import HydraulicParams
from hybridsusp_mj.metrics import RideMetrics
from hybridsusp_mj.power import ActiveActuatorSupply
from hybridsusp_mj.scenario import Scenario, ride_metrics


@pytest.mark.parametrize("phase", [0.0, 0.4, math.pi / 2, 2.5])
def test_positive_and_net_power_of_a_sinusoidal_stroke(phase):
    """``F = F1 sin(w t)`` on ``v = V sin(w t + phi)``: ``P = (F1 V / 2)(cos phi - cos(2 w t + phi))``,
    positive for ``2 w t + phi`` in ``(phi, 2 pi - phi)``, so its mean positive part is
    ``(F1 V / 2)(cos phi (1 - phi / pi) + sin phi / pi)`` and its mean ``F1 V cos phi / 2``."""
    t = np.arange(0, 10.0, 1e-4)
    f1, v1, w = 3000.0, 0.2, 2 * np.pi * 1.5
    power = f1 * np.sin(w * t) * v1 * np.sin(w * t + phase)
    m = RideMetrics.from_signals({"time": t, "rod_power": power, "active_power": power})
    positive = 0.5 * f1 * v1 * (math.cos(phase) * (1 - phase / math.pi) + math.sin(phase) / math.pi)
    net = 0.5 * f1 * v1 * math.cos(phase)
    for got, want in ((m.rod_mean_power, positive), (m.active_mean_power, positive), (m.rod_net_power, net),
                      (m.active_net_power, net)):
        assert got == pytest.approx(want, abs=1e-3 * f1 * v1)


def test_the_active_supply_is_the_smallest_cylinder_for_the_force_limit():
    """``A = F_max / (p_s - p_T)`` on the series actuator's supply (report Table 1); at
    ``v = V sin(w t)`` its mean supply power is ``p_s A 2 V / pi``; its loss over any force
    within the limit, ``p_s A |v| - F v``, is never negative."""
    supply = ActiveActuatorSupply(force_limit=4000.0)
    hyd = HydraulicParams()
    assert supply.area == pytest.approx(4000.0 / (hyd.p_V - hyd.p_T), rel=1e-12)
    t = np.arange(0, 10.0, 1e-4)
    v = 0.15 * np.sin(2 * np.pi * 2.0 * t)
    m = RideMetrics.from_signals({"time": t, "active_supply_power": supply.supply_power(v)})
    assert m.active_supply_mean_power == pytest.approx(hyd.p_V * supply.area * 2 * 0.15 / math.pi, rel=1e-3)
    assert m.supply_mean_power == m.active_supply_mean_power
    force = np.random.default_rng(3).uniform(-4000.0, 4000.0, t.size)
    assert np.all(supply.supply_power(v) - force * v >= 0.0)


@pytest.mark.parametrize("values", [(200e5, 200e5, 4000.0), (200e5, 2e5, 0.0), (math.nan, 2e5, 4000.0)])
def test_a_bad_supply_is_refused(values):
    with pytest.raises(ValueError, match="active actuator supply"):
        ActiveActuatorSupply(*values)


def _run(configuration, controller, duration=4.0):
    scenario = Scenario(scene=configuration, configuration=configuration, controller=controller,
                        road="iso:C:20,seed=7", duration=duration, discard=1.0)
    sim = scenario.make_simulator()
    recording = sim.run(duration)
    metrics = ride_metrics(recording, sim.rig, 1.0, sim.suspension.description,
                           fully_active=configuration == "fully_active")
    return sim, recording, metrics


def test_the_series_rods_power_is_its_force_times_its_velocity_and_the_supply_covers_it():
    """Hybrid skyhook, hydraulic actuator: the recorded rod power is ``A p_c`` times the
    differentiated rod position (correlation above 0.99, mean within 3 %: the derivative's
    error), and the supply delivers more energy than the rod takes net (the rest the valve's
    throttling, the leakage and the oil's compression)."""
    sim, rec, m = _run("hybrid", "hybrid-skyhook")
    keep = rec.time >= 1.0
    area = sim.suspension.cylinder.params.A
    velocity = np.gradient(rec["actuator_pos"], rec.time)
    differentiated = area * rec["cylinder_pressure"] * velocity
    assert np.corrcoef(differentiated[keep], rec["rod_power"][keep])[0, 1] > 0.99
    assert np.mean(np.maximum(differentiated[keep], 0)) == pytest.approx(m["rod_mean_power"], rel=0.03)
    assert m["rod_mean_power"] > abs(m["rod_net_power"])
    assert m["hydraulic_mean_power"] > m["rod_net_power"]
    assert m["supply_mean_power"] == m["hydraulic_mean_power"]


def test_the_fully_active_supply_covers_its_mechanical_power():
    """Active skyhook: supply = mechanical + throttling loss, the loss never negative at any
    sample, and the energies ordered supply > positive > net."""
    sim, rec, m = _run("fully_active", "active-skyhook")
    supply = ActiveActuatorSupply(force_limit=sim.suspension.description.active_force_limit)
    loss = supply.supply_power(rec["strut_vel"]) - rec["active_power"]
    assert np.all(loss >= 0.0)
    assert m["active_supply_mean_power"] > m["active_mean_power"] >= m["active_net_power"]
    assert m["supply_mean_power"] == m["active_supply_mean_power"]
    assert "rod_mean_power" not in m and "hydraulic_mean_power" not in m
