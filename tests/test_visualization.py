"""Meshcat views, checked in a real browser (Debian's chromium, software WebGL)."""

from __future__ import annotations

import base64
import os
import re
import shutil
import signal
import subprocess

import numpy as np
import pytest
import umsgpack
from click.testing import CliRunner
from PIL import Image

import wmm
from controllers import TaskSpaceComputedTorque
from wmm import paper
from wmm.cli import main
from wmm.exceptions import InvalidArgumentError
from wmm.io.viewer import MAX_FRAMES, Viewer, export_html, frame_count, frame_indices

Q0 = np.array(wmm.scenarios.PAPER_QP0)
CHROMIUM = shutil.which("chromium")
FLAGS = ["--headless", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
         "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--window-size=900,700",
         "--virtual-time-budget=6000"]


@pytest.fixture(scope="module")
def run(robot):
    ctrl = TaskSpaceComputedTorque(robot, wmm.trajectories.paper_line())
    return wmm.simulate(robot, ctrl, paper.q_from_paper(robot, Q0), np.zeros(5), 3.0, 1e-3)


@pytest.fixture(scope="module")
def html(robot, run, tmp_path_factory):
    path = tmp_path_factory.mktemp("html") / "run.html"
    frames = export_html(robot, run, path)
    return path, frames


@pytest.fixture()
def chromium():
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is not installed: .ci/run must install Debian's chromium")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return CHROMIUM


def screenshot(chromium: str, url: str, tmp_path, attempts: int = 3) -> np.ndarray:
    """Chromium's screenshot of ``url``. Headless chromium now and then hangs before it
    writes one (seen once in a CI run, a quiet machine): such a chromium is killed after
    60 s and started again, up to ``attempts`` times; the page is the same each time."""
    for attempt in range(attempts):
        out = tmp_path / f"shot{len(list(tmp_path.iterdir()))}.png"
        profile = tmp_path / f"profile{len(list(tmp_path.iterdir()))}"
        process = subprocess.Popen([chromium, *FLAGS, f"--user-data-dir={profile}",
                                    f"--screenshot={out}", url], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, start_new_session=True)
        try:
            _, err = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # chromium and every process it started
            process.communicate()
            if attempt == attempts - 1:
                raise
            continue
        assert process.returncode == 0, err.decode(errors="replace")[-2000:]
        return np.asarray(Image.open(out).convert("RGB")).astype(int)
    raise AssertionError("unreachable")


