"""Meshcat views of a robot and of recorded runs: live viewer, animation, static HTML.

Views read a :class:`~wmm.result.Result`; they never recompute the dynamics (they place
the recorded configurations). The meshcat server runs in a child process that this module
starts and ends itself (``Visualizer.close()`` of meshcat 0.3.2 is broken); meshcat picks the
next free port when its default one is taken, and :attr:`Viewer.url` says which.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import signal
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from wmm._io import atomic_write
from wmm.exceptions import InvalidArgumentError, WmmError

if TYPE_CHECKING:
    import meshcat

    from wmm.result import Result
    from wmm.robot import MobileManipulator

#: Colours (RGB hex) of the drawn paths, (executed, desired), one pair per position task.
PATH_COLORS = ((0xF07010, 0x222222), (0x1E50D8, 0x555555), (0x10A040, 0x333333))


class ViewerError(WmmError, RuntimeError):
    """The meshcat server could not be started or reached."""


class Viewer:
    """A meshcat viewer of one robot, owning its server process.

    Use it as a context manager (or call :meth:`close`); it also closes at interpreter exit.

    Args:
        robot: The robot to show (its visual geometry).
        zmq_url: Connect to a running meshcat server instead of starting one, e.g.
            ``tcp://127.0.0.1:6000``.
    """

    def __init__(self, robot: MobileManipulator, zmq_url: str | None = None) -> None:
        import meshcat
        from pinocchio.visualize import MeshcatVisualizer

        if robot.visual_model is None:
            raise InvalidArgumentError("robot: has no visual geometry to show")
        self.robot = robot
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            try:
                self.meshcat: meshcat.Visualizer = meshcat.Visualizer(zmq_url=zmq_url)
            except Exception as exc:  # zmq or the server subprocess
                raise ViewerError(f"could not start or reach a meshcat server: {exc}") from exc
        self._server = getattr(self.meshcat.window, "server_proc", None)
        self._closed = False
        atexit.register(self.close)
        self.viz = MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)
        self.viz.initViewer(viewer=self.meshcat)
        self.viz.loadViewerModel(rootNodeName=robot.name or "robot")
        self.viz.displayCollisions(False)

    @property
    def url(self) -> str:
        """The viewer's web address."""
        return self.meshcat.url()

    def display(self, q: np.ndarray, frames: bool = True) -> None:
        """Place the robot at configuration ``q``; with ``frames``, draw the E and C frames."""
        q = self.robot.check_q(q)
        if frames and not self.viz.display_frames:
            self.viz.displayFrames(True, frame_ids=list(self.robot.frame_ids), axis_length=0.15,
                                   axis_width=3)
        self.viz.display(q)

    def draw_paths(self, result: Result) -> None:
        """Draw the executed and desired paths of the position tasks.

        Planar ones go on the ground: for the paper's stack, E in 3-D and C on the floor.
        """
        import meshcat.geometry as mg

        for index, task in enumerate(result.meta.get("tasks", [])):
            axes = task.get("axes")
            if task.get("kind") not in ("FramePosition", "PlanarPoint") or axes not in (
                    "xyz", "xy"):
                continue
            rows = task["rows"]
            for kind, values in (("", result.x), ("_desired", result.xd)):
                points = values[:, rows]
                if axes == "xy":
                    points = _on_ground(points)
                points = points[np.all(np.isfinite(points), axis=1)]
                if len(points) < 2:
                    continue
                color = PATH_COLORS[index % len(PATH_COLORS)][1 if kind else 0]
                self.meshcat["paths"][f"{task['slug']}{kind}"].set_object(mg.Line(
                    mg.PointsGeometry(np.ascontiguousarray(points.T, dtype=np.float32)),
                    mg.LineBasicMaterial(color=color, linewidth=2)))

    def animation(self, result: Result, speed: float = 1.0, fps: float = 30.0):
        """Return the meshcat animation of a recorded run.

        Frames are taken every ``speed / fps`` seconds of simulated time, so the animation
        plays at ``speed`` times real time.

        Args:
            result: The recorded run.
            speed: Playback speed relative to real time.
            fps: Frames per second of the animation.

        Returns:
            A ``meshcat.animation.Animation``.
        """
        from meshcat.animation import Animation

        indices = frame_indices(result, speed, fps)
        anim = Animation(default_framerate=fps)
        viewer = self.viz.viewer
        try:
            for frame, k in enumerate(indices):
                with anim.at_frame(self.meshcat, frame) as recording:
                    self.viz.viewer = recording  # the visualizer's transforms go into frames
                    self.viz.display(result.q_pin[k])
        finally:
            self.viz.viewer = viewer
        return anim

    def play(self, result: Result, speed: float = 1.0, fps: float = 30.0,
             repetitions: int = 1) -> int:
        """Show a recorded run: paths, start pose, animation. Returns the number of frames."""
        self.draw_paths(result)
        self.display(result.q_pin[0])
        anim = self.animation(result, speed, fps)
        self.meshcat.set_animation(anim, play=True, repetitions=repetitions)
        return len(frame_indices(result, speed, fps))

    def static_html(self) -> str:
        """Return the scene (with its animation) as one self-contained HTML page."""
        return self.meshcat.static_html()

    def save_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` to ``path`` (through a temporary file)."""
        html = self.static_html()
        return atomic_write(Path(path), lambda f: f.write(html.encode()))

    def close(self) -> None:
        """End the meshcat server process (and its process group) and the zmq socket."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self.meshcat.window.zmq_socket.close(linger=0)
        server = self._server
        if server is not None and server.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(server.pid, signal.SIGTERM)
            try:
                server.wait(timeout=5)
            except Exception:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(server.pid, signal.SIGKILL)
                server.wait(timeout=5)
        for stream in (getattr(server, "stdout", None), getattr(server, "stderr", None)):
            if stream is not None:
                stream.close()

    @property
    def server_pid(self) -> int | None:
        """Process id of the meshcat server this viewer started (None if it connected)."""
        return None if self._server is None else self._server.pid

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _on_ground(xy: np.ndarray) -> np.ndarray:
    return np.column_stack((xy, np.zeros(len(xy))))


def frame_indices(result: Result, speed: float = 1.0, fps: float = 30.0) -> np.ndarray:
    """Indices of the samples shown by an animation at ``speed`` x real time and ``fps``."""
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(fps) and fps > 0):
        raise InvalidArgumentError(f"speed, fps: expected positive numbers, got {speed}, {fps}")
    times = np.arange(result.t[0], result.t[-1] + 1e-12, speed / fps)
    return np.unique(np.clip(np.searchsorted(result.t, times - 1e-9), 0, len(result.t) - 1))


def export_html(robot: MobileManipulator, result: Result, path: str | Path, speed: float = 1.0,
                fps: float = 30.0) -> int:
    """Write a self-contained HTML animation of ``result``; returns the number of frames."""
    with Viewer(robot) as viewer:
        frames = viewer.play(result, speed, fps)
        viewer.save_html(path)
    return frames
