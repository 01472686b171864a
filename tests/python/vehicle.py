"""Helpers for the tests of `dirigible run`, the vehicle with its embedded
autopilot: starting it, a small MAVLink endpoint over a plain UDP socket
(pymavlink for the encoding only, so every send and receive is explicit),
the mission protocol done by hand as a ground station does it, and a MAVSDK
connection.

Ports are those of PX4 SITL instance N: the vehicle's GCS link is
127.0.0.1:18570+N → 127.0.0.1:14550, its API link 127.0.0.1:14580+N →
127.0.0.1:14540+N; its system id is N+1, its component 1. Above instance 9
PX4 sends every API link to 14549; the tests name 14540+N instead
(`--api-address`), so that no two tests' vehicles share a port."""

import asyncio
import contextlib
import math
import socket
import struct
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

HOME = (47.397742, 8.545594, 488.0)
READY = "Ctrl-C stops"
GCS_REMOTE_PORT = 14550

# MAV_MISSION_RESULT, MAV_RESULT, MAV_MISSION_TYPE.
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED


class Vehicle:
    """A running `dirigible run --instance N`."""

    def __init__(self, daemon, instance, params_path, speed):
        self.daemon = daemon
        self.instance = instance
        self.params_path = params_path
        self.speed = speed
        self.system_id = instance + 1
        self.component_id = 1
        self.gcs_local_port = 18570 + instance
        self.api_local_port = 14580 + instance
        self.api_remote_port = 14540 + instance

    @property
    def mavsdk_url(self):
        return f"udpin://0.0.0.0:{self.api_remote_port}"

    def api(self, **kw):
        """Listens where the vehicle's API link sends (MAVSDK's place)."""
        return MavSocket.listen(self.api_remote_port, only_system=self.system_id, **kw)

    def api_client(self, **kw):
        """A second API client: sends to the vehicle's API port."""
        return MavSocket.connect(self.api_local_port, **kw)

    def gcs(self, **kw):
        """A ground station on UDP 14550 (one per machine)."""
        try:
            return MavSocket.listen(GCS_REMOTE_PORT, only_system=self.system_id, **kw)
        except OSError as e:
            raise RuntimeError(f"UDP {GCS_REMOTE_PORT}, the ground stations' port, is taken by another process "
                               f"(another test run?): {e}") from e


def start(daemons, dirigible, tmp_path, instance, *extra, speed="5", params=None, home=HOME):
    """Starts the vehicle with its parameters in `tmp_path`."""
    # Instance 10's API port, 14540 + 10, is the ground stations' 14550.
    assert instance != 10 and 0 <= instance < 100
    params = str(params or tmp_path / f"params.{instance}.toml")
    lat, lon, alt = home
    args = [dirigible, "run", "--instance", str(instance), "--params", params,
            "--speed-factor", str(speed), "--home", f"{lat},{lon},{alt}", "--seed", "7",
            *api_address(instance), *extra]
    d = daemons(args, READY)
    return Vehicle(d, instance, params, float(speed) if speed != "max" else None)


def api_address(instance):
    """The --api-address that keeps instance N's API link on 14540+N above
    instance 9 too (PX4's own rule sends them all to 14549)."""
    return ["--api-address", f"127.0.0.1:{14540 + instance}"] if instance > 9 else []


class Timeout(AssertionError):
    pass


