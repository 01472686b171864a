"""The dirigible binary, free loopback ports, and daemons started as
subprocesses and stopped cleanly: fixtures shared by the Python tests
(tests/python) and the mission tests (tests/missions), whose conftest files
import them from here."""


import os
import pathlib
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def pytest_configure(config):
    """Keep the tests' model cache out of the user's cache folder; with
    DIRIGIBLE_TEST_STRESS=1, run the session on a desktop's terms (see
    `Stress`)."""
    if "DIRIGIBLE_CACHE_DIR" not in os.environ:
        import tempfile

        os.environ["DIRIGIBLE_CACHE_DIR"] = tempfile.mkdtemp(prefix="dirigible-test-cache-")
    # Each conftest that imports this hook calls it: start the stress once.
    if os.environ.get("DIRIGIBLE_TEST_STRESS") == "1" and not hasattr(config, "_dirigible_stress"):
        config._dirigible_stress = Stress()


def pytest_unconfigure(config):
    stress = getattr(config, "_dirigible_stress", None)
    if stress is not None:
        stress.stop()
        config._dirigible_stress = None


class Stress:
    """A busy desktop for the whole session: a foreign vehicle (system 42,
    a PX4 quadrotor) heartbeating at 1 Hz and streaming ATTITUDE at 10 Hz to
    the ground stations' UDP 14550, as a second simulator or a real vehicle
    on the machine would, and two processes that each keep a core busy.
    The tests must pass all the same: none may count heartbeats it did not
    check the sender of, none may judge a flight on the wall clock.
    Everything goes to 127.0.0.1 and stops with the session."""

    SYSTEM_ID = 42
    HOGS = 2

    def __init__(self):
        from pymavlink.dialects.v20 import common as mavlink

        self._stop = threading.Event()
        self._mav = mavlink.MAVLink(None, srcSystem=self.SYSTEM_ID, srcComponent=1)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._thread = threading.Thread(target=self._beat, args=(mavlink,), daemon=True)
        self._thread.start()
        burn = "while True:\n    pass\n"
        self._hogs = [subprocess.Popen([sys.executable, "-c", burn]) for _ in range(self.HOGS)]
        print(f"stress: foreign system {self.SYSTEM_ID} on 127.0.0.1:14550, {self.HOGS} CPU-bound processes")

    def _beat(self, mavlink):
        tick = 0
        while not self._stop.wait(0.1):
            msgs = [mavlink.MAVLink_attitude_message(tick * 100, 0.01, -0.02, 1.0, 0.0, 0.0, 0.0)]
            if tick % 10 == 0:
                msgs.append(mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, mavlink.MAV_STATE_STANDBY, 3))
            for m in msgs:
                try:
                    self._sock.sendto(m.pack(self._mav), ("127.0.0.1", 14550))
                except OSError:
                    pass  # nobody listening yet: ICMP port unreachable
            tick += 1

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=2)
        self._sock.close()
        for h in self._hogs:
            h.kill()
            h.wait()


@pytest.fixture(scope="session")
def dirigible() -> str:
    """Path of the built binary (the test script builds it in release)."""
    path = os.environ.get("DIRIGIBLE_BIN", str(ROOT / "target" / "release" / "dirigible"))
    if not os.access(path, os.X_OK):
        pytest.fail(f"dirigible binary not found at {path}; run ./test.sh or cargo build --release")
    return path


@pytest.fixture(scope="session")
def cache_dir() -> str:
    """The model cache shared by the session's daemons (built once)."""
    return os.environ["DIRIGIBLE_CACHE_DIR"]


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Daemon:
    """A dirigible process; `stop()` sends SIGINT and returns its stderr."""

    def __init__(self, args, cache_dir, ready_text, timeout=60.0):
        env = dict(os.environ, DIRIGIBLE_CACHE_DIR=cache_dir)
        self.proc = subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env, text=True)
        self.lines = []
        # What it writes after the ready text (read by a thread).
        self.later = []
        self._reader = None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line:
                break
            self.lines.append(line)
            if ready_text in line:
                # Keep reading, so a daemon that writes much to stderr never
                # blocks on a full pipe.
                self._reader = threading.Thread(target=self._drain, daemon=True)
                self._reader.start()
                return
        self.proc.kill()
        raise RuntimeError("daemon did not start: " + "".join(self.lines))

    def _drain(self):
        for line in self.proc.stderr:
            self.later.append(line)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout=20.0) -> str:
        """SIGINT, then the whole stderr; `returncode` and `stop_seconds`
        (SIGINT to exit, wall clock) tell how it ended."""
        started = time.monotonic()
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.stop_seconds = time.monotonic() - started
        self.returncode = self.proc.returncode
        if self._reader is not None:
            self._reader.join(timeout=5.0)
        else:
            self.later.append(self.proc.stderr.read())
        return "".join(self.lines + self.later)


@pytest.fixture
def daemons(cache_dir):
    """Starts daemons for a test and stops whatever is left at its end."""
    started = []

    def start(args, ready_text):
        d = Daemon(args, cache_dir, ready_text)
        started.append(d)
        return d

    yield start
    for d in started:
        d.stop()
