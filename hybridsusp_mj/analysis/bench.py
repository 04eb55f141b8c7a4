"""``hybridsusp bench``: where the time goes, measured side by side in one run so that the ratios
hold on a noisy machine.

Figures (``run_benchmark(quick)`` returns them as a dict, :func:`main` prints a table or JSON):

* ``bare_step_us``: ``mj_step`` of the hybrid rig without Python (``mujoco.rollout``), the median
  of every bare measurement of the run;
* per configuration and actuator mode: cost per physics step of the full run (road, hydraulic
  ODE, damper, estimator, controller, logging; what of it runs in Python is named), its ratio to
  the bare step and the real-time factor. Each
  ratio is the median of ``pairs`` (at least five) bare and loaded measurements taken back to
  back, with its spread (min .. max): the machine's speed drifts between seconds, so only a
  bare step measured next to the loaded one is a fair yardstick;
* ``start``: cold start (a fresh process with an empty numba cache, ``NUMBA_CACHE_DIR`` in a
  temporary folder: the kernels compile) and warm start (a second fresh process on that cache):
  wall time from launch to the end of a first short hybrid run, and its parts;
* ``render_fps``: offscreen frames per second at 640x480 (``MUJOCO_GL=egl``, run in a child
  process because the GL backend is chosen at import): the renderer alone, a video as ``render``
  writes it, and that video with the live panel;
* ``hydraulic_element_us``: ``HydraulicCylinder.prepare + commit`` alone, and its ratio (paired
  like the runs);
* ``sweep``: runs per second of a parameter sweep with 1 worker and with all cores
  (``ProcessPoolExecutor.map`` with a chunksize), raw (pool start-up included) and with the
  workers warmed up; see :func:`sweep_scaling` for what limits it;
* ``length_scaling``: cost of runs of growing length (linear: cost per simulated second flat) and
  the peak traced Python memory while streaming to a sink (flat);
* ``front``: candidates per second of a ``hybridsusp front`` search and the estimated wall time
  of the published study (:func:`front_rate`);
* ``env``: control steps per second of the Gymnasium environment (one core, 1 kHz control), beside
  the same simulator's loop with its compiled controller and with a Python controller that
  commands nothing, per control period: the loop's share, the kernel's re-entry at each tick
  and the environment's own Python (:func:`env_rate`);
* ``identification``: wall time of ``hybridsusp identify`` for the actuator and the damper on
  synthetic records of 20 s (``--full``: 60 s, the goal's length) (:func:`identification_time`);
* ``soak`` (``--soak-hours``): an ISO class E run of that length with the hybrid controller and
  the hydraulic actuator, streamed to disk: real-time factor, MuJoCo warnings, non-finite
  samples and peak traced memory.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import mujoco
import numpy as np

from hybridsusp_mj.analysis.bench_workflows import env_rate, identification_time
from hybridsusp_mj.scenario import Scenario
from hybridsusp_mj.suspension import CONFIGURATIONS

__all__ = ["run_benchmark", "main"]


class BareStep:
    """One measurement per call: cost (us) of ``mj_step`` of the hybrid rig without Python, ram
    moving as it does, over the steps of ``duration`` s from the same state."""

    def __init__(self, duration: float) -> None:
        sim = Scenario(configuration="hybrid").make_simulator()
        self.model, self.data = sim.model, sim.data
        self.n_steps = n_steps = max(1, round(duration / self.model.opt.timestep))
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, self.state, spec)
        try:
            from mujoco import rollout

            ctrl = np.tile(self.data.ctrl, (n_steps, 1))[None]
            rollout.rollout(self.model, self.data, self.state[None], ctrl[:, :10])  # warm up
            self._steps = lambda: rollout.rollout(self.model, self.data, self.state[None], ctrl)
        except Exception:  # noqa: BLE001 - fall back to a tight loop
            self._steps = self._loop

    def _loop(self) -> None:
        mujoco.mj_setState(self.model, self.data, self.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for _ in range(self.n_steps):
            mujoco.mj_step(self.model, self.data)

    def __call__(self) -> float:
        t0 = time.perf_counter()
        self._steps()
        return (time.perf_counter() - t0) / self.n_steps * 1e6


def _python_parts(sim) -> str:
    """What of a simulator runs in Python, in a few words ("compiled": nothing)."""
    parts = sim.python_parts()
    return "python: " + ", ".join(parts) if parts else "compiled"


def paired_ratio(loaded: Callable[[], float], bare: Callable[[], float], pairs: int) -> dict:
    """Median and spread of ``loaded() / bare()`` (two costs per step, us) over ``pairs`` pairs
    measured back to back, bare first in even pairs and loaded first in odd ones, so that a drift
    of the machine's speed falls on both alike."""
    loaded_us, bare_us = [], []
    for i in range(pairs):
        first, second = (bare, loaded) if i % 2 == 0 else (loaded, bare)
        a, b = first(), second()
        bare_us.append(a if first is bare else b)
        loaded_us.append(b if first is bare else a)
    ratios = [x / y for x, y in zip(loaded_us, bare_us)]
    return {"step_us": float(np.median(loaded_us)), "bare_step_us": float(np.median(bare_us)),
            "ratio_to_bare": float(np.median(ratios)), "ratio_min": min(ratios),
            "ratio_max": max(ratios), "pairs": pairs, "bare_samples_us": bare_us}