class MavSocket:
    """One MAVLink endpoint on a UDP socket on 127.0.0.1.

    `listen(port)` binds the port and answers whoever sent last (how MAVSDK's
    udpin and QGroundControl behave); `connect(port)` binds an ephemeral
    port and sends to `port`. Unless `heartbeat=False`, a GCS HEARTBEAT goes
    out once a second from within the receive calls, so the vehicle keeps
    the endpoint as a peer. `sim_ms` follows the vehicle's time_boot_ms
    (ATTITUDE and the other stamped messages)."""

    def __init__(self, sock, remote, system_id=255, component_id=190, heartbeat=True, only_system=None):
        self.sock = sock
        self.remote = remote
        self.listening = remote is None
        # A ground station's port hears every vehicle on the machine: with
        # `only_system`, this endpoint keeps that vehicle's messages alone
        # and answers only its address (as a ground station that selected it).
        self.only_system = only_system
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.heartbeat = heartbeat
        self.next_heartbeat = 0.0
        self.sim_ms = None
        self.sim_ms_wall = None
        self.backlog = []
        self.send_lock = threading.Lock()
        self.received = 0

    @classmethod
    def listen(cls, port, host="127.0.0.1", **kw):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        s.bind((host, port))
        return cls(s, None, **kw)

    @classmethod
    def connect(cls, port, **kw):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        s.bind(("127.0.0.1", 0))
        return cls(s, ("127.0.0.1", port), **kw)

    def close(self):
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # Sending.

    def send(self, msg):
        # A ground station announces itself before it asks anything: the
        # vehicle answers only endpoints that sent a HEARTBEAT.
        if (self.heartbeat and self.remote is not None and msg.get_type() != "HEARTBEAT"
                and time.monotonic() >= self.next_heartbeat):
            self.send_heartbeat()
        with self.send_lock:
            data = msg.pack(self.mav)
            self.mav.seq = (self.mav.seq + 1) % 256
        if self.remote is None:
            raise Timeout("nothing heard yet: no address to answer")
        self.sock.sendto(data, self.remote)

    def send_heartbeat(self):
        self.send(mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3))
        self.next_heartbeat = time.monotonic() + 1.0

    # Receiving.

    def _pump(self, timeout):
        """Messages received within `timeout` (at least one datagram's worth
        if any is waiting)."""
        if self.heartbeat and self.remote is not None and time.monotonic() >= self.next_heartbeat:
            self.send_heartbeat()
        self.sock.settimeout(max(timeout, 1e-4))
        try:
            data, addr = self.sock.recvfrom(65535)
        except (socket.timeout, BlockingIOError):
            return []
        msgs = []
        for m in self.mav.parse_buffer(data) or []:
            if m.get_type() == "BAD_DATA":
                continue
            if self.only_system is not None and m.get_srcSystem() != self.only_system:
                continue
            self.received += 1
            t = getattr(m, "time_boot_ms", None)
            if t is not None and m.get_srcComponent() == 1:
                self.sim_ms = t
                self.sim_ms_wall = time.monotonic()
            msgs.append(m)
        if self.listening and (msgs or self.only_system is None):
            self.remote = addr
        return msgs

    def recv(self, timeout=1.0):
        """Every message that arrives within `timeout`, starting with any kept back."""
        out, self.backlog = self.backlog, []
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return out
            out.extend(self._pump(min(left, 0.2)))

    def wait(self, kind, pred=None, timeout=5.0, keep_others=False):
        """The first message of type `kind` (a name or a set of names) for
        which `pred` holds, within `timeout` s of wall time; raises Timeout."""
        kinds = {kind} if isinstance(kind, str) else set(kind)
        deadline = time.monotonic() + timeout
        kept = []
        queue, self.backlog = self.backlog, []
        try:
            while True:
                while queue:
                    m = queue.pop(0)
                    if m.get_type() in kinds and (pred is None or pred(m)):
                        return m
                    if keep_others:
                        kept.append(m)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise Timeout(f"no {sorted(kinds)} within {timeout} s")
                queue = self._pump(min(left, 0.2))
        finally:
            self.backlog = kept + queue + self.backlog

    def for_me(self, m):
        """Whether a message is addressed to this endpoint (or to all)."""
        return (getattr(m, "target_system", 0) in (0, self.mav.srcSystem)
                and getattr(m, "target_component", 0) in (0, self.mav.srcComponent))

    def wait_text(self, pred, timeout=3.0):
        """The first whole STATUSTEXT (chunks joined by their id) for which
        `pred(text)` holds; returns (severity, text)."""
        deadline = time.monotonic() + timeout
        chunks = {}
        while True:
            m = self.wait("STATUSTEXT", timeout=max(0.0, deadline - time.monotonic()))
            raw = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            if m.id == 0:
                text = raw
            else:
                chunks.setdefault(m.id, {})[m.chunk_seq] = raw
                if len(raw) == 50:
                    continue
                parts = chunks.pop(m.id)
                text = "".join(parts[i] for i in sorted(parts))
            if pred(text):
                return m.severity, text

    def wait_sim(self, timeout=10.0):
        """The vehicle's time since boot in s, waiting for a stamped message."""
        self.wait({"ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT"}, timeout=timeout)
        return self.sim_ms / 1000.0

    def heard_from(self, timeout=10.0):
        """Waits for the vehicle's HEARTBEAT (so the remote address is known)."""
        return self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout=timeout)

    # Commands.

    def command_long(self, vehicle, command, *params, confirmation=0):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(
            vehicle.system_id, vehicle.component_id, command, confirmation, *p))

    def command(self, vehicle, command, *params, timeout=3.0, retries=3):
        """Sends a COMMAND_LONG and returns its COMMAND_ACK, resending after
        `timeout` like MAVSDK does; raises Timeout after the retries."""
        for attempt in range(retries + 1):
            self.command_long(vehicle, command, *params, confirmation=attempt)
            try:
                return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout=timeout)
            except Timeout:
                continue
        raise Timeout(f"no COMMAND_ACK for command {command}")