def robot_pixels(image: np.ndarray) -> int:
    """Pixels of the links' orange and the end effector's red: warm, saturated colours that
    neither the background gradient, the grid nor the axes have."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return int(np.count_nonzero((r > 120) & (r > 1.5 * g) & (r > 2.5 * b)))


def _commands(html_text: str) -> list[dict]:
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html_text)
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def test_animation_has_the_recorded_number_of_frames(html, run):
    path, frames = html
    expected = frame_indices(run, speed=1.0, fps=30.0)
    assert frames == len(expected) == 91  # 3 s at 30 frames per second, both ends included
    animations = [c for c in _commands(path.read_text()) if c["type"] == "set_animation"]
    assert len(animations) == 1
    tracks = [track for clip in animations[0]["animations"]
              for track in clip["clip"]["tracks"]]
    assert tracks and {len(track["keys"]) for track in tracks} == {frames}


def test_html_has_no_network_loads(html):
    text = html[0].read_text()
    assert re.findall(r'fetch\("(?!data:)', text) == []
    assert re.findall(r'<script[^>]+src=', text) == []
    assert re.findall(r'<link[^>]+href=', text) == []
    assert re.findall(r'(?:src|href)\s*=\s*["\']https?:', text) == []
    assert "MeshCat.Viewer" in text  # the viewer itself is inlined


def test_the_exported_html_draws_the_robot(chromium, html, tmp_path):
    with Viewer(wmm.paper_robot()) as viewer:
        viewer.viz.viewer["/"].delete()  # an empty scene: background, grid and axes only
        empty_path = tmp_path / "empty.html"
        viewer.save_html(empty_path)
    empty_image = screenshot(chromium, empty_path.as_uri(), tmp_path)
    drawn = robot_pixels(screenshot(chromium, html[0].as_uri(), tmp_path))
    assert empty_image.std() > 10  # the viewer did render: the background gradient and grid
    assert robot_pixels(empty_image) < 20
    assert drawn > 400


def test_the_live_viewer_draws_the_robot(chromium, robot, tmp_path):
    with Viewer(robot) as viewer:
        viewer.display(paper.q_from_paper(robot, Q0))
        image = screenshot(chromium, viewer.url, tmp_path)
    assert robot_pixels(image) > 400


def test_the_server_ends_with_the_viewer_and_a_taken_port_moves_on(robot):
    with Viewer(robot) as first, Viewer(robot) as second:
        pids = first.server_pid, second.server_pid
        assert first.url != second.url  # the second server took the next free ports
        for pid in pids:
            os.kill(pid, 0)  # alive
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_cli_animate_view_and_simulate_viz(run, tmp_path):
    run.save(tmp_path / "run", plots=False)
    runner = CliRunner()
    result = runner.invoke(main, ["animate", str(tmp_path / "run" / "results.npz"), "--html",
                                  str(tmp_path / "out.html"), "--fps", "10"])
    assert result.exit_code == 0, result.output
    assert "31 frames" in result.output and (tmp_path / "out.html").stat().st_size > 100_000
    result = runner.invoke(main, ["view", "--no-wait"])
    assert result.exit_code == 0 and "viewer: http://127.0.0.1:" in result.output
    result = runner.invoke(main, ["simulate", "--duration", "0.5", "--viz", "--no-wait",
                                  "--no-plots", "--no-progress", "--out", str(tmp_path / "s")])
    assert result.exit_code == 0, result.output
    assert "viewer: http://" in result.output and "16 frames" in result.output
    result = runner.invoke(main, ["animate", str(tmp_path / "missing.npz"), "--html", "x.html"])
    assert result.exit_code == 2


@pytest.mark.parametrize(("speed", "fps", "count"), [(1e-9, 30.0, "9e+10"),
                                                     (1.0, 1e12, "3e+12"),
                                                     (1e-300, 1e300, "inf"),
                                                     (1e-4, 30.0, "9e+05")])
def test_too_many_frames_are_refused_before_anything_is_allocated(run, speed, fps, count):
    import tracemalloc

    tracemalloc.start()
    try:
        with pytest.raises(InvalidArgumentError, match=rf"^speed, fps: .* makes {re.escape(count)} "
                           rf"frames, more than the {MAX_FRAMES}"):
            frame_indices(run, speed, fps)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000  # [B]; 9e5 frame times alone would be 7.2 MB


def test_the_frame_limit_is_inclusive(run):
    span = run.t[-1] - run.t[0]
    step = span / (MAX_FRAMES - 0.5)  # speed / fps [s] giving MAX_FRAMES frames
    slots = np.arange(run.t[0], run.t[-1] + 1e-12, step)
    assert frame_count(run, step, 1.0) == len(slots) == MAX_FRAMES
    assert len(frame_indices(run, step, 1.0)) == MAX_FRAMES
    with pytest.raises(InvalidArgumentError):
        frame_count(run, span / (MAX_FRAMES + 0.5), 1.0)  # MAX_FRAMES + 1 frames


def test_cli_refuses_too_many_frames_in_one_line(run, tmp_path):
    run.save(tmp_path / "run", plots=False)
    runner = CliRunner()
    for options in (["--speed", "1e-9", "--no-wait"], ["--fps", "1e12", "--html",
                                                      str(tmp_path / "x.html")]):
        result = runner.invoke(main, ["animate", str(tmp_path / "run"), *options])
        assert result.exit_code == 2, result.output
        assert "Invalid value for --speed/--fps" in result.output
        assert f"frames, more than the {MAX_FRAMES}" in result.output
        assert "Traceback" not in result.output and not (tmp_path / "x.html").exists()
    result = runner.invoke(main, ["simulate", "--duration", "0.5", "--viz", "--speed", "1e-9",
                                  "--no-wait", "--no-plots", "--no-progress", "--out",
                                  str(tmp_path / "s")])
    assert result.exit_code == 2, result.output
    assert "Invalid value for --speed" in result.output and "1.5e+10 frames" in result.output
    assert "the run is saved" in result.output and (tmp_path / "s" / "results.npz").exists()


@pytest.mark.parametrize(("every", "speed"), [(50, 1.0), (1, 0.01)])
def test_slow_motion_and_coarse_recordings_keep_their_speed(run, every, speed):
    from types import SimpleNamespace

    recorded = SimpleNamespace(t=run.t[::every])  # every 50th: a sample each 0.05 s
    indices = frame_indices(recorded, speed, 30.0)
    span = recorded.t[-1] - recorded.t[0]
    assert (len(indices) - 1) / 30.0 == pytest.approx(span / speed)  # [s] of playback
    for k in range(0, len(indices), max(1, len(indices) // 200)):
        frame_time = recorded.t[0] + k * speed / 30.0
        expected = next(i for i, t in enumerate(recorded.t) if t >= frame_time - 1e-9)
        assert indices[k] == expected
