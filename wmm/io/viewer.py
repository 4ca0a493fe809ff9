"""Meshcat views of a robot and of recorded runs: live viewer, animation, static HTML.

Views read a :class:`~wmm.io.record.Record`; they never recompute the dynamics (they place
the recorded configurations). The meshcat server runs in a child process that this module
starts and ends itself (``Visualizer.close()`` of meshcat 0.3.2 is broken, and its server
listens on every interface). Its web server listens on 127.0.0.1 unless told otherwise, its
command (zmq) socket always on 127.0.0.1; meshcat picks the next free ports when its default
ones are taken, and :attr:`Viewer.url` says which. The server ends with the viewer, and with
the process that started it however that process ends (even by SIGKILL).
"""

from __future__ import annotations

import atexit
import contextlib
import io
import ipaddress
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from wmm._files import atomic_write
from wmm.exceptions import InvalidArgumentError, WmmError

if TYPE_CHECKING:
    import meshcat

    from wmm.io.record import Record
    from wmm.model.robot import MobileManipulator

#: Colours (RGB hex) of the drawn paths, (executed, desired), one pair per position task.
PATH_COLORS = ((0xF07010, 0x222222), (0x1E50D8, 0x555555), (0x10A040, 0x333333))

#: Address the viewer's web server listens on by default: this machine only.
DEFAULT_HOST = "127.0.0.1"

#: Most frames an animation may have (about 17 minutes at 30 frames per second; each frame
#: takes some 8 ms and 3 kB to build, 1 kB of HTML); more is refused before anything is
#: allocated.
MAX_FRAMES = 30_000

#: Longest wait for a starting meshcat server to say where it listens [s].
SERVER_START_TIMEOUT = 120.0

# The server process: meshcat 0.3.2's ZMQWebSocketBridge with the web server's listen
# address set (meshcat's own ``app.listen(port)`` binds every interface) and the zmq socket
# on 127.0.0.1. argv: listen host, host shown in the URL, pid to watch (0: none). Its stdin
# is a pipe whose write end only the parent holds: end of file means the parent is gone.
_SERVER_SCRIPT = r"""
import functools, os, signal, sys, threading

host, url_host, parent = sys.argv[1], sys.argv[2], int(sys.argv[3])


def lifeline():
    while os.read(0, 4096):
        pass
    os._exit(0)


threading.Thread(target=lifeline, daemon=True).start()
if parent and sys.platform.startswith("linux"):
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before the call
        os._exit(0)

from meshcat.servers import zmqserver


class Bridge(zmqserver.ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        app.listen = functools.partial(app.listen, address=host)
        return app


bridge = Bridge(host="127.0.0.1")
bridge.web_url = "http://{}:{}/static/".format(url_host, bridge.fileserver_port)
print("zmq_url=" + bridge.zmq_url)
print("web_url=" + bridge.web_url, flush=True)
null = os.open(os.devnull, os.O_WRONLY)
os.dup2(null, 1)
os.dup2(null, 2)
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""


class ViewerError(WmmError, RuntimeError):
    """The meshcat server could not be started or reached."""


class ViewerExposedWarning(UserWarning):
    """The viewer's web server listens on an address other machines may reach."""