def rate_hz(link, kind, sim_seconds=4.0):
    """How often `kind` arrives per second of simulated time."""
    link.wait(kind, timeout=3.0)
    start_ms = link.sim_ms
    n = 0
    while link.sim_ms - start_ms < sim_seconds * 1000:
        link.wait(kind, timeout=3.0)
        n += 1
    return n / ((link.sim_ms - start_ms) / 1000.0)


# The mission protocol by hand.

def item_int(vehicle, seq, command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
             params=(0.0, 2.0, 0.0, math.nan), x=473977420, y=85455940, z=20.0, current=0, autocontinue=1,
             mission_type=MISSION):
    return mavlink.MAVLink_mission_item_int_message(
        vehicle.system_id, vehicle.component_id, seq, frame, command, current, autocontinue,
        *params, x, y, z, mission_type)


def waypoints(vehicle, n, mission_type=MISSION):
    """`n` distinct waypoints near home, every field different per item."""
    return [item_int(vehicle, i, params=(float(i % 7), 1.5 + i / 8, 0.0, float("nan") if i % 2 else 10.0 * i),
                     x=473977420 + 137 * i, y=85455940 - 91 * i, z=20.0 + 0.25 * i, current=int(i == 0),
                     autocontinue=1 - (i % 5 == 4), mission_type=mission_type)
            for i in range(n)]


def fence(vehicle):
    """An inclusion polygon of 4 vertices and an exclusion circle."""
    lat, lon = 473977420, 85455940
    d = 20000
    corners = [(lat - d, lon - d), (lat - d, lon + d), (lat + d, lon + d), (lat + d, lon - d)]
    items = [item_int(vehicle, i, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_FRAME_GLOBAL_INT,
                      (4.0, 0.0, 0.0, 0.0), x, y, 0.0, mission_type=FENCE)
             for i, (x, y) in enumerate(corners)]
    items.append(item_int(vehicle, 4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mavlink.MAV_FRAME_GLOBAL_INT,
                          (15.0, 0.0, 0.0, 0.0), lat + 500, lon + 500, 0.0, mission_type=FENCE))
    return items


