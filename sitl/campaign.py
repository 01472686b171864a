#!/usr/bin/env python3
"""Monte-Carlo campaigns of dirigible flights on Ray: one seeded, dispersed
headless flight per Ray task, reduced to one row of results.

    sitl/campaign.py CAMPAIGN.toml --out DIR [--address ADDR] [--binary PATH] [--ship-binary]

A campaign file names a base scenario (a `dirigible fly` scenario, relative
to the campaign file), the number of runs, a seed and the dispersions:

    scenario = "drift_base.toml"
    runs = 1000                   # default: the grid's size
    seed = 100                    # run i flies with seed + i
    [vary]                        # dotted paths into the scenario
    "environment.wind.speed_mps" = { uniform = [0.0, 6.0] }
    "environment.wind.from_deg" = { uniform = [0.0, 360.0] }
    "environment.temperature_offset_k" = { normal = [0.0, 5.0], min = -15.0, max = 15.0 }
    "environment.wind.turbulence" = { choice = ["light", "moderate"], weights = [3, 1] }
    "initial.position_ned_m.2" = { grid = [-50.0, -100.0] }   # a number indexes an array
    "dt_s" = 0.002                # a plain value: the same in every run
    [mission]                     # optional: runs are `dirigible run` + a MAVSDK mission
    plan = "../../missions/square_patrol.plan"   # relative to this file
    speed_factor = 20.0           # simulated seconds per wall-clock second, or "max"
    max_duration_s = 1800.0       # simulated; a mission not landed by then failed

Draws. `uniform = [a, b]`, `normal = [mean, sd]` (optionally truncated to
[min, max]), `choice = [v…]` (optional `weights`) take one uniform number
u in (0, 1) each: the first 64 bits of SHA-256("seed/run/key"), so a run's
draws depend only on the campaign's seed, the run's index and the key's
name, not on the order in which a cluster happens to fly the runs, nor on
the other keys. `normal` maps u through the inverse normal CDF (Python's
statistics.NormalDist), exact and the same on every platform. `grid` keys
form a full factorial: run i takes point i mod G (the first grid key varies
slowest), so `runs` must be a multiple of G; seeds still differ per run.

Runs. A run writes its scenario (the base with the drawn values, seed and
output set) and runs the `dirigible` binary headless: `dirigible fly`, or
with [mission] `dirigible run` on an instance of its own (ports 14540+N,
14580+N, 18570+N; N chosen under a lock file and a bind test, so parallel
runs on one machine never share one) while missions/fly_plan.py flies the
plan through MAVSDK. The model file is read here and shipped with every run,
so every node flies the same model. The row of a run: `run`, `seed`, every
varied key by its dotted name, `success` (a flight: it flew its whole
duration; a mission: the vehicle reported it finished, came home, landed
and disarmed within max_duration_s, having reached every planned item in
order) and `error` (why not), then for every column of the flight's CSV
`final_<col>`, `min_<col>`, `max_<col>`. Mission runs add `items_planned`,
`items_reached` (in the planned order), `track_rms_m`, `track_max_m` and
`legs_s` (the time from the first item reached to the last), defined in
missions/track_error.py. A flight is deterministic: the same row on any
node. A mission is flown against the wall clock of its MAVSDK client (when
it arms, when it starts), so its rows vary a little from call to call.

Output. DIR/results.csv and DIR/results.parquet (one row per run, in run
order); DIR/runs/NNNNN/ keeps each run's scenario (with its model and plan:
`dirigible fly DIR/runs/NNNNN/scenario.toml` flies it again), its log
(flight.csv.gz or truth.csv.gz; stderr.log: the binary's, and the mission's
progress; for a failed mission its telemetry log flight.tlog.gz), row.json
and run.json (node, binary, instance, wall time). A second call with the
same --out flies only the runs that have no row.json; a run whose scenario
or binary differs from the one stored refuses to mix (use another --out).

Ray. Without --address a local Ray is started (all cores); with it the
campaign joins that cluster (`ray start --head` prints its address). Every
node needs this Python environment (requirements-test.txt) and the binary at
the same path, or --ship-binary to send it in the job's runtime environment.
"""

import argparse
import copy
import fcntl
import gzip
import hashlib
import io
import json
import math
import os
import pathlib
import re
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from dataclasses import dataclass, field

