"""``hybridsusp report``: the HTML pages of a run with its video, of a comparison and of a tuning
result, opened in a real headless browser (Debian's ``chromium``, driven by Playwright): each
loads without console errors and without a request beyond its own file, its tables show the
numbers of the folder's JSON, its images are the folder's PNGs, and the video decodes and plays.
Without the browser those tests skip and say how to install it."""

from __future__ import annotations

import json
import re
import shutil
import struct
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from tests.test_bad_input import _run_cli

pytestmark = pytest.mark.slow  # runs the rig and a headless browser

BUMP = "bump:height=0.05,length=0.5,speed=5"
VIDEO_SIZE = (160, 120)
VIDEO_FPS = 10.0
DURATION = 1.2

UNIT_TO_SI = {"": 1.0, "s": 1.0, "m/s²": 1.0, "mm": 1e-3, "% static": 1e-2, "% of time": 1e-2,
              "W": 1.0, "J": 1.0, "V": 1.0}
"""What one unit the page shows is in SI units (the JSON files hold SI values)."""

SHOWN_DIGITS = 4
"""The page shows metrics to 4 significant digits: the value shown differs from the true one by
at most half a unit in its 4th digit."""


def chromium_path() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.skip("no headless browser: Debian's chromium is not installed (apt-get install chromium)")
    return path


@pytest.fixture(scope="module")
def browser():
    executable = chromium_path()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright is not installed (pip install -e '.[test]' brings it)")
    driver = sync_playwright().start()
    try:
        launched = driver.chromium.launch(executable_path=executable, args=["--no-sandbox"])
    except Exception as exc:  # noqa: BLE001 - any launch failure: say what it was
        driver.stop()
        pytest.skip(f"chromium at {executable} does not start headless: {' '.join(str(exc).split())[:300]}")
    yield launched
    launched.close()
    driver.stop()


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A short hybrid run over a bump, with a tiny video."""
    from hybridsusp_mj.render import VideoSettings
    from hybridsusp_mj.scenario import Scenario, run_scenario

    width, height = VIDEO_SIZE
    result = run_scenario(Scenario(scene="hybrid", road=BUMP, duration=DURATION),
                          out_root=tmp_path_factory.mktemp("runs"),
                          video=VideoSettings(width=width, height=height, fps=VIDEO_FPS))
    return result.folder


def report(argv: list[str], cwd: Path) -> Path:
    """``hybridsusp report ...`` through the command line: its one line names the page."""
    code, out, err = _run_cli(["--quiet", "report", *argv], cwd)
    assert code == 0, err
    lines = out.splitlines()
    assert len(lines) == 1 and lines[0].startswith("report written to "), out
    path = Path(lines[0].removeprefix("report written to "))
    return path if path.is_absolute() else cwd / path


def open_page(browser, path: Path):
    """The page loaded in a fresh tab, and what went wrong on the way: console errors, script
    errors, failed requests and any request but the page's own file."""
    page = browser.new_page()
    problems: list[str] = []
    url = path.resolve().as_uri()
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning")
            else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"failed: {r.url[:100]}"))
    page.on("request", lambda r: None if r.url == url or r.url.startswith("data:") else
            problems.append(f"request beyond the page: {r.url[:100]}"))
    page.goto(url, wait_until="load")
    return page, problems


def shown_tables(page) -> list[dict]:
    """Every metrics table as the page shows it: its road, column names, and rows of cell texts."""
    return page.eval_on_selector_all("table.metrics", """tables => tables.map(t => ({
        road: t.dataset.road || "",
        columns: [...t.tHead.rows[0].cells].map(c => c.textContent.trim()),
        rows: [...t.tBodies[0].rows].map(r => [...r.cells].map(c => c.textContent.trim())),
    }))""")