def check_host(host: str) -> str:
    """Check that ``host`` is an address (or name) of this machine a server can listen on.

    Args:
        host: An IP address or host name, e.g. ``127.0.0.1``, ``::1``, ``localhost``, or
            ``0.0.0.0`` / ``::`` for every interface.

    Returns:
        The host to write in the viewer's URL: ``host`` itself, in brackets if it is an
        IPv6 address, and the loopback address for the wildcard addresses.

    Raises:
        InvalidArgumentError: ``host`` is empty, cannot be resolved, or is not an address of
            this machine.
    """
    if not isinstance(host, str) or not host.strip():
        raise InvalidArgumentError(f"host: expected an address or name of this machine, e.g. "
                                   f"127.0.0.1 or 0.0.0.0, got {host!r}")
    for family, address in _addresses(host):
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            try:
                probe.bind(address)
            except OSError as exc:
                raise InvalidArgumentError(f"host: {host!r} ({address[0]}) is not an address "
                                           f"of this machine: {exc.strerror}") from None
    try:
        ip = ipaddress.ip_address(host.split("%")[0])
    except ValueError:
        return host
    if ip.is_unspecified:
        return DEFAULT_HOST if ip.version == 4 else "[::1]"
    return host if ip.version == 4 else f"[{host}]"


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` resolves to is a loopback address."""
    return all(ipaddress.ip_address(address[0].split("%")[0]).is_loopback
               for _, address in _addresses(host))


def _addresses(host: str) -> list[tuple[int, tuple]]:
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise InvalidArgumentError(f"host: cannot resolve {host!r}: {exc}") from None
    return list(dict.fromkeys((info[0], info[4]) for info in infos))


class Viewer:
    """A meshcat viewer of one robot, owning its server process.

    Use it as a context manager (or call :meth:`close`); it also closes at interpreter exit,
    and its server ends when the process that started it ends, however it ends.

    Args:
        robot: The robot to show (its visual geometry).
        zmq_url: Connect to a running meshcat server instead of starting one, e.g.
            ``tcp://127.0.0.1:6000``.
        host: Address the started server's web page listens on; ``127.0.0.1`` (this machine
            only) by default, ``0.0.0.0`` for every IPv4 interface. An address that is not a
            loopback one gets a :class:`ViewerExposedWarning`: whoever reaches it can watch
            the scene. The command socket listens on 127.0.0.1 whatever ``host`` is.

    Raises:
        InvalidArgumentError: The robot has no visual geometry, ``host`` is not an address of
            this machine, or ``host`` is given with ``zmq_url``.
        ViewerError: The server could not be started or reached.
    """

    def __init__(self, robot: MobileManipulator, zmq_url: str | None = None,
                 host: str | None = None) -> None:
        import meshcat
        from pinocchio.visualize import MeshcatVisualizer

        if robot.visual_model is None:
            raise InvalidArgumentError("robot: has no visual geometry to show")
        if zmq_url is not None and host is not None:
            raise InvalidArgumentError("host: sets the address of a server this viewer "
                                       "starts; it cannot be given with zmq_url")
        self.robot = robot
        self._server: subprocess.Popen | None = None
        self._closed = False
        self._owner = os.getpid()
        atexit.register(self.close)  # before the server exists: no moment without a cleanup
        try:
            if zmq_url is None:
                host = DEFAULT_HOST if host is None else host
                url_host = check_host(host)
                if not is_loopback(host):
                    warnings.warn(ViewerExposedWarning(
                        f"the meshcat viewer listens on {host}, not a loopback address: "
                        "whoever reaches this machine on its port can watch the scene"),
                        stacklevel=2)
                self.meshcat: meshcat.Visualizer = meshcat.Visualizer(
                    window=_window(*self._start_server(host, url_host)))
            else:
                with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
                    try:
                        self.meshcat = meshcat.Visualizer(zmq_url=zmq_url)
                    except Exception as exc:  # zmq
                        raise ViewerError(f"could not reach a meshcat server: {exc}") from exc
            self.viz = MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)
            self.viz.initViewer(viewer=self.meshcat)
            self.viz.loadViewerModel(rootNodeName=robot.name or "robot")
            self.viz.displayCollisions(False)
        except BaseException:  # Ctrl-C or a failure half-way: the server ends now
            self.close()
            raise

    def _start_server(self, host: str, url_host: str) -> tuple[str, str]:
        """Start the server process; return its zmq and web URLs once it listens."""
        import meshcat

        main_thread = threading.current_thread() is threading.main_thread()
        env = dict(os.environ)  # meshcat's own launcher also puts meshcat on the path
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [
            env.get("PYTHONPATH"), str(Path(meshcat.__file__).parent.parent)]))
        with tempfile.TemporaryFile() as errors:
            # The server watches its stdin (a pipe only this process writes to) and, when
            # started from the main thread, gets SIGTERM when this process dies
            # (PR_SET_PDEATHSIG follows the thread that started it, so not from others).
            self._server = subprocess.Popen(
                [sys.executable, "-u", "-c", _SERVER_SCRIPT, host, url_host,
                 str(os.getpid() if main_thread else 0)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=errors, env=env,
                start_new_session=True)  # Ctrl-C in a terminal or notebook is not for it
            lines = _read_lines(self._server, 2, SERVER_START_TIMEOUT)
            if len(lines) < 2 or not lines[0].startswith("zmq_url="):
                errors.seek(0)
                detail = errors.read().decode(errors="replace").strip().splitlines()
                raise ViewerError(f"the meshcat server did not start (exit code "
                                  f"{self._server.poll()}): "
                                  f"{detail[-1] if detail else 'no output'}")
        assert self._server.stdout is not None  # stdout=PIPE
        self._server.stdout.close()
        return lines[0].removeprefix("zmq_url="), lines[1].removeprefix("web_url=")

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

    def draw_paths(self, result: Record) -> None:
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

    def animation(self, result: Record, speed: float = 1.0, fps: float = 30.0):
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

    def play(self, result: Record, speed: float = 1.0, fps: float = 30.0,
             repetitions: int = 1) -> int:
        """Show a recorded run: paths, start pose, animation. Returns the number of frames."""
        frame_count(result, speed, fps)  # a bad speed or fps is refused before any drawing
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
        """End the meshcat server process (and its process group) and the zmq socket.

        A process forked from the one that started the viewer leaves the server alone.
        """
        if self._closed or os.getpid() != self._owner:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self.meshcat.window.zmq_socket.close(linger=0)
        server = self._server
        if server is None:
            return
        if server.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(server.pid, signal.SIGTERM)
            try:
                server.wait(timeout=5)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(server.pid, signal.SIGKILL)
                server.wait(timeout=5)
        for stream in (server.stdin, server.stdout):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()

    @property
    def server_pid(self) -> int | None:
        """Process id of the meshcat server this viewer started (None if it connected)."""
        return None if self._server is None else self._server.pid

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _window(zmq_url: str, web_url: str) -> meshcat.visualizer.ViewerWindow:
    """A meshcat window on a server whose URLs are known: one zmq connection, no printing.

    (meshcat's own window, given a zmq URL, asks the server for the web URL and then drops
    that first connection unclosed.)
    """
    from meshcat.visualizer import ViewerWindow

    window = ViewerWindow.__new__(ViewerWindow)
    window.server_proc, window.zmq_url, window.web_url = None, zmq_url, web_url
    window.connect_zmq()
    return window


def _read_lines(process: subprocess.Popen, count: int, timeout: float) -> list[str]:
    """The first ``count`` lines ``process`` writes to stdout.

    Fewer if it closes its stdout or ``timeout`` [s] passes first.
    """
    assert process.stdout is not None  # stdout=PIPE
    fd, data = process.stdout.fileno(), b""
    deadline = time.monotonic() + timeout
    while data.count(b"\n") < count:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
            break
        chunk = os.read(fd, 4096)
        if not chunk:
            break
        data += chunk
    complete = data.decode(errors="replace").split("\n")[:-1]
    return [line.strip() for line in complete[:count]]


def _on_ground(xy: np.ndarray) -> np.ndarray:
    return np.column_stack((xy, np.zeros(len(xy))))


def frame_count(result: Record, speed: float = 1.0, fps: float = 30.0) -> int:
    """Number of frames of an animation of ``result`` at ``speed`` x real time and ``fps``.

    Args:
        result: The recorded run.
        speed: Playback speed relative to real time.
        fps: Frames per second of the animation [1/s].

    Raises:
        InvalidArgumentError: ``speed`` or ``fps`` is not a positive number, or the
            animation would have more than :data:`MAX_FRAMES` frames.
    """
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(fps) and fps > 0):
        raise InvalidArgumentError(f"speed, fps: expected positive numbers, got {speed}, {fps}")
    span = float(result.t[-1] - result.t[0])
    with np.errstate(all="ignore"):  # what np.arange(t0, t1 + 1e-12, speed / fps) counts
        slots = np.float64(result.t[-1] + 1e-12 - result.t[0]) / np.float64(speed / fps)
    if not slots <= MAX_FRAMES:
        raise InvalidArgumentError(
            f"speed, fps: a {span:.6g} s run at speed {speed:g} x real time and {fps:g} "
            f"frames per second makes {slots:.3g} frames, more than the {MAX_FRAMES} an "
            "animation may have; raise the speed or lower the fps")
    return max(1, int(np.ceil(slots)))


def frame_indices(result: Record, speed: float = 1.0, fps: float = 30.0) -> np.ndarray:
    """Indices of the samples shown by an animation at ``speed`` x real time and ``fps``.

    One per frame, the first sample at or after the frame's time: a sample is repeated when
    frames come faster than samples (slow motion, a coarse recording), so that the animation
    keeps its speed.

    Raises:
        InvalidArgumentError: As :func:`frame_count`, before anything is allocated.
    """
    frame_count(result, speed, fps)
    times = np.arange(result.t[0], result.t[-1] + 1e-12, speed / fps)
    return np.clip(np.searchsorted(result.t, times - 1e-9), 0, len(result.t) - 1)


def export_html(robot: MobileManipulator, result: Record, path: str | Path, speed: float = 1.0,
                fps: float = 30.0) -> int:
    """Write a self-contained HTML animation of ``result``; returns the number of frames."""
    frame_count(result, speed, fps)  # refused before a server starts
    with Viewer(robot) as viewer:
        frames = viewer.play(result, speed, fps)
        viewer.save_html(path)
    return frames