import numpy as np
import tomli_w

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
MISSIONS = ROOT / "missions"
sys.path.insert(0, str(MISSIONS))

import fly_plan  # noqa: E402
import track_error  # noqa: E402

# Exit codes, as the binary's: 1 a failure while running, 2 bad input.
EXIT_RUNTIME, EXIT_INPUT = 1, 2

# Keys the campaign sets in every run's scenario.
RESERVED = {"seed", "output"}
# What --ship-binary sends: the binary under this name in the job's working_dir.
SHIPPED_NAME = "dirigible"


class CampaignError(Exception):
    """A mistake in a campaign file (named with the file and key) or in the
    way it is run: exit code 2."""


# ---------------------------------------------------------------- the file


def uniform01(seed, run, key):
    """The run's uniform number in (0, 1) for `key`: a counter-based draw
    (SHA-256 of "seed/run/key"), independent of every other draw."""
    digest = hashlib.sha256(f"{seed}/{run}/{key}".encode()).digest()
    return (int.from_bytes(digest[:8], "big") + 0.5) / 2.0**64


@dataclass(frozen=True)
class Dispersion:
    """One [vary] entry: a law and its parameters, or a fixed value."""

    key: str
    law: str  # uniform | normal | choice | grid | fixed
    values: tuple = ()
    weights: tuple = ()
    low: float = -math.inf
    high: float = math.inf

    def draw(self, u):
        if self.law == "uniform":
            a, b = self.values
            return a + (b - a) * u
        if self.law == "normal":
            law = statistics.NormalDist(*self.values)
            lo = law.cdf(self.low) if self.low > -math.inf else 0.0
            hi = law.cdf(self.high) if self.high < math.inf else 1.0
            return law.inv_cdf(lo + (hi - lo) * u)
        if self.law == "choice":
            total, target = sum(self.weights), u * sum(self.weights)
            acc = 0.0
            for value, weight in zip(self.values, self.weights):
                acc += weight
                if target < acc:
                    return value
            return self.values[-1] if total > 0 else None
        if self.law == "fixed":
            return self.values[0]
        raise AssertionError(f"{self.law} is not drawn")


def _number(where, x):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise CampaignError(f"{where}: {x!r} is not a finite number")
    return float(x)


def parse_dispersion(where, key, spec):
    """A [vary] entry from its TOML value."""
    if not isinstance(spec, dict):
        return Dispersion(key, "fixed", (spec,))
    laws = [law for law in ("uniform", "normal", "choice", "grid") if law in spec]
    if len(laws) != 1:
        raise CampaignError(f"{where}: give exactly one of uniform, normal, choice, grid "
                            f"(or a plain value), not {sorted(spec)}")
    law = laws[0]
    extra = set(spec) - {law} - ({"min", "max"} if law == "normal" else set()) \
        - ({"weights"} if law == "choice" else set())
    if extra:
        raise CampaignError(f"{where}: unknown field(s) {sorted(extra)} for {law}")
    values = spec[law]
    if not isinstance(values, list) or not values:
        raise CampaignError(f"{where}.{law}: a non-empty array")
    if law == "uniform":
        if len(values) != 2:
            raise CampaignError(f"{where}.uniform: [low, high]")
        a, b = (_number(f"{where}.uniform", x) for x in values)
        if not a <= b:
            raise CampaignError(f"{where}.uniform: low {a} above high {b}")
        return Dispersion(key, law, (a, b))
    if law == "normal":
        if len(values) != 2:
            raise CampaignError(f"{where}.normal: [mean, standard deviation]")
        mean, sd = (_number(f"{where}.normal", x) for x in values)
        if not sd > 0:
            raise CampaignError(f"{where}.normal: the standard deviation must be > 0, not {sd}")
        low = _number(f"{where}.min", spec["min"]) if "min" in spec else -math.inf
        high = _number(f"{where}.max", spec["max"]) if "max" in spec else math.inf
        if not low < high:
            raise CampaignError(f"{where}: min {low} not below max {high}")
        return Dispersion(key, law, (mean, sd), low=low, high=high)
    if law == "choice":
        weights = spec.get("weights", [1.0] * len(values))
        if not isinstance(weights, list) or len(weights) != len(values):
            raise CampaignError(f"{where}.weights: one weight per choice")
        weights = tuple(_number(f"{where}.weights", w) for w in weights)
        if any(w < 0 for w in weights) or sum(weights) <= 0:
            raise CampaignError(f"{where}.weights: not negative, and not all zero")
        return Dispersion(key, law, tuple(values), weights)
    return Dispersion(key, "grid", tuple(values))