def assert_shown_values_match(table: dict, sources: dict[str, dict]) -> None:
    """Each value shown, read back through its unit, equals the JSON's within the digits shown;
    every numeric metric of every column is in the table."""
    columns = table["columns"]
    assert columns[:2] == ["quantity", "unit"] and columns[-1] == "metrics.json key", columns
    names = columns[2:-1]
    assert set(names) == set(sources), (names, list(sources))
    keys = [row[-1] for row in table["rows"]]
    assert len(keys) == len(set(keys)), keys
    for name, metrics in sources.items():
        numeric = {k for k, v in metrics.items() if isinstance(v, (int, float))}
        assert numeric <= set(keys), (name, numeric - set(keys))
    for row in table["rows"]:
        unit, key = row[1], row[-1]
        for name, text in zip(names, row[2:-1]):
            true = sources[name].get(key)
            if true is None:
                assert text == "-", (name, key, text)
                continue
            in_unit = true / UNIT_TO_SI[unit]
            allowed = 0.5 * 10.0 ** (np.floor(np.log10(abs(in_unit))) - SHOWN_DIGITS + 1) if true else 0.0
            assert abs(float(text) - in_unit) <= allowed * (1 + 1e-9), (name, key, text, unit, true)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def assert_images_are_the_folders_pngs(page, folder: Path) -> None:
    shown = page.eval_on_selector_all("figure img", "imgs => imgs.map(i => [i.alt, i.complete, i.naturalWidth, "
                                                     "i.naturalHeight])")
    expected = {p.stem: png_size(p) for p in folder.glob("*.png")}
    assert expected and {alt: (w, h) for alt, done, w, h in shown if done} == expected, (shown, expected)


PLAY_VIDEO = """async () => {
    const v = document.querySelector("video");
    const within = (promise, ms, what) => Promise.race([promise, new Promise((_, no) =>
        setTimeout(() => no(new Error(what + " within " + ms + " ms")), ms))]);
    const happens = (event) => new Promise((yes, no) => {
        v.addEventListener(event, yes, {once: true});
        v.addEventListener("error", () => no(new Error("video error " + (v.error && v.error.message))), {once: true});
    });
    if (v.readyState < 2) await within(happens("loadeddata"), 10000, "no frame");
    const ready = v.readyState;
    await within(v.play(), 10000, "play() did not resolve");
    const start = v.currentTime;
    await new Promise(r => setTimeout(r, 500));
    const advanced = v.currentTime - start;
    v.pause();
    const seeked = happens("seeked");
    v.currentTime = 0;
    await within(seeked, 10000, "no seek to 0");
    const canvas = document.createElement("canvas");
    canvas.width = v.videoWidth;
    canvas.height = v.videoHeight;
    const context = canvas.getContext("2d");
    context.drawImage(v, 0, 0);
    return {ready, advanced, width: v.videoWidth, height: v.videoHeight, duration: v.duration,
            frame: Array.from(context.getImageData(0, 0, canvas.width, canvas.height).data)};
}"""


def first_frame(path: Path) -> np.ndarray:
    """The video's first frame as ffmpeg decodes it (RGB)."""
    import imageio_ffmpeg

    frames = imageio_ffmpeg.read_frames(str(path))
    meta = next(frames)
    width, height = meta["size"]
    frame = np.frombuffer(next(frames), dtype=np.uint8).reshape(height, width, 3)
    frames.close()
    return frame


def test_every_ride_metric_has_a_readable_name_and_unit():
    from hybridsusp_mj.metrics import RideMetrics
    from hybridsusp_mj.report_html import METRIC_LABELS

    missing = {f.name for f in fields(RideMetrics)} - set(METRIC_LABELS)
    assert not missing, missing
    assert {unit.replace("^2", "²") for _, unit, _ in METRIC_LABELS.values()} <= set(UNIT_TO_SI)


def test_run_report_opens_offline_with_its_metrics_plots_and_a_video_that_plays(browser, run_folder):
    page_path = report([str(run_folder)], run_folder.parent)
    assert page_path == run_folder / "report.html"
    page, problems = open_page(browser, page_path)
    try:
        metrics = json.loads((run_folder / "metrics.json").read_text())
        scenario = json.loads((run_folder / "scenario.json").read_text())
        assert "hybrid" in page.title() and BUMP in page.inner_text("h1")
        [table] = shown_tables(page)
        assert_shown_values_match(table, {"value": metrics})
        assert_images_are_the_folders_pngs(page, run_folder)
        assert json.loads(page.inner_text("pre")) == scenario
        played = page.evaluate(PLAY_VIDEO)
    finally:
        page.close()
    assert played["ready"] >= 2 and played["advanced"] > 0.1, {k: v for k, v in played.items() if k != "frame"}
    assert (played["width"], played["height"]) == VIDEO_SIZE
    assert played["duration"] == pytest.approx(DURATION, abs=1.5 / VIDEO_FPS)
    shown = np.array(played["frame"], dtype=float).reshape(VIDEO_SIZE[1], VIDEO_SIZE[0], 4)[..., :3]
    decoded = first_frame(run_folder / "video.mp4").astype(float)
    assert decoded.std() > 10  # a picture, not a blank frame
    # The browser shows the frame ffmpeg decodes (colour conversion aside: a few levels).
    assert np.abs(shown - decoded).mean() < 4, np.abs(shown - decoded).mean()
    assert problems == []


