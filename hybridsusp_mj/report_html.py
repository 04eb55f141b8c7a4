"""A result folder (``run``, ``demo``), a comparison (``compare``) or tuning results (``tune``) as
one self-contained HTML page: metrics with units, the plots and the video embedded as data URIs,
the scenario or settings as run. The page loads nothing from outside (no scripts, fonts or style
sheets; its Content-Security-Policy forbids it), so it opens offline and can be mailed as one file.
"""

from __future__ import annotations

import base64
import datetime
import html
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hybridsusp_mj.atomic_files import write_text_atomic
from hybridsusp_mj.safe_read import MAX_IMAGE_BYTES, MAX_JSON_BYTES, MAX_MEDIA_BYTES, ReadError, read_bytes, read_text
from hybridsusp_mj.terminal import HEADLINE_METRICS, significant

__all__ = ["METRIC_LABELS", "VIDEO_EMBED_LIMIT", "report_kind", "report_page", "write_report"]

VIDEO_EMBED_LIMIT = 16 * 2**20
"""Largest video (bytes) embedded in the page; a larger one is linked instead (base64 makes it a
third larger, and browsers hold the whole page in memory)."""

METRIC_LABELS: dict[str, tuple[str, str, float]] = {
    "duration": ("analysed time", "s", 1.0),
    **{key: (label, unit, scale) for key, label, unit, scale in HEADLINE_METRICS},
    "stop_share": ("time at a travel stop", "% of time", 100.0),
    "actuator_end_share": ("series actuator within 1 mm of a stroke end", "% of time", 100.0),
    "active_force_limit_share": ("parallel force at its limit", "% of time", 100.0),
    "valve_voltage_rms": ("valve voltage RMS", "V", 1.0),
    "hydraulic_energy": ("hydraulic supply energy", "J", 1.0),
    "damper_energy": ("energy dissipated in the damper", "J", 1.0),
    "active_energy": ("active energy (no recuperation)", "J", 1.0),
}
"""Metric key (:class:`hybridsusp_mj.metrics.RideMetrics` field) -> readable name, unit shown and
the scale from the SI value to it; the order of the tables."""

PLOT_ORDER = ("time_histories.png", "frequency_response.png", "tradeoff.png")
"""Plots shown first, in this order; any other PNG of the folder follows by name."""

STYLE = """
:root { --ink: #1d2430; --muted: #5b6675; --rule: #d5dae1; --band: #f3f5f8; --accent: #1f5fa8; }
* { box-sizing: border-box; }
body { margin: 0; color: var(--ink); background: #fff; line-height: 1.45;
       font: 15px/1.45 -apple-system, "Segoe UI", "DejaVu Sans", "Liberation Sans", Arial, sans-serif; }
main { max-width: 1120px; margin: 0 auto; padding: 28px 32px 48px; }
header { border-bottom: 3px solid var(--accent); padding-bottom: 14px; margin-bottom: 8px; }
header .kind { color: var(--accent); font-weight: 600; letter-spacing: .08em; text-transform: uppercase;
               font-size: 12px; }
h1 { font-size: 26px; margin: 4px 0 10px; font-weight: 650; }
h2 { font-size: 18px; margin: 34px 0 10px; padding-bottom: 4px; border-bottom: 1px solid var(--rule); }
h3 { font-size: 15px; margin: 22px 0 8px; }
dl.facts { display: grid; grid-template-columns: max-content 1fr; gap: 3px 18px; margin: 0; font-size: 14px; }
dl.facts dt { color: var(--muted); }
dl.facts dd { margin: 0; }
p.note { color: var(--muted); font-size: 13.5px; margin: 6px 0 10px; }
p.warning { background: #fff6e0; border-left: 4px solid #d99a00; padding: 8px 12px; font-size: 14px; }
table { border-collapse: collapse; font-size: 14px; margin: 4px 0 8px; }
table.wide { width: 100%; }
th, td { padding: 5px 12px; border-bottom: 1px solid var(--rule); text-align: left; vertical-align: top; }
thead th { background: var(--band); border-bottom: 2px solid var(--rule); font-weight: 600; }
tbody tr:nth-child(even) { background: #fafbfc; }
td.value, th.value { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.unit { color: var(--muted); white-space: nowrap; }
table.metrics td:first-child { white-space: nowrap; }
code, td.key, pre { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; }
td.key { color: var(--muted); font-size: 12.5px; }
td.params { color: var(--muted); font-size: 12.5px; min-width: 16em; overflow-wrap: anywhere; }
figure { margin: 14px 0 22px; }
figure img, figure video { display: block; max-width: 100%; height: auto; border: 1px solid var(--rule); }
figcaption { color: var(--muted); font-size: 13px; margin-top: 5px; }
pre { background: var(--band); border: 1px solid var(--rule); padding: 12px 14px; font-size: 12.5px;
      overflow-x: auto; max-height: 480px; }
ul.files { columns: 2; font-size: 13.5px; padding-left: 18px; }
a { color: var(--accent); }
footer { margin-top: 40px; color: var(--muted); font-size: 12.5px; border-top: 1px solid var(--rule);
         padding-top: 8px; }
@media print { main { max-width: none; padding: 0; } pre { max-height: none; } }
"""

