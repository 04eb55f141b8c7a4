"""Real-time pacing (hybridsusp_mj/realtime.py): against a virtual clock, where the schedule is
exact, and against the wall clock with the full hybrid simulation."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hybridsusp_mj.realtime import RealTimePacer, run_realtime
from hybridsusp_mj.scenario import Scenario


class VirtualClock:
    """A clock that moves only when slept on or told to."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


class CountingSim:
    """Stands in for the Simulator: ``run`` advances time by whole steps and costs ``cost`` s of
    the virtual clock per simulated second."""

    timestep = 1.0 / 3000.0  # a chunk of 1/30 s is 100 whole steps

    def __init__(self, clock: VirtualClock, cost: float) -> None:
        self.clock, self.cost, self.steps = clock, cost, 0

    @property
    def time(self) -> float:
        return self.steps * self.timestep

    def run(self, duration: float, record: bool = True) -> None:
        n = round(duration / self.timestep)
        self.steps += n
        self.clock.now += self.cost * n * self.timestep


@pytest.mark.parametrize("speed", [0.5, 1.0, 4.0])
def test_virtual_clock_wall_time_is_simulated_time_over_speed(speed):
    clock = VirtualClock()
    sim = CountingSim(clock, cost=0.1)  # ten times faster than real time
    start = clock.now
    report = run_realtime(sim, 1.0, speed=speed, clock=clock, sleep=clock.sleep)
    assert report.simulated == pytest.approx(1.0, abs=1e-12)
    assert clock.now - start == pytest.approx(1.0 / speed, rel=1e-12)
    assert report.wall == pytest.approx(1.0 / speed, rel=1e-12)
    assert report.kept_pace and report.time_lost == 0.0
    assert report.real_time_factor == pytest.approx(speed, rel=1e-12)
    # each chunk (whole steps of about speed / 30 s) sleeps what its simulation did not use
    chunk = round(speed / 30.0 / sim.timestep) * sim.timestep
    assert clock.sleeps[0] == pytest.approx(chunk / speed - 0.1 * chunk, rel=1e-9)


def test_virtual_clock_lateness_within_tolerance_is_made_up():
    clock = VirtualClock()
    sim = CountingSim(clock, cost=0.1)
    delays = iter([0.02] + [0.0] * 100)  # one chunk 20 ms late, within the 50 ms tolerance
    report = run_realtime(sim, 1.0, clock=clock, sleep=clock.sleep,
                          on_chunk=lambda s, rec: setattr(clock, "now", clock.now + next(delays)))
    assert report.kept_pace
    assert report.wall == pytest.approx(1.0, rel=1e-12)


def test_virtual_clock_falling_behind_is_reported_and_the_schedule_restarts():
    clock = VirtualClock()
    sim = CountingSim(clock, cost=3.0)  # three times slower than real time
    lags = []
    report = run_realtime(sim, 1.0, clock=clock, sleep=clock.sleep, on_behind=lags.append)
    assert report.late_chunks == report.chunks == len(lags) == 30
    # a chunk of 1/30 s takes 0.1 s: 2/30 s late each, never more (no accumulation)
    assert [x.lag for x in lags] == pytest.approx([2 / 30] * 30, rel=1e-9)
    assert report.max_lag == pytest.approx(2 / 30, rel=1e-9)
    assert report.time_lost == pytest.approx(2.0, rel=1e-9)
    assert report.wall == pytest.approx(3.0, rel=1e-9)
    assert report.real_time_factor == pytest.approx(1 / 3, rel=1e-9)
    assert lags[-1].sim_time == pytest.approx(1.0)


def test_a_pause_does_not_count_as_run_time_or_lag():
    clock = VirtualClock()
    sim = CountingSim(clock, cost=0.1)
    pacer = RealTimePacer(sim, clock=clock, sleep=clock.sleep)
    for _ in range(15):
        pacer.advance()
    clock.now += 5.0  # paused
    pacer.restart()
    for _ in range(15):
        pacer.advance()
    report = pacer.report()
    assert report.kept_pace
    assert report.wall == pytest.approx(1.0, rel=1e-9)
    assert report.simulated == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_speed_and_period_must_be_positive_finite(bad):
    sim = CountingSim(VirtualClock(), cost=0.1)
    with pytest.raises(ValueError, match="speed"):
        RealTimePacer(sim, speed=bad)
    with pytest.raises(ValueError, match="period"):
        RealTimePacer(sim, period=bad)


@pytest.fixture(scope="module")
def hybrid_sim():
    sim = Scenario(scene="hybrid", road="iso:C:20").make_simulator()
    sim.run(0.05, record=False)  # compiled and warm
    return sim


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_full_simulation_keeps_wall_clock_pace(hybrid_sim, speed):
    start_time = hybrid_sim.time
    start = time.perf_counter()
    report = run_realtime(hybrid_sim, 1.0, speed=speed)
    wall = time.perf_counter() - start
    assert hybrid_sim.time - start_time == pytest.approx(1.0, abs=hybrid_sim.timestep)
    assert wall == pytest.approx(1.0 / speed, rel=0.10), report
    assert report.wall == pytest.approx(wall, rel=0.01)


def test_full_simulation_behind_schedule_with_a_slow_callback(hybrid_sim):
    period = 1.0 / 30.0
    lags = []
    # each chunk takes three periods: two periods (67 ms) late, beyond the 50 ms tolerance
    report = run_realtime(hybrid_sim, 0.5, period=period, on_chunk=lambda sim, rec: time.sleep(3 * period),
                          on_behind=lags.append)
    assert report.late_chunks == report.chunks == len(lags) >= 15  # chunks of whole control periods
    assert all(x.lag >= 2 * period for x in lags)
    assert report.real_time_factor < 1 / 3
    assert report.time_lost == pytest.approx(sum(x.lag for x in lags))


def test_recorded_chunks_join_into_the_run(hybrid_sim):
    """With record=True each chunk hands over its own rows: together one row per control tick."""
    pieces = []
    start = hybrid_sim.time
    run_realtime(hybrid_sim, 0.5, speed=4.0, record=True, on_chunk=lambda sim, rec: pieces.append(rec))
    times = np.concatenate([rec.time for rec in pieces])
    assert len(pieces) == 4  # 0.5 s in chunks of 4 / 30 s
    assert np.all(np.diff(times) > 0)
    period = hybrid_sim.suspension.control_period
    assert times.size == round(0.5 / period)
    assert times[0] == pytest.approx(start, abs=period) and times[-1] == pytest.approx(start + 0.5, abs=period)
