"""Regenerate the documentation's figures and their manifest: `python docs/make_figures.py`.

    python docs/make_figures.py                 the cheap figures (seconds to a few minutes)
    python docs/make_figures.py --all           every figure, the expensive ones too
    python docs/make_figures.py NAME ...        the figures named (see --list)

Each figure is drawn from its data: numbers computed here from fixed seeds (cheap), or a published
JSON in docs/ that an expensive command wrote (the fronts, the comparison, the actuator
validation). `docs/figures.json` records per figure the command that makes it, the package
versions and the sha256 digest of its data, so tests/test_figures.py can tell when a figure no
longer shows what the code gives.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import sys
import tempfile
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from hybridsusp_mj.atomic_files import write_bytes_atomic, write_text_atomic  # noqa: E402

DOCS = Path(__file__).resolve().parent
MANIFEST = DOCS / "figures.json"
PACKAGES = ("hybridsusp-mj", "mujoco", "numpy", "scipy", "matplotlib", "numba", "control")
PUBLISHED_FRONTS = {"iso:C:20": "fronts.json", "iso:B:30": "fronts_iso_b30.json", "iso:D:20": "fronts_iso_d20.json"}


def quantised(value):
    """``value`` with every float array rounded to 4 significant digits of its largest magnitude,
    so that a digest survives the last-bit differences between numerical libraries."""
    if isinstance(value, dict):
        return {str(k): quantised(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) and not all(isinstance(v, (int, float)) for v in value):
        return [quantised(v) for v in value]
    if isinstance(value, str) or value is None or isinstance(value, bool):
        return value
    array = np.atleast_1d(np.asarray(value, dtype=float))
    finite = array[np.isfinite(array)]
    scale = float(np.max(np.abs(finite))) if finite.size else 0.0
    if scale == 0.0:
        return np.where(np.isfinite(array), 0, None).tolist()
    step = 10.0 ** (math.floor(math.log10(scale)) - 3)
    return np.where(np.isfinite(array), np.round(array / step), None).tolist() + [f"x{step:.0e}"]


def digest(data) -> str:
    """sha256 of ``data``: the bytes themselves, or the quantised numbers as canonical JSON."""
    raw = data if isinstance(data, bytes) else json.dumps(quantised(data), sort_keys=True).encode()
    return hashlib.sha256(raw).hexdigest()


@dataclass(frozen=True)
class Figure:
    outputs: tuple[str, ...]
    data: Callable[[], object]
    """The numbers the figure shows (cheap figures) or the bytes of its published JSON."""
    draw: Callable[[object, Path], None]
    cheap: bool
    source: str = ""
    """For a figure drawn from a published JSON: the command that wrote that JSON."""
    computes_data: bool = False
    """``draw`` runs the expensive computation and writes the JSON that ``data`` reads."""


def _copy(source: Path, target: Path) -> None:
    write_bytes_atomic(target, source.read_bytes())


def _model_files() -> bytes:
    from hybridsusp_mj.resources import model_path, scene_path

    paths = [scene_path("showroom"), scene_path("hybrid"), model_path("hybrid_corner.xml"), model_path("stage.xml")]
    return b"".join(Path(p).read_bytes() for p in paths)


def _draw_renders(_, out: Path) -> None:
    import mediapy
    import mujoco

    from hybridsusp_mj.render import VideoSettings, prepare_model
    from hybridsusp_mj.resources import scene_path
    from hybridsusp_mj.rig import build_rig

    rig = build_rig(xml=scene_path("showroom"))
    data = rig.make_data()
    prepare_model(rig.model, VideoSettings(width=480, height=360, quality="high"))  # anti-aliased stills
    with mujoco.Renderer(rig.model, 360, 480) as renderer:
        for camera in ("corner", "wide"):
            renderer.update_scene(data, camera=camera)
            mediapy.write_image(out / f"{camera}.png", renderer.render())


VIDEO_FRAME = dict(scene="hybrid", road="pothole:depth=0.05,width=0.5,speed=8", time=0.62)
"""The video still: the pothole's exit, when the wheel has just come back down."""


