"""The process harness: ports, readiness, stopping, polling (real processes, no mocks)."""

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from simknot.local import LocalSystem, ProcessError, free_port, stop, wait_for, wait_ready

READYZ_SERVER = """
import http.server, sys
class Handler(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(200 if self.path == "/readyz" else 404)
        self.end_headers()
    def log_message(self, *args):
        pass
http.server.HTTPServer(("127.0.0.1", int(sys.argv[1])), Handler).serve_forever()
"""


def test_a_free_port_can_be_bound() -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", free_port()))


def test_wait_ready_returns_once_readyz_answers_and_stop_ends_the_process() -> None:
    port = free_port()
    server = subprocess.Popen([sys.executable, "-c", READYZ_SERVER, str(port)])
    try:
        wait_ready(f"http://127.0.0.1:{port}", server, seconds=30)
    finally:
        stop(server, seconds=5)
    assert server.returncode is not None


def test_wait_ready_says_when_the_process_exited_first() -> None:
    exited = subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"])
    with pytest.raises(ProcessError, match="exited with status 3"):
        wait_ready(f"http://127.0.0.1:{free_port()}", exited, seconds=30)


def test_wait_ready_gives_up_after_its_seconds() -> None:
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        started = time.monotonic()
        with pytest.raises(ProcessError, match="did not answer 200 within 1 s"):
            wait_ready(f"http://127.0.0.1:{free_port()}", sleeper, seconds=1)
        assert time.monotonic() - started < 10
    finally:
        stop(sleeper, seconds=5)


def test_stop_takes_a_whole_process_group_and_kills_what_ignores_sigterm() -> None:
    stubborn = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(60)"
    leader = subprocess.Popen([sys.executable, "-c", stubborn], start_new_session=True)
    time.sleep(0.5)
    stop(leader, seconds=1)
    assert leader.returncode == -9


def test_wait_for_returns_the_first_truthy_value_or_none() -> None:
    calls = iter([0, "", "found"])
    assert wait_for(lambda: next(calls), seconds=5, every=0.01) == "found"
    assert wait_for(lambda: None, seconds=0.1, every=0.01) is None


def test_a_system_that_cannot_start_says_why_with_its_logs(tmp_path: Path) -> None:
    system = LocalSystem(tmp_path / "data", env={"PATH": "/usr/bin", "SIMKNOT_NO_SUCH": "1"})
    taken = socket.socket()
    taken.bind(("127.0.0.1", system.port))
    taken.listen()
    try:
        with pytest.raises(ProcessError, match=r"exited with status|serve\.log"):
            system.start_serve(seconds=60)
    finally:
        taken.close()
        system.stop()
    assert (tmp_path / "data" / "serve.log").exists()