def set_dotted(tree, key, value):
    """Sets `key` ("a.b.2.c": a number indexes an array) in the nested
    tables of `tree`, making tables that are missing."""
    parts = key.split(".")
    node = tree
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise CampaignError(f"vary.\"{key}\": {'.'.join(parts[:depth]) or 'the scenario'} is an "
                                    f"array of {len(node)}, `{part}` is no index of it")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise CampaignError(f"vary.\"{key}\": {'.'.join(parts[:depth])} is a value, not a table or array")


@dataclass(frozen=True)
class Mission:
    """A [mission] table: the plan flown by MAVSDK on `dirigible run`."""

    plan_name: str
    plan_text: str
    speed_factor: str
    max_duration_s: float


@dataclass(frozen=True)
class RunSpec:
    """Everything a task needs to fly run `index`, and nothing machine-bound."""

    index: int
    seed: int
    values: dict
    scenario_text: str
    model: tuple | None  # (file name, text), shipped with the run; None: built into the binary
    mission: Mission | None = None

    @property
    def name(self):
        return f"{self.index:05d}"

    def fingerprint(self):
        """What makes the run this run: a stored row with another one
        belongs to another campaign."""
        text = json.dumps([self.scenario_text, self.model, self.mission and self.mission.__dict__])
        return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class Campaign:
    path: pathlib.Path
    base: dict
    base_path: pathlib.Path
    runs: int
    seed: int
    vary: list = field(default_factory=list)
    mission: Mission | None = None

    @property
    def grid(self):
        return [d for d in self.vary if d.law == "grid"]

    def values(self, run):
        """The varied values of run `run`, in [vary] order."""
        point = run % math.prod(len(d.values) for d in self.grid)
        grid = {}
        for d in reversed(self.grid):
            point, k = divmod(point, len(d.values))
            grid[d.key] = d.values[k]
        return {d.key: grid[d.key] if d.law == "grid" else d.draw(uniform01(self.seed, run, d.key))
                for d in self.vary}

    def spec(self, run):
        values = self.values(run)
        scenario = copy.deepcopy(self.base)
        for key, value in values.items():
            set_dotted(scenario, key, value)
        scenario["seed"] = self.seed + run
        scenario["output"] = "flight.csv"
        model = model_file(scenario.get("model"), self.base_path)
        if model is not None:
            scenario["model"] = model[0]
        return RunSpec(run, self.seed + run, values, tomli_w.dumps(scenario), model, self.mission)


def models_dir():
    """Where the binary looks first for a model given by name (src/config/mod.rs)."""
    return pathlib.Path(os.environ.get("DIRIGIBLE_MODELS", ROOT / "sitl" / "models"))


def model_file(model, base_path):
    """(file name, text) of the scenario's model as the binary would read it
    here: a path relative to the base scenario, or a name in the models
    folder; None for a model that only the binary holds."""
    if not isinstance(model, str):
        raise CampaignError(f"{base_path}: `model` must name a model")
    if "/" in model or model.endswith(".toml"):
        path = (base_path.parent / model).resolve()
    else:
        path = models_dir() / f"{model}.toml"
        if not path.is_file():
            return None
    try:
        return (path.name, path.read_text())
    except OSError as e:
        raise CampaignError(f"{base_path}: model {model}: {e}") from None


