"""The ``hybridsusp identify`` command: ``actuator DATA``, ``damper DATA`` and ``excite``."""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
import tomllib
from dataclasses import asdict, fields
from pathlib import Path

__all__ = ["identify_command"]


def _read_params(path: Path | None):
    """Start values from a TOML: a scenario file's ``[rig.hydraulics]``, ``[rig.damper]``,
    ``[rig.damper_dynamics]`` (checked as the rig checks them) and a ``[bench]`` table of the
    actuator bench's load (``c_c``, ``F_c0``, ``g_axis``)."""
    from hybridsusp_mj.identification.actuator_model import BenchLoad
    from hybridsusp_mj.rig import RigParams

    if path is None:
        return RigParams(), BenchLoad(), {}
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"--params {path} does not exist") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"--params {path} is not valid TOML: {exc}") from None
    rig = data.get("rig", {})
    groups = ({k: v for k, v in rig.items() if k in ("hydraulics", "damper", "damper_dynamics")}
              if isinstance(rig, dict) else {})
    params = RigParams(**groups)
    bench = data.get("bench", {})
    known = {f.name for f in fields(BenchLoad)}
    if not isinstance(bench, dict) or set(bench) - known:
        raise ValueError(f"--params {path}: [bench] may hold {sorted(known)}, got {bench!r}")
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in bench.values()):
        raise ValueError(f"--params {path}: [bench] values must be numbers, got {bench!r}")
    return params, BenchLoad(**{k: float(v) for k, v in bench.items()}), groups.get("hydraulics", {})


def _header(kind: str, data: Path) -> str:
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return (f"# Identified by `hybridsusp identify {kind} {data}` ({stamp}).\n"
            "# Run the rig with them: hybridsusp run hybrid --scenario parameters.toml\n")


def _report_lines(result, summary: dict) -> list[str]:
    from hybridsusp_mj.terminal import significant

    lines = []
    for name, entry in summary["parameters"].items():
        if entry["identified"]:
            se = entry["standard_error"]
            lines.append(f"{name} = {significant(entry['value'], 6)} +- {significant(se, 2)} (start "
                         f"{significant(entry['start'], 6)})")
    lines += [f"not identified: {note}" for note in result.notes if " not identified, " in note]
    lines.append("NRMS fitted " + ", ".join(f"{c} {100 * v:.2f} %" for c, v in result.nrms_fit.items())
                 + ("; held out " + ", ".join(f"{c} {100 * v:.2f} %" for c, v in result.nrms_holdout.items())
                    if result.nrms_holdout else ""))
    lines += [note for note in result.notes if " not identified, " not in note]
    return lines


def _actuator(args: argparse.Namespace) -> dict:
    from hybridsusp_mj.identification.actuator_fit import ACTUATOR_DEFAULT_FREE, identify_actuator
    from hybridsusp_mj.identification.data import read_record
    from hybridsusp_mj.identification.plots import plot_confidence, plot_fit
    from hybridsusp_mj.identification.results import fit_summary, toml_table, write_results

    params, load, given = _read_params(args.params)
    record = read_record(args.data, "actuator")
    t0 = time.perf_counter()
    result = identify_actuator(record, params.hydraulics, load, tuple(args.free or ACTUATOR_DEFAULT_FREE),
                               args.holdout, args.segment, params.timestep)
    wall = time.perf_counter() - t0
    if not result.fit.names:
        raise ValueError("identify actuator: no parameter is identified from these data: "
                         + "; ".join(f"{k}: {v}" for k, v in result.fit.refused.items()))
    summary = {"kind": "actuator", "data": str(args.data), "samples": int(record.time.size),
               "sample_period_s": record.dt, "segment_s": args.segment, "holdout": args.holdout,
               "channels": list(result.nrms_fit), **fit_summary(result.fit),
               "nrms_fit": result.nrms_fit, "nrms_holdout": result.nrms_holdout, "whiteness": result.whiteness,
               "notes": result.notes, "bench_load": asdict(result.load), "valve_law": params.hydraulics.valve_law,
               "wall_s": wall}
    hydraulic = {**given, **{n: result.fit.value(n) for n in result.fit.names if n not in ("c_c", "F_c0")}}
    write_results(args.out, summary, _header("actuator", args.data) + toml_table("rig.hydraulics", hydraulic))
    channels = [("stroke x_r (mm)", 1e3, record["x_r"], result.simulated["x_r"])]
    if "p_c" in record:
        channels.append(("pressure p_c (bar)", 1e-5, record["p_c"], result.simulated["p_c"]))
    plot_fit(args.out / "fit.png", record.time, channels, result.fit_mask, result.holdout_mask,
             f"Actuator identification: measured and simulated, {args.data.name} (segments of {args.segment:g} s)")
    plot_confidence(args.out / "confidence.png", result.fit)
    return {"summary": summary, "lines": _report_lines(result, summary)}