def rally(vehicle):
    return [item_int(vehicle, i, mavlink.MAV_CMD_NAV_RALLY_POINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                     (0.0, 0.0, 0.0, 0.0), 473977420 + 3000 * (i + 1), 85455940 - 2000 * i, 15.0 + i,
                     mission_type=RALLY)
            for i in range(3)]


def f32(v):
    return struct.pack("<f", v)


FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
          "x", "y", "z", "mission_type")


def item_fields(m):
    """A mission item (pymavlink's or MAVSDK's) as comparable values, floats
    as their f32 bit patterns."""
    return tuple(f32(getattr(m, f)) if f in ("param1", "param2", "param3", "param4", "z") else int(getattr(m, f))
                 for f in FIELDS)


def assert_same_items(got, sent):
    """Every field as sent. Fence and rally items have no current item: the
    vehicle, like PX4 (`wp.current = (_current_seq == seq)` for every plan
    type in `mavlink_mission.cpp`), marks item 0, so `current` is compared
    for missions only."""
    assert len(got) == len(sent), f"{len(got)} items, {len(sent)} sent"
    for g, s in zip(got, sent):
        want, have = item_fields(s), item_fields(g)
        if s.mission_type != MISSION:
            i = FIELDS.index("current")
            want, have = want[:i] + want[i + 1:], have[:i] + have[i + 1:]
        assert have == want, f"item {s.seq}: got {have}, sent {want}"


def upload(link, vehicle, items, mission_type=MISSION, step_timeout=0.5, retries=10):
    """Uploads `items` as a ground station does: MISSION_COUNT, then the item
    of each MISSION_REQUEST(_INT), resending the last message when nothing
    comes within `step_timeout`. Returns (MISSION_ACK, statistics)."""
    count = mavlink.MAVLink_mission_count_message(vehicle.system_id, vehicle.component_id, len(items), mission_type)
    link.send(count)
    return serve_upload(link, items, mission_type, count, step_timeout, retries)