def load_campaign(path):
    """Reads and checks a campaign file; errors name the file and key."""
    path = pathlib.Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise CampaignError(f"{path}: {e}") from None
    unknown = set(data) - {"scenario", "runs", "seed", "vary", "mission"}
    if unknown:
        raise CampaignError(f"{path}: unknown field(s) {sorted(unknown)}")
    if not isinstance(data.get("scenario"), str):
        raise CampaignError(f"{path}: scenario: the base scenario file, relative to the campaign file")
    base_path = (path.parent / data["scenario"]).resolve()
    try:
        with open(base_path, "rb") as f:
            base = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise CampaignError(f"{path}: scenario {data['scenario']}: {e}") from None
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CampaignError(f"{path}: seed: a whole number ≥ 0, not {seed!r}")
    vary = data.get("vary", {})
    if not isinstance(vary, dict):
        raise CampaignError(f"{path}: vary: a table of dotted keys")
    dispersions = []
    for key, spec in vary.items():
        if key in RESERVED:
            raise CampaignError(f"{path}: vary.\"{key}\": the campaign sets `{key}` in every run")
        dispersions.append(parse_dispersion(f"{path}: vary.\"{key}\"", key, spec))
    grid_size = math.prod(len(d.values) for d in dispersions if d.law == "grid")
    runs = data.get("runs", grid_size)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise CampaignError(f"{path}: runs: a whole number ≥ 1, not {runs!r}")
    if runs % grid_size:
        raise CampaignError(f"{path}: runs = {runs} is not a multiple of the grid's {grid_size} points")
    mission = None
    if "mission" in data:
        mission = parse_mission(path, data["mission"])
    campaign = Campaign(path, base, base_path, runs, seed, dispersions, mission)
    try:
        campaign.spec(0)  # every key can be set, the model is there
    except CampaignError as e:
        raise CampaignError(f"{path}: {e}") from None
    return campaign


def parse_mission(path, table):
    if not isinstance(table, dict) or not isinstance(table.get("plan"), str):
        raise CampaignError(f"{path}: mission.plan: a QGroundControl .plan, relative to the campaign file")
    unknown = set(table) - {"plan", "speed_factor", "max_duration_s"}
    if unknown:
        raise CampaignError(f"{path}: mission: unknown field(s) {sorted(unknown)}")
    plan = (path.parent / table["plan"]).resolve()
    try:
        text = plan.read_text()
        json.loads(text)
    except (OSError, ValueError) as e:
        raise CampaignError(f"{path}: mission.plan {table['plan']}: {e}") from None
    speed = table.get("speed_factor", 20.0)
    if speed != "max":
        speed = _number(f"{path}: mission.speed_factor", speed)
        if speed <= 0:
            raise CampaignError(f"{path}: mission.speed_factor: > 0, or \"max\"")
        speed = repr(speed)
    duration = _number(f"{path}: mission.max_duration_s", table.get("max_duration_s", 1800.0))
    if duration <= 0:
        raise CampaignError(f"{path}: mission.max_duration_s: > 0 s")
    return Mission(plan.name, text, speed, duration)


# --------------------------------------------------------------- the runs


_hashes = {}


def sha256_of(path):
    """SHA-256 of a file, remembered per (path, size, mtime): a worker hashes
    its binary once, not once per run."""
    st = os.stat(path)
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _hashes:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _hashes[key] = h.hexdigest()
    return _hashes[key]


def read_log(path):
    """(header, rows as a float array) of a flight's CSV; a line cut short
    (the last one of a killed process) is left out."""
    with open(path) as f:
        header = f.readline().strip().split(",")
        width = len(header) - 1
        good = [line for line in f if line.count(",") == width]
    if not good:
        return header, np.empty((0, len(header)))
    return header, np.loadtxt(io.StringIO("".join(good)), delimiter=",", ndmin=2)


def reduce_log(header, rows):
    """final_, min_ and max_ of every column (None for an empty log)."""
    out = {}
    for j, col in enumerate(header):
        x = rows[:, j]
        empty = x.size == 0
        out[f"final_{col}"] = None if empty else float(x[-1])
        out[f"min_{col}"] = None if empty else float(x.min())
        out[f"max_{col}"] = None if empty else float(x.max())
    return out


@dataclass
class Flown:
    """What a run left: its outcome fields, its log (path, and the parsed
    table if the run read it already), stderr, other files to keep."""

    outcome: dict
    log: pathlib.Path | None
    stderr: str
    keep: list = field(default_factory=list)
    table: tuple | None = None


def write_inputs(spec, work):
    (work / "scenario.toml").write_text(spec.scenario_text)
    if spec.model is not None:
        (work / spec.model[0]).write_text(spec.model[1])
    if spec.mission is not None:
        (work / spec.mission.plan_name).write_text(spec.mission.plan_text)