def _damper(args: argparse.Namespace) -> dict:
    from hybridsusp_mj.identification.damper_fit import DAMPER_PARAMETERS, damper_tables, identify_damper
    from hybridsusp_mj.identification.data import read_record
    from hybridsusp_mj.identification.plots import plot_confidence, plot_fit
    from hybridsusp_mj.identification.results import fit_summary, toml_table, write_results

    params, _, _ = _read_params(args.params)
    record = read_record(args.data, "damper")
    t0 = time.perf_counter()
    result = identify_damper(record, params.damper, params.damper_dynamics, tuple(args.free or DAMPER_PARAMETERS),
                             args.holdout, params.timestep)
    wall = time.perf_counter() - t0
    if not result.fit.names:
        raise ValueError("identify damper: no parameter is identified from these data: "
                         + "; ".join(f"{k}: {v}" for k, v in result.fit.refused.items()))
    summary = {"kind": "damper", "data": str(args.data), "samples": int(record.time.size),
               "sample_period_s": record.dt, "holdout": args.holdout, "channels": ["F_d"], **fit_summary(result.fit),
               "nrms_fit": result.nrms_fit, "nrms_holdout": result.nrms_holdout, "whiteness": result.whiteness,
               "notes": result.notes, "wall_s": wall}
    text = _header("damper", args.data) + "\n".join(toml_table(k, v) for k, v in
                                                    damper_tables(result.map_params, result.dynamics).items())
    write_results(args.out, summary, text)
    plot_fit(args.out / "fit.png", record.time,
             [("damper force F_d (kN)", 1e-3, record["F_d"], result.simulated["F_d"])],
             result.fit_mask, result.holdout_mask, f"Damper identification: measured and simulated, {args.data.name}")
    plot_confidence(args.out / "confidence.png", result.fit)
    return {"summary": summary, "lines": _report_lines(result, summary)}


def _excite(args: argparse.Namespace) -> int:
    import numpy as np

    from hybridsusp_mj.hydraulics import HydraulicParams
    from hybridsusp_mj.identification.data import write_record
    from hybridsusp_mj.identification.excitation import actuator_excitation, damper_excitation

    dt = 1e-3
    if args.model == "actuator":
        w = actuator_excitation(args.duration, HydraulicParams().stroke, dt, seed=args.seed)
        signals = {"w": w}
        comment = ("Actuator excitation (hybridsusp identify excite actuator): position reference w (m) every 1 ms\n"
                   "for the P controller u = 120 V/m (w - x_r); record time,u,x_r,p_c (s, V, m, Pa) while it runs.")
    else:
        signals = damper_excitation(args.duration, dt, seed=args.seed)
        comment = ("Damper excitation (hybridsusp identify excite damper): strut displacement x (m) and velocity v\n"
                   "(m/s), valve current commands i_c_cmd, i_r_cmd (A) every 1 ms; record time,v,F_d,i_c_cmd,i_r_cmd.")
    n = next(iter(signals.values())).size
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_record(args.out, np.arange(n) * dt, signals, comment)
    print(f"{args.model} excitation of {args.duration:g} s written to {args.out}")
    return 0


def identify_command(args: argparse.Namespace) -> int:
    """Run ``hybridsusp identify``; the result's key figures on stdout, the files in ``--out``."""
    if args.model == "excite":
        args.model = args.signal
        return _excite(args)
    out = (_actuator if args.model == "actuator" else _damper)(args)
    if args.json:
        json.dump(out["summary"], sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    for line in out["lines"]:
        print(line)
    print(f"parameters.toml, identification.json, fit.png, confidence.png written to {args.out} "
          f"(hybridsusp report {args.out})")
    return 0

