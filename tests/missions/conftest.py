"""Fixtures of the mission tests: `dirigible run` at a speed factor of at
least 10, a passive ground-station listener, and a MAVSDK client on the API
port, the way a user's mission script connects."""

import asyncio
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "missions"))
sys.path.insert(0, str(ROOT / "tests" / "python"))

import fly_plan  # noqa: E402
from dirigible_daemon import cache_dir, daemons, dirigible, pytest_configure, pytest_unconfigure  # noqa: E402,F401
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mission_flight import HOME, GcsListener, read_truth  # noqa: E402
from vehicle import api_address  # noqa: E402

# Simulated seconds per wall-clock second; the issue asks for at least 10.
SPEED = 20.0


class MissionRun:
    """One `dirigible run` with its logs and listener."""

    def __init__(self, daemon, instance, truth_path, tlog_path, gcs, speed):
        self.daemon = daemon
        self.instance = instance
        self.truth_path = truth_path
        self.tlog_path = tlog_path
        self.gcs = gcs
        self.speed = speed
        self.api_url = f"udpin://0.0.0.0:{14540 + instance}"
        self._truth = None

    def wall_timeout(self, sim_seconds):
        """Wall time for `sim_seconds` of flight: a guard against a hang, not
        a verdict, so its margin covers a machine three times slower than the
        speed factor promises (two cores, each also running a CPU-bound
        process: `DIRIGIBLE_TEST_STRESS=1`)."""
        return 60.0 + 6.0 * sim_seconds / self.speed

    def stop(self):
        """Stops the daemon; returns its stderr."""
        self.gcs.close()
        return self.daemon.stop()

    def truth(self):
        if self._truth is None:
            if self.daemon.alive():
                self.stop()
            self._truth = read_truth(self.truth_path)
        return self._truth


@pytest.fixture
def mission_run(dirigible, daemons, tmp_path):
    """Starts `dirigible run` for a test: `mission_run(instance=…, model=…,
    scenario=…, extra=[…])`. Each test uses its own instance, so its ports
    are its own; the GCS port 14550 is shared, so only one runs at a time."""
    runs = []

    def start(instance, model="cloudship", scenario=None, seed=1, speed=SPEED, extra=()):
        truth = tmp_path / "truth.csv"
        tlog = tmp_path / "flight.tlog"
        args = [dirigible, "run", "--instance", str(instance), "--model", model,
                "--speed-factor", str(speed), "--seed", str(seed),
                "--home", ",".join(map(str, HOME)),
                "--truth", str(truth), "--tlog", str(tlog),
                "--params", str(tmp_path / "params.toml"), *api_address(instance), *extra]
        if scenario is not None:
            args += ["--scenario", str(scenario)]
        # PX4 SITL instance N is system N + 1.
        gcs = GcsListener(system_id=instance + 1)
        daemon = daemons(args, "Ctrl-C stops")
        run = MissionRun(daemon, instance, truth, tlog, gcs, speed)
        runs.append(run)
        return run

    yield start
    for run in runs:
        run.gcs.close()


def fly(coroutine_fn, timeout_s):
    """Runs a MAVSDK coroutine `coroutine_fn(mavsdk)` to its end."""

    async def main():
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as mavsdk:
            return await coroutine_fn(mavsdk)

    return asyncio.run(asyncio.wait_for(main(), timeout_s))


@pytest.fixture
def mavsdk_fly():
    return fly


@pytest.fixture
def plans():
    return ROOT / "missions"


@pytest.fixture
def fly_plan_module():
    return fly_plan
