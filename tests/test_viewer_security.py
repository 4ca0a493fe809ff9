"""The meshcat server a viewer starts: where it listens, and that it never outlives its parent.

Listening sockets are read from the server process itself (psutil, a dependency of Dask's
distributed); the lifetime tests kill or interrupt a real child process and wait, with a
deadline, for the server to vanish.
"""

from __future__ import annotations

import ipaddress
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import uuid
import warnings
from pathlib import Path

import psutil
import pytest
from click.testing import CliRunner
from conftest import default_signals

from wmm.cli import main
from wmm.exceptions import InvalidArgumentError
from wmm.io.viewer import Viewer, ViewerExposedWarning

DEADLINE = 60.0  # [s] for any awaited event; generous for a loaded machine


def listening(pid: int) -> set[tuple[str, int]]:
    """The (address, port) pairs the process listens on with TCP."""
    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("tcp")
            if c.status == psutil.CONN_LISTEN}


def web_port(url: str) -> int:
    return int(url.rsplit(":", 1)[1].split("/")[0])


def gone(pid: int) -> bool:
    """Whether the process has ended (a zombie nobody reaped has ended too)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def wait_until(condition, what: str, timeout: float = DEADLINE) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not after {timeout:g} s")
        time.sleep(0.05)  # a poll interval, not a wait for the event


def read_until(process: subprocess.Popen, marker: str, timeout: float = DEADLINE) -> str:
    """Read the child's stdout until a line starts with ``marker``; return that line."""
    lines: list[str] = []
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not selector.select(deadline - time.monotonic()):
                continue
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith(marker):
                return line.strip()
    process.kill()
    raise AssertionError(f"{marker!r} never appeared: {lines}; stderr: "
                         f"{process.communicate(timeout=DEADLINE)[1][-2000:]}")


def processes_with(token: str, exclude: int) -> list[int]:
    """Live processes whose environment holds ``token`` (the child's and its server's)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != exclude:
            try:
                environ = (entry / "environ").read_bytes()
            except OSError:
                continue
            if token.encode() in environ and not gone(int(entry.name)):
                found.append(int(entry.name))
    return found


def interface_address() -> str | None:
    """An IPv4 address of this machine that is not a loopback one, if there is one."""
    for addresses in psutil.net_if_addrs().values():
        for address in addresses:
            if address.family == socket.AF_INET and not ipaddress.ip_address(
                    address.address).is_loopback:
                return address.address
    return None


def ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as probe:
            probe.bind(("::1", 0))
    except OSError:
        return False
    return True


# --------------------------------------------------------------------------- listening
def test_the_server_listens_on_loopback_only(robot):
    with Viewer(robot) as viewer:
        sockets = listening(viewer.server_pid)
        assert urllib.request.urlopen(viewer.url, timeout=DEADLINE).status == 200
    assert viewer.url.startswith("http://127.0.0.1:")
    assert ("127.0.0.1", web_port(viewer.url)) in sockets  # the web page
    assert len(sockets) >= 2  # and the zmq command socket
    assert {address for address, _ in sockets} <= {"127.0.0.1", "::1"}, sockets


EXPOSED = [pytest.param("0.0.0.0", True, id="every-ipv4-interface"),
           pytest.param(interface_address(), True, id="an-interface",
                        marks=pytest.mark.skipif(interface_address() is None,
                                                 reason="no non-loopback IPv4 address")),
           pytest.param("::1", False, id="ipv6-loopback",
                        marks=pytest.mark.skipif(not ipv6_loopback(), reason="no IPv6")),
           pytest.param("localhost", False, id="a-name")]


@pytest.mark.parametrize(("host", "exposed"), EXPOSED)
def test_the_web_page_follows_an_explicit_host(robot, host, exposed):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viewer = Viewer(robot, host=host)
    with viewer:
        sockets = listening(viewer.server_pid)
        port = web_port(viewer.url)
        shown = viewer.url.split("//")[1].rsplit(":", 1)[0].strip("[]")
        assert urllib.request.urlopen(viewer.url, timeout=DEADLINE).status == 200
        if host != "0.0.0.0":
            assert shown == host
    expected = {info[4][0] for info in socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)}
    assert {address for address, p in sockets if p == port} == expected
    assert {address for address, p in sockets if p != port} == {"127.0.0.1"}  # zmq stays local
    exposures = [w for w in caught if issubclass(w.category, ViewerExposedWarning)]
    assert len(exposures) == (1 if exposed else 0)
    if exposed:
        assert host in str(exposures[0].message) and "watch" in str(exposures[0].message)


@pytest.mark.parametrize("host", ["", "no-such-host.invalid", "203.0.113.7"])
def test_a_host_that_is_not_this_machine_is_refused(robot, host):
    with pytest.raises(InvalidArgumentError, match=r"^host: "):
        Viewer(robot, host=host)


def test_a_host_cannot_go_with_a_zmq_url(robot):
    with pytest.raises(InvalidArgumentError, match=r"^host: .*zmq_url"):
        Viewer(robot, zmq_url="tcp://127.0.0.1:6000", host="127.0.0.1")


def test_cli_host(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["view", "--no-wait", "--host", "localhost"])
    assert result.exit_code == 0 and "viewer: http://localhost:" in result.output
    with pytest.warns(ViewerExposedWarning):
        result = runner.invoke(main, ["view", "--no-wait", "--host", "0.0.0.0"])
    assert result.exit_code == 0, result.output
    for command in (["view"], ["animate", str(tmp_path)],
                    ["simulate", "--viz", "--out", str(tmp_path / "s")]):
        result = runner.invoke(main, [*command, "--no-wait", "--host", "203.0.113.7"])
        assert result.exit_code == 2, result.output
        assert "Invalid value for '--host'" in result.output
        assert "not an address of this machine" in result.output
        assert "Traceback" not in result.output


# --------------------------------------------------------------------------- lifetime
# A child that starts a viewer (in its main thread or another one) and says its server's pid.
STARTS_A_VIEWER = """
import sys, threading
import wmm
from wmm.io.viewer import Viewer