class PythonPlugin:
    """A controller plug-in written in Python (called from Python at every control tick) with the
    law of a built-in: what a user's own controller costs in the loop."""

    def __init__(self, name: str) -> None:
        from hybridsusp_mj.control import load_controller

        self.inner = load_controller(name)

    def reset(self, rig) -> None:
        self.inner.reset(rig)

    def update(self, t: float, y):
        return self.inner.update(t, y)


def run_cost(configuration: str, actuator_mode: str, duration: float, bare: Callable[[], float],
             pairs: int = 5, plugin: bool = False) -> dict:
    """Cost per physics step (us) of a full run against the bare step (see :func:`paired_ratio`),
    the real-time factor at the median cost, and what of it runs in Python; with ``plugin`` the
    configuration's controller is a :class:`PythonPlugin`. The kernels are loaded (or compiled)
    before the clock starts; the loaded measurements are successive ``duration`` s stretches of
    one run on the 100 s class C road."""
    scenario = Scenario(configuration=configuration, actuator_mode=actuator_mode, road="iso:C:20:duration=100")
    sim = scenario.make_simulator()
    if plugin:
        sus = sim.suspension
        sus.controller = PythonPlugin(CONFIGURATIONS[configuration])
        sus.controller.reset(sus.description)
    sim.run(0.01)
    used = _python_parts(sim)

    def once() -> float:
        steps = sim.step_count
        t0 = time.perf_counter()
        sim.run(duration)
        return (time.perf_counter() - t0) / (sim.step_count - steps) * 1e6

    out = paired_ratio(once, bare, pairs)
    out["rtf"] = sim.model.opt.timestep / (out["step_us"] * 1e-6)
    out["backend"] = used
    return out


def hydraulic_element_us(bare: Callable[[], float], pairs: int, n_steps: int = 20_000) -> dict:
    """Cost (us) of ``HydraulicCylinder.prepare + commit`` alone, rod moving sinusoidally,
    against the bare step (see :func:`paired_ratio`)."""
    from hybridsusp_mj.hydraulics import HydraulicCylinder, HydraulicParams

    p = HydraulicParams()
    cyl = HydraulicCylinder.equilibrium(0.043, p.p_c0 * p.A, p)
    cyl.u = 0.5
    h = 5e-4
    q = 0.043 + 1e-3 * np.sin(np.arange(n_steps) * 0.01)
    qd = np.gradient(q, h)
    qs, qds = q.tolist(), qd.tolist()

    def once() -> float:
        t0 = time.perf_counter()
        for i in range(n_steps):
            cyl.prepare(0.0, h, qs[i], qds[i])
            cyl.commit(0.0, h, qs[i], qds[i])
        return (time.perf_counter() - t0) / n_steps * 1e6

    return paired_ratio(once, bare, pairs)


