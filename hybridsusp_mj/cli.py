"""The ``hybridsusp`` command line.

Every user mistake (unknown scene, bad road spec, bad number) ends in one line on stderr and exit
code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import signal
import subprocess
import sys
import threading
from dataclasses import asdict

from hybridsusp_mj.atomic_files import write_text_atomic
from hybridsusp_mj.cli_arguments import EXIT_USAGE, command_of
from hybridsusp_mj.cli_arguments import parser as _parser
from hybridsusp_mj.cli_errors import error_line, held_warnings, quiet_mujoco_log
from hybridsusp_mj.cli_inputs import check_output_file, parse_setting, read_front
from hybridsusp_mj.controller_guard import TIMEOUT_VARIABLE, Interrupted, Terminated
from hybridsusp_mj.identification.command import identify_command
from hybridsusp_mj.safe_read import read_text
from hybridsusp_mj.terminal import demo_table, headline_metrics, progress_counter, progress_fraction, significant

__all__ = ["main"]



def _cmd_kinematics(args: argparse.Namespace) -> int:
    from hybridsusp_mj.kinematics import corner_kinematics
    from hybridsusp_mj.rig import build_rig

    kin = corner_kinematics(build_rig(), n=args.points)
    if args.plot:
        from hybridsusp_mj.plots import plot_kinematics

        plot_kinematics(kin, args.plot)
        print(f"kinematics plot written to {args.plot}", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        json.dump(kin.to_dict(), sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(f"{'travel mm':>10} {'ratio':>7} {'wheel rate N/mm':>16} {'strut mm':>9} {'camber deg':>11}")
    for s, i, k, length, c in zip(
        kin.wheel_travel_m, kin.transmission_ratio, kin.wheel_rate_N_per_m, kin.strut_length_m, kin.camber_deg
    ):
        print(f"{s * 1e3:10.1f} {i:7.4f} {k / 1e3:16.2f} {length * 1e3:9.1f} {c:11.3f}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from hybridsusp_mj.scenario import Scenario, metrics_discard_used, run_scenario

    rig = dict(parse_setting(item) for item in args.set)
    options = dict(
        scene=args.scene,
        road=args.road,
        duration=args.duration,
        controller=args.controller,
        configuration=args.configuration,
        actuator_mode=args.actuator_mode,
    )
    if args.scenario:
        scenario = Scenario.from_toml(args.scenario, **options)
    else:
        scenario = Scenario.from_dict({k: v for k, v in options.items() if v is not None})
    if rig:
        scenario = Scenario.from_dict({**asdict(scenario), "rig": {**scenario.rig, **rig}})
    scenario.check_discard()
    video = None
    if args.video:
        from hybridsusp_mj.render import VideoSettings

        video = VideoSettings(camera=args.camera, panel=args.panel, quality=args.quality)
    result = run_scenario(scenario, out_root=args.out, progress=progress_fraction(scenario.scene, args.quiet),
                          video=video)
    if args.json:
        json.dump(result.metrics, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        discarded = metrics_discard_used(scenario.metrics_discard(), result.recording.time)
        print(f"{scenario.scene}: road {scenario.road}, {significant(result.metrics['duration'])} s analysed "
              f"(after {significant(discarded)} s of start-up)")
        print(headline_metrics(result.metrics))
        print(f"results written to {result.folder}" + (" (with video.mp4)" if video is not None else ""))
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from hybridsusp_mj.render import RenderError, VideoSettings, render_video
    from hybridsusp_mj.scenario import Scenario, scenario_title

    if args.out.suffix.lower() != ".mp4":
        raise ValueError(f"--out {args.out} must end in .mp4")
    scenario = Scenario(scene=args.scene, road=args.road, duration=args.duration, configuration=args.configuration)
    sim = scenario.make_simulator()
    settings = VideoSettings(
        camera=args.camera, width=args.width, height=args.height, fps=args.fps, speed=args.speed,
        panel=args.panel, quality=args.quality, title=scenario_title(scenario, sim),
    )
    shown = progress_counter("render", settings.frame_count(args.duration), "frame", args.quiet)
    try:
        frames = render_video(sim, args.duration, args.out, settings, on_frame=shown)
    except RenderError as exc:
        if os.environ.get("MUJOCO_GL", "egl") == "egl" and not os.environ.get("HYBRIDSUSP_GL_RETRY"):
            print(f"hybridsusp: {exc}; retrying with OSMesa", file=sys.stderr)
            return _retry_with_osmesa(sys.argv[1:])
        raise RenderError(f"{exc}. Install EGL (libegl1) or OSMesa (libosmesa6) for offscreen rendering") from exc
    print(f"wrote {frames} frames to {args.out}")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from hybridsusp_mj.scenario import Scenario
    from hybridsusp_mj.viewer import ViewerOptions, view

    scenario = Scenario(scene=args.scene, road=args.road, controller=args.controller,
                        configuration=args.configuration)
    sim = scenario.make_simulator()
    options = ViewerOptions(speed=args.speed, camera=args.camera, duration=args.duration)
    report = view(sim, options, on_event=lambda text: print(f"viewer {text}", flush=True))
    print(f"{report.simulated:.3f} s simulated in {report.wall:.3f} s wall-clock at {args.speed:g}x; "
          f"{report.late_chunks} of {report.chunks} frames behind real time "
          f"(max {report.max_lag * 1e3:.0f} ms, {report.time_lost:.3f} s lost)")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from hybridsusp_mj.plots import plot_time_histories
    from hybridsusp_mj.scenario import Scenario, run_scenario

    results = {}
    for scene in ("hybrid", "passive"):
        scenario = Scenario(scene=scene, road=args.road, duration=args.duration)
        results[scene] = run_scenario(scenario, out_root=args.out, progress=progress_fraction(scene, args.quiet))
    compare = args.out / f"demo-{results['hybrid'].folder.name.split('-', 1)[1]}.png"
    plot_time_histories({k: r.recording for k, r in results.items()}, compare,
                        title=f"scenes hybrid (hybrid configuration, its default controller) and passive; "
                              f"road {args.road}, {args.duration:g} s")
    if args.json:
        json.dump({k: r.metrics for k, r in results.items()}, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(f"road {args.road}, {args.duration:g} s simulated")
    print(demo_table(results["hybrid"].metrics, results["passive"].metrics))
    for scene, result in results.items():
        print(f"{scene} results: {result.folder}")
    print(f"comparison plot: {compare}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    folder = args.out / args.model
    folder.mkdir(parents=True, exist_ok=True)

    def say(stage: str) -> None:
        if not args.quiet:
            print(f"validate {args.model}: {stage}", file=sys.stderr, flush=True)

    if args.model == "actuator":
        from hybridsusp_mj.analysis.validate_actuator import run_actuator_validation
        from hybridsusp_mj.rig import build_rig

        result = run_actuator_validation(folder, quick=args.quick, progress=say)
        result["equilibrium_pressure_bar"] = build_rig().static.cylinder_pressure / 1e5
        lines = ["static flow gain extending/retracting (V/(m/s)): " + ", ".join(
            f"{significant(g['pos'])}/{significant(g['neg'])} {law}"
            for law, g in result["static_gains_V_per_mps"].items())]
        lines += [f"closed loop at the {name.removesuffix('Hz')} Hz setting: -3 dB "
                  + (f"at {significant(d['f_3db_hz'])} Hz" if d["f_3db_hz"] else f"above {max(d['freq_hz']):g} Hz")
                  + f" (report eq. 14: {significant(d['eq14_f_3db_hz'])} Hz)"
                  for name, d in result["closed_loop"].items()]
        fit = result["eq14_fit"]
        lines.append(f"eq. 14 against the nonlinear loop: NRMS {_percent(fit['nrms_x_r_linear_compensation'])} "
                     f"(linear compensation), {_percent(fit['nrms_x_r_orifice_compensation'])} (orifice)")
        lines += [f"coupled MuJoCo element vs stiff reference, step "
                  f"{h.removeprefix('h_').replace('ms', ' ms')}: NRMS x_r "
                  f"{_percent(d['nrms_x_r'])}, p_c {_percent(d['nrms_p_c'])}"
                  for h, d in result["coupled_vs_reference"].items()]
    else:
        from hybridsusp_mj.analysis.validate_damper import run_damper_validation

        say("maps, step responses, inverse round trip and passivity")
        result = run_damper_validation(folder)
        force, times = result["force_at_0p5_mps_N"], result["time_constants_s"]
        lines = [f"force at 0.5 m/s: rebound {significant(force['rebound_hard_0A'])} N at 0 A, "
                 f"{significant(force['rebound_soft_1p6A'])} N at 1.6 A; compression "
                 f"{significant(force['compression_hard_0A'])} N, {significant(force['compression_soft_1p6A'])} N",
                 f"time constants: T_el {significant(times['T_el_measured'] * 1e3)} ms (given "
                 f"{significant(times['T_el_given'] * 1e3)}), T_mech {significant(times['T_mech_measured'] * 1e3)} "
                 f"ms (given {significant(times['T_mech_given'] * 1e3)})",
                 "passivity violations: " + ", ".join(f"{k} {v}" for k, v in result["passivity_violations"].items()
                                                      if k != "points_per_map")
                 + f" of {result['passivity_violations']['points_per_map']} points",
                 f"tabulated vs parametric: max {significant(result['tabulated_vs_parametric']['max_abs_N'])} N"]
    write_text_atomic(folder / "validation.json", json.dumps(result, indent=1))
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print("\n".join(lines))
        print(f"{args.model} validation: plots and every number (validation.json) in {folder}")
    return 0


def _percent(fraction: float) -> str:
    return f"{significant(100 * fraction)} %"


def _cmd_compare(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis.compare import (
        DEFAULT_ROADS,
        FREQUENCY_ROAD,
        check_params,
        comparison_table,
        params_of,
        run_comparison,
        write_comparison,
    )

    params = None
    if args.params:
        try:
            params = json.loads(read_text(args.params, "--params"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"--params {args.params}: {exc}") from None
        params = params_of(params)
        check_params(params, f"--params {args.params}")
    from hybridsusp_mj.analysis.executors import executor_scope

    with executor_scope(args.executor) as executor:
        if not args.no_frequency and not args.quiet:
            print(f"compare: each configuration also runs 20 s on {FREQUENCY_ROAD} for the frequency "
                  "responses (--no-frequency skips it)", file=sys.stderr)
        with _partial_on_interrupt(args.out / "comparison.partial.json"):
            result = run_comparison(
                roads=args.roads or DEFAULT_ROADS, duration=args.duration, params=params,
                actuator_mode=args.actuator_mode, executor=executor,
                frequency_road=None if args.no_frequency else FREQUENCY_ROAD,
                progress=progress_fraction("compare", args.quiet),
            )
    write_comparison(result, args.out)
    if args.json:
        json.dump({k: v for k, v in result.items() if not k.startswith("_")}, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    else:
        print(comparison_table(result))
        print(f"plots and comparison.json in {args.out}")
    return 0


@contextlib.contextmanager
def _partial_on_interrupt(path):
    """On Ctrl-C or SIGTERM inside the block: what the analysis finished (its exception's
    ``partial``) written to ``path``, marked partial, and the path noted on the exception."""
    try:
        yield
    except (KeyboardInterrupt, Terminated) as exc:
        partial = getattr(exc, "partial", None)
        if partial is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(path, json.dumps(partial, indent=1, default=float))
            exc.partial_path = path
        raise


def _cmd_tune(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis.executors import executor_scope
    from hybridsusp_mj.analysis.tuning import tune

    partial = args.out / f"{args.configuration}.partial.json"
    with executor_scope(args.executor) as executor, _partial_on_interrupt(partial):
        result = tune(
            args.configuration, road=args.road, duration=args.duration, budget=args.budget,
            seed=args.seed, actuator_mode=args.actuator_mode, executor=executor,
            controller=args.controller, progress=progress_fraction("tune", args.quiet),
        )
    from hybridsusp_mj.suspension import CONFIGURATIONS

    controller = args.controller or CONFIGURATIONS[args.configuration]
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.configuration}.json"
    # compare --params reads the configuration's entry as it is; "_tune" is the whole search.
    write_text_atomic(path, json.dumps({args.configuration: {"controller": controller, **result.params},
                                       "_tune": result.to_dict()}, indent=1, default=float))
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    else:
        m, passive = result.metrics or {}, result.passive_metrics
        load, limit = m.get("wheel_load_ratio_rms", float("nan")), passive["wheel_load_ratio_rms"]
        stops = m.get("stop_share", 0.0)
        verdict = "feasible" if result.feasible else "NOT feasible (no candidate met both constraints)"
        params = ", ".join(f"{k}={significant(v, 4) if isinstance(v, float) else v}" for k, v in result.params.items())
        print(f"{args.configuration} ({controller}): best {params}")
        print(f"{verdict}: wheel load RMS {100 * load:.2f} {'<=' if load <= limit else '>'} passive "
              f"{100 * limit:.2f} % static (margin {100 * (limit - load):+.2f} points), share of time at a stop "
              f"{stops:.2g} (must be 0)")
        print(f"W_k RMS {significant(m.get('body_acc_wk_rms'), 4)} m/s^2 vs passive "
              f"{significant(passive['body_acc_wk_rms'], 4)}")
    print(f"tuning result written to {path} (use it as: hybridsusp compare --params {path})",
          file=sys.stderr if args.json else sys.stdout)
    return 0


def _front_items(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """(configuration, controller) of each CONFIGURATION[:CONTROLLER] item."""
    items = [tuple(item.split(":", 1)) if ":" in item else (item, None) for item in args.configurations]
    if args.controller is not None:
        if len(items) != 1 or items[0][1] is not None:
            raise ValueError("--controller goes with one configuration; name several as CONFIGURATION:CONTROLLER")
        items = [(items[0][0], args.controller)]
    return items


def _cmd_front(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis import front
    from hybridsusp_mj.analysis.executors import executor_scope
    from hybridsusp_mj.analysis.front_output import front_table, write_front

    roads = args.roads or ["iso:C:20"]
    if args.publish is not None and (len(roads) > 1 or args.publish.suffix != ".json"):
        raise ValueError(f"--publish {args.publish}: one road's front, to a .json file")
    ranges = dict(args.ranges)
    options = dict(samples=args.samples or front.DEFAULT_SAMPLES, duration=args.duration or front.DEFAULT_DURATION)
    plans = [[front.front_settings(c, k, road, ranges=ranges, **options) for c, k in _front_items(args)]
             for road in roads]
    unknown = sorted(set(ranges) - {name for plan in plans for s in plan for name in s.space})
    if unknown:
        raise ValueError(f"--range {', '.join(unknown)}: no searched parameter of that name")
    args.out.mkdir(parents=True, exist_ok=True)
    storage_url = args.storage or f"sqlite:///{(args.out / 'front.db').resolve()}"
    results = []
    with front.storage_lock(storage_url), executor_scope(args.executor) as executor, \
            _partial_on_interrupt(args.out / "front.partial.json"):
        storage = front.open_storage(storage_url)
        try:
            for road, plan in zip(roads, plans):
                result = front.run_fronts(plan, storage, executor, budget=args.budget or front.DEFAULT_BUDGET,
                                          seed=args.seed, progress=lambda label, total: progress_counter(
                                              label, total, "candidate", args.quiet))
                folder = args.out if len(roads) == 1 else args.out / road.replace(":", "-").replace(",", "-")
                results.append((result, write_front(result, folder)))
        except (KeyboardInterrupt, Terminated) as exc:
            exc.partial = {"front": "partial", "note": "every finished evaluation is in the storage; the same "
                           "command resumes", "storage": "--storage" if args.storage else storage_url,
                           "fronts written": [str(paths["json"]) for _, paths in results]}
            raise
    if args.publish is not None:
        write_front(results[0][0], args.publish.parent, args.publish.stem)
    if args.json:
        json.dump([r for r, _ in results] if len(results) > 1 else results[0][0], sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        for result, paths in results:
            print(front_table(result))
            print(f"front written to {paths['json']}, {paths['csv'].name}, {paths['png'].name}"
                  + (f" and {args.publish}" if args.publish else ""))
    return 0


def _cmd_statics(args: argparse.Namespace) -> int:
    from hybridsusp_mj.model_statics import stale_statics, write_statics
    from hybridsusp_mj.resources import model_path
    from hybridsusp_mj.rig import build_rig

    path = model_path("hybrid_corner.xml")
    static = build_rig().static
    written = write_statics(path) if args.write else []
    stale = [] if args.write else stale_statics(path)
    if args.json:
        json.dump({**asdict(static), "model_file": str(path), "written": written, "stale": stale},
                  sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(f"spring force     {static.spring_force:9.1f} N")
    print(f"wheel load       {static.tire_force:9.1f} N")
    print(f"cylinder         {static.cylinder_pressure / 1e5:9.2f} bar")
    print(f"strut support    {static.strut_support:9.1f} N")
    if args.write:
        print(f"{path}: {f'static values updated: {len(written)}' if written else 'already up to date'}")
    elif stale:
        print(f"{path}: static values that differ: {len(stale)}; run 'hybridsusp statics --write'")
        print("\n".join(f"  {line}" for line in stale))
    else:
        print(f"{path}: up to date")
    return 0


def _cmd_bounds(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis.answer import answer_table, plot_answer
    from hybridsusp_mj.analysis.bounds import bounds_table, linear_bounds
    from hybridsusp_mj.analysis.bounds_plot import plot_bounds
    from hybridsusp_mj.linear.plants import parse_iso_road

    parse_iso_road(args.road)  # bad input fails before any computation
    if args.plot:
        check_output_file("--plot", args.plot, ".png")
    front = read_front(args.fronts, args.road) if args.fronts else None
    show = not args.quiet and sys.stderr.isatty()
    say = (lambda stage: print(f"bounds: {stage}", file=sys.stderr)) if show else None
    result = linear_bounds(args.road, progress=say)
    if args.plot:
        if front is not None:
            plot_answer(front, result, args.plot)
        else:
            plot_bounds(result, args.plot)
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(bounds_table(result))
        if front is not None:
            print(f"\nthe rig ({args.fronts}), best held-out point at passive's wheel load and travel:")
            print(answer_table(front, result))
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from hybridsusp_mj.report_html import write_report

    path = write_report(args.dir, args.out, video_limit=round(args.video_limit * 2**20))
    print(f"report written to {path}")
    return 0


def _cmd_scenes(args: argparse.Namespace) -> int:
    from hybridsusp_mj.resources import list_scenes, scene_texts
    from hybridsusp_mj.suspension import CONFIGURATIONS

    print(f"{'scene':<13} {'configuration':<13} {'default controller':<19} what it shows")
    for scene in list_scenes():
        texts = scene_texts(scene)
        configuration = texts.get("configuration", "passive")
        print(f"{scene:<13} {configuration:<13} {CONFIGURATIONS[configuration]:<19} {texts.get('description', '')}")
    return 0


def _cmd_roads(args: argparse.Namespace) -> int:
    from hybridsusp_mj.roads import road_spec_help

    print(road_spec_help())
    return 0


COMMANDS = {
    "kinematics": _cmd_kinematics,
    "run": _cmd_run,
    "render": _cmd_render,
    "view": _cmd_view,
    "scenes": _cmd_scenes,
    "roads": _cmd_roads,
    "statics": _cmd_statics,
    "demo": _cmd_demo,
    "validate": _cmd_validate,
    "compare": _cmd_compare,
    "tune": _cmd_tune,
    "bounds": _cmd_bounds,
    "report": _cmd_report,
    "front": _cmd_front,
    "export-fmu": lambda args: __import__("hybridsusp_mj.fmi.export", fromlist=["_"]).cli_export_fmu(args),
    "identify": identify_command,
}


class _StderrNotes(logging.Handler):
    """The package's log notes (compiling kernels on first use) as ``hybridsusp: ...`` lines on
    the current stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        print(f"hybridsusp: {record.getMessage()}", file=sys.stderr)