POLICY = "default-src 'none'; img-src data:; media-src data:; style-src 'unsafe-inline'"
"""The page's Content-Security-Policy: nothing but its own inline style and data URIs."""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def report_kind(folder: Path) -> str:
    """``"run"``, ``"comparison"``, ``"tune"``, ``"front"`` or ``"identification"`` for a folder the page
    can be made of; ValueError saying what the folder is otherwise."""
    if not folder.exists():
        raise ValueError(f"{folder} does not exist")
    if not folder.is_dir():
        raise ValueError(f"{folder} is not a folder (give a result, comparison or tune folder)")
    if (folder / "metrics.json").exists():  # a FIFO or device of that name is refused when read
        return "run"
    if (folder / "comparison.json").exists():
        return "comparison"
    if _tune_files(folder):
        return "tune"
    if (folder / "front.json").exists():
        return "front"
    if (folder / "identification.json").is_file():
        return "identification"
    for marker, what in (("DIVERGED.txt", "a diverged run"), ("ERROR.txt", "a run stopped by an error"),
                         ("comparison.partial.json", "an interrupted comparison")):
        if (folder / marker).is_file():
            raise ValueError(f"{folder} holds {what} ({marker}), not a finished result: nothing to report")
    raise ValueError(f"{folder} is not a result folder: no metrics.json (run, demo), comparison.json "
                     "(compare), CONFIGURATION.json with a '_tune' entry (tune), front.json (front) or "
                     "identification.json (identify)")


def _tune_files(folder: Path) -> list[Path]:
    found = []
    for path in _listed(folder, "*.json"):
        if path.name.endswith(".partial.json"):
            continue
        try:
            data = _read_json(path)
        except ValueError:
            continue
        if isinstance(data, dict) and isinstance(data.get("_tune"), dict):
            found.append(path)
    return found


def _listed(folder: Path, pattern: str) -> list[Path]:
    """The folder's files matching ``pattern``, by name, without hidden ones (a write that was
    killed leaves its temporary ``.NAME.XXXX.tmp.png``: no part of the result)."""
    return sorted(p for p in folder.glob(pattern) if not p.name.startswith("."))