_START = r"""
import json, time
t0 = time.perf_counter()
from hybridsusp_mj.scenario import Scenario
t1 = time.perf_counter()
sim = Scenario(configuration="hybrid", road="iso:C:20:duration=100").make_simulator()
sim.run(0.01)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_run_s": t2 - t1,
                  "backend": "compiled" if not sim.python_parts() else "python parts"}))
"""


def start_times() -> dict:
    """Cold and warm start: two fresh processes on one empty numba cache (``NUMBA_CACHE_DIR`` in a
    temporary folder), the first compiling the kernels, the second loading them. Each: wall time
    from launch to the end of a first 10 ms hybrid run (``wall_s``), of which the import of the
    package and the first simulator built and run."""
    out: dict = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for name in ("cold", "warm"):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", _START], env=env, capture_output=True,
                                  text=True, timeout=600)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                out[name] = {"wall_s": None, "error": proc.stderr.strip().splitlines()[-1:]}
                continue
            out[name] = {"wall_s": wall, **json.loads(proc.stdout.strip().splitlines()[-1])}
    return out


_RENDER = r"""
import json, os, sys, tempfile, time
from pathlib import Path
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco
from hybridsusp_mj.render import VideoSettings, render_video
from hybridsusp_mj.scenario import Scenario
n = int(sys.argv[1])
scenario = Scenario(scene="hybrid", configuration="hybrid", road="bump:height=0.05,length=0.5,speed=5")
sim = scenario.make_simulator()
with mujoco.Renderer(sim.model, 480, 640) as r:
    for _ in range(3):
        r.update_scene(sim.data, camera="corner"); r.render()
    t0 = time.perf_counter()
    for _ in range(n):
        r.update_scene(sim.data, camera="corner"); r.render()
    out = {"fps": n / (time.perf_counter() - t0)}
with tempfile.TemporaryDirectory() as tmp:
    for panel in (False, True):
        stamps = []
        settings = VideoSettings(panel=panel)
        render_video(scenario.make_simulator(), (n + 5) * settings.frame_interval, Path(tmp) / "v.mp4", settings,
                     on_frame=lambda i: stamps.append(time.perf_counter()))
        out["video_panel_fps" if panel else "video_fps"] = (len(stamps) - 5) / (stamps[-1] - stamps[4])
print(json.dumps(out))
"""


def render_fps(frames: int = 30) -> dict:
    """Offscreen frames per second at 640x480 (EGL; reports the error where there is no GL), one
    child process: the renderer alone (``fps``), a video as ``render`` writes it (simulation,
    rendering and encoding: ``video_fps``) and that video with the live panel
    (``video_panel_fps``), the hybrid rig over a bump, after five frames of warm-up."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    try:
        out = subprocess.run([sys.executable, "-c", _RENDER, str(frames)], env=env, capture_output=True,
                             text=True, timeout=600)
        if out.returncode == 0:
            return {**json.loads(out.stdout.strip().splitlines()[-1]), "backend": env["MUJOCO_GL"]}
        return {"fps": None, "backend": env["MUJOCO_GL"], "error": out.stderr.strip().splitlines()[-1:]}
    except Exception as exc:  # noqa: BLE001
        return {"fps": None, "backend": env["MUJOCO_GL"], "error": str(exc)}


SWEEP_RUN_S = 10.0
"""Simulated seconds per sweep run: long enough (about 0.15 s of wall time compiled) that
building the simulator (about 40 ms) and the pool's dispatch are a small part of each run."""


def _sweep_case(k_comp: float, duration: float = SWEEP_RUN_S) -> float:
    sim = Scenario(configuration="hybrid", road="iso:C:20:duration=100",
                   controller_params={"k_comp": k_comp}).make_simulator()
    rec = sim.run(duration)
    return float(np.std(rec["body_acc"]))


def _sweep_warm(_: int) -> int:
    """Import everything and build and run one short simulation in a worker; its pid."""
    _sweep_case(0.5, 0.2)
    return os.getpid()