def _draw_video_frame(_, out: Path) -> None:
    import imageio_ffmpeg
    import mediapy

    from hybridsusp_mj.render import VideoSettings, render_video
    from hybridsusp_mj.scenario import Scenario, scenario_title

    scenario = Scenario(scene=VIDEO_FRAME["scene"], road=VIDEO_FRAME["road"], duration=VIDEO_FRAME["time"])
    sim = scenario.make_simulator()
    settings = VideoSettings(panel=True, speed=0.5, quality="high", title=scenario_title(scenario, sim))
    with tempfile.TemporaryDirectory() as tmp:
        video = Path(tmp) / "frame.mp4"
        render_video(sim, VIDEO_FRAME["time"], video, settings)
        reader = imageio_ffmpeg.read_frames(str(video))
        meta = next(reader)
        (last,) = deque(reader, maxlen=1)
    width, height = meta["size"]
    mediapy.write_image(out / "video_frame.png", np.frombuffer(last, np.uint8).reshape(height, width, 3))


def _kinematics_data():
    from hybridsusp_mj.kinematics import corner_kinematics
    from hybridsusp_mj.rig import build_rig

    kin = corner_kinematics(build_rig())
    return {"travel": kin.wheel_travel_m, "ratio": kin.transmission_ratio, "rate": kin.wheel_rate_N_per_m,
            "camber": kin.camber_deg, "strut": kin.strut_length_m}


def _draw_kinematics(_, out: Path) -> None:
    from hybridsusp_mj.kinematics import corner_kinematics
    from hybridsusp_mj.plots import plot_kinematics
    from hybridsusp_mj.rig import build_rig

    plot_kinematics(corner_kinematics(build_rig()), out / "kinematics.png")


PSD_ROAD = dict(road_class="C", speed=20.0, seed=1, duration=200.0)


def _psd_data():
    from hybridsusp_mj.roads import IsoRoad, road_psd
    from hybridsusp_mj.roads.iso8608 import ISO8608_BAND

    road = IsoRoad(**PSD_ROAD)
    fs = 8.0 * ISO8608_BAND[1] * road.speed
    nperseg = min(int(road.duration * fs), int(8 * fs / (ISO8608_BAND[0] * road.speed)))  # as plot_iso_road_psd
    f, p = road_psd(road, road.duration, fs, nperseg=nperseg)
    return {"f": f, "psd": p}


def _draw_psd(_, out: Path) -> None:
    from hybridsusp_mj.plots import plot_iso_road_psd
    from hybridsusp_mj.roads import IsoRoad

    ax = plot_iso_road_psd(IsoRoad(**PSD_ROAD))
    ax.set_ylim(1e-8, 1e-2)
    ax.set_xlim(5e-3, 5.0)
    ax.figure.savefig(out / "iso_road_psd.png", dpi=90, bbox_inches="tight")


DAMPER_FIGURES = ("damper_force_velocity.png", "damper_surface.png", "damper_step_response.png")


def _damper_data():
    from hybridsusp_mj.analysis.validate_damper import run_damper_validation

    with tempfile.TemporaryDirectory() as tmp:
        result = run_damper_validation(Path(tmp))
    return {k: v for k, v in result.items() if k != "figures"}


def _draw_damper(_, out: Path) -> None:
    from hybridsusp_mj.analysis.validate_damper import run_damper_validation

    with tempfile.TemporaryDirectory() as tmp:
        run_damper_validation(Path(tmp))
        for name in DAMPER_FIGURES:
            _copy(Path(tmp) / name, out / name)


IDENTIFICATION_FIGURES = {("actuator", "fit.png"): "identification_actuator_fit.png",
                          ("actuator", "confidence.png"): "identification_actuator_confidence.png",
                          ("damper", "fit.png"): "identification_damper_fit.png"}
