"""All five configurations on the same roads: metrics, measured frequency responses, plots.

:func:`run_comparison` returns a JSON-able dict::

    {
      "passive": {"iso:C:20": {metrics...}, ...},     # one key per configuration, then road
      ...
      "fully_active": {...},
      "_meta": {roads, duration, actuator_mode, params (per configuration), frequency_road,
                frequency_duration, quarter_car (linearised passive numbers)},
      "_series": {"time_histories": {road, configuration: {signal: list}},
                  "frequency_response": {configuration: {f, body_acc, tire_force, deflection,
                                         coherence: {...}}} (magnitudes per road velocity)},
    }

Keys starting with ``_`` are not configurations. Every configuration sees the same road objects
(same spec, so the same seed). :func:`write_comparison` writes ``comparison.json`` (without the
bulky ``_series``), ``comparison.md`` and the plots.

Measured frequency responses: each configuration is run on a broadband small-amplitude road
(``noise:rms=0.002,fmax=25``, 20 s by default); H1 from the recorded ram displacement ``z_r`` to
the body acceleration, the dynamic tire force and the deflection (``z_s - z_u = -wheel_travel``)
is estimated by :func:`hybridsusp_mj.metrics.frequency_response` and divided by ``j 2 pi f`` to give
the response per road *velocity* (identical to using the differentiated ram signal as input).
"""

from __future__ import annotations

import json
import math
import os
import textwrap
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from hybridsusp_mj.atomic_files import atomic_paths, make_folder
from hybridsusp_mj.figure_style import concept_colour, controller_marker, label_points
from hybridsusp_mj.suspension import CONFIGURATIONS
from hybridsusp_mj.versions import stack_versions

__all__ = [
    "check_params",
    "params_of",
    "DEFAULT_ROADS",
    "FREQUENCY_ROAD",
    "RunTask",
    "run_one",
    "passive_linearisation",
    "measured_frequency_response",
    "run_comparison",
    "write_comparison",
    "comparison_table",
]

DEFAULT_ROADS = ("iso:C:20", "iso:D:20", "bump:height=0.05,length=0.5,speed=10,start=2")
FREQUENCY_ROAD = "noise:rms=0.002,fmax=25"
SERIES_SIGNALS = ("road", "body_acc", "tire_force", "wheel_travel", "actuator_pos")
SERIES_DECIMATE = 5
"""Time histories kept every 5th control tick (200 Hz at the 1 ms control period)."""
FRF_NPERSEG = 4096
FRF_MIN_COHERENCE = 0.5
"""Frequency responses are drawn only where the ordinary coherence reaches this: below it the
ram explains less than half the output's power there, and the H1 estimate is noise."""


@dataclass(frozen=True)
class RunTask:
    configuration: str
    road: str
    duration: float
    params: dict
    actuator_mode: str = "hydraulic"
    discard: float = 1.0
    keep: str = "series"
    """"series": keep decimated time histories; "frf": keep the frequency response; "": none."""


def measured_frequency_response(recording, discard: float = 1.0, nperseg: int = FRF_NPERSEG) -> dict[str, Any]:
    """H1 per road velocity of body acceleration, tire force and deflection from a recording."""
    from hybridsusp_mj.metrics import frequency_response

    t = recording.time
    keep = t >= t[0] + discard
    fs = 1.0 / float(np.mean(np.diff(t)))
    zr = recording["road"][keep]
    nper = min(nperseg, int(keep.sum()))
    outputs = {
        "body_acc": recording["body_acc"][keep],
        "tire_force": recording["tire_force"][keep],
        "deflection": -recording["wheel_travel"][keep],
    }
    out: dict[str, Any] = {"coherence": {}}
    for name, y in outputs.items():
        fr = frequency_response(zr, y, fs, nperseg=nper)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = fr.h / (2j * np.pi * fr.f)
        h[0] = np.nan
        out["f"] = fr.f
        out[name] = h
        out["coherence"][name] = fr.coherence
    return out


