"""``hybridsusp view``: the interactive viewer, without a display (one line, exit 2) and under a
virtual X display (Debian's ``xvfb``): it opens, keeps wall-clock pace, and its window shows the rig."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # runs the viewer under a virtual X display


def no_display_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def test_without_a_display_view_fails_with_one_line_pointing_to_render(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "view", "hybrid"], cwd=tmp_path,
                          env=no_display_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("hybridsusp: error:") and "display" in lines[0] and "hybridsusp render" in lines[0]


def read_xwd(data: bytes) -> np.ndarray:
    """An X window dump (``xwd``, ZPixmap, 24 or 32 bits per pixel) as an RGB array."""
    header = np.frombuffer(data[:100], dtype=">u4").astype(int)
    header_size, version, pixmap_format, _, width, height = header[:6]
    byte_order, bits_per_pixel, bytes_per_line = header[7], header[11], header[12]
    assert version == 7 and pixmap_format == 2 and bits_per_pixel in (24, 32), header[:12]
    start = header_size + 12 * header[19]  # after the colour map
    size = bits_per_pixel // 8
    rows = np.frombuffer(data[start : start + bytes_per_line * height], dtype=np.uint8).reshape(height, bytes_per_line)
    pixels = rows[:, : width * size].reshape(height, width, size).astype(np.uint32)
    order = range(size) if byte_order == 0 else range(size - 1, -1, -1)
    value = sum(pixels[..., i] << (8 * k) for k, i in enumerate(order))
    masks = [int(m) for m in header[14:17]]
    return np.stack([((value & m) >> (m.bit_length() - 8)).astype(np.uint8) for m in masks], axis=-1)


@pytest.fixture
def virtual_display():
    """A fresh Xvfb server on a free display number (Xvfb picks it: -displayfd)."""
    missing = [tool for tool, package in (("Xvfb", "xvfb"), ("xwd", "x11-apps")) if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"no virtual X display: {', '.join(missing)} not installed (Debian packages xvfb, x11-apps)")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    os.close(write)
    with os.fdopen(read) as announced:
        number = announced.readline().strip()
    if not number:
        server.kill()
        pytest.skip(f"Xvfb did not start: {server.communicate()[1].decode(errors='replace').strip()[-300:]}")
    yield f":{number}"
    server.terminate()
    server.wait(timeout=10)


def open_view(display: str, cwd, *args: str) -> subprocess.Popen:
    """``hybridsusp view hybrid ARGS`` on ``display``, returned once its window is up."""
    viewer = subprocess.Popen([sys.executable, "-m", "hybridsusp_mj.cli", "view", "hybrid", *args], cwd=cwd,
                              env=dict(os.environ, DISPLAY=display), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    opened = viewer.stdout.readline()
    if opened.strip() != "viewer open":
        viewer.kill()
        pytest.fail(f"the viewer did not open: {opened!r} {viewer.communicate()[1]}")
    return viewer


def finish(viewer: subprocess.Popen) -> tuple[float, float, str]:
    """Wait for the viewer to close; its simulated and (pauses excluded) wall-clock seconds and
    what it printed."""
    try:
        out, err = viewer.communicate(timeout=120)
    finally:
        if viewer.poll() is None:
            viewer.kill()
    assert viewer.returncode == 0, err
    assert "Traceback" not in err and "Error" not in err, err
    found = re.search(r"([\d.]+) s simulated in ([\d.]+) s wall-clock", out)
    assert found, out
    return float(found[1]), float(found[2]), out


def test_view_keeps_pace_and_its_window_shows_the_rig(virtual_display, tmp_path):
    viewer = open_view(virtual_display, tmp_path, "--duration", "2")
    time.sleep(1.0)  # half way through the run
    shot = subprocess.run(["xwd", "-root", "-silent", "-display", virtual_display], capture_output=True,
                          timeout=30, check=True).stdout
    simulated, wall, _ = finish(viewer)
    assert simulated == pytest.approx(2.0, abs=1e-3)
    assert wall == pytest.approx(2.0, rel=0.10)

    image = read_xwd(shot).astype(int)
    assert image.std() > 20.0, "blank screen"
    red, green, blue = image[..., 0], image[..., 1], image[..., 2]
    # the damper's orange (material "damper", rgba 0.80 0.45 0.10) under the stage's lights
    damper = (red > 150) & (green > 90) & (blue < 70) & (red > green)
    assert damper.sum() > 500, f"the damper is not in the window ({damper.sum()} orange pixels)"


def test_space_pauses_and_backspace_restarts_from_the_keyframe(virtual_display, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool not installed (Debian package xdotool): no key presses to send")

    def key(name: str) -> None:
        subprocess.run(["xdotool", "key", name], env=dict(os.environ, DISPLAY=virtual_display), check=True,
                       timeout=30)

    viewer = open_view(virtual_display, tmp_path, "--duration", "4")  # room for the keys on a busy machine
    opened = time.perf_counter()
    time.sleep(0.5)
    key("space")
    time.sleep(1.0)  # paused
    key("space")
    time.sleep(0.5)
    key("BackSpace")  # the run starts again: 4 s more from the keyframe
    simulated, wall, out = finish(viewer)
    elapsed = time.perf_counter() - opened
    events = re.findall(r"viewer (paused at|resumed|restarted at) ?([\d.]*)", out)
    assert [name for name, _ in events] == ["paused at", "resumed", "restarted at"], out
    paused_at, restarted_at = float(events[0][1]), float(events[2][1])
    assert 0.2 < paused_at < restarted_at < 4.0, out
    assert simulated == pytest.approx(restarted_at + 4.0, abs=0.05), out
    assert wall == pytest.approx(simulated, rel=0.10), "the paced time is the simulated time"
    assert elapsed > wall + 0.9, "the pause did not stop the simulation"
