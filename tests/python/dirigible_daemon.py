"""The dirigible binary, free loopback ports, and daemons started as
subprocesses and stopped cleanly: fixtures shared by the Python tests
(tests/python) and the mission tests (tests/missions), whose conftest files
import them from here."""


import os
import pathlib
import signal
import socket
import subprocess
import threading
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def pytest_configure(config):
    """Keep the tests' model cache out of the user's cache folder."""
    if "DIRIGIBLE_CACHE_DIR" not in os.environ:
        import tempfile

        os.environ["DIRIGIBLE_CACHE_DIR"] = tempfile.mkdtemp(prefix="dirigible-test-cache-")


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