def fly_run(spec, binary, work):
    """`dirigible fly`."""
    proc = subprocess.run([binary, "fly", "scenario.toml"], cwd=work, capture_output=True, text=True)
    if proc.returncode == EXIT_INPUT:
        return Flown({"input_error": proc.stderr.strip()}, None, proc.stderr)
    if proc.returncode not in (0, EXIT_RUNTIME):
        raise RuntimeError(f"dirigible fly ended with {proc.returncode}: {proc.stderr.strip()}")
    error = proc.stderr.strip().splitlines()[-1] if proc.returncode else ""
    return Flown({"success": proc.returncode == 0, "error": error}, work / "flight.csv", proc.stderr)


# Instances a campaign's mission runs use: 14540+N (MAVSDK) must not meet
# another instance's 14580+M (N - M = 40) nor the GCS port 14550 (N = 10);
# instance 0 is left to the user.
INSTANCES = [n for n in range(1, 40) if n != 10]


def instance_ports(n):
    return (14540 + n, 14580 + n, 18570 + n)


class Instance:
    """Holds an instance number of this machine for one run: a lock file
    (flock, released when the process ends however it ends) keeps other
    campaign runs off it, a bind test keeps off ports that anything else
    has open."""

    def __init__(self, start=0):
        self.start = start
        self.number = None
        self._file = None

    def __enter__(self):
        for k in range(len(INSTANCES)):
            n = INSTANCES[(self.start + k) % len(INSTANCES)]
            f = open(os.path.join(tempfile.gettempdir(), f"dirigible-instance-{n}.lock"), "w")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                continue
            if all(udp_port_free(p) for p in instance_ports(n)):
                self.number, self._file = n, f
                return self
            f.close()
        raise RuntimeError(f"no free dirigible instance among {INSTANCES[0]}..{INSTANCES[-1]} on this machine")

    def __exit__(self, *exc):
        self._file.close()


def udp_port_free(port):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


