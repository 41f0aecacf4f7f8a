"""`psoviz view` opens a recording in Rerun's viewer, or serves the web viewer where there is no screen."""

from __future__ import annotations

import os
import selectors
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from urllib.parse import parse_qs, urlsplit

import pytest
from click.testing import CliRunner

from psoviz.cli import main


pytestmark = pytest.mark.slow  # processes, the viewer or a cluster


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is for X11/Wayland")
def test_without_a_display_the_native_viewer_is_refused_with_a_pointer_to_the_web_viewer(small_rrd, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = CliRunner().invoke(main, ["view", str(small_rrd)])
    assert out.exit_code == 2
    assert "no display" in out.stderr and "psoviz view --web" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_the_same_port_for_page_and_recording_is_refused(small_rrd):
    out = CliRunner().invoke(main, ["view", str(small_rrd), "--web", "--port", "9300", "--grpc-port", "9300"])
    assert out.exit_code == 2 and "must differ" in out.stderr


def test_web_serves_the_viewer_page_and_the_recording_at_the_printed_url(small_rrd):
    page_port, grpc_port = _free_port(), _free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "psoviz", "view", str(small_rrd), "--web",
         "--port", str(page_port), "--grpc-port", str(grpc_port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        selector = selectors.DefaultSelector()
        selector.register(process.stderr, selectors.EVENT_READ)
        assert selector.select(timeout=30), "psoviz view printed nothing"
        first = process.stderr.readline()
        url = first.split("serving the web viewer at ", 1)[1].split()[0]
        assert process.stdout.readline().strip() == url  # the URL alone on stdout, for scripts
        parts = urlsplit(url)
        assert (parts.hostname, parts.port) == ("127.0.0.1", page_port)
        assert parse_qs(parts.query)["url"] == [f"rerun+http://127.0.0.1:{grpc_port}/proxy"]

        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(url, timeout=5) as response:
                    assert response.status == 200
                    break
            except OSError:
                if time.monotonic() > deadline or process.poll() is not None:
                    raise
                time.sleep(0.2)
        with socket.create_connection(("127.0.0.1", grpc_port), timeout=5):
            pass  # the recording's gRPC server is up where the URL says
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=30)
        process.stderr.close()