def _read_json(path: Path) -> Any:
    try:
        return json.loads(read_text(path, "report input", MAX_JSON_BYTES))
    except ReadError as exc:
        raise ValueError(f"{path}: cannot read it ({exc.reason})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: cannot read it as JSON ({' '.join(str(exc).split())})") from None


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def metrics_table(columns: Mapping[str, Mapping[str, Any]], road: str = "") -> str:
    """One row per metric (readable name, unit, one value per column, metrics.json key), in the
    order of :data:`METRIC_LABELS`, then any other numeric key as it is; ``road`` (the road or
    configuration the table is of) goes into its ``data-road``."""
    keys = [k for k in METRIC_LABELS if any(k in m for m in columns.values())]
    keys += sorted({k for m in columns.values() for k, v in m.items() if _number(v)} - set(keys))
    head = "".join(f'<th class="value">{_e(name)}</th>' for name in columns)
    rows = []
    for key in keys:
        label, unit, scale = METRIC_LABELS.get(key, (key, "", 1.0))
        cells = "".join(
            f'<td class="value">{_e(significant(m[key] * scale, 4)) if _number(m.get(key)) else "-"}</td>'
            for m in columns.values())
        rows.append(f'<tr><td>{_e(label)}</td><td class="unit">{_e(unit.replace("^2", "²"))}</td>{cells}'
                    f'<td class="key">{_e(key)}</td></tr>')
    road_attr = f' data-road="{_e(road)}"' if road else ""
    wide = " wide" if len(columns) > 2 else ""
    return (f'<table class="metrics{wide}"{road_attr}><thead><tr><th>quantity</th><th>unit</th>{head}'
            f'<th>metrics.json key</th></tr></thead><tbody>{"".join(rows)}</tbody></table>')


def _facts(items: list[tuple[str, Any]]) -> str:
    return '<dl class="facts">' + "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items) + "</dl>"


def _json_block(data: Any) -> str:
    return f"<pre>{_e(json.dumps(data, indent=2))}</pre>"


def _data_uri(path: Path, mime: str, limit: int) -> str:
    return f"data:{mime};base64,{base64.b64encode(read_bytes(path, 'report input', limit)).decode('ascii')}"


def _size(n_bytes: int) -> str:
    return f"{n_bytes / 2**20:.1f} MiB" if n_bytes >= 2**20 else f"{n_bytes / 2**10:.0f} KiB"


def _link(path: Path, page_folder: Path) -> str:
    """``path`` relative to the page's folder (an absolute file URI where none exists)."""
    try:
        return Path(os.path.relpath(path.resolve(), page_folder.resolve())).as_posix()
    except ValueError:  # another drive
        return path.resolve().as_uri()


def _plots(folder: Path) -> str:
    pngs = sorted(_listed(folder, "*.png"), key=lambda p: (PLOT_ORDER.index(p.name) if p.name in PLOT_ORDER
                                                        else len(PLOT_ORDER), p.name))
    if not pngs:
        return ""
    figures = "".join(f'<figure><img alt="{_e(p.stem)}" src="{_data_uri(p, "image/png", MAX_IMAGE_BYTES)}">'
                      f"<figcaption>{_e(p.name)}</figcaption></figure>" for p in pngs)
    return f"<h2>Plots</h2>{figures}"


def _videos(folder: Path, page_folder: Path, limit: int) -> str:
    parts = []
    for path in _listed(folder, "*.mp4"):
        size = path.stat().st_size
        if size <= limit:
            uri = _data_uri(path, "video/mp4", min(limit, MAX_MEDIA_BYTES))
            parts.append(f'<figure><video controls muted loop preload="auto" src="{uri}">'
                         f"</video><figcaption>{_e(path.name)} (MP4, {_size(size)}, embedded)</figcaption></figure>")
        else:
            parts.append(f'<p class="warning">{_e(path.name)} is {_size(size)}, above the {_size(limit)} '
                         f"that the page embeds (<code>hybridsusp report --video-limit MB</code> raises it), "
                         f'so it is linked: <a href="{_e(_link(path, page_folder))}">{_e(path.name)}</a> '
                         "(the link works while the page stays beside the result folder).</p>")
    return "<h2>Video</h2>" + "".join(parts) if parts else ""


def _files(folder: Path, page_folder: Path, page: Path) -> str:
    items = [f'<li><a href="{_e(_link(p, page_folder))}">{_e(p.name)}</a> ({_size(p.stat().st_size)})</li>'
             for p in _listed(folder, "*") if p.is_file() and p.resolve() != page.resolve()]
    return (f"<h2>Files</h2><p class=\"note\">In {_e(folder)}; linked, not embedded.</p>"
            f'<ul class="files">{"".join(items)}</ul>')