def run_one(task: RunTask) -> dict[str, Any]:
    """One run (top-level, picklable): metrics plus what ``keep`` asks for, as lists."""
    from hybridsusp_mj.scenario import Scenario, run_scenario

    params = dict(task.params)
    controller = params.pop("controller", None)
    scenario = Scenario(scene=task.configuration, road=task.road, duration=task.duration,
                        configuration=task.configuration, controller=controller,
                        controller_params=params, actuator_mode=task.actuator_mode,
                        discard=task.discard)
    res = run_scenario(scenario, out_root=None)
    out: dict[str, Any] = {"metrics": res.metrics}
    rec = res.recording
    if task.keep == "series":
        out["series"] = {"time": rec.time[::SERIES_DECIMATE].tolist()}
        for name in SERIES_SIGNALS:
            if name in rec.signals:
                out["series"][name] = rec[name][::SERIES_DECIMATE].tolist()
    elif task.keep == "frf":
        fr = measured_frequency_response(rec, discard=task.discard)
        band = fr["f"] <= 30.0
        out["frf"] = {"f": fr["f"][band].tolist(), "coherence": {}}
        for name in ("body_acc", "tire_force", "deflection"):
            h = fr[name][band]
            out["frf"][name] = {"re": np.nan_to_num(h.real).tolist(), "im": np.nan_to_num(h.imag).tolist()}
            out["frf"]["coherence"][name] = fr["coherence"][name][band].tolist()
    return out


def passive_linearisation(rig=None, v_small: float = 1e-3) -> dict[str, float]:
    """Linear quarter-car numbers of the passive rig at small amplitude.

    Masses, wheel rate and transmission ratio from the rig (as controllers see them); damping at
    the wheel ``c = i^2 * (k_reb + k_comp) / 2`` from the damper map's slopes at ``+-v_small`` and
    the passive current 0.6 A: the damper is asymmetric (rebound about twice as stiff), and the
    first-harmonic equivalent of a bilinear damper is the mean of its two slopes.
    """
    from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap
    from hybridsusp_mj.rig import build_rig
    from hybridsusp_mj.suspension import Suspension, SuspensionSettings

    rig = rig or build_rig()
    desc = Suspension(rig, SuspensionSettings(configuration="passive")).description
    dmap = ParametricDamperMap(DamperMapParams())
    i_p = SuspensionSettings().passive_current
    k_reb = float(dmap.dforce_dv(v_small, i_p, i_p))
    k_comp = float(dmap.dforce_dv(-v_small, i_p, i_p))
    i = float(desc.transmission_ratio)
    return {
        "ms": float(desc.sprung_mass),
        "mu": float(desc.unsprung_mass),
        "ks": float(desc.wheel_rate),
        "cs": i**2 * 0.5 * (k_reb + k_comp),
        "kt": float(rig.params.tire_stiffness),
        "ct": float(rig.params.tire_damping),
        "transmission_ratio": i,
        "damper_slope_rebound": k_reb,
        "damper_slope_compression": k_comp,
    }


def params_of(data: Any) -> Any:
    """``--params`` as :func:`run_comparison` takes them: a point of a ``front.json`` (it has a
    ``front`` table) becomes ``{configuration: {"controller": name, **controller_params}}``;
    anything else is returned as it is."""
    if isinstance(data, dict) and isinstance(data.get("front"), dict):
        configuration, controller = data.get("configuration"), data.get("controller")
        values = data.get("controller_params", {})
        if not isinstance(configuration, str) or not isinstance(values, dict):
            raise ValueError("a front point needs a configuration name and a controller_params table")
        return {configuration: {**({"controller": controller} if controller is not None else {}), **values}}
    return data


def check_params(params: Any, source: str = "params") -> None:
    """ValueError (one line, naming ``source``) unless ``params`` is ``{configuration:
    {"controller": name (optional), parameter: value}}`` with known configurations and the
    parameters of each configuration's controller (built once to check)."""
    from hybridsusp_mj.control import load_controller

    if not isinstance(params, dict):
        raise ValueError(f"{source}: expected a table {{configuration: {{parameter: value}}}}, got "
                         f"{type(params).__name__}")
    for configuration, values in params.items():
        if configuration not in CONFIGURATIONS:
            raise ValueError(f"{source}: unknown configuration {configuration!r}; one of {', '.join(CONFIGURATIONS)}")
        if not isinstance(values, dict):
            raise ValueError(f"{source}: {configuration} must be a table of controller parameters, got {values!r}")
        values = dict(values)
        controller = values.pop("controller", CONFIGURATIONS[configuration])
        if not isinstance(controller, str):
            raise ValueError(f"{source}: {configuration}.controller must be a controller name, got {controller!r}")
        try:
            load_controller(controller, **values)
        except ValueError as exc:
            raise ValueError(f"{source}: {configuration}: {exc}") from None