class Daemon:
    """`dirigible run` as a subprocess, its stderr kept."""

    READY = "Ctrl-C stops"

    def __init__(self, args, cwd, timeout_s=120.0):
        self.proc = subprocess.Popen(args, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        self.lines = []
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        deadline = time.monotonic() + timeout_s
        while not self._ready.wait(0.1):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self._reader.join(timeout=5)
                break

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line)
            if self.READY in line:
                self._ready.set()

    @property
    def ready(self):
        return self._ready.is_set()

    def home(self):
        """The simulator's home (lat, lon), the origin of its truth log,
        from its first line."""
        for line in self.lines:
            m = re.search(r" at (-?\d+\.\d+), (-?\d+\.\d+), (-?\d+\.\d+) m AMSL", line)
            if m:
                return float(m[1]), float(m[2])
        raise RuntimeError("dirigible run did not say where home is")

    def stop(self, timeout_s=30.0):
        """SIGTERM, which the daemon takes as Ctrl-C: a Ray task's thread
        blocks SIGINT, and its children inherit the mask."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(timeout=5)
        return "".join(self.lines)


_mavsdk_log = []


def _mavsdk_log_sink(level, message, file, line):
    _mavsdk_log.append(f"mavsdk {level.name.lower()}: {message}")
    return True  # not on the worker's stdout


async def fly_mission(vehicle_url, plan, mission, daemon, log):
    """Flies the plan; (items as uploaded, error text: empty for success)."""
    import asyncio

    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    speed = math.inf if mission.speed_factor == "max" else float(mission.speed_factor)
    # No phase of a mission takes longer than the whole of it: wall time only
    # guards against a hang; the simulated limit is the daemon's --duration.
    wall_s = 120.0 + 3.0 * mission.max_duration_s / min(speed, 100.0)
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        vehicle = await fly_plan.connect(mavsdk, vehicle_url)
        flight = asyncio.ensure_future(fly_plan.fly(vehicle, plan, wall_s, log))

        async def daemon_ended():
            while daemon.proc.poll() is None:
                await asyncio.sleep(0.2)

        ended = asyncio.ensure_future(daemon_ended())
        try:
            await asyncio.wait({flight, ended}, return_when=asyncio.FIRST_COMPLETED)
            if flight.done():
                return flight.result(), ""
            flight.cancel()
            error = (f"not landed within {mission.max_duration_s:g} s of simulated time "
                     f"(dirigible run ended with {daemon.proc.returncode})")
        except Exception as e:  # noqa: BLE001 (the reason the mission failed is a result)
            error = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
        finally:
            ended.cancel()
        return (await vehicle.mission.import_qgroundcontrol_mission(plan)).mission_items, error


def mission_run(spec, binary, work):
    """`dirigible run` + the plan flown by MAVSDK; its stderr carries the
    mission's log."""
    import asyncio

    from mavsdk import logging as mavsdk_logging

    mavsdk_logging.log_subscribe(_mavsdk_log_sink)
    mission = spec.mission
    for attempt in range(5):
        with Instance(start=spec.index + attempt) as instance:
            n = instance.number
            # PX4's rule sends every API link above instance 9 to 14549:
            # runs side by side keep one port each.
            daemon = Daemon([binary, "run", "--instance", str(n), "--api-address", f"127.0.0.1:{14540 + n}",
                             "--scenario", "scenario.toml",
                             "--speed-factor", mission.speed_factor, "--duration", repr(mission.max_duration_s),
                             "--truth", "truth.csv", "--tlog", "flight.tlog", "--params", "params.toml"], cwd=work)
            if not daemon.ready:
                stderr = daemon.stop()
                if daemon.proc.returncode == EXIT_INPUT:
                    return Flown({"input_error": stderr.strip()}, None, stderr)
                if "is in use" in stderr:
                    continue  # something took a port after the bind test
                raise RuntimeError(f"dirigible run did not start: {stderr.strip()}")
            started = time.monotonic()
            lines = []

            def log(text):
                lines.append(f"[{time.monotonic() - started:7.1f} s wall] {text}")

            del _mavsdk_log[:]
            try:
                items, error = asyncio.run(fly_mission(
                    f"udpin://127.0.0.1:{14540 + n}", str(work / mission.plan_name), mission, daemon, log))
            finally:
                stderr = daemon.stop()
            break
    else:
        raise RuntimeError("five instances were taken between their bind test and the start")
    # PX4 SITL instance N is MAVLink system N + 1, as `dirigible run`'s.
    reached = track_error.reached_in_tlog(work / "flight.tlog", n + 1)
    planned = track_error.mission_sequence(items)
    in_order = track_error.reached_in_order(planned, reached)
    table = header, rows = read_log(work / "truth.csv")
    truth = {col: rows[:, j] for j, col in enumerate(header)}
    track = track_error.track_error(truth, items, reached, daemon.home()) if rows.size else None
    if not error and in_order < len(planned):
        error = f"items reached {[s for _, s in reached]}, planned {planned}"
    outcome = {
        "success": not error,
        "error": error,
        "items_planned": len(planned),
        "items_reached": in_order,
        "track_rms_m": track.rms_m if track else None,
        "track_max_m": track.max_m if track else None,
        "legs_s": track.t1_s - track.t0_s if track else None,
        "instance": n,
    }
    lines += [f"reached item {seq} at {t:.2f} s" for t, seq in reached] + _mavsdk_log
    # The telemetry log is kept where it tells why: for a failed mission.
    keep = [work / "flight.tlog"] if error else []
    return Flown(outcome, work / "truth.csv", stderr + "\n".join(["", "# mission", *lines, ""]), keep, table)


def execute(spec, binary):
    """One run, on whichever node Ray chose: writes the inputs, flies,
    reduces the log. Returns the row and the files to keep."""
    if binary is None:  # shipped in the job's working_dir
        binary = os.path.abspath(SHIPPED_NAME)
        if not os.access(binary, os.X_OK):
            os.chmod(binary, 0o755)
    if not os.access(binary, os.X_OK):
        raise RuntimeError(f"no dirigible binary at {binary} on {socket.gethostname()}: install it there "
                           "or pass --ship-binary")
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="dirigible-run-") as tmp:
        work = pathlib.Path(tmp)
        write_inputs(spec, work)
        run = mission_run if spec.mission is not None else fly_run
        flown = run(spec, binary, work)
        files = {"stderr.log": flown.stderr.encode()}
        if "input_error" in flown.outcome:
            return {"input_error": flown.outcome["input_error"], "files": files}
        instance = flown.outcome.pop("instance", None)
        row = {"run": spec.index, "seed": spec.seed}
        row.update({key: table_value(v) for key, v in spec.values.items()})
        row.update(flown.outcome)
        row.update(reduce_log(*(flown.table or read_log(flown.log))))
        for path in [flown.log, *flown.keep]:
            files[path.name + ".gz"] = gzip.compress(path.read_bytes(), compresslevel=1, mtime=0)
    meta = {"host": socket.gethostname(), "node": node_id(), "binary": binary, "binary_sha256": sha256_of(binary),
            "instance": instance, "started": started, "wall_s": time.time() - started}
    return {"row": row, "meta": meta, "files": files}


