"""The report's linear valve law (eq. 9) beside the orifice law (eq. 4): closed forms, the
kernels that run the rig, and the report's measured inverse static gains."""

import math
from dataclasses import replace

import pytest

from hybridsusp_mj.analysis.validate_actuator import REPORT_STATIC_GAINS, bench_spring, measure_static_gains
from hybridsusp_mj.hydraulics import HydraulicCylinder, HydraulicParams, valve_flow

ORIFICE = HydraulicParams()
LINEAR = replace(ORIFICE, valve_law="linear")


def test_linear_law_is_proportional_to_the_open_edges_drop():
    gain = LINEAR.k_sv / math.sqrt(LINEAR.p_0)
    for x_v, p_v in ((0.3, 80e5), (0.3, 150e5), (-0.2, 60e5), (-0.2, 10e5)):
        drop = LINEAR.p_V - p_v if x_v >= 0 else p_v - LINEAR.p_T
        assert valve_flow(x_v, p_v, LINEAR) == pytest.approx(gain * x_v * drop, rel=1e-12)


def test_linear_law_equals_orifice_law_at_the_equilibrium_supply_drop():
    # the secant through p_0 = p_V - p_c0: same flow at p_v = p_c0 on the supply edge ...
    q_lin = valve_flow(0.4, ORIFICE.p_c0, LINEAR)
    q_orf = valve_flow(0.4, ORIFICE.p_c0, ORIFICE)
    assert q_lin == pytest.approx(q_orf, rel=1e-4)  # the orifice's laminar rounding: (dp_lam/p_0)^2/4
    # ... and on the tank edge the report's ratio 0.49 (eq. 11 with p_T) against sqrt of it
    ratio_lin = -valve_flow(-0.4, ORIFICE.p_c0, LINEAR) / q_lin
    ratio_orf = -valve_flow(-0.4, ORIFICE.p_c0, ORIFICE) / q_orf
    assert ratio_lin == pytest.approx((ORIFICE.p_c0 - ORIFICE.p_T) / ORIFICE.p_0, rel=1e-9)
    assert ratio_orf == pytest.approx(math.sqrt((ORIFICE.p_c0 - ORIFICE.p_T) / ORIFICE.p_0), rel=1e-3)


def test_cylinder_element_runs_the_chosen_law():
    for par in (ORIFICE, LINEAR):
        cyl = HydraulicCylinder(par, state=(60e5, 60e5, 0.0, -0.3, 0.0, -1.0, 0.04, 0.0))
        assert cyl.valve_flow() == pytest.approx(valve_flow(-0.3, 60e5, par), rel=1e-12)
    with pytest.raises(ValueError, match="valve_law"):
        replace(ORIFICE, valve_law="quadratic")


def test_linear_law_reproduces_the_reports_static_gains():
    """Report 3.2.2: 8.9 V/(m/s) extending, 18.2 retracting, measured by ramps; within 5 %."""
    gains = measure_static_gains(LINEAR, bench_spring(LINEAR), v_ramp=0.05)
    assert gains["pos"] == pytest.approx(REPORT_STATIC_GAINS["pos"], rel=0.05)
    assert gains["neg"] == pytest.approx(REPORT_STATIC_GAINS["neg"], rel=0.05)