"""``hybridsusp identify`` of the example records in tests/data: each folder's figure and its name here."""


def _identify(tmp: Path) -> dict:
    from hybridsusp_mj.cli import main

    results = {}
    for what in ("actuator", "damper"):
        record = DOCS.parent / "tests" / "data" / f"{what}_record.csv"
        if main(["identify", what, str(record), "--out", str(tmp / what), "--quiet"]) != 0:
            raise RuntimeError(f"hybridsusp identify {what} {record} failed")
        results[what] = json.loads((tmp / what / "identification.json").read_text())
    return results


def _identification_data():
    with tempfile.TemporaryDirectory() as tmp:
        results = _identify(Path(tmp))
    return {what: {name: [p["value"], p.get("standard_error")] for name, p in r["parameters"].items()}
            for what, r in results.items()}


def _draw_identification(_, out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        _identify(Path(tmp))
        for (what, name), target in IDENTIFICATION_FIGURES.items():
            _copy(Path(tmp) / what / name, out / target)


def _published(name: str) -> Callable[[], bytes]:
    return lambda: (DOCS / name).read_bytes()


def _draw_front(name: str, png: str) -> Callable[[object, Path], None]:
    def draw(data, out: Path) -> None:
        from hybridsusp_mj.analysis.front_output import plot_front

        plot_front(json.loads(data), out / png)

    return draw


def _draw_answer(road: str, png: str) -> Callable[[object, Path], None]:
    def draw(data, out: Path) -> None:
        from hybridsusp_mj.analysis.answer import plot_answer
        from hybridsusp_mj.analysis.bounds import linear_bounds

        plot_answer(json.loads(data), linear_bounds(road), out / png)

    return draw


def _draw_bounds(_, out: Path) -> None:
    from hybridsusp_mj.analysis.bounds import linear_bounds
    from hybridsusp_mj.analysis.bounds_plot import plot_bounds
    result = linear_bounds("iso:C:20")
    plot_bounds(result, out / "bounds_iso_c20.png")
    write_text_atomic(out / "bounds_iso_c20.json", json.dumps(result, indent=1) + "\n")


ACTUATOR_FIGURES = ("fig9_coupled_vs_reference.png", "bode_closed_loop.png", "fig12_eq14_vs_nonlinear.png")
COMPARE_FIGURES = ("frequency_response.png", "tradeoff.png")


def _draw_actuator(_, out: Path) -> None:
    from hybridsusp_mj.analysis.validate_actuator import run_actuator_validation

    with tempfile.TemporaryDirectory() as tmp:
        result = run_actuator_validation(Path(tmp))
        for name in ACTUATOR_FIGURES:
            _copy(Path(tmp) / name, out / name)
    write_text_atomic(out / "validation_actuator.json", json.dumps(result, indent=1, default=float) + "\n")


def _draw_compare(_, out: Path) -> None:
    from hybridsusp_mj.analysis.compare import run_comparison, write_comparison

    with tempfile.TemporaryDirectory() as tmp:
        paths = write_comparison(run_comparison(), Path(tmp))
        for name in COMPARE_FIGURES:
            _copy(Path(tmp) / name, out / name)
        _copy(paths["json"], out / "comparison.json")


def _front_command(road: str, name: str) -> str:
    if road == "iso:C:20":
        controllers = ("semi_active semi_active:semi-active-lq slow_active hybrid fully_active fully_active:active-lqr "
                       "slow_active:slow-active-lq hybrid:hybrid-lq hybrid:hybrid-adaptive --budget 48")
    else:
        controllers = "hybrid fully_active:active-lqr slow_active:slow-active-lq hybrid:hybrid-lq --budget 24"
    return f"hybridsusp front {controllers} --road {road} --publish docs/{name}"


FIGURES: dict[str, Figure] = {
    "renders": Figure(("corner.png", "wide.png"), _model_files, _draw_renders, cheap=True),
    "video_frame": Figure(("video_frame.png",), lambda: [_model_files().hex(), json.dumps(VIDEO_FRAME)],
                          _draw_video_frame, cheap=True),
    "kinematics": Figure(("kinematics.png",), _kinematics_data, _draw_kinematics, cheap=True),
    "iso_road_psd": Figure(("iso_road_psd.png",), _psd_data, _draw_psd, cheap=True),
    "damper": Figure(DAMPER_FIGURES, _damper_data, _draw_damper, cheap=True),
    "identification": Figure(tuple(IDENTIFICATION_FIGURES.values()), _identification_data, _draw_identification,
                             cheap=True),
    "actuator": Figure(ACTUATOR_FIGURES, _published("validation_actuator.json"), _draw_actuator, cheap=False,
                       source="hybridsusp validate actuator (docs/validation_actuator.json is its validation.json)",
                       computes_data=True),
    "bounds": Figure(("bounds_iso_c20.png",), _published("bounds_iso_c20.json"), _draw_bounds, cheap=False,
                     source="hybridsusp bounds --road iso:C:20 --json (docs/bounds_iso_c20.json)", computes_data=True),
    "compare": Figure(COMPARE_FIGURES, _published("comparison.json"), _draw_compare, cheap=False,
                      source="hybridsusp compare (docs/comparison.json is its comparison.json)", computes_data=True),
}
for _road, _name in PUBLISHED_FRONTS.items():
    _tag = "" if _road == "iso:C:20" else "_iso_" + _road.split(":", 1)[1].replace(":", "").lower()
    _suffix = "iso_" + _road.split(":", 1)[1].replace(":", "").lower()
    FIGURES[f"fronts{_tag}"] = Figure((f"fronts{_tag}.png",), _published(_name),
                                      _draw_front(_name, f"fronts{_tag}.png"), cheap=False,
                                      source=_front_command(_road, _name))
    FIGURES[f"answer_{_suffix}"] = Figure((f"answer_{_suffix}.png",), _published(_name),
                                          _draw_answer(_road, f"answer_{_suffix}.png"), cheap=False,
                                          source=_front_command(_road, _name))


def versions() -> dict[str, str]:
    return {"python": platform.python_version(), **{name: version(name) for name in PACKAGES}}


def make(names: list[str]) -> None:
    for name in names:
        figure = FIGURES[name]
        print(f"make_figures: {name} ({', '.join(figure.outputs)})", file=sys.stderr, flush=True)
        if figure.computes_data:
            figure.draw(None, DOCS)
            data = figure.data()
        else:
            data = figure.data()
            figure.draw(data, DOCS)
        entry = {"outputs": list(figure.outputs), "command": f"python docs/make_figures.py {name}",
                 **({"source": figure.source} if figure.source else {}), "cheap": figure.cheap,
                 "versions": versions(), "data_sha256": digest(data)}
        manifest = json.loads(MANIFEST.read_text()) if MANIFEST.exists() else {}  # read late: runs may overlap
        write_text_atomic(MANIFEST, json.dumps(dict(sorted({**manifest, name: entry}.items())), indent=1) + "\n")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", metavar="NAME", help="figures to make (default: every cheap one)")
    parser.add_argument("--all", action="store_true", help="every figure, the expensive ones too")
    parser.add_argument("--list", action="store_true", help="list the figures and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, figure in FIGURES.items():
            print(f"{name:<20} {'cheap' if figure.cheap else 'expensive':<10} {', '.join(figure.outputs)}")
        return
    unknown = [n for n in args.names if n not in FIGURES]
    if unknown:
        parser.error(f"unknown figure {', '.join(unknown)}; --list lists them")
    make(args.names or [n for n, f in FIGURES.items() if f.cheap or args.all])


if __name__ == "__main__":
    main()