def serve_upload(link, items, mission_type=MISSION, last=None, step_timeout=0.5, retries=10):
    """Answers the vehicle's requests of an upload under way until its
    MISSION_ACK; `last` is what to resend on silence."""
    stats = {"requests": 0, "resends": 0}
    tries = 0
    while True:
        try:
            m = link.wait({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"},
                          lambda m: m.mission_type == mission_type and link.for_me(m), timeout=step_timeout)
        except Timeout:
            tries += 1
            if tries > retries or last is None:
                raise
            stats["resends"] += 1
            link.send(last)
            continue
        tries = 0
        if m.get_type() == "MISSION_ACK":
            return m, stats
        stats["requests"] += 1
        last = items[m.seq] if m.seq < len(items) else last
        link.send(last)


def download(link, vehicle, mission_type=MISSION, step_timeout=0.5, retries=10):
    """Downloads a plan as a ground station does, re-asking on silence;
    returns its MISSION_ITEM_INTs."""

    def ask(msg, kind, pred):
        for _ in range(retries + 1):
            link.send(msg)
            try:
                return link.wait(kind, pred, timeout=step_timeout)
            except Timeout:
                continue
        raise Timeout(f"no {kind} after {retries} retries")

    count = ask(mavlink.MAVLink_mission_request_list_message(vehicle.system_id, vehicle.component_id, mission_type),
                "MISSION_COUNT", lambda m: m.mission_type == mission_type and link.for_me(m)).count
    items = []
    for seq in range(count):
        items.append(ask(mavlink.MAVLink_mission_request_int_message(
            vehicle.system_id, vehicle.component_id, seq, mission_type),
            "MISSION_ITEM_INT", lambda m, seq=seq: m.seq == seq and m.mission_type == mission_type and link.for_me(m)))
    link.send(mavlink.MAVLink_mission_ack_message(
        vehicle.system_id, vehicle.component_id, ACCEPTED, mission_type))
    return items


def mission_ack_name(result):
    return mavlink.enums["MAV_MISSION_RESULT"][result].name


# MAVSDK.

@contextlib.asynccontextmanager
async def mavsdk_system(vehicle, timeout=10.0):
    """MAVSDK (4.x, ctypes) connected to the vehicle's API link."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as m:
        await m.add_any_connection(vehicle.mavsdk_url)
        system = await m.first_autopilot(timeout)
        assert system is not None, f"MAVSDK found no autopilot on {vehicle.mavsdk_url} within {timeout} s"
        yield system


def run_async(coro, timeout=50.0):
    """Runs a coroutine with an overall wall-clock bound."""
    return asyncio.run(asyncio.wait_for(coro, timeout))


def mixed_mission(vehicle, n):
    """`n` items (n >= 10) of the commands a mission flies: takeoff,
    waypoints, speed change, loiter, delay, jump, land and return, in the
    frames each takes, every item's fields distinct."""
    cmd = mavlink
    items = [item_int(vehicle, 0, cmd.MAV_CMD_NAV_TAKEOFF, params=(0.0, 0.0, 0.0, float("nan")), z=15.0, current=1)]
    for seq in range(1, n - 2):
        kind = seq % 8
        if kind == 3:
            items.append(item_int(vehicle, seq, cmd.MAV_CMD_DO_CHANGE_SPEED, cmd.MAV_FRAME_MISSION,
                                  (1.0, 2.5 + seq / 10, -1.0, 0.0), 0, 0, 0.0))
        elif kind == 5:
            items.append(item_int(vehicle, seq, cmd.MAV_CMD_NAV_LOITER_TIME, params=(12.5 + seq, 0.0, 30.0, 1.0),
                                  x=473977420 + 211 * seq, y=85455940 + 55 * seq, z=25.0 + seq / 4))
        elif kind == 6:
            items.append(item_int(vehicle, seq, cmd.MAV_CMD_NAV_DELAY, cmd.MAV_FRAME_MISSION,
                                  (float(seq), -1.0, -1.0, -1.0), 0, 0, 0.0))
        elif kind == 7 and seq > 2:
            items.append(item_int(vehicle, seq, cmd.MAV_CMD_DO_JUMP, cmd.MAV_FRAME_MISSION,
                                  (float(seq - 2), 2.0, 0.0, 0.0), 0, 0, 0.0))
        else:
            items.append(item_int(vehicle, seq, params=(float(seq % 4), 1.5 + seq / 8, 0.0,
                                                        float("nan") if seq % 2 else 3.0 * seq),
                                  x=473977420 + 137 * seq, y=85455940 - 91 * seq, z=20.0 + 0.25 * seq,
                                  autocontinue=int(seq % 9 != 4)))
    items.append(item_int(vehicle, n - 2, cmd.MAV_CMD_NAV_LAND, params=(0.0, 0.0, 0.0, float("nan")),
                          x=473977420 + 10, y=85455940 + 10, z=0.0))
    items.append(item_int(vehicle, n - 1, cmd.MAV_CMD_NAV_RETURN_TO_LAUNCH, cmd.MAV_FRAME_MISSION,
                          (0.0, 0.0, 0.0, 0.0), 0, 0, 0.0))
    return items


def to_mavsdk(items):
    """pymavlink MISSION_ITEM_INTs as MAVSDK mission_raw items."""
    from mavsdk.plugins.mission_raw import MissionItem

    return [MissionItem(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2, m.param3,
                        m.param4, m.x, m.y, m.z, m.mission_type) for m in items]


async def first(subscription, pred, timeout):
    """The first value of a MAVSDK subscription for which `pred` holds
    (MAVSDK's one-shot getters return NaN until a message came)."""

    async def scan():
        async for value in subscription:
            if pred(value):
                return value

    try:
        return await asyncio.wait_for(scan(), timeout)
    except asyncio.TimeoutError:
        raise AssertionError(f"no such value from {subscription.__qualname__} within {timeout:.1f} s") from None