_NOTES = _StderrNotes()


def _terminated(signum, frame) -> None:
    raise Terminated()


def _interrupted(signum, frame) -> None:
    raise Interrupted()  # a real Ctrl-C, told from a KeyboardInterrupt a controller raises


def _mujoco_import_error() -> str | None:
    """MuJoCo loads its OpenGL backend (MUJOCO_GL) at import; say why that failed, if it did."""
    try:
        import mujoco  # noqa: F401
    except Exception as exc:  # the GL libraries fail with several exception types
        return f"{type(exc).__name__}: {exc}"
    return None


def _retry_with_osmesa(argv: list[str]) -> int:
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa", HYBRIDSUSP_GL_RETRY="1")
    return subprocess.call([sys.executable, "-m", "hybridsusp_mj.cli", *argv], env=env)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hybridsusp`` console script."""
    argv = sys.argv[1:] if argv is None else argv
    chosen = "MUJOCO_GL" in os.environ
    if command_of(argv) == "view":
        os.environ["MUJOCO_GL"] = "glfw"  # the viewer's window and context come from GLFW
    os.environ.setdefault("MUJOCO_GL", "egl")
    problem = _mujoco_import_error()
    if problem is not None:
        backend = os.environ["MUJOCO_GL"]
        if backend == "egl" and not chosen and not os.environ.get("HYBRIDSUSP_GL_RETRY"):
            print(f"hybridsusp: EGL unavailable ({problem}); retrying with OSMesa", file=sys.stderr)
            return _retry_with_osmesa(argv)
        print(
            f"hybridsusp: error: MuJoCo could not load its OpenGL backend MUJOCO_GL={backend} "
            f"({' '.join(problem.split())}); install EGL (libegl1) or OSMesa (libosmesa6), "
            "or set MUJOCO_GL=egl",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if command_of(argv) == "bench":
        # The benchmark has its own argument parser (hybridsusp bench --help); options before it are its own too.
        from hybridsusp_mj.analysis.bench import main as bench_main

        return bench_main([a for a in argv if a != "bench"])
    args = _parser().parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = ((signal.signal(signal.SIGTERM, _terminated), signal.signal(signal.SIGINT, _interrupted))
                if main_thread else None)
    timeout = os.environ.get(TIMEOUT_VARIABLE)
    if args.controller_timeout is not None:  # pool workers inherit it
        os.environ[TIMEOUT_VARIABLE] = repr(args.controller_timeout)
    try:
        notes = logging.getLogger("hybridsusp_mj")
        if not args.quiet and _NOTES not in notes.handlers:  # the library's notes on stderr
            notes.addHandler(_NOTES)
        elif args.quiet and not notes.handlers:  # not even through logging's last resort (forked workers inherit it)
            notes.addHandler(logging.NullHandler())
        with quiet_mujoco_log(), held_warnings():
            return COMMANDS[args.command](args)
    except (KeyboardInterrupt, Terminated) as exc:
        cause = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else "terminated (SIGTERM)"
        path = getattr(exc, "partial_path", None)
        kept = f"what finished is in {path} (marked partial)" if path else "nothing written for the unfinished part"
        print(f"hybridsusp: error: {cause}; {kept}", file=sys.stderr)
        return 130 if isinstance(exc, KeyboardInterrupt) else 128 + signal.SIGTERM
    except BrokenPipeError:
        # The reader went away (`hybridsusp kinematics | head`): stop quietly.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, KeyError, OSError, RuntimeError) as exc:
        # User mistakes, missing files, diverging simulations, controllers' errors, rendering: one line each.
        if args.debug:
            raise
        print(error_line(exc), file=sys.stderr)
        return EXIT_USAGE
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a defect or a plug-in's exit: still one line
        if args.debug:
            raise
        one_line = " ".join(str(exc).split())
        print(f"hybridsusp: error: unexpected {type(exc).__name__}: {one_line} (--debug shows where)", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous[0])
            signal.signal(signal.SIGINT, previous[1])
        if timeout is None:
            os.environ.pop(TIMEOUT_VARIABLE, None)
        else:
            os.environ[TIMEOUT_VARIABLE] = timeout


if __name__ == "__main__":
    sys.exit(main())