def node_id():
    import ray

    return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None


def table_value(v):
    """A varied value as a results column holds it: scalars as they are,
    arrays and tables as JSON text."""
    return v if isinstance(v, (bool, int, float, str)) else json.dumps(v)


# ------------------------------------------------------------------ output


class Output:
    """DIR: the runs' folders, their rows, the results tables."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.runs = self.path / "runs"

    def stored(self, spec):
        """The stored record of a finished run (None if not finished); raises
        for a run of another campaign."""
        try:
            record = json.loads((self.runs / spec.name / "row.json").read_text())
        except FileNotFoundError:
            return None
        if record["fingerprint"] != spec.fingerprint():
            raise CampaignError(f"{self.runs / spec.name} holds run {spec.index} of another campaign "
                                "(its scenario, model or plan differ): use another --out")
        return record

    def store(self, spec, result):
        folder = self.runs / spec.name
        folder.mkdir(parents=True, exist_ok=True)
        write_inputs(spec, folder)
        for name, data in result["files"].items():
            (folder / name).write_bytes(data)
        if "row" not in result:
            return
        (folder / "run.json").write_text(json.dumps(result["meta"], indent=1) + "\n")
        record = {"fingerprint": spec.fingerprint(), "binary_sha256": result["meta"]["binary_sha256"],
                  "row": result["row"]}
        atomic_write(folder / "row.json", (json.dumps(record) + "\n").encode())

    def results_exist(self):
        return (self.path / "results.csv").is_file() and (self.path / "results.parquet").is_file()

    def write_results(self, rows):
        """results.csv and results.parquet, one row per run in run order."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = sorted(rows, key=lambda r: r["run"])
        columns = list(dict.fromkeys(c for r in rows for c in r))
        text = io.StringIO()
        text.write(",".join(csv_field(c) for c in columns) + "\n")
        for r in rows:
            text.write(",".join(csv_field(r.get(c)) for c in columns) + "\n")
        atomic_write(self.path / "results.csv", text.getvalue().encode())
        table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
        sink = io.BytesIO()
        pq.write_table(table, sink)
        atomic_write(self.path / "results.parquet", sink.getvalue())


def csv_field(v):
    """A CSV field: floats in their shortest exact form (repr), empty for
    missing, quoted where needed."""
    if v is None:
        return ""
    text = repr(v) if isinstance(v, float) else str(v)
    if any(ch in text for ch in ',"\n\r'):
        text = '"' + text.replace('"', '""') + '"'
    return text


def atomic_write(path, data):
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


# ------------------------------------------------------------------ driver


def resolve_binary(given):
    """The binary the runs use: --binary, $DIRIGIBLE_BIN, this tree's
    release build, or `dirigible` on the PATH."""
    for candidate in (given, os.environ.get("DIRIGIBLE_BIN"), ROOT / "target" / "release" / "dirigible"):
        if candidate and (given or pathlib.Path(candidate).is_file()):
            return str(pathlib.Path(candidate).resolve())
    found = shutil.which("dirigible")
    if found is None:
        raise CampaignError("no dirigible binary: build it (cargo build --release) or pass --binary")
    return found


def connect(address, runtime_env):
    """ray.init: a new local Ray without an address (address="local", so a
    cluster started on this machine is not joined by accident), else the
    cluster at `address`."""
    import logging

    import ray

    ray.init(address=address or "local", runtime_env=runtime_env, log_to_driver=False,
             logging_level=logging.WARNING, **({} if address else {"include_dashboard": False}))
    return ray