def test_a_video_above_the_limit_is_linked_relative_to_the_page(run_folder, tmp_path):
    page_path = report([str(run_folder), "--out", str(tmp_path / "elsewhere" / "page.html"),
                        "--video-limit", "0.001"], tmp_path)
    text = page_path.read_text()
    assert "<video" not in text
    [link] = re.findall(r'<p class="warning">video\.mp4 is [^<]* above the 1 KiB that the page embeds.*?'
                        r'<a href="([^"]+)">video\.mp4</a>', text)
    assert not Path(link).is_absolute()
    assert (page_path.parent / link).resolve() == (run_folder / "video.mp4").resolve()


def test_comparison_and_tuning_reports_show_their_json(browser, tmp_path):
    from hybridsusp_mj.analysis.compare import run_comparison, write_comparison
    from hybridsusp_mj.analysis.executors import make_executor

    result = run_comparison([BUMP, "zero"], duration=DURATION, configurations=("passive", "hybrid"),
                            frequency_road=None, executor=make_executor("serial"), discard=0.5)
    write_comparison(result, tmp_path / "compare")
    code, _, err = _run_cli(["--quiet", "tune", "semi_active", "--road", BUMP, "--duration", str(DURATION),
                             "--budget", "1", "--executor", "serial", "--out", str(tmp_path / "tune")], tmp_path)
    assert code == 0, err
    comparison = json.loads((tmp_path / "compare" / "comparison.json").read_text())
    tuned = json.loads((tmp_path / "tune" / "semi_active.json").read_text())["_tune"]
    sources = {
        "compare": {road: {c: comparison[c][road] for c in ("passive", "hybrid")} for road in (BUMP, "zero")},
        "tune": {"semi_active": {"best": tuned["metrics"], "passive": tuned["passive_metrics"]}},
    }
    for folder, expected in sources.items():
        page, problems = open_page(browser, report([folder], tmp_path))
        try:
            tables = shown_tables(page)
            assert sorted(t["road"] for t in tables) == sorted(expected)
            for table in tables:
                assert_shown_values_match(table, expected[table["road"]])
            if folder == "compare":
                assert_images_are_the_folders_pngs(page, tmp_path / folder)
        finally:
            page.close()
        assert problems == [], folder


def test_a_front_folder_becomes_a_table_of_its_points(tmp_path):
    from hybridsusp_mj.report_html import report_kind, write_report

    point = {"configuration": "hybrid", "controller": "hybrid-lq", "controller_params": {"travel_weight": 0.25},
             "body_acc_wk_rms": 1.2061, "body_acc_wk_rms_se": 0.0049, "wheel_load_ratio_rms": 0.1897,
             "deflection_rms": 0.01005, "mean_power_W": 461.2}
    front = {"road": "iso:C:20", "samples": 8, "duration": 20.0, "budget": 48, "held_out_seeds": [1000, 1007],
             "studies": {"hybrid (hybrid-lq)": {"evaluated": 48}}, "points": [point]}
    (tmp_path / "front.json").write_text(json.dumps(front))
    assert report_kind(tmp_path) == "front"
    page = write_report(tmp_path).read_text()
    row = page[page.index("<td>hybrid</td>"):]
    for shown in ("hybrid-lq", "1.206 ± 0.0049", "18.97", "10.05", "461.2", "travel_weight=0.25"):
        assert shown in row[:row.index("</tr>")], shown
    (tmp_path / "front.json").write_text(json.dumps({"points": "no"}))
    with pytest.raises(ValueError, match="not a front.json"):
        write_report(tmp_path)
