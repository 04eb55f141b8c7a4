"""Benchmarks of the workflows built on the run loop: the Gymnasium environment's control steps
per second and the identification of a record's parameters (``hybridsusp bench`` prints both)."""

from __future__ import annotations

import time

__all__ = ["env_rate", "identification_time"]


class _Idle:
    """A Python controller that commands nothing (the loop's cost of handing a tick to Python)."""

    def reset(self, rig) -> None:
        pass

    def update(self, t: float, y):
        from hybridsusp_mj.control import Commands

        return Commands()


def env_rate(steps: int, configuration: str = "hybrid") -> dict:
    """Environment steps per second (a fixed mid-range action) and, per control period (us), the
    environment's step, the loop with a Python controller and with the compiled one. Each is
    timed by the wall clock and by this thread's CPU time (``*_cpu``: what one core spends, the
    figure that holds on a machine shared with other work)."""
    from hybridsusp_mj.envs.suspension_env import HybridSuspensionEnv

    env = HybridSuspensionEnv(configuration=configuration, episode_duration=(steps + 10) * 1e-3)
    env.reset(seed=0)
    action = 0.5 * (env.action_space.low + env.action_space.high)
    env.step(action)

    def timed(work) -> tuple[float, float]:
        t0, c0 = time.perf_counter(), time.thread_time()
        work()
        return (time.perf_counter() - t0) / steps * 1e6, (time.thread_time() - c0) / steps * 1e6

    env_us, env_cpu = timed(lambda: [env.step(action) for _ in range(steps)])
    out = {"configuration": configuration, "steps": steps, "steps_per_s": 1e6 / env_us,
           "steps_per_cpu_s": 1e6 / env_cpu, "env_step_us": env_us, "env_step_us_cpu": env_cpu}
    for name, controller in (("python_tick_us", _Idle()), ("compiled_tick_us", None)):
        sim = env.scenario.make_simulator(rig=env.rig, controller=controller)
        sim.run(0.01)
        out[name], out[name + "_cpu"] = timed(lambda sim=sim: sim.run(steps * sim.control_period, record=False))
    env.close()
    return out


def identification_time(record_s: float) -> dict:
    """Wall time of ``hybridsusp identify`` on synthetic records of ``record_s`` s (1 kHz) with
    known parameters (:mod:`hybridsusp_mj.identification.synthetic`): the actuator with its
    default free parameters (six, 0.5 s segments) and the damper with all fifteen, after a fit of
    a short piece of each has compiled the kernels; the records' generation is timed apart (the
    actuator's steps MuJoCo from Python)."""
    from dataclasses import replace

    from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams
    from hybridsusp_mj.hydraulics import HydraulicParams
    from hybridsusp_mj.identification.actuator_fit import identify_actuator
    from hybridsusp_mj.identification.actuator_model import BenchLoad
    from hybridsusp_mj.identification.damper_fit import damper_parameters, identify_damper
    from hybridsusp_mj.identification.data import Record
    from hybridsusp_mj.identification.synthetic import synthetic_actuator_record, synthetic_damper_record

    nominal = HydraulicParams()
    t0 = time.perf_counter()
    record, load = synthetic_actuator_record(replace(nominal, K_v=0.43, T_v=0.0016, d_v=0.7, d_r=8000.0), record_s)
    truth = damper_parameters({"rebound_hard.c_low": 27000.0, "T_mech": 0.007}, DamperMapParams(),
                              DamperDynamicsParams())
    damper_record = synthetic_damper_record(*truth, record_s)
    generation = time.perf_counter() - t0
    head = Record(record.time[:2000], {k: v[:2000] for k, v in record.signals.items()})
    identify_actuator(head, nominal, BenchLoad(c_c=load["c_c"]), free=("K_v",))  # compiles the kernels
    identify_damper(Record(damper_record.time[:500], {k: v[:500] for k, v in damper_record.signals.items()}),
                    free=("T_el",))
    t0 = time.perf_counter()
    actuator = identify_actuator(record, nominal, BenchLoad(c_c=load["c_c"]))
    actuator_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    damper = identify_damper(damper_record)
    damper_s = time.perf_counter() - t0
    return {"record_s": record_s, "generation_s": generation,
            "actuator_s": actuator_s, "actuator_evaluations": actuator.fit.evaluations,
            "actuator_nrms_holdout": actuator.nrms_holdout,
            "damper_s": damper_s, "damper_evaluations": damper.fit.evaluations,
            "damper_nrms_holdout": damper.nrms_holdout}