def run_campaign(campaign, out, binary, address=None, ship_binary=False, say=print):
    """Flies the runs that `out` does not hold yet; returns the exit code."""
    specs = [campaign.spec(i) for i in range(campaign.runs)]
    local_hash = sha256_of(binary) if os.path.isfile(binary) else None
    records, pending = {}, []
    for spec in specs:
        record = out.stored(spec)
        if record is None:
            pending.append(spec)
            continue
        if local_hash is not None and record["binary_sha256"] != local_hash:
            raise CampaignError(f"{out.runs / spec.name} was flown by another dirigible binary "
                                f"(sha256 {record['binary_sha256'][:12]}…, now {local_hash[:12]}…): "
                                "use another --out")
        records[spec.index] = record
    if not pending:
        if not out.results_exist():
            out.write_results([r["row"] for r in records.values()])
        say(f"{plural_runs(campaign.runs)}, all finished in {out.path}: nothing to fly")
        return 0
    say(f"{plural_runs(campaign.runs)}: {len(records)} finished in {out.path}, {len(pending)} to fly")
    out.path.mkdir(parents=True, exist_ok=True)

    from tqdm import tqdm

    ship_dir = tempfile.mkdtemp(prefix="dirigible-ship-") if ship_binary else None
    try:
        runtime_env = None
        if ship_dir:
            shutil.copy2(binary, os.path.join(ship_dir, SHIPPED_NAME))
            runtime_env = {"working_dir": ship_dir}
        ray = connect(address, runtime_env)
        # The mission helpers travel with the task instead of being looked
        # for on the nodes.
        for module in (fly_plan, track_error, sys.modules[__name__]):
            if module.__name__ != "__main__":
                ray.cloudpickle.register_pickle_by_value(module)
        task = ray.remote(num_cpus=1, max_retries=3)(execute)
        refs = {task.remote(spec, None if ship_binary else binary): spec for spec in pending}
        expected_hash, failures, input_error = local_hash, [], None
        with tqdm(total=len(pending), unit="run", disable=None, file=sys.stderr) as bar:
            while refs and input_error is None:
                ready, _ = ray.wait(list(refs), num_returns=min(len(refs), 64), timeout=0.5)
                for ref in ready:
                    spec = refs.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as e:  # noqa: BLE001 (one run that could not run stops nothing else)
                        failures.append(f"run {spec.index}: {e}")
                        bar.update()
                        continue
                    out.store(spec, result)
                    bar.update()
                    if "input_error" in result:
                        input_error = f"run {spec.index} ({out.runs / spec.name / 'scenario.toml'}): " \
                                      f"{result['input_error']}"
                        break
                    got = result["meta"]["binary_sha256"]
                    expected_hash = expected_hash or got
                    if got != expected_hash:
                        input_error = (f"node {result['meta']['host']} runs another dirigible binary "
                                       f"(sha256 {got[:12]}…, expected {expected_hash[:12]}…)")
                        break
                    records[spec.index] = {"row": result["row"]}
        for ref in refs:
            ray.cancel(ref)
        ray.shutdown()
    finally:
        if ship_dir:
            shutil.rmtree(ship_dir, ignore_errors=True)
    if input_error:
        raise CampaignError(input_error)
    out.write_results([r["row"] for r in records.values()])
    succeeded = sum(1 for r in records.values() if r["row"].get("success"))
    say(f"{len(records)} of {plural_runs(campaign.runs)} in {out.path / 'results.csv'} "
        f"(and results.parquet): {succeeded} succeeded")
    for failure in failures:
        say(f"could not run: {failure}", file=sys.stderr)
    if failures:
        say(f"{plural_runs(len(failures))} could not run; call again with the same --out to retry them", file=sys.stderr)
        return EXIT_RUNTIME
    return 0


def plural_runs(n):
    return f"{n} run" if n == 1 else f"{n} runs"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("campaign", help="campaign file (TOML)")
    parser.add_argument("--out", required=True, help="folder of the results (resumed if it holds some)")
    parser.add_argument("--address", help="Ray cluster to join (host:port, or auto); default: a new local Ray")
    parser.add_argument("--binary", help="dirigible binary, at this path on every node "
                        "(default: $DIRIGIBLE_BIN, this tree's target/release/dirigible, or the PATH's)")
    parser.add_argument("--ship-binary", action="store_true",
                        help="send the binary to every node in the job's runtime environment")
    args = parser.parse_args(argv)
    try:
        campaign = load_campaign(args.campaign)
        binary = resolve_binary(args.binary)
        return run_campaign(campaign, Output(args.out), binary, args.address, args.ship_binary)
    except CampaignError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("interrupted: the finished runs are kept; call again with the same --out to go on",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
