"""The ``hybridsusp`` command line.

Every user mistake (unknown scene, bad road spec, bad number) ends in one line on stderr and exit
code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
from dataclasses import asdict
from pathlib import Path

from hybridsusp_mj.cli_arguments import (
    EXIT_USAGE,
    MAX_POINTS,
    OneLineParser,
    positive_float,
    positive_int,
    travel_points,
)

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    # --debug and --quiet are accepted before and after the command; after it they only switch on.
    common = OneLineParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks on errors")
    common.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bar")
    parser = OneLineParser(
        prog="hybridsusp",
        description=(
            "Simulate the hybrid suspension quarter-car test rig (MuJoCo): a continuously "
            "variable damper and a slow hydraulic actuator in series with the spring."
        ),
        epilog="Start with 'hybridsusp demo'. Each command has its own --help.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("kinematics", parents=[common], help="transmission ratio, wheel rate, camber over wheel travel")
    p.add_argument("--json", action="store_true", help="print the curves as JSON to stdout")
    p.add_argument("--points", type=travel_points, default=33, help=f"number of travel points (33; 2..{MAX_POINTS})")
    p.add_argument("--plot", type=Path, help="also write a PNG plot of the curves here")

    p = sub.add_parser("run", parents=[common], help="run a scene and write its result folder")
    p.add_argument("scene", help="scene name (see 'hybridsusp scenes') or an MJCF file")
    p.add_argument("--road", help="road spec, e.g. iso:C:20, step:0.05 (see 'hybridsusp roads'; "
                                  "default iso:C:20)")
    p.add_argument("--duration", type=positive_float, help="simulated seconds (default: the road's)")
    p.add_argument("--scenario", type=Path, help="TOML file with Scenario fields; options override it")
    p.add_argument("--controller", help="controller name or path/to/file.py:Class")
    p.add_argument("--configuration", help="override the scene's configuration (passive, hybrid, ...)")
    p.add_argument("--actuator-mode", choices=("hydraulic", "servo"), help="series actuator model")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a rig parameter, e.g. --set spring_rate=90000 (repeatable)")
    p.add_argument("--out", type=Path, default=Path("results"), help="parent folder of results")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON to stdout")
    p.add_argument("--video", action="store_true", help="also render video.mp4 into the result folder")
    p.add_argument("--camera", default="corner", help="video camera (corner, wheel, strut, wide)")
    p.add_argument("--panel", action="store_true", help="video with live plots next to the 3-D view")

    p = sub.add_parser("render", parents=[common], help="render a scene offscreen to an MP4 video")
    p.add_argument("scene", help="scene name or MJCF file")
    p.add_argument("--out", type=Path, required=True, help="video file (.mp4)")
    p.add_argument("--road", default="bump:height=0.05,length=0.5,speed=5", help="road spec")
    p.add_argument("--duration", type=positive_float, default=2.0, help="simulated seconds (2)")
    p.add_argument("--camera", default="corner", help="camera name (corner, wheel, strut, wide)")
    p.add_argument("--fps", type=positive_float, default=30.0, help="frames per second (30)")
    p.add_argument("--speed", type=positive_float, default=1.0, help="playback speed, <1 = slow motion")
    p.add_argument("--width", type=positive_int, default=640)
    p.add_argument("--height", type=positive_int, default=480)
    p.add_argument("--panel", action="store_true",
                   help="add live plots (body acc, tire force, actuator stroke) to the right")
    p.add_argument("--configuration", help="override the scene's configuration")

    p = sub.add_parser("demo", parents=[common], help="the main job: hybrid suspension next to passive on an ISO road")
    p.add_argument("--road", default="iso:C:20", help="road spec (iso:C:20: class C at 20 m/s)")
    p.add_argument("--duration", type=positive_float, default=15.0, help="simulated seconds (15)")
    p.add_argument("--out", type=Path, default=Path("results"), help="parent folder of results")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON to stdout")

    p = sub.add_parser("validate", parents=[common], help="validate the actuator or damper models, write plots")
    p.add_argument("model", choices=("actuator", "damper"), help="which model to validate")
    p.add_argument("--out", type=Path, default=Path("results/validation"), help="plot folder")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON to stdout")
    p.add_argument("--quick", action="store_true", help="shorter runs (actuator only)")

    p = sub.add_parser("compare", parents=[common], help="every configuration on the same roads: table, JSON, plots")
    p.add_argument("--road", action="append", dest="roads", metavar="SPEC",
                   help="road spec (repeatable; default iso:C:20, iso:D:20 and a bump)")
    p.add_argument("--duration", type=positive_float, default=8.0, help="simulated seconds per run (8)")
    p.add_argument("--params", type=Path, help='JSON {configuration: {"controller": name (optional), parameter: value}}')
    p.add_argument("--actuator-mode", choices=("hydraulic", "servo"), default="hydraulic")
    p.add_argument("--executor", metavar="SPEC", default=None,
                   help="where runs go: processes (default, one per core), processes:N, threads:N, "
                        "serial, dask (a local Dask cluster), dask:ADDRESS (needs hybridsusp-mj[cluster])")
    p.add_argument("--out", type=Path, default=Path("results/compare"), help="output folder")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON to stdout")

    p = sub.add_parser("tune", parents=[common], help="seeded search of a configuration's controller parameters")
    p.add_argument("configuration", help="semi_active, slow_active, hybrid or fully_active")
    p.add_argument("--road", default="iso:C:20", help="road spec (iso:C:20)")
    p.add_argument("--duration", type=positive_float, default=8.0, help="simulated seconds per run (8)")
    p.add_argument("--budget", type=positive_int, default=12, help="controller evaluations (12)")
    p.add_argument("--controller", help="tune this controller instead of the configuration's default")
    p.add_argument("--seed", type=int, default=0, help="random seed (0)")
    p.add_argument("--executor", metavar="SPEC", default=None,
                   help="where runs go: processes (default, one per core), processes:N, threads:N, "
                        "serial, dask (a local Dask cluster), dask:ADDRESS (needs hybridsusp-mj[cluster])")
    p.add_argument("--actuator-mode", choices=("hydraulic", "servo"), default="hydraulic")
    p.add_argument("--json", action="store_true", help="print the result as JSON to stdout")

    p = sub.add_parser("bounds", parents=[common], help="linear optimal bounds: covariance fronts of every concept")
    p.add_argument("--road", default="iso:C:20", help="ISO 8608 road spec (iso:C:20: class C at 20 m/s)")
    p.add_argument("--json", action="store_true", help="print the fronts as JSON to stdout")
    p.add_argument("--plot", type=Path, help="also write a PNG of the fronts here")

    sub.add_parser("bench", parents=[common], help="speed figures measured side by side in one run (own --help)")

    p = sub.add_parser("statics", parents=[common],
                       help="the rig's static operating point and the model file that holds it")
    p.add_argument("--write", action="store_true",
                   help="write it into models/hybrid_corner.xml (spring preload, ram plate, keyframe 'static')")
    p.add_argument("--json", action="store_true", help="print it as JSON to stdout")

    sub.add_parser("scenes", parents=[common], help="list the runnable scenes")
    sub.add_parser("roads", parents=[common], help="list the road kinds and their spec grammar")
    return parser


def _cmd_kinematics(args: argparse.Namespace) -> int:
    from hybridsusp_mj.kinematics import corner_kinematics
    from hybridsusp_mj.rig import build_rig

    kin = corner_kinematics(build_rig(), n=args.points)
    if args.plot:
        from hybridsusp_mj.plots import plot_kinematics

        plot_kinematics(kin, args.plot)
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
    from hybridsusp_mj.scenario import Scenario, run_scenario

    rig = dict(_parse_setting(item) for item in args.set)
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

        video = VideoSettings(camera=args.camera, panel=args.panel)
    result = run_scenario(scenario, out_root=args.out, progress=_progress_bar(args, scenario.scene), video=video)
    if args.json:
        json.dump(result.metrics, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(f"results written to {result.folder}")
    return 0


def _progress_bar(args: argparse.Namespace, label: str):
    """A progress bar on stderr when it is a terminal and --quiet is not given, else None."""
    if args.quiet or not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        filled = int(30 * fraction)
        end = "\n" if fraction >= 1.0 else ""
        sys.stderr.write(f"\r{label:<12} [{'#' * filled}{'.' * (30 - filled)}] {100 * fraction:5.1f} %{end}")
        sys.stderr.flush()

    return show


def _parse_setting(item: str) -> tuple[str, float | None]:
    name, sep, text = item.partition("=")
    if not sep or not name:
        raise ValueError(f"--set {item!r}: expected NAME=VALUE, e.g. spring_rate=90000")
    if text.lower() == "none":
        return name, None
    try:
        return name, float(text)
    except ValueError:
        raise ValueError(f"--set {item!r}: {text!r} is not a number") from None


def _cmd_render(args: argparse.Namespace) -> int:
    from hybridsusp_mj.render import RenderError, VideoSettings, render_video
    from hybridsusp_mj.scenario import Scenario

    settings = VideoSettings(
        camera=args.camera, width=args.width, height=args.height, fps=args.fps, speed=args.speed,
        panel=args.panel,
    )
    if args.out.suffix.lower() != ".mp4":
        raise ValueError(f"--out {args.out} must end in .mp4")
    sim = Scenario(
        scene=args.scene, road=args.road, duration=args.duration, configuration=args.configuration
    ).make_simulator()
    try:
        frames = render_video(sim, args.duration, args.out, settings)
    except RenderError as exc:
        if os.environ.get("MUJOCO_GL", "egl") == "egl" and not os.environ.get("HYBRIDSUSP_GL_RETRY"):
            print(f"hybridsusp: {exc}; retrying with OSMesa", file=sys.stderr)
            return _retry_with_osmesa(sys.argv[1:])
        raise RenderError(f"{exc}. Install EGL (libegl1) or OSMesa (libosmesa6) for offscreen rendering") from exc
    print(f"wrote {frames} frames to {args.out}")
    return 0


DEMO_METRICS = (
    ("body_acc_rms", "body acc RMS", "m/s^2", 1.0),
    ("body_acc_wk_rms", "body acc W_k RMS", "m/s^2", 1.0),
    ("wheel_load_ratio_rms", "dyn. wheel load RMS", "% static", 100.0),
    ("deflection_rms", "wheel travel RMS", "mm", 1e3),
    ("actuator_stroke_used", "actuator stroke used", "mm", 1e3),
    ("hydraulic_mean_power", "hydraulic supply power", "W", 1.0),
)


def _cmd_demo(args: argparse.Namespace) -> int:
    from hybridsusp_mj.plots import plot_time_histories
    from hybridsusp_mj.scenario import Scenario, run_scenario

    results = {}
    for scene in ("hybrid", "passive"):
        scenario = Scenario(scene=scene, road=args.road, duration=args.duration)
        results[scene] = run_scenario(scenario, out_root=args.out, progress=_progress_bar(args, scene))
    compare = args.out / f"demo-{results['hybrid'].folder.name.split('-', 1)[1]}.png"
    plot_time_histories({k: r.recording for k, r in results.items()}, compare)
    if args.json:
        json.dump({k: r.metrics for k, r in results.items()}, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(f"road {args.road}, {args.duration:g} s simulated")
    print(f"{'metric':<24} {'unit':<9} {'hybrid':>10} {'passive':>10}")
    for key, label, unit, scale in DEMO_METRICS:
        row = [results[s].metrics.get(key) for s in ("hybrid", "passive")]
        cells = [f"{v * scale:10.3g}" if v is not None else f"{'-':>10}" for v in row]
        print(f"{label:<24} {unit:<9} {cells[0]} {cells[1]}")
    for scene, result in results.items():
        print(f"{scene} results: {result.folder}")
    print(f"comparison plot: {compare}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    folder = args.out / args.model
    folder.mkdir(parents=True, exist_ok=True)
    if args.model == "actuator":
        from hybridsusp_mj.analysis.validate_actuator import run_actuator_validation
        from hybridsusp_mj.rig import build_rig

        result = run_actuator_validation(folder, quick=args.quick)
        result["equilibrium_pressure_bar"] = build_rig().static.cylinder_pressure / 1e5
    else:
        from hybridsusp_mj.analysis.validate_damper import run_damper_validation

        result = run_damper_validation(folder)
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(f"{args.model} validation plots in {folder}; use --json for the numbers")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis.compare import (
        DEFAULT_ROADS,
        check_params,
        comparison_table,
        run_comparison,
        write_comparison,
    )

    params = None
    if args.params:
        try:
            params = json.loads(args.params.read_text(encoding="utf-8-sig"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"--params {args.params}: {exc}") from None
        check_params(params, f"--params {args.params}")
    from hybridsusp_mj.analysis.executors import executor_scope

    with executor_scope(args.executor) as executor:
        result = run_comparison(
            roads=args.roads or DEFAULT_ROADS, duration=args.duration, params=params,
            actuator_mode=args.actuator_mode, executor=executor,
        )
    write_comparison(result, args.out)
    if args.json:
        json.dump({k: v for k, v in result.items() if not k.startswith("_")}, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    else:
        print(comparison_table(result))
        print(f"plots and comparison.json in {args.out}")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis.executors import executor_scope
    from hybridsusp_mj.analysis.tuning import tune

    with executor_scope(args.executor) as executor:
        result = tune(
            args.configuration, road=args.road, duration=args.duration, budget=args.budget,
            seed=args.seed, actuator_mode=args.actuator_mode, executor=executor,
            controller=args.controller,
        )
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    else:
        state = "feasible" if result.feasible else "NOT feasible (no candidate met the constraints)"
        print(f"{args.configuration}: best {result.params} ({state})")
        print(f"W_k RMS {result.metrics.get('body_acc_wk_rms', float('nan')):.3f} m/s^2 vs passive "
              f"{result.passive_metrics['body_acc_wk_rms']:.3f}; wheel load RMS "
              f"{result.metrics.get('wheel_load_ratio_rms', float('nan')):.3f} vs passive "
              f"{result.passive_metrics['wheel_load_ratio_rms']:.3f}")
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
def _cmd_bounds(args: argparse.Namespace) -> int:
    from hybridsusp_mj.analysis.bounds import bounds_table, linear_bounds
    from hybridsusp_mj.analysis.bounds_plot import plot_bounds
    from hybridsusp_mj.analysis.linear_models import parse_iso_road

    parse_iso_road(args.road)  # bad input fails before any computation
    if args.plot and args.plot.suffix.lower() != ".png":
        raise ValueError(f"--plot {args.plot} must end in .png")
    show = not args.quiet and sys.stderr.isatty()
    result = linear_bounds(args.road, progress=(lambda stage: print(f"bounds: {stage}", file=sys.stderr)) if show else None)
    if args.plot:
        plot_bounds(result, args.plot)
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(bounds_table(result))
    return 0


def _cmd_scenes(args: argparse.Namespace) -> int:
    from hybridsusp_mj.resources import list_scenes

    print("\n".join(list_scenes()))
    return 0


def _cmd_roads(args: argparse.Namespace) -> int:
    from hybridsusp_mj.roads import road_spec_help

    print(road_spec_help())
    return 0


COMMANDS = {
    "kinematics": _cmd_kinematics,
    "run": _cmd_run,
    "render": _cmd_render,
    "scenes": _cmd_scenes,
    "roads": _cmd_roads,
    "statics": _cmd_statics,
    "demo": _cmd_demo,
    "validate": _cmd_validate,
    "compare": _cmd_compare,
    "tune": _cmd_tune,
    "bounds": _cmd_bounds,
}


class Terminated(BaseException):
    """SIGTERM arrived: raised in the main thread so that pools and result folders are closed."""


def _terminated(signum, frame) -> None:
    raise Terminated()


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


SIMULATING = ("run", "demo", "render", "validate", "compare", "tune")
"""Commands that step the simulator (and so compile the run loop on first use)."""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hybridsusp`` console script."""
    chosen = "MUJOCO_GL" in os.environ
    os.environ.setdefault("MUJOCO_GL", "egl")
    argv = sys.argv[1:] if argv is None else argv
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
    if argv[:1] == ["bench"]:
        # The benchmark has its own argument parser (hybridsusp bench --help).
        from hybridsusp_mj.analysis.bench import main as bench_main

        return bench_main(argv[1:])
    args = _parser().parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    try:
        if args.command in SIMULATING and not args.quiet:
            from hybridsusp_mj.compiled import kernels_cached

            if not kernels_cached():
                print("hybridsusp: compiling kernels, first run only (about a minute)", file=sys.stderr)
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("hybridsusp: error: interrupted (Ctrl-C); nothing written for the unfinished part", file=sys.stderr)
        return 130
    except Terminated:
        print("hybridsusp: error: terminated (SIGTERM); nothing written for the unfinished part", file=sys.stderr)
        return 128 + signal.SIGTERM
    except BrokenPipeError:
        # The reader went away (`hybridsusp kinematics | head`): stop quietly.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, KeyError, OSError, RuntimeError) as exc:
        # User mistakes, missing files, diverging simulations, controllers' errors, rendering: one line each.
        if args.debug:
            raise
        from hybridsusp_mj.simulator import SimulationDiverged

        kind = "simulation diverged" if isinstance(exc, SimulationDiverged) else "error"
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        one_line = " ".join(str(message).split())  # MuJoCo's XML errors span several lines
        print(f"hybridsusp: {kind}: {one_line}", file=sys.stderr)
        return EXIT_USAGE
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a defect or a plug-in's exit: still one line
        if args.debug:
            raise
        one_line = " ".join(str(exc).split())
        print(f"hybridsusp: error: unexpected {type(exc).__name__}: {one_line} (--debug shows where)", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
