"""The linearised passive rig (linear strut damper of the MJCF, no CVD model) against the
analytic 2-DOF quarter car: body acceleration, dynamic tire force and suspension deflection per
road displacement, from steady sine runs.

Tolerance 5 %: the quarter car lumps the corner into one sprung and one unsprung mass with the
design-height wheel rate and ratio; the rig's transmission ratio changes by 0.2 % over the
+-2 mm used here, its unsprung inertia includes link rotations, and the 0.5 ms implicit step
adds a little numerical damping near the wheel hop.
"""

import numpy as np
import pytest

from hybridsusp_mj.kinematics import corner_kinematics, effective_unsprung_mass
from hybridsusp_mj.metrics import quarter_car_response
from hybridsusp_mj.roads import FadeIn, Sine
from hybridsusp_mj.simulator import Simulator

AMPLITUDE = 0.002


@pytest.fixture(scope="module")
def linear_model(rig):
    kin = corner_kinematics(rig, n=3, travel_range=(-1e-3, 1e-3))
    ratio = kin.transmission_ratio[1]
    return dict(
        ms=rig.sprung_mass,
        mu=effective_unsprung_mass(rig),
        ks=kin.wheel_rate_N_per_m[1],
        cs=rig.params.strut_damping * ratio**2,
        kt=rig.params.tire_stiffness,
        ct=rig.params.tire_damping,
    )


def _amplitude(t, x, f):
    c, s = np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)
    return 2 * np.hypot(x @ c, x @ s) / len(t)


@pytest.mark.slow
@pytest.mark.parametrize("f", [0.8, 1.2, 2.5, 5.0, 9.5, 15.0])
def test_linear_passive_rig_matches_the_analytic_quarter_car(rig, linear_model, f):
    sim = Simulator(rig, road=FadeIn(Sine(amplitude=AMPLITUDE, frequency=f, duration=12.0), 0.5))
    rec = sim.run(6.0 + 4.0 / f)
    keep = rec.time > rec.time[-1] - 4.0 / f * max(1.0, f / 2)
    t = rec.time[keep]
    expected = quarter_car_response(np.array([f]), per="displacement", **linear_model)
    measured = {
        "body_acc": _amplitude(t, rec["body_acc"][keep], f),
        "tire_force": _amplitude(t, rec["tire_force"][keep] - rig.static.tire_force, f),
        "deflection": _amplitude(t, rec["wheel_travel"][keep], f),
    }
    for name, value in measured.items():
        reference = abs(getattr(expected, name)[0]) * AMPLITUDE
        assert value == pytest.approx(reference, rel=0.05), (name, value, reference)
