"""psoviz ends cleanly whenever it is stopped, and takes its child processes with it."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import textwrap
import sys
import time
from pathlib import Path

import pytest


from helpers import SCENARIOS

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")]


def _psoviz(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "psoviz", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _children(pid: int) -> list[int]:
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except FileNotFoundError:  # a thread that ended while we looked: it has no children now
            pass
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")  # a zombie has exited; only its parent's wait is missing


def _wait_for_child(process: subprocess.Popen, timeout: float = 60) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        children = _children(process.pid)
        if children:
            return children[0]
        time.sleep(0.05)
    raise AssertionError("psoviz started no child process")


def _gone(pid: int, timeout: float = 15) -> bool:
    deadline = time.monotonic() + timeout
    while _alive(pid):
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)  # do not leave it behind for the next test
            return False
        time.sleep(0.05)
    return True


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_the_headless_viewer_dies_with_a_killed_render(small_rrd, tmp_path, signum, renderer):
    process = _psoviz("render", str(small_rrd), "--view", "all", "--out", str(tmp_path))
    viewer = _wait_for_child(process)
    os.kill(process.pid, signum)
    process.communicate(timeout=30)
    assert _gone(viewer), f"the viewer (pid {viewer}) outlived psoviz render"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _port_in_use(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_a_terminated_web_viewer_releases_its_ports(small_rrd):
    page_port, grpc_port = _free_port(), _free_port()
    process = _psoviz("view", str(small_rrd), "--web", "--port", str(page_port), "--grpc-port", str(grpc_port))
    viewer = _wait_for_child(process)
    deadline = time.monotonic() + 60
    while not _port_in_use(grpc_port):
        assert time.monotonic() < deadline, "the web viewer never listened"
        time.sleep(0.1)
    process.send_signal(signal.SIGTERM)  # psoviz alone: the viewer runs in a session of its own
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "psoviz: interrupted"
    assert _gone(viewer), "the Rerun server outlived psoviz view"
    assert not _port_in_use(grpc_port) and not _port_in_use(page_port)


def _wait_for_psoviz_to_start(process: subprocess.Popen, timeout: float = 30) -> None:
    """Until psoviz's first line has run: it catches SIGTERM (bit 15 of the kernel's SigCgt mask)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        status = Path(f"/proc/{process.pid}/status").read_text()
        caught = int(next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16)
        if caught & (1 << (signal.SIGTERM - 1)):
            return
        time.sleep(0.005)


ENTRY_POINTS = {"python -m psoviz": [sys.executable, "-m", "psoviz"],
                "psoviz": [str(Path(sys.executable).with_name("psoviz"))]}


@pytest.mark.parametrize("entry", ENTRY_POINTS)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay", [0.0, 0.1, 0.2, 0.3, 0.5])
def test_a_signal_during_startup_exits_130_with_one_line(tmp_path, entry, signum, delay):
    # While Python imports click, numpy, scipy and the planner: no traceback, whatever was loading.
    # (Before psoviz's first line runs, ~0.05 s of interpreter start-up, Python's defaults apply:
    # the test starts counting when psoviz has taken over SIGTERM.)
    command = ENTRY_POINTS[entry]
    if not Path(command[0]).exists():
        pytest.skip(f"{command[0]} is not installed (not an installed environment)")
    process = subprocess.Popen([*command, "run", str(SCENARIOS / "three_obstacles.yaml"), "--out", str(tmp_path), "-q"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_psoviz_to_start(process)
    time.sleep(delay)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert "Traceback" not in stderr
    if process.returncode == 0:  # it finished first: nothing to check
        return
    assert process.returncode == 130, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["run", "--help"]])
def test_help_and_version_load_no_numerical_or_recording_library(args):
    probe = (
        "import sys\n"
        "from psoviz.launch import main\n"
        f"sys.argv = ['psoviz', *{args!r}]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('numpy', 'scipy', 'rerun', 'numba', 'yaml', 'mcap') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_a_signal_while_the_files_are_closed_waits_for_them_and_leaves_them_whole(tmp_path):
    import psoviz
    from helpers import small_scenario
    from psoviz.formats.info import recording_info
    from psoviz.formats.mcap.recorder import McapRecorder

    class SignalsAtClose:
        def open(self, run):
            pass

        def write(self, state):
            pass

        def close(self, result):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the sinks are being closed

    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        psoviz.plan(small_scenario(10, 5), observers=[SignalsAtClose(), McapRecorder(path)])
    assert recording_info(path)["complete"] is True  # the recorder after it still finished its file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_an_interrupt_python_would_drop_in_a_weakref_callback_is_raised_a_moment_later():
    # importlib's module locks run weakref callbacks: a signal landing in one (a Ctrl-C or SIGTERM
    # during any import) raises KeyboardInterrupt where Python prints "Exception ignored" and drops it.
    program = textwrap.dedent("""
        import time, weakref
        from psoviz import launch
        launch.deliver_lost_interrupts()
        class Thing: pass
        def callback(ref): raise KeyboardInterrupt
        thing = Thing(); ref = weakref.ref(thing, callback)
        try:
            del thing
            time.sleep(5)
            print("lost")
        except KeyboardInterrupt:
            print("delivered")
    """)
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=60)
    assert (done.stdout, done.stderr) == ("delivered\n", "")
