"""The ``hybridsusp`` command line's arguments: every command, option and its help text, and
their types; every mistake in the arguments is one line ``hybridsusp: error: ...`` and exit 2."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

__all__ = ["EXIT_USAGE", "MAX_POINTS", "TIMEOUT_HELP", "command_of", "OneLineParser", "parser", "non_negative_int",
           "parameter_range", "positive_float", "positive_int", "travel_points"]

EXIT_USAGE = 2


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def parameter_range(text: str) -> tuple[str, tuple[float, float]]:
    """``NAME=LOW:HIGH``: a parameter's searched box (checked finite and not empty)."""
    name, sep, box = text.partition("=")
    low, colon, high = box.partition(":")
    if not (sep and colon and name.strip()):
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=LOW:HIGH")
    try:
        bounds = (float(low), float(high))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: LOW and HIGH must be numbers") from None
    if not all(math.isfinite(b) for b in bounds):
        raise argparse.ArgumentTypeError(f"{text!r}: the range is not finite")
    if not bounds[0] < bounds[1]:
        raise argparse.ArgumentTypeError(f"{text!r}: the range is empty (LOW must be < HIGH)")
    return name.strip(), bounds


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``hybridsusp: error: ...``, and exit 2."""

    def error(self, message: str):
        where = "" if self.prog == "hybridsusp" else f"{self.prog}: "
        sys.stderr.write(f"hybridsusp: error: {where}{' '.join(message.split())} (see {self.prog} --help)\n")
        sys.exit(EXIT_USAGE)

    def parse_args(self, args=None, namespace=None):
        """As argparse's, but an unknown option is reported by the command it was given to."""
        namespace, extra = self.parse_known_args(args, namespace)
        if extra:
            commands = self._subparsers._group_actions[0].choices if self._subparsers is not None else {}
            command = commands.get(getattr(namespace, "command", None), self)
            command.error(f"unrecognized arguments: {' '.join(extra)}")
        return namespace


TIMEOUT_HELP = ("wall-clock seconds a Python controller's import, reset or update call may take before the run "
                "ends with an error (default 10)")

def command_of(argv: list[str]) -> str | None:
    """The command word of ``argv``: its first argument that is neither an option nor an option's value."""
    skip = False
    for arg in argv:
        if skip:
            skip = False
        elif arg == "--controller-timeout":
            skip = True
        elif not arg.startswith("-"):
            return arg
    return None


MAX_POINTS = 10_001
"""Most travel points ``kinematics --points`` computes (each is a MuJoCo solve)."""


def travel_points(text: str) -> int:
    value = positive_int(text)
    if not 2 <= value <= MAX_POINTS:
        raise argparse.ArgumentTypeError(f"{text!r} must lie in 2..{MAX_POINTS}")
    return value


def fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a fraction in [0, 1)")
    return value


def _identify_parser(sub, common: argparse.ArgumentParser) -> None:
    """``identify actuator|damper DATA`` and ``identify excite actuator|damper``."""
    p = sub.add_parser("identify", parents=[common],
                       help="fit the actuator's or the damper's parameters to a measured record "
                            "(docs/identification.md)")
    models = p.add_subparsers(dest="model", required=True, metavar="WHAT")
    for model, free in (("actuator", "K_v T_v d_v beta d_r F_c0"), ("damper", "every curve parameter and both lags")):
        q = models.add_parser(model, parents=[common], help=f"identify the {model} from a record CSV")
        q.add_argument("data", type=Path, metavar="DATA", help="record CSV with named columns in SI units "
                                                               "(docs/identification.md)")
        q.add_argument("--params", type=Path, metavar="TOML",
                       help="start values: a scenario TOML's [rig.hydraulics] / [rig.damper] tables (and [bench] "
                            "for the actuator's load); default the report's values")
        q.add_argument("--free", nargs="+", metavar="NAME", help=f"parameters to fit (default: {free})")
        q.add_argument("--holdout", type=fraction, default=0.25, metavar="FRACTION",
                       help="share of the record's end kept out of the fit and validated on (0.25)")
        if model == "actuator":
            q.add_argument("--segment", type=positive_float, default=0.5, metavar="S",
                           help="length of the simulated segments (0.5 s), each started from the measurement")
        q.add_argument("--out", type=Path, default=Path(f"results/identify-{model}"),
                       help="folder of parameters.toml, identification.json and the figures")
        q.add_argument("--json", action="store_true", help="print identification.json to stdout")
    q = models.add_parser("excite", parents=[common], help="write an excitation signal CSV to run on the rig")
    q.add_argument("signal", choices=("actuator", "damper"), help="what it excites")
    q.add_argument("--duration", type=positive_float, default=60.0, help="seconds (60)")
    q.add_argument("--seed", type=non_negative_int, default=0, help="random seed of phases and levels (0)")
    q.add_argument("--out", type=Path, required=True, help="the CSV to write")


