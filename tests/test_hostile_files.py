"""Hostile files, in a real ``hybridsusp`` process each: FIFOs and ``/dev/zero`` (or a link to it)
where a scenario, fronts, parameters, a road profile, a controller or a report folder's files are
read; inputs past their size cap; a full disk (a small tmpfs, where the test may mount one);
denied permissions; an interrupted write; an odd video size; no usable display. Each must end in
one ``hybridsusp: error:`` line and exit 2 within the timeout (a FIFO read would hang), with no
traceback, and leave no file that a later command misreads."""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hybridsusp_mj.atomic_files import WriteError, atomic_paths, write_marker, write_text_atomic
from hybridsusp_mj.safe_read import ReadError

ENV = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
TIMEOUT = 240
"""Seconds a failing command may take (a fresh tree compiles the kernels for a minute or two)."""


def hybridsusp(args: list[str], cwd: Path, env: dict | None = None, prefix: list[str] | None = None,
               timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    return subprocess.run([*(prefix or []), sys.executable, "-m", "hybridsusp_mj.cli", *args], cwd=cwd,
                          env=env or ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          timeout=timeout)


def one_error_line(proc: subprocess.CompletedProcess, *expected: str) -> str:
    """The run's only stderr line, checked: ``hybridsusp: error: ...`` naming ``expected``, exit 2."""
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1 and lines[0].startswith("hybridsusp: error: "), proc.stderr
    for text in expected:
        assert text in lines[0], (text, lines[0])
    return lines[0]


TOML = 'scene = "passive"\nroad = "sine:0.01:2"\nduration = 0.3\n'


@pytest.fixture(scope="module")
def result_folder(tmp_path_factory) -> Path:
    """A finished run's folder (metrics, scenario, signals, plot), made once."""
    root = tmp_path_factory.mktemp("hostile_result")
    proc = hybridsusp(["--quiet", "run", "passive", "--road", "sine:0.01:2", "--duration", "0.3", "--out", "out"],
                      root)
    assert proc.returncode == 0, proc.stderr
    (folder,) = (root / "out").iterdir()
    return folder


def _report_folder(result_folder: Path, tmp_path: Path, name: str, hostile: str) -> Path:
    folder = tmp_path / "report_of"
    shutil.copytree(result_folder, folder)
    (folder / name).unlink(missing_ok=True)
    if hostile == "fifo":
        os.mkfifo(folder / name)
    else:
        (folder / name).symlink_to("/dev/zero")
    return folder


# --- FIFOs, /dev/zero and links to it where a file is read -------------------------------------

def _hostile(tmp_path: Path, kind: str, name: str) -> Path:
    path = tmp_path / name
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "link":
        path.symlink_to("/dev/zero")
    else:
        return Path("/dev/zero")
    return path


READERS = {
    "scenario_toml": (lambda p: ["run", "passive", "--scenario", str(p)], "s.toml", "scenario file"),
    "scenario_json": (lambda p: ["run", "passive", "--scenario", str(p)], "s.json", "scenario file"),
    "fronts": (lambda p: ["bounds", "--fronts", str(p)], "front.json", "--fronts"),
    "compare_params": (lambda p: ["compare", "--params", str(p)], "params.json", "--params"),
    "road_profile": (lambda p: ["run", "passive", "--road", f"csv:{p}", "--duration", "0.2"], "road.csv",
                     "csv profile"),
    "controller_file": (lambda p: ["run", "hybrid", "--controller", f"{p}:C", "--duration", "0.2"], "ctl.py",
                        "controller file"),
}


@pytest.mark.parametrize("reader,kind", [(reader, kind) for reader in sorted(READERS)
                                         for kind in ("fifo", "dev_zero", "link")
                                         if not (reader == "controller_file" and kind == "dev_zero")])  # no .py name
def test_a_fifo_or_dev_zero_is_refused_before_reading(tmp_path, reader, kind):
    argv, name, what = READERS[reader]
    path = _hostile(tmp_path, kind, name)
    proc = hybridsusp(["--quiet", *argv(path)], tmp_path, timeout=60)
    line = one_error_line(proc, what, str(path))
    assert {"fifo": "FIFO", "dev_zero": "character device", "link": "link to /dev/zero"}[kind] in line


@pytest.mark.parametrize("kind", ["fifo", "link"])
@pytest.mark.parametrize("name", ["metrics.json", "scenario.json", "time_histories.png", "video.mp4"])
def test_a_fifo_or_dev_zero_in_a_report_folder_is_refused(result_folder, tmp_path, name, kind):
    folder = _report_folder(result_folder, tmp_path, name, kind)
    proc = hybridsusp(["report", str(folder)], tmp_path, timeout=60)
    one_error_line(proc, str(folder / name), "FIFO" if kind == "fifo" else "link to /dev/zero")
    assert not (folder / "report.html").exists()


@pytest.mark.parametrize("reader", ["scenario_toml", "fronts", "compare_params"])
def test_an_input_past_its_size_cap_is_refused_unread(tmp_path, reader):
    argv, name, what = READERS[reader]
    path = tmp_path / name
    with open(path, "wb") as file:  # sparse: 65 MiB of size, no disk
        file.truncate(65 * 2**20)
    one_error_line(hybridsusp(["--quiet", *argv(path)], tmp_path, timeout=60), what, "above the limit of 64 MiB")


def test_an_unreadable_scenario_names_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(TOML)
    path.chmod(0)
    prefix = _no_override_prefix()
    one_error_line(hybridsusp(["--quiet", "run", "passive", "--scenario", str(path)], tmp_path, prefix=prefix,
                              timeout=60), str(path), "Permission denied")


# --- a full disk -------------------------------------------------------------------------------

@pytest.fixture
def small_disk(tmp_path):
    """A 64 KiB tmpfs at ``tmp_path/disk`` (unmounted afterwards); skipped where none can be mounted."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root (mount -t tmpfs -o size=64k tmpfs DIR)")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {' '.join(mounted.stdout.split())}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk: Path) -> None:
    """Fill the disk to its last byte."""
    with contextlib.suppress(OSError), open(disk / "filler", "wb", buffering=0) as file:
        while True:
            file.write(b"\0" * 4096)


def _temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if ".tmp" in p.name]


def test_a_full_disk_at_the_first_write_leaves_a_marked_partial_folder(small_disk, tmp_path):
    _fill(small_disk)
    proc = hybridsusp(["--quiet", "run", "passive", "--duration", "0.3", "--out", str(small_disk)], tmp_path)
    line = one_error_line(proc, "cannot write", "scenario.json", "No space left on device")
    (partial,) = [p for p in small_disk.iterdir() if p.name != "filler"]
    assert partial.name.endswith(".partial") and str(partial) in line
    assert (partial / "ERROR.txt").exists(), "the marker is there even when nothing else fits"
    assert not (partial / "scenario.json").exists(), "no 0-byte scenario.json"
    assert not _temporaries(small_disk)


def test_a_full_disk_mid_run_keeps_whole_files_and_the_reason(small_disk, tmp_path):
    proc = hybridsusp(["--quiet", "run", "passive", "--duration", "0.3", "--out", str(small_disk)], tmp_path)
    line = one_error_line(proc, "cannot write", "No space left on device", ".partial")
    (partial,) = small_disk.iterdir()
    assert (partial / "ERROR.txt").read_text().strip() in line, "the reason beside the files"
    assert json.loads((partial / "scenario.json").read_text())["scene"] == "passive"
    if (partial / "signals.csv").exists():  # whole or absent: every row up to the run's end
        rows = (partial / "signals.csv").read_text().splitlines()
        assert all(r.count(",") == rows[0].count(",") for r in rows)
        assert float(rows[-1].split(",")[0]) == pytest.approx(0.3, abs=2e-3)
    assert not _temporaries(small_disk)


def test_a_full_disk_leaves_no_truncated_report(small_disk, result_folder, tmp_path):
    _fill(small_disk)
    page = small_disk / "report.html"
    one_error_line(hybridsusp(["report", str(result_folder), "--out", str(page)], tmp_path, timeout=60),
                   str(page), "No space left on device")
    assert not page.exists() and not _temporaries(small_disk)


def test_a_full_disk_leaves_no_truncated_video(small_disk, tmp_path):
    _fill(small_disk)
    out = small_disk / "clip.mp4"
    proc = hybridsusp(["--quiet", "render", "passive", "--width", "320", "--height", "240", "--duration", "1",
                       "--out", str(out)], tmp_path)
    one_error_line(proc, f"cannot write {out}", "No space left on device")
    assert not out.exists() and not _temporaries(small_disk)


# --- permissions -------------------------------------------------------------------------------

def _no_override_prefix() -> list[str]:
    """A command prefix under which permission bits bind: none for a user, ``setpriv`` dropping
    root's override capabilities for root (skipped where it is missing)."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("root ignores permission bits and setpriv (util-linux) is not there to drop that")
    return ["setpriv", "--bounding-set=-dac_override,-dac_read_search", "--"]


def test_a_folder_without_write_permission_is_named(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    proc = hybridsusp(["--quiet", "run", "passive", "--duration", "0.3", "--out", str(locked)], tmp_path,
                      prefix=_no_override_prefix())
    one_error_line(proc, str(locked), "Permission denied")
    assert not any(locked.iterdir())


def test_a_report_into_a_read_only_folder_is_named(result_folder, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    page = locked / "page.html"
    proc = hybridsusp(["report", str(result_folder), "--out", str(page)], tmp_path, prefix=_no_override_prefix(),
                      timeout=60)
    one_error_line(proc, str(page), "Permission denied")


# --- interrupted writes ------------------------------------------------------------------------

def test_a_failed_rename_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    target.write_text('{"old": 1}')

    def no_rename(source, destination):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", no_rename)
    with pytest.raises(WriteError, match=f"cannot write {target}: No space left on device"):
        write_text_atomic(target, '{"new": 2}')
    assert target.read_text() == '{"old": 1}'
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_a_set_of_files_lands_together_or_not_at_all(tmp_path):
    (tmp_path / "front.json").write_text("old json")
    (tmp_path / "front.csv").write_text("old csv")
    with pytest.raises(RuntimeError, match="the plot failed"):
        with atomic_paths() as stage:
            stage(tmp_path / "front.json").write_text("new json")
            stage(tmp_path / "front.csv").write_text("new csv")
            stage(tmp_path / "front.png")
            raise RuntimeError("the plot failed")
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == {"front.json": "old json", "front.csv": "old csv"}


def test_the_errors_cross_from_a_worker_to_its_parent_intact():
    write = WriteError("/x/metrics.json", OSError(28, "No space left on device"))
    read = ReadError("scenario file", Path("/x/s.toml"), "is a FIFO (named pipe), not a regular file: refused")
    for error in (write, read):
        again = pickle.loads(pickle.dumps(error))
        assert type(again) is type(error) and str(again) == str(error)
    assert str(write) == "cannot write /x/metrics.json: No space left on device"


def test_a_marker_is_written_even_on_a_full_disk(small_disk):
    _fill(small_disk)
    write_marker(small_disk / "ERROR.txt", "cannot write x: No space left on device\n")
    assert (small_disk / "ERROR.txt").exists()


KILLED_WRITER = """
import sys
from hybridsusp_mj.atomic_files import write_bytes_atomic
write_bytes_atomic(sys.argv[1], b"n" * (512 * 2**20))
"""


def test_a_write_killed_midway_leaves_the_old_file_whole(tmp_path):
    """SIGKILL while 512 MiB are being written: the target keeps its old content (a later run
    of ``report`` ignores the hidden temporary the killed process leaves)."""
    target = tmp_path / "metrics.json"
    target.write_text('{"old": 1}')
    writer = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(target)], env=ENV)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any(p.stat().st_size > 2**20 for p in _temporaries(tmp_path)):
            time.sleep(0.01)
        assert writer.poll() is None, "the write finished before it could be interrupted"
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.wait()
    assert target.read_text() == '{"old": 1}'


def test_sigterm_during_a_run_leaves_a_marked_partial_folder(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "hybridsusp_mj.cli", "run", "passive", "--duration", "60",
                             "--out", "out"], cwd=tmp_path, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline and not list((tmp_path / "out").glob("*.partial/scenario.json")):
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM and "Traceback" not in err, err
    (partial,) = (tmp_path / "out").iterdir()
    assert partial.name.endswith(".partial")
    assert "interrupted" in (partial / "ERROR.txt").read_text()


# --- video sizes and the display ---------------------------------------------------------------

def test_an_odd_video_size_is_refused(tmp_path):
    proc = hybridsusp(["--quiet", "render", "passive", "--width", "641", "--height", "479", "--out", "x.mp4"],
                      tmp_path, timeout=60)
    one_error_line(proc, "641x479", "even")
    assert not (tmp_path / "x.mp4").exists()


def test_view_without_a_usable_display_says_so_in_one_line(tmp_path):
    env = dict(ENV, DISPLAY=":4095")
    env.pop("WAYLAND_DISPLAY", None)
    proc = hybridsusp(["view", "passive", "--duration", "0.5"], tmp_path, env=env, timeout=60)
    line = one_error_line(proc, "cannot open a window", ":4095")
    assert "GLFW" not in proc.stderr.replace(line, "")