def _warm_pool(pool: ProcessPoolExecutor, workers: int) -> None:
    """Until every worker has run :func:`_sweep_warm` (each warm-up takes long enough that the
    idle workers pick up the others)."""
    seen: set[int] = set()
    for _ in range(10):
        seen.update(pool.map(_sweep_warm, range(workers)))
        if len(seen) >= workers:
            return


_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def sweep_scaling(n_runs: int, duration: float = SWEEP_RUN_S, blas_threads: int | None = 1) -> dict:
    """Runs per second of a parameter sweep of ``duration`` s runs with 1 worker and with all
    cores, ``executor.map(..., chunksize=...)``, each worker with ``blas_threads`` OpenBLAS/OpenMP
    threads (spawned workers, the thread variables set before numpy loads).

    ``raw``: timed from creating the pool, cold workers included (what a user's sweep sees);
    warmed: every worker has imported the package and built a simulator before the clock
    starts. What limits it on the reference machine (2 cores, 1 thread each): OpenBLAS. A
    single run left with OpenBLAS's default thread pool keeps both cores busy (0.13 s wall for
    0.24 s CPU per 2 s run), so a 1-worker baseline already uses the whole machine and more
    workers only oversubscribe it (measured x1.34 warmed, x1.06 with fork; the former figure,
    1 s runs without warm-up, x1.24 to x1.43). With one BLAS thread per worker (the default
    here) the baseline is one core: 8 runs of 2 s, warmed 3.5 -> 6.1 runs/s (x1.75), raw
    2.8 -> 4.0 (x1.44); the rest of the gap to x2 is the main process, the OS and the shared
    caches on the same 2 cores. Pool start-up (spawn, ``import mujoco``/scipy, the first rig:
    about 1 s per worker) is what separates the raw figure from the warmed one. The throughput
    on all cores is the same either way (about 6 runs/s).
    """
    from functools import partial

    values = [float(v) for v in np.linspace(0.0, 1.0, n_runs)]
    cores = os.cpu_count() or 1
    case = partial(_sweep_case, duration=duration)
    out: dict = {"cores": cores, "runs": n_runs, "run_s": duration, "blas_threads": blas_threads}
    saved = {k: os.environ.get(k) for k in _BLAS_VARS}
    if blas_threads is not None:
        os.environ.update({k: str(blas_threads) for k in _BLAS_VARS})
    context = multiprocessing.get_context("spawn")
    try:
        for workers in sorted({1, cores}):
            chunksize = max(1, n_runs // (4 * workers))
            t0 = time.perf_counter()
            with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                list(pool.map(case, values, chunksize=chunksize))
            out[f"runs_per_s_{workers}_raw"] = n_runs / (time.perf_counter() - t0)
            with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                _warm_pool(pool, workers)
                t0 = time.perf_counter()
                list(pool.map(case, values, chunksize=chunksize))
                out[f"runs_per_s_{workers}"] = n_runs / (time.perf_counter() - t0)
            out[f"chunksize_{workers}"] = chunksize
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    out["speedup_raw"] = out[f"runs_per_s_{cores}_raw"] / out["runs_per_s_1_raw"]
    out["speedup"] = out[f"runs_per_s_{cores}"] / out["runs_per_s_1"]
    return out


def length_scaling(durations: list[float]) -> dict:
    """Wall time per simulated second for growing run lengths, and the peak traced memory of
    the same runs streamed to a sink (both flat for a linear, constant-memory simulator)."""
    from hybridsusp_mj.simulator import NpyChunkSink

    rows = []
    for duration in durations:
        scenario = Scenario(configuration="hybrid", road="iso:C:20:duration=100")
        scenario.make_simulator().run(0.01)  # kernels loaded
        sim = scenario.make_simulator()
        t0 = time.perf_counter()
        sim.run(duration)
        wall = time.perf_counter() - t0
        sim = scenario.make_simulator()
        with tempfile.TemporaryDirectory() as folder:
            tracemalloc.start()
            sim.run(duration, sink=NpyChunkSink(folder, chunk_rows=1000))
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
        rows.append({"duration_s": duration, "wall_s": wall, "wall_per_sim_s": wall / duration,
                     "peak_traced_MiB_streamed": peak / 2**20})
    return {"runs": rows}


PUBLISHED_SEARCHES = 9
"""Controllers the published study (README, ``docs/fronts.json``) searches: the four
configurations' defaults and the five LQ controllers, beside passive's one evaluation."""
PUBLISHED_BUDGET = 48
"""Candidates per controller of the published study."""


def front_rate(candidates: int) -> dict:
    """Candidates per second of a ``hybridsusp front`` search on this machine, and the wall time
    of the whole published study (:data:`PUBLISHED_SEARCHES` at :data:`PUBLISHED_BUDGET`)
    estimated from it.

    Hybrid with the hydraulic actuator (the costliest configuration), the default samples and
    sample duration, one worker per core, a SQLite study in a temporary folder; the clock runs
    over one batch of ``candidates`` after passive's reference has warmed the pool. The estimate
    counts passive's evaluation and its held-out re-run, the searches and, as an assumption, a
    held-out re-run of one population's worth of front points per search; every configuration
    is counted at the hybrid's cost, so the estimate errs long.
    """
    from hybridsusp_mj.analysis import front
    from hybridsusp_mj.analysis.executors import make_executor

    with tempfile.TemporaryDirectory() as folder, make_executor("processes") as executor:
        storage = front.open_storage(f"sqlite:///{folder}/bench.db")
        passive, hybrid = front.front_settings("passive"), front.front_settings("hybrid")
        reference_study = front.open_study(storage, passive)
        front.search(reference_study, passive, 1, executor, None)
        reference = reference_study.trials[0].user_attrs["metrics"]
        study = front.open_study(storage, hybrid)
        t0 = time.perf_counter()
        front.search(study, hybrid, candidates, executor, reference)
        wall = time.perf_counter() - t0
    rate = candidates / wall
    evaluations = 2 + PUBLISHED_SEARCHES * (PUBLISHED_BUDGET + front.POPULATION)
    return {"candidates": candidates, "samples": hybrid.samples, "sample_s": hybrid.duration,
            "workers": os.cpu_count(), "wall_s": wall, "candidates_per_s": rate,
            "study_searches": PUBLISHED_SEARCHES, "study_budget": PUBLISHED_BUDGET,
            "study_evaluations": evaluations,
            "study_estimate_s": evaluations / rate}


SOAK_ROAD_PERIOD_S = 600.0


def soak(hours: float) -> dict:
    """ISO class E, hybrid controller, hydraulic actuator, ``hours`` long, streamed to a
    temporary folder; then every streamed sample checked finite."""
    from hybridsusp_mj.simulator import NpyChunkSink

    duration = hours * 3600.0
    # class E at 20 m/s; the generated profile repeats every SOAK_ROAD_PERIOD_S (a longer one
    # only costs memory for the road's spline, fixed before the run starts)
    road = f"iso:E:20:duration={min(duration, SOAK_ROAD_PERIOD_S):g}"
    sim = Scenario(configuration="hybrid", road=road).make_simulator()
    with tempfile.TemporaryDirectory() as folder:
        sink = NpyChunkSink(folder, chunk_rows=60_000)
        tracemalloc.start()
        t0 = time.perf_counter()
        sim.run(duration, sink=sink)
        wall = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        non_finite = 0
        for path in sink.files():
            with np.load(path) as z:
                non_finite += sum(int(np.count_nonzero(~np.isfinite(z[k]))) for k in z.files)
    return {"hours": hours, "wall_s": wall, "rtf": duration / wall, "rows": sink.rows,
            "warnings": int(sum(w.number for w in sim.data.warning)), "non_finite_samples": non_finite,
            "peak_traced_MiB": peak / 2**20, "backend": _python_parts(sim)}


def run_benchmark(quick: bool = True, soak_hours: float = 0.0, render: bool = True) -> dict:
    """All figures of the module docstring; ``quick`` keeps it to about two minutes."""
    duration = 2.0 if quick else 10.0
    pairs = 5 if quick else 9
    result: dict = {"quick": quick, "mujoco": mujoco.__version__, "cores": os.cpu_count(), "pairs": pairs}
    bare = BareStep(duration)
    bare_samples: list[float] = []
    runs = {}
    for configuration in ("passive", "semi_active", "slow_active", "hybrid", "fully_active"):
        for mode in ("hydraulic", "servo"):
            if mode == "servo" and configuration not in ("slow_active", "hybrid"):
                continue
            r = run_cost(configuration, mode, duration, bare, pairs)
            bare_samples += r.pop("bare_samples_us")
            runs[f"{configuration}/{mode}"] = r
    r = run_cost("hybrid", "hydraulic", duration, bare, pairs, plugin=True)
    bare_samples += r.pop("bare_samples_us")
    runs["hybrid/hydraulic/Python plug-in"] = r
    result["runs"] = runs
    hyd = hydraulic_element_us(bare, pairs, 10_000 if quick else 50_000)
    bare_samples += hyd.pop("bare_samples_us")
    result["hydraulic_element"] = hyd
    result["bare_step_us"] = float(np.median(bare_samples))
    result["start"] = start_times()
    result["render"] = render_fps(20 if quick else 100) if render else {"fps": None, "skipped": True}
    result["sweep"] = sweep_scaling(4 * (os.cpu_count() or 1) if quick else 16 * (os.cpu_count() or 1),
                                    duration=SWEEP_RUN_S if quick else 4 * SWEEP_RUN_S)
    result["length_scaling"] = length_scaling([2.0, 4.0, 8.0] if quick else [10.0, 20.0, 40.0])
    result["front"] = front_rate(2 if quick else 8)
    result["env"] = env_rate(2000 if quick else 20_000)
    result["identification"] = identification_time(20.0 if quick else 60.0)
    if soak_hours > 0:
        result["soak"] = soak(soak_hours)
    return result


def format_table(r: dict) -> str:
    lines = [f"mujoco {r['mujoco']}, {r['cores']} cores{' (quick)' if r['quick'] else ''}; "
             f"x bare: median of {r['pairs']} back-to-back pairs (min-max)",
             f"bare mj_step (rollout)          {r['bare_step_us']:8.2f} us (median of all pairs)",
             f"{'run (configuration/actuator)':38s} {'us/step':>9s} {'x bare':>7s} "
             f"{'min-max':>11s} {'RTF':>7s}"]
    for name, v in r["runs"].items():
        lines.append(f"{name:38s} {v['step_us']:9.1f} {v['ratio_to_bare']:7.2f} "
                     f"{v['ratio_min']:5.2f}-{v['ratio_max']:<5.2f} {v['rtf']:7.1f}")
    hyd = r["hydraulic_element"]
    lines.append(f"hydraulic element prepare+commit {hyd['step_us']:7.2f} us "
                 f"({hyd['ratio_to_bare']:.2f} x bare, {hyd['ratio_min']:.2f}-{hyd['ratio_max']:.2f})")
    for name, k in r["start"].items():
        what = "empty numba cache: kernels compile" if name == "cold" else "second process: cache loads"
        lines.append(f"{name} start ({what}) "
                     + (f"{k['wall_s']:.1f} s to a first run: import {k['import_s']:.1f} s, "
                        f"first simulator and run {k['first_run_s']:.1f} s ({k['backend']})"
                        if k["wall_s"] is not None else f"failed: {k['error']}"))
    rend = r["render"]
    lines.append(f"render 640x480 ({rend.get('backend')})      "
                 + (f"{rend['fps']:.1f} fps renderer alone, video {rend['video_fps']:.1f} fps, with live panel "
                    f"{rend['video_panel_fps']:.1f} fps ({rend['video_panel_fps'] / rend['video_fps']:.2f} x video)"
                    if rend.get("fps") else f"n/a {rend.get('error', '')}"))
    s = r["sweep"]
    all_cores = s["runs_per_s_" + str(s["cores"])]
    raw_all = s["runs_per_s_" + str(s["cores"]) + "_raw"]
    lines.append(f"sweep ({s['runs']} runs of {s['run_s']:g} s), warmed: {s['runs_per_s_1']:.2f} runs/s at 1 worker, "
                 f"{all_cores:.2f} at {s['cores']} (x{s['speedup']:.2f}); raw (pool start-up included): "
                 f"{s['runs_per_s_1_raw']:.2f}, {raw_all:.2f} (x{s['speedup_raw']:.2f})")
    for row in r["length_scaling"]["runs"]:
        lines.append(f"length {row['duration_s']:6.1f} s: {row['wall_per_sim_s'] * 1e3:7.1f} ms wall per sim s, "
                     f"peak traced {row['peak_traced_MiB_streamed']:.2f} MiB (streamed)")
    f = r["front"]
    lines.append(f"front search (hybrid, {f['samples']} samples of {f['sample_s']:g} s, {f['workers']} workers): "
                 f"{f['candidates_per_s']:.3f} candidates/s; published study ({f['study_searches']} controllers "
                 f"at budget {f['study_budget']}, "
                 f"{f['study_evaluations']} evaluations): about {f['study_estimate_s'] / 60:.1f} min "
                 "(goal: under 20 min on 2 cores)")
    e = r["env"]
    lines.append(f"gymnasium env ({e['configuration']}, 1 kHz control): {e['steps_per_s']:.0f} steps/s wall, "
                 f"{e['steps_per_cpu_s']:.0f} per CPU second of one core (goal: 10000); per period (CPU) "
                 f"{e['env_step_us_cpu']:.0f} us = loop {e['compiled_tick_us_cpu']:.0f} + tick to Python "
                 f"{e['python_tick_us_cpu'] - e['compiled_tick_us_cpu']:.0f} + env "
                 f"{e['env_step_us_cpu'] - e['python_tick_us_cpu']:.0f}")
    k = r["identification"]
    lines.append(f"identify {k['record_s']:g} s records (1 kHz): actuator {k['actuator_s']:.1f} s "
                 f"({k['actuator_evaluations']} model evaluations), damper {k['damper_s']:.1f} s "
                 f"({k['damper_evaluations']}); goal for 60 s: under 2 min on 2 cores")
    if "soak" in r:
        k = r["soak"]
        lines.append(f"soak {k['hours']} h ({k['backend']}): wall {k['wall_s']:.0f} s, RTF {k['rtf']:.1f}, "
                     f"{k['rows']} rows, warnings {k['warnings']}, non-finite samples {k['non_finite_samples']}, "
                     f"peak traced {k['peak_traced_MiB']:.2f} MiB")
    return "\n".join(lines)


MAX_SOAK_HOURS = 24.0
"""Longest soak ``--soak-hours`` runs."""


def _hours(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= MAX_SOAK_HOURS:
        raise argparse.ArgumentTypeError(f"{text!r} must lie in 0..{MAX_SOAK_HOURS:g} hours")
    return value


def main(argv: list[str] | None = None) -> int:
    from hybridsusp_mj.cli_arguments import TIMEOUT_HELP, OneLineParser, positive_float

    parser = OneLineParser(prog="hybridsusp bench", description=__doc__.replace("``", ""),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--full", action="store_true",
                        help="longer runs (10 s instead of 2 s) and 9 pairs instead of 5")
    parser.add_argument("--soak-hours", type=_hours, default=0.0, metavar="H",
                        help=f"also run an ISO E soak this long (0..{MAX_SOAK_HOURS:g} hours)")
    parser.add_argument("--no-render", action="store_true", help="skip the render measurement")
    parser.add_argument("--quiet", action="store_true",
                        help="as for every command (the bench prints no progress: only its table or JSON)")
    parser.add_argument("--controller-timeout", type=positive_float, metavar="SECONDS", help=TIMEOUT_HELP)
    args = parser.parse_args(argv)
    if args.controller_timeout is not None:
        from hybridsusp_mj.controller_guard import TIMEOUT_VARIABLE

        os.environ[TIMEOUT_VARIABLE] = repr(args.controller_timeout)
    r = run_benchmark(quick=not args.full, soak_hours=args.soak_hours, render=not args.no_render)
    print(json.dumps(r, indent=1) if args.json else format_table(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