def _configuration_and_controller(scenario: Mapping[str, Any]) -> tuple[str, str]:
    """The configuration and controller a scenario ran with, saying where None took a default."""
    from hybridsusp_mj.resources import scene_texts
    from hybridsusp_mj.suspension import CONFIGURATIONS

    configuration = scenario.get("configuration")
    if configuration is None:
        try:
            configuration = f"{scene_texts(str(scenario.get('scene'))).get('configuration', 'passive')} (the scene's)"
        except (ValueError, OSError):
            configuration = "the scene's own"
    controller = scenario.get("controller")
    if controller is None:
        name = str(configuration).split(" ")[0]
        controller = f"{CONFIGURATIONS[name]} (default)" if name in CONFIGURATIONS else "the configuration's default"
    return str(configuration), str(controller)


Body = tuple[str, str, list[tuple[str, Any]], str, str]
"""What a kind of folder gives the page: title, kind, facts, the sections before the video and
plots, and those after them."""


def _run_body(folder: Path) -> Body:
    metrics = _read_json(folder / "metrics.json")
    if not isinstance(metrics, dict):
        raise ValueError(f"{folder / 'metrics.json'}: expected a table of metrics, got {type(metrics).__name__}")
    scenario = _read_json(folder / "scenario.json") if (folder / "scenario.json").exists() else {}
    if not isinstance(scenario, dict):
        raise ValueError(f"{folder / 'scenario.json'}: expected a scenario table, got {type(scenario).__name__}")
    scene = Path(str(scenario.get("scene", folder.name))).stem
    configuration, controller = _configuration_and_controller(scenario)
    facts = [("configuration", configuration), ("controller", controller),
             ("actuator model", scenario.get("actuator_mode", "?")),
             ("simulated", f"{scenario['duration']:g} s" if _number(scenario.get("duration"))
              else "the road's duration")]
    body = ("<h2>Metrics</h2><p class=\"note\">Over the analysed time, after the start-up the run leaves out; "
            "values to 4 significant digits, metrics.json holds them in SI units.</p>"
            + metrics_table({"value": metrics}))
    scenario_html = ("<h2>Scenario as run</h2><p class=\"note\">scenario.json: <code>hybridsusp run "
                     f"{_e(scene)} --scenario scenario.json</code> runs it again.</p>" + _json_block(scenario)
                     if scenario else "")
    title = f"scene {scene} on road {scenario['road']}" if "road" in scenario else f"scene {scene}"
    return title, "Run", facts, body, scenario_html


def _comparison_body(folder: Path) -> Body:
    from hybridsusp_mj.suspension import CONFIGURATIONS

    result = _read_json(folder / "comparison.json")
    meta = result.get("_meta") if isinstance(result, dict) else None
    if not isinstance(meta, dict) or not isinstance(meta.get("roads"), list):
        raise ValueError(f"{folder / 'comparison.json'}: not a comparison (no _meta with its roads)")
    configs = [k for k in result if not k.startswith("_") and isinstance(result[k], dict)]
    params = meta.get("params") or {}
    controllers = [(c, p.get("controller", CONFIGURATIONS.get(c, "?")),
                    ", ".join(f"{k}={v:g}" if _number(v) else f"{k}={v}" for k, v in p.items() if k != "controller")
                    or "defaults") for c, p in params.items()]
    facts = [("roads", ", ".join(meta["roads"])), ("configurations", ", ".join(configs)),
             ("simulated", f"{meta.get('duration')} s per road, first {meta.get('discard')} s discarded"),
             ("actuator model", meta.get("actuator_mode", "?"))]
    controller_rows = "".join(f"<tr><td>{_e(c)}</td><td>{_e(name)}</td><td>{_e(p)}</td></tr>"
                              for c, name, p in controllers)
    body = ("<h2>Controllers</h2><table><thead><tr><th>configuration</th><th>controller</th><th>parameters</th>"
            f"</tr></thead><tbody>{controller_rows}</tbody></table><h2>Metrics</h2>")
    roads = list(meta["roads"]) + (["frequency_road"] if meta.get("frequency_road") else [])
    for road in roads:
        shown = (f"{meta['frequency_road']} ({meta.get('frequency_duration')} s broadband, frequency responses)"
                 if road == "frequency_road" else road)
        body += f"<h3>road {_e(shown)}</h3>" + metrics_table({c: result[c].get(road, {}) for c in configs},
                                                            road=road)
    return "comparison of configurations", "Comparison", facts, body, "<h2>Settings as run</h2>" + _json_block(meta)