def run_comparison(
    roads: tuple[str, ...] | list[str] = DEFAULT_ROADS,
    duration: float | None = 8.0,
    params: dict[str, dict] | None = None,
    executor: Executor | None = None,
    *,
    actuator_mode: str = "hydraulic",
    configurations: tuple[str, ...] = tuple(CONFIGURATIONS),
    frequency_road: str | None = FREQUENCY_ROAD,
    frequency_duration: float = 20.0,
    series_road: str | None = None,
    discard: float = 1.0,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Every configuration on every road (module docstring). ``params[config]`` are controller
    keyword parameters (default: the controller's defaults), with an optional ``"controller"``
    entry naming another controller for that configuration; ``duration`` None takes each road's
    own; ``series_road`` (default the first road) is the one whose time histories are kept;
    ``frequency_road`` None skips the frequency responses; ``progress`` is called with the
    fraction of the runs done after each run."""
    roads = list(roads)
    if not roads:
        raise ValueError("roads must name at least one road")
    for c in configurations:
        if c not in CONFIGURATIONS:
            raise ValueError(f"unknown configuration {c!r}; one of {', '.join(CONFIGURATIONS)}")
    params = {c: dict((params or {}).get(c, {})) for c in configurations}
    series_road = series_road or roads[0]
    tasks = []
    for c in configurations:
        for r in roads:
            tasks.append(RunTask(c, r, duration, params[c], actuator_mode, discard,
                                 "series" if r == series_road else ""))
        if frequency_road is not None:
            tasks.append(RunTask(c, frequency_road, frequency_duration, params[c], actuator_mode, discard, "frf"))
    # Slow ones first so the pool's tail is short.
    order = sorted(range(len(tasks)), key=lambda k: -(tasks[k].duration or 10.0)
                   * (2.0 if tasks[k].configuration == "hybrid" else 1.0))
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=os.cpu_count() or 1)
    outs_sorted: list = []
    try:
        for out in executor.map(run_one, [tasks[k] for k in order]):
            outs_sorted.append(out)
            if progress is not None:
                progress(len(outs_sorted) / len(tasks))
    except BaseException as exc:  # an interruption: the finished runs go with it (``exc.partial``)
        exc.partial = {"comparison": "partial", "finished_runs": [
            {"configuration": tasks[k].configuration, "road": tasks[k].road, "metrics": o.get("metrics")}
            for k, o in zip(order, outs_sorted)], "runs": len(tasks)}
        raise
    finally:
        if own:
            executor.shutdown()
    outs = [None] * len(tasks)
    for k, o in zip(order, outs_sorted):
        outs[k] = o
    result: dict[str, Any] = {c: {} for c in configurations}
    series: dict[str, Any] = {"time_histories": {"road": series_road, "runs": {}}, "frequency_response": {}}
    for t, o in zip(tasks, outs):
        if t.keep == "frf":
            series["frequency_response"][t.configuration] = o["frf"]
            result[t.configuration]["frequency_road"] = o["metrics"]
            continue
        result[t.configuration][t.road] = o["metrics"]
        if t.keep == "series":
            series["time_histories"]["runs"][t.configuration] = o["series"]
    result["_meta"] = {
        "roads": roads,
        "duration": duration,
        "actuator_mode": actuator_mode,
        "params": params,
        "frequency_road": frequency_road,
        "frequency_duration": frequency_duration,
        "discard": discard,
        "quarter_car": passive_linearisation() if frequency_road is not None else None,
        "versions": stack_versions(),
    }
    result["_series"] = series
    return result


# --- output ------------------------------------------------------------------------------------

COLUMNS = (
    # metric key, header with the unit shown, scale from SI to that unit, format
    ("body_acc_wk_rms", "a_w W_k RMS (m/s^2)", 1.0, "{:.3f}"),
    ("body_acc_rms", "body acc RMS (m/s^2)", 1.0, "{:.3f}"),
    ("wheel_load_ratio_rms", "dyn. wheel load RMS (% static)", 100.0, "{:.1f}"),
    ("deflection_rms", "dynamic travel RMS (mm)", 1e3, "{:.1f}"),
    ("deflection_mean", "travel mean (mm)", 1e3, "{:+.1f}"),
    ("deflection_peak", "wheel travel peak (mm)", 1e3, "{:.1f}"),
    ("stop_share", "at a stop (% of time)", 100.0, "{:.2f}"),
    ("supply_mean_power", "supply power (W)", 1.0, "{:.3g}"),
    ("hydraulic_mean_power", "series supply power (W)", 1.0, "{:.3g}"),
    ("active_supply_mean_power", "active supply power (W)", 1.0, "{:.3g}"),
    ("rod_mean_power", "rod power + (W)", 1.0, "{:.3g}"),
    ("rod_net_power", "rod power net (W)", 1.0, "{:.3g}"),
    ("active_mean_power", "active power + (W)", 1.0, "{:.3g}"),
    ("active_net_power", "active power net (W)", 1.0, "{:.3g}"),
    ("damper_mean_power", "damper dissipation (W)", 1.0, "{:.3g}"),
)


def _controllers(meta: dict[str, Any]) -> str:
    """Each configuration's controller, marked where --params set its parameters."""
    names = []
    for c, p in meta["params"].items():
        tuned = " (given parameters)" if any(k != "controller" for k in p) else ""
        names.append(f"{c} {p.get('controller', CONFIGURATIONS[c])}{tuned}")
    return ", ".join(names)


def _configs(result: dict[str, Any]) -> list[str]:
    return [k for k in result if not k.startswith("_")]


def comparison_table(result: dict[str, Any]) -> str:
    """Markdown table, one section per road."""
    lines = []
    roads = list(result["_meta"]["roads"])
    if result["_meta"].get("frequency_road"):
        roads.append("frequency_road")
    for road in roads:
        title = road if road != "frequency_road" else f"{result['_meta']['frequency_road']} (broadband)"
        lines += [f"### {title}", "", "| configuration | " + " | ".join(label for _, label, _, _ in COLUMNS) + " |",
                  "|---|" + "---|" * len(COLUMNS)]
        for c in _configs(result):
            m = result[c].get(road, {})
            cells = []
            for key, _, scale, fmt in COLUMNS:
                v = m.get(key)
                cells.append("-" if v is None else fmt.format(v * scale))
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def write_comparison(result: dict[str, Any], outdir: Path | str) -> dict[str, Path]:
    """Write ``comparison.json`` (without ``_series``), ``comparison.md`` and the plots
    ``time_histories.png``, ``frequency_response.png``, ``tradeoff.png``, all landing together
    (:func:`hybridsusp_mj.atomic_files.atomic_paths`: a failed write leaves the old set); returns
    their paths."""
    out = make_folder(Path(outdir))
    with atomic_paths() as stage:
        return _write_comparison_files(result, out, stage)


def _write_comparison_files(result: dict[str, Any], out: Path, stage: Callable[[Path], Path]) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hybridsusp_mj.plots import TIME_SIGNALS

    paths = {}
    slim = {k: v for k, v in result.items() if k != "_series"}
    paths["json"] = out / "comparison.json"
    stage(paths["json"]).write_text(json.dumps(_jsonable(slim), indent=1), encoding="utf-8")
    paths["md"] = out / "comparison.md"
    meta = result["_meta"]
    header = (f"# Configuration comparison\n\nduration {meta['duration']} s per road (first "
              f"{meta['discard']} s discarded), actuator mode {meta['actuator_mode']}.\n\n"
              f"Controller parameters: `{json.dumps(meta['params'])}`\n\n")
    stage(paths["md"]).write_text(header + comparison_table(result), encoding="utf-8")
    configs = _configs(result)
    series = result.get("_series", {})

    runs = series.get("time_histories", {}).get("runs", {})
    if runs:
        fig, axes = plt.subplots(len(TIME_SIGNALS), 1, figsize=(11, 10), sharex=True, constrained_layout=True)
        for c in configs:
            if c not in runs:
                continue
            s = runs[c]
            t = np.asarray(s["time"])
            for ax, (name, scale, ylabel, _) in zip(axes, TIME_SIGNALS):
                if name in s:
                    ax.plot(t, np.asarray(s[name]) * scale, label=c, lw=0.7, color=concept_colour(c))
                ax.set_ylabel(ylabel)
                ax.grid(True, alpha=0.3)
        axes[0].legend(loc="upper right", fontsize=8, ncol=5)
        fig.suptitle(f"every configuration on road {series['time_histories']['road']}, {meta['duration']} s, "
                     f"{meta['actuator_mode']} actuator\ncontrollers: {_controllers(meta)}", fontsize=10)
        axes[-1].set_xlabel("time (s)")
        paths["time_histories"] = out / "time_histories.png"
        fig.savefig(stage(paths["time_histories"]), dpi=100)
        plt.close(fig)

    frfs = series.get("frequency_response", {})
    if frfs:
        from hybridsusp_mj.metrics import quarter_car_response

        qc = meta.get("quarter_car")
        names = (("body_acc", "|body acc / road vel| (1/s)"),
                 ("tire_force", "|dyn. tire force / road vel| (N s/m)"),
                 ("deflection", "|deflection / road vel| (s)"))
        fig, axes = plt.subplots(2, 3, figsize=(15, 7.5), sharex=True, constrained_layout=True,
                                 gridspec_kw={"height_ratios": [3, 1]})
        for c in configs:
            if c not in frfs:
                continue
            fr = frfs[c]
            f = np.asarray(fr["f"])
            sel = f >= 0.3
            for k, (name, label) in enumerate(names):
                h = np.asarray(fr[name]["re"]) + 1j * np.asarray(fr[name]["im"])
                coherence = np.asarray(fr["coherence"][name])
                trusted = np.where(coherence >= FRF_MIN_COHERENCE, np.abs(h), np.nan)
                line, = axes[0, k].loglog(f[sel], trusted[sel], label=c, lw=0.9, color=concept_colour(c))
                axes[1, k].semilogx(f[sel], coherence[sel], lw=0.7, color=line.get_color())
                axes[0, k].set_ylabel(label)
                axes[1, k].set_ylabel("coherence (-)")
                axes[1, k].set_ylim(0.0, 1.02)
                axes[1, k].set_xlabel("frequency (Hz)")
        if qc:
            f = np.logspace(np.log10(0.3), np.log10(30), 400)
            ana = quarter_car_response(f, qc["ms"], qc["mu"], qc["ks"], qc["cs"], qc["kt"], qc["ct"])
            for k, (name, _) in enumerate(names):
                axes[0, k].loglog(f, np.abs(getattr(ana, name)), "k--", lw=1.2,
                                  label=f"linear quarter car (c={qc['cs']:.0f} N s/m)")
        for ax in axes[1]:
            ax.axhline(FRF_MIN_COHERENCE, color="k", lw=0.8, ls=":", label=f"threshold {FRF_MIN_COHERENCE:g}")
        for ax in axes.flat:
            ax.grid(True, which="both", alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        axes[1, 0].legend(fontsize=7, loc="lower left")
        fig.suptitle(f"measured H1 per road velocity on {meta['frequency_road']} ({meta['frequency_duration']} s, "
                     f"{meta['actuator_mode']} actuator), drawn where the coherence is at least "
                     f"{FRF_MIN_COHERENCE:g}; analytic passive quarter car dashed")
        paths["frequency_response"] = out / "frequency_response.png"
        fig.savefig(stage(paths["frequency_response"]), dpi=100)
        plt.close(fig)

    roads = list(meta["roads"])
    fig, axes = plt.subplots(1, len(roads), figsize=(4.6 * len(roads) + 0.6, 4.8), constrained_layout=True,
                             squeeze=False)
    params = meta.get("params", {})
    for ax, road in zip(axes[0], roads):
        labels = []
        for c in configs:
            m = result[c].get(road)
            if not m:
                continue
            controller = params.get(c, {}).get("controller", CONFIGURATIONS.get(c, c))
            x, y = 100 * m["wheel_load_ratio_rms"], m["body_acc_wk_rms"]
            ax.scatter(x, y, marker=controller_marker(controller), color=concept_colour(c), s=50, zorder=3)
            labels.append((x, y, f"{c}, {controller}"))
        ax.margins(x=0.12, y=0.12)
        ax.set_xlim(right=ax.get_xlim()[1] + 0.7 * (ax.get_xlim()[1] - ax.get_xlim()[0]))  # room for labels
        label_points(ax, labels, fontsize=7.5)
        ax.set_title(textwrap.fill(road.replace(",", ", "), 50), fontsize=9)
        ax.set_xlabel("RMS dynamic wheel load (% static)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("a_w, W_k-weighted RMS body acc (m/s²)")
    fig.suptitle(f"comfort against wheel load, each configuration's controller as run, {meta['duration']} s per "
                 f"road, {meta['actuator_mode']} actuator (lower left is better)", fontsize=9)
    paths["tradeoff"] = out / "tradeoff.png"
    fig.savefig(stage(paths["tradeoff"]), dpi=100)
    plt.close(fig)
    return paths