viewers = []
start = lambda: viewers.append(Viewer(wmm.paper_robot()))
if sys.argv[1] == "thread":
    worker = threading.Thread(target=start)
    worker.start()
    worker.join()
else:
    start()
print("server", viewers[0].server_pid, flush=True)
sys.stdin.read()
"""


def child(script: str, *args: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *args], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_signals, env=env)


@pytest.mark.process
@pytest.mark.parametrize("thread", ["main", "thread"])
def test_the_server_ends_when_its_parent_is_killed(thread):
    parent = child(STARTS_A_VIEWER, thread)
    server = int(read_until(parent, "server ").split()[1])
    assert not gone(server)
    assert server in {p.pid for p in psutil.Process(parent.pid).children()}
    parent.kill()
    parent.communicate(timeout=DEADLINE)
    assert parent.returncode == -signal.SIGKILL
    wait_until(lambda: gone(server), f"the server {server} outlived its SIGKILLed parent")


# A child that starts a viewer and, interrupted, keeps the exception (and so the frames of the
# interrupted start-up, as IPython does with sys.last_value) and lives on, like a notebook.
INTERRUPTED_AT_START = """
import os, sys
import wmm
from wmm.io.viewer import Viewer

robot = wmm.paper_robot()
os.environ["WMM_TEST_PARENT"] = str(os.getpid())
try:
    Viewer(robot)
    print("started", flush=True)
except KeyboardInterrupt as exc:
    kept = exc
    print("interrupted", flush=True)
sys.stdin.read()
"""

# The server process (a Python child of that child) announces that it is starting by writing
# its pid to the file WMM_TEST_STARTING names, then holds before it prints its first line
# until the file WMM_TEST_HOLD names exists: the viewer is still waiting for it.
HOLD = """
import os, time

if os.environ.get("WMM_TEST_HOLD") and str(os.getppid()) == os.environ.get("WMM_TEST_PARENT"):
    with open(os.environ["WMM_TEST_STARTING"] + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(os.environ["WMM_TEST_STARTING"] + ".tmp", os.environ["WMM_TEST_STARTING"])
    while not os.path.exists(os.environ["WMM_TEST_HOLD"]):
        time.sleep(0.02)
"""


@pytest.mark.process
def test_ctrl_c_while_the_server_starts_leaves_no_server(tmp_path):
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "sitecustomize.py").write_text(HOLD)
    starting, release, token = tmp_path / "starting", tmp_path / "release", uuid.uuid4().hex
    env = {**os.environ, "WMM_TEST_TOKEN": token, "WMM_TEST_HOLD": str(release),
           "WMM_TEST_STARTING": str(starting),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path / "site"),
                                                       os.environ.get("PYTHONPATH")]))}
    parent = child(INTERRUPTED_AT_START, env=env)
    try:
        wait_until(starting.exists, "the server never said it was starting")
        server = int(starting.read_text())
        parent.send_signal(signal.SIGINT)
        read_until(parent, "interrupted")
        wait_until(lambda: gone(server), f"the server {server} outlived an interrupted start")
        release.touch()  # a server still there would now start up and serve
        wait_until(lambda: not processes_with(token, exclude=parent.pid),
                   "a server outlived an interrupted start")
        assert parent.poll() is None  # all while its parent lives on
    finally:
        release.touch()
        _, err = parent.communicate(timeout=DEADLINE)
    assert parent.returncode == 0, err[-2000:]