def _tune_body(folder: Path) -> Body:
    body, names = "", []
    for path in _tune_files(folder):
        data = _read_json(path)
        search = data["_tune"]
        configuration = str(search.get("configuration", path.stem))
        names.append(configuration)
        entry = data.get(configuration, {})
        best, passive = search.get("metrics") or {}, search.get("passive_metrics") or {}
        verdict = "feasible" if search.get("feasible") else "NOT feasible (no candidate met both constraints)"
        load, limit = best.get("wheel_load_ratio_rms"), passive.get("wheel_load_ratio_rms")
        margin = f", wheel load margin {limit - load:+.2e} to passive" if _number(load) and _number(limit) else ""
        params = ", ".join(f"{k}={significant(v, 4)}" if _number(v) else f"{k}={v}"
                           for k, v in (search.get("params") or {}).items()) or "defaults"
        body += (f"<h2>{_e(configuration)}: {_e(entry.get('controller', '?'))}</h2>"
                 + _facts([("result", verdict + margin), ("best parameters", params),
                           ("search", f"road {search.get('road')}, {search.get('duration')} s, budget "
                                      f"{search.get('budget')}, seed {search.get('seed')}, "
                                      f"{len(search.get('history') or [])} evaluations"),
                           ("file", f"{path.name} (hybridsusp compare --params {path.name})")])
                 + metrics_table({"best": best, "passive": passive}, road=configuration))
    facts = [("configurations", ", ".join(names))]
    return "controller tuning", "Tuning", facts, body, ""


def _front_body(folder: Path) -> Body:
    result = _read_json(folder / "front.json")
    if not (isinstance(result, dict) and isinstance(result.get("points"), list) and "studies" in result):
        raise ValueError(f"{folder / 'front.json'}: not a front.json of hybridsusp front (no points and studies)")
    rows = ""
    for p in result["points"]:
        params = ", ".join(f"{k}={significant(v, 4)}" if _number(v) else f"{k}={v}"
                           for k, v in (p.get("controller_params") or {}).items()) or "defaults"
        power = p.get("mean_power_W")
        cells = (f"{significant(p['body_acc_wk_rms'], 4)} ± {significant(p['body_acc_wk_rms_se'], 2)}",
                 significant(100 * p["wheel_load_ratio_rms"], 4), significant(1e3 * p["deflection_rms"], 4),
                 significant(power, 4) if _number(power) else "-")
        rows += (f"<tr><td>{_e(p.get('configuration'))}</td><td>{_e(p.get('controller'))}</td>"
                 + "".join(f'<td class="value">{_e(c)}</td>' for c in cells)
                 + f'<td class="params">{_e(params)}</td></tr>')
    body = ("<h2>Front points (held-out samples)</h2><table><thead><tr><th>configuration</th><th>controller</th>"
            '<th class="value">a_w (m/s²)</th><th class="value">wheel load RMS (% static)</th>'
            '<th class="value">dynamic travel RMS (mm)</th><th class="value">power (W)</th>'
            f"<th>parameters</th></tr></thead><tbody>{rows}</tbody></table>")
    seeds = result.get("held_out_seeds") or ["?"]
    facts = [("road", result.get("road")),
             ("samples", f"{result.get('samples')} of {result.get('duration')} s per candidate, held-out seeds "
                         f"{seeds[0]}..{seeds[-1]}"),
             ("budget", f"{result.get('budget')} candidates per controller"),
             ("studies", ", ".join(result["studies"]))]
    return f"Pareto fronts on road {result.get('road')}", "Front", facts, body, (
        "<h2>Studies</h2>" + _json_block(result["studies"]))