def parser() -> argparse.ArgumentParser:
    """The parser of every command but ``bench`` (which has its own)."""
    # --debug and --quiet are accepted before and after the command; after it they only switch on.
    common = OneLineParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks on errors")
    common.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bar")
    common.add_argument("--controller-timeout", type=positive_float, default=argparse.SUPPRESS, metavar="SECONDS",
                        help=TIMEOUT_HELP)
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
    parser.add_argument("--controller-timeout", type=positive_float, metavar="SECONDS", help=TIMEOUT_HELP)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help: str, **options) -> argparse.ArgumentParser:
        """A command whose --help opens with its one-line help as a sentence."""
        return sub.add_parser(name, parents=[common], help=help,
                              description=options.pop("description", help[0].upper() + help[1:] + "."), **options)


    p = command("kinematics", help="transmission ratio, wheel rate, camber over wheel travel")
    p.add_argument("--json", action="store_true", help="print the curves as JSON to stdout")
    p.add_argument("--points", type=travel_points, default=33, help=f"number of travel points (33; 2..{MAX_POINTS})")
    p.add_argument("--plot", type=Path, help="also write a PNG plot of the curves here")

    p = command("run", help="run a scene and write its result folder")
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
    p.add_argument("--quality", choices=("fast", "high"), default="fast",
                   help="video quality: fast (about 30 frames/s on a CPU) or high (large shadow map, 8x "
                        "anti-aliasing; several times slower)")

    p = command("render", help="render a scene offscreen to an MP4 video")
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
    p.add_argument("--quality", choices=("fast", "high"), default="fast",
                   help="fast (about 30 frames/s on a CPU) or high (large shadow map, 8x anti-aliasing; "
                        "several times slower)")
    p.add_argument("--configuration", help="override the scene's configuration")

    p = command("view",
                       help="interactive viewer of the full simulation in real time (needs a display)")
    p.add_argument("scene", help="scene name or MJCF file")
    p.add_argument("--road", default="iso:C:20", help="road spec (iso:C:20)")
    p.add_argument("--controller", help="controller name or path/to/file.py:Class")
    p.add_argument("--configuration", help="override the scene's configuration")
    p.add_argument("--speed", type=positive_float, default=1.0,
                   help="simulated seconds per wall-clock second (1; 0.25 = slow motion)")
    p.add_argument("--camera", default="corner", help="first camera (corner, wheel, strut, wide)")
    p.add_argument("--duration", type=positive_float,
                   help="close the viewer after this many simulated seconds (default: when the window is closed)")

    p = command("demo", help="the main job: hybrid suspension next to passive on an ISO road")
    p.add_argument("--road", default="iso:C:20", help="road spec (iso:C:20: class C at 20 m/s)")
    p.add_argument("--duration", type=positive_float, default=15.0, help="simulated seconds (15)")
    p.add_argument("--out", type=Path, default=Path("results"), help="parent folder of results")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON to stdout")

    p = command("validate", help="validate the actuator or damper models, write plots")
    p.add_argument("model", choices=("actuator", "damper"), help="which model to validate")
    p.add_argument("--out", type=Path, default=Path("results/validation"), help="plot folder")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON to stdout")
    p.add_argument("--quick", action="store_true", help="shorter runs (actuator only)")

    p = command("compare", help="every configuration on the same roads: table, JSON, plots")
    p.add_argument("--road", action="append", dest="roads", metavar="SPEC",
                   help="road spec (repeatable; default iso:C:20, iso:D:20 and "
                        "bump:height=0.05,length=0.5,speed=10,start=2). Each configuration also runs 20 s "
                        "on the broadband road noise:rms=0.002,fmax=25 for the frequency responses, unless "
                        "--no-frequency")
    p.add_argument("--no-frequency", action="store_true",
                   help="skip the broadband run and the frequency-response plot")
    p.add_argument("--duration", type=positive_float, default=8.0, help="simulated seconds per run (8)")
    p.add_argument("--params", type=Path,
                   help='JSON {configuration: {"controller": name (optional), parameter: value}}')
    p.add_argument("--actuator-mode", choices=("hydraulic", "servo"), default="hydraulic")
    p.add_argument("--executor", metavar="SPEC", default=None,
                   help="where runs go: processes (default, one per core), processes:N, threads:N, "
                        "serial, dask (a local Dask cluster), dask:ADDRESS (needs hybridsusp-mj[cluster])")
    p.add_argument("--out", type=Path, default=Path("results/compare"), help="output folder")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON to stdout")

    p = command("tune", help="seeded search of a configuration's controller parameters")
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
    p.add_argument("--out", type=Path, default=Path("results/tune"),
                   help="folder of CONFIGURATION.json, the result (feeds compare --params as it is)")
    p.add_argument("--json", action="store_true", help="print the result as JSON to stdout")

    p = command("front",
                       help="Pareto fronts of a_w against wheel load: NSGA-II over controllers' parameters")
    p.add_argument("configurations", nargs="+", metavar="CONFIGURATION",
                   help="semi_active, slow_active, hybrid, fully_active (or passive); CONFIGURATION:CONTROLLER "
                        "searches another controller; several give one front each, in one front.json; passive, "
                        "the reference, is always in it")
    p.add_argument("--controller", help="search this controller (with one configuration)")
    p.add_argument("--budget", type=positive_int, help="candidates per configuration (64: four generations of 16)")
    p.add_argument("--road", action="append", dest="roads", metavar="SPEC",
                   help="random road (iso or noise) whose seed s gives the search samples s..s+K-1 and the "
                        "held-out ones s+1000.. (default iso:C:20; repeatable: one front.json per road)")
    p.add_argument("--samples", type=positive_int, help="road samples per candidate, K (8)")
    p.add_argument("--duration", type=positive_float, help="simulated seconds per sample (20)")
    p.add_argument("--range", action="append", default=[], dest="ranges", type=parameter_range,
                   metavar="NAME=LOW:HIGH", help="search this box for a parameter (repeatable)")
    p.add_argument("--executor", metavar="SPEC", default=None,
                   help="where runs go: processes (default, one per core), processes:N, threads:N, "
                        "serial, dask (a local Dask cluster), dask:ADDRESS (needs hybridsusp-mj[cluster])")
    p.add_argument("--storage", metavar="URL",
                   help="Optuna storage of the studies, e.g. postgresql://host/db for workers on several "
                        "machines (default sqlite:///OUT/front.db); a rerun resumes them")
    p.add_argument("--out", type=Path, default=Path("results/front"),
                   help="folder of front.json, front.csv, front.png (one subfolder per road with several)")
    p.add_argument("--publish", type=Path, metavar="JSON",
                   help="also write the front.json here, its CSV and figure beside it (one road)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="sampler seed (0)")
    p.add_argument("--json", action="store_true", help="print front.json to stdout")

    p = command("bounds", help="linear optimal bounds: covariance fronts of every concept")
    p.add_argument("--road", default="iso:C:20", help="ISO 8608 road spec (iso:C:20: class C at 20 m/s)")
    p.add_argument("--json", action="store_true", help="print the fronts as JSON to stdout")
    p.add_argument("--plot", type=Path, help="also write a PNG of the fronts here")
    p.add_argument("--fronts", type=Path, metavar="FRONT_JSON",
                   help="a front.json of the same road (hybridsusp front): the table and the plot put the rig's "
                        "fronts beside the bounds, each relative to its own passive")

    p = command("report", help="one self-contained HTML page of a result, comparison, tune or front folder")
    p.add_argument("dir", type=Path, metavar="DIR",
                   help="a result folder (run, demo), a comparison (compare), tune (tune) or front (front) folder")
    p.add_argument("--out", type=Path, help="the page to write (default DIR/report.html)")
    p.add_argument("--video-limit", type=positive_float, default=16.0, metavar="MB",
                   help="embed videos up to this many MiB (16); a larger one is linked")

    command("bench", help="speed figures measured side by side in one run (own --help)")

    _identify_parser(sub, common)

    p = command("statics",
                       help="the rig's static operating point and the model file that holds it")
    p.add_argument("--write", action="store_true",
                   help="write it into models/hybrid_corner.xml (spring preload, ram plate, keyframe 'static')")
    p.add_argument("--json", action="store_true", help="print it as JSON to stdout")

    p = command("export-fmu",
                help="the rig as an FMI 3.0 co-simulation FMU (inputs: commands and road; outputs: the signals)")
    p.add_argument("scene", help="scene name (see 'hybridsusp scenes') or an MJCF file")
    p.add_argument("--out", type=Path, required=True, help="the FMU to write (.fmu)")
    p.add_argument("--configuration", help="override the scene's configuration (passive, hybrid, ...)")
    p.add_argument("--actuator-mode", choices=("hydraulic", "servo"), help="series actuator model")
    p.add_argument("--control-period", type=positive_float, default=0.001,
                   help="control period (s, 0.001); the FMU's communication step is a whole number of them")

    command("scenes",
                   help="list the runnable scenes: configuration, default controller, what each shows")
    command("roads", help="list the road kinds and their spec grammar")
    return parser