def _identification_body(folder: Path) -> Body:
    result = _read_json(folder / "identification.json")
    if not (isinstance(result, dict) and isinstance(result.get("parameters"), dict)):
        raise ValueError(f"{folder / 'identification.json'}: not an identification of hybridsusp identify "
                         "(no parameters)")
    rows = ""
    for name, p in result["parameters"].items():
        se = p.get("standard_error")
        rel = p.get("relative_standard_error")
        status = "identified" if p.get("identified") else f"not identified: {p.get('reason', '')}"
        cells = (significant(p.get("start"), 6), significant(p.get("value"), 6),
                 significant(se, 2) if _number(se) else "-", f"{100 * rel:.2g}" if _number(rel) else "-")
        rows += (f"<tr><td>{_e(name)}</td>" + "".join(f'<td class="value">{_e(c)}</td>' for c in cells)
                 + f"<td>{_e(status)}</td></tr>")
    body = ("<h2>Parameters</h2><table><thead><tr><th>parameter</th><th class=\"value\">start</th>"
            '<th class="value">fitted</th><th class="value">standard error</th><th class="value">rel. (%)</th>'
            f"<th>status</th></tr></thead><tbody>{rows}</tbody></table>")
    notes = result.get("notes") or []
    if notes:
        body += "<h2>Notes</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>"
    toml = folder / "parameters.toml"
    if toml.is_file():
        body += ("<h2>parameters.toml</h2><p class=\"note\"><code>hybridsusp run hybrid --scenario parameters.toml"
                 f"</code> runs the rig with them.</p><pre>{_e(toml.read_text(encoding='utf-8'))}</pre>")

    def nrms(key: str) -> str:
        return ", ".join(f"{k} {100 * v:.3g} %" for k, v in (result.get(key) or {}).items() if _number(v)) or "-"

    facts = [("data", f"{result.get('data')} ({result.get('samples')} samples every "
                      f"{result.get('sample_period_s')} s)"),
             ("NRMS fitted", nrms("nrms_fit")),
             ("NRMS held out", f"{nrms('nrms_holdout')} (last {100 * (result.get('holdout') or 0):g} % of the record)"),
             ("fit", f"{result.get('evaluations')} model evaluations, {significant(result.get('wall_s'), 3)} s")]
    kind = str(result.get("kind", "model"))
    return f"{kind} identification", "Identification", facts, body, (
        "<h2>Correlations</h2>" + _json_block(result.get("correlations")))


BODIES = {"run": _run_body, "comparison": _comparison_body, "tune": _tune_body, "front": _front_body,
          "identification": _identification_body}


def report_page(folder: Path, page: Path, video_limit: int = VIDEO_EMBED_LIMIT) -> str:
    """The HTML page of ``folder`` (see :func:`report_kind`), to be written to ``page`` (which
    relative links start from)."""
    from hybridsusp_mj import __version__

    folder, page = Path(folder), Path(page)
    title, kind, facts, before, after = BODIES[report_kind(folder)](folder)
    media = _videos(folder, page.parent, video_limit) + _plots(folder)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    facts = facts + [("generated", f"{stamp} by hybridsusp-mj {__version__}"), ("from", str(folder.resolve()))]
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{POLICY}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>{_e(kind)}: {_e(title)} - hybridsusp-mj</title><style>{STYLE}</style></head>
<body><main><header><div class="kind">hybridsusp-mj · {_e(kind.lower())} report</div><h1>{_e(title)}</h1>
{_facts(facts)}</header>
{before}{media}{after}
{_files(folder, page.parent, page)}
<footer>hybridsusp-mj {_e(__version__)}: MuJoCo simulator of the hybrid suspension quarter-car rig.
Made with <code>hybridsusp report {_e(folder)}</code>; self-contained, opens offline.</footer>
</main></body></html>
"""


def write_report(folder: Path, out: Path | None = None, video_limit: int = VIDEO_EMBED_LIMIT) -> Path:
    """Write the page of ``folder`` to ``out`` (default ``folder/report.html``); returns its path."""
    folder = Path(folder)
    out = Path(out) if out is not None else folder / "report.html"
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"--out {out} must end in .html")
    text = report_page(folder, out, video_limit)
    blocking = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise ValueError(f"cannot write the report to {out}: {blocking} is a file, not a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out, text)
    except OSError as exc:
        reason = getattr(exc, "reason", None) or exc.strerror or exc
        raise ValueError(f"cannot write the report to {out}: {reason}") from None
    return out
