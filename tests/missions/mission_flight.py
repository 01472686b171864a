"""What the mission tests share: a `dirigible run` daemon with its truth
log, a passive ground-station listener on UDP 14550 that records what the
vehicle reports (with the vehicle's clock), and the geometry and statistics
the acceptance checks need.

The listener sends nothing unless a test asks it to (`command_long`): the
vehicle streams to 14550 without being asked (PX4's GCS link does too), so
a test can silence every client that talks to the vehicle and watch what
the vehicle does about it.
"""

import asyncio
import csv
import pathlib
import threading
import time

import numpy as np
from pymavlink import mavutil
from track_error import Geodesy, distance_to_segments  # noqa: F401 (the tests import them from here)

ROOT = pathlib.Path(__file__).resolve().parents[2]

# The default home (PX4's SITL home), where the plans in missions/ are drawn.
HOME = (47.397742, 8.545594, 488.0)

# PX4 custom modes (main << 16 | sub << 24), as HEARTBEAT.custom_mode.
SUB_RTL = 5


def px4_mode(custom_mode):
    """(main, sub) of a PX4 custom mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


class GcsListener:
    """Records the vehicle's messages on the GCS port, each with the
    vehicle's time since boot (the last `time_boot_ms` seen, in s)."""

    KEEP = {"HEARTBEAT", "MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT", "COMMAND_ACK",
            "AVAILABLE_MODES", "CURRENT_MODE",
            "ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "SYS_STATUS",
            "EXTENDED_SYS_STATE", "BATTERY_STATUS", "HOME_POSITION"}

    def __init__(self, port=14550, system_id=None):
        # pymavlink's `development` dialect: `common` and the standard-mode
        # messages (AVAILABLE_MODES, CURRENT_MODE), which this pymavlink's
        # `common` does not have yet (the same wire format and CRCs).
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="development")
        self.messages = []  # (vehicle time s, wall time s, message)
        self.vehicle_time = 0.0
        # The vehicle to record (None: every vehicle): the port hears every
        # vehicle on the machine, a foreign one's heartbeats included.
        self.only_system = system_id
        self.system_id = system_id
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is None or m.get_type() not in self.KEEP:
                continue
            if m.get_srcComponent() != 1:
                continue
            if self.only_system is not None and m.get_srcSystem() != self.only_system:
                continue
            self.system_id = m.get_srcSystem()
            boot_ms = getattr(m, "time_boot_ms", None)
            with self._lock:
                if boot_ms is not None:
                    self.vehicle_time = boot_ms * 1e-3
                self.messages.append((self.vehicle_time, time.monotonic(), m))

    def command_long(self, command, *params):
        """Sends a COMMAND_LONG to the vehicle heard, as a ground station's
        menu does (the listener otherwise only listens)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.system_id or 1, 1, command, 0, *p)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()

    def of(self, kind):
        """[(vehicle time, message)] of one type."""
        with self._lock:
            return [(t, m) for t, _, m in self.messages if m.get_type() == kind]

    def reached(self):
        return [(t, m.seq) for t, m in self.of("MISSION_ITEM_REACHED")]

    def statustexts(self):
        return [(t, m.text) for t, m in self.of("STATUSTEXT")]

    def modes(self, clock="vehicle"):
        """[(time, (main, sub), armed)] at every change, on the vehicle's
        clock or ("wall") on this process's monotonic clock."""
        with self._lock:
            beats = [(tv if clock == "vehicle" else tw, m) for tv, tw, m in self.messages
                     if m.get_type() == "HEARTBEAT"]
        out, last = [], None
        for t, m in beats:
            now = (px4_mode(m.custom_mode), bool(m.base_mode & 128))
            if now != last:
                out.append((t, *now))
                last = now
        return out

    def wait_for(self, predicate, timeout_s, what):
        """Waits (wall time) until `predicate(self)` returns something truthy."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = predicate(self)
            if got:
                return got
            time.sleep(0.05)
        raise TimeoutError(f"{what}: not within {timeout_s:.0f} s of wall time")


def read_truth(path):
    """The truth CSV's columns as float arrays by name."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader if len(row) == len(header)])
    return {name: rows[:, i] for i, name in enumerate(header)}


def between(truth, t0, t1):
    """Mask of truth rows with t0 <= t <= t1."""
    return (truth["t_s"] >= t0) & (truth["t_s"] <= t1)


def quat_rotate(q, v):
    """Rotates body vector `v` by quaternions q (N×4, w x y z) into NED."""
    w, x, y, z = (q[:, i] for i in range(4))
    r = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    return r @ np.asarray(v)


def euler_to_quat(roll, pitch, yaw):
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], -1)


def interp(truth, name, t):
    return np.interp(t, truth["t_s"], truth[name])


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


async def take_off(vehicle, height_m, timeout_s):
    """Arms and climbs to `height_m` above home with the action plugin."""
    await vehicle.action.set_takeoff_altitude(height_m)
    await vehicle.action.arm()
    await vehicle.action.takeoff()

    async def climbed():
        async for p in vehicle.telemetry.subscribe_position():
            if p.relative_altitude_m > height_m - 1.0:
                return

    await asyncio.wait_for(climbed(), timeout_s)


async def until_vehicle_time(gcs, t_s, wall_timeout_s):
    """Waits until the vehicle's clock (as the ground-station listener sees
    it) reaches `t_s`: durations of flight are simulated seconds, whatever
    speed the machine manages."""
    deadline = time.monotonic() + wall_timeout_s
    while gcs.vehicle_time < t_s:
        if time.monotonic() > deadline:
            raise TimeoutError(f"the vehicle's clock did not reach {t_s:.1f} s "
                               f"(at {gcs.vehicle_time:.1f} s) within {wall_timeout_s:.0f} s of wall time")
        await asyncio.sleep(0.02)
    return gcs.vehicle_time


def truth_velocity_ned(truth):
    """N×3 ground-truth velocity in NED from the body velocities."""
    q = np.stack([truth[k] for k in ("qw", "qx", "qy", "qz")], -1)
    uvw = np.stack([truth[k] for k in ("u_mps", "v_mps", "w_mps")], -1)
    return np.einsum("nij,nj->ni", quat_rotate(q, np.eye(3)), uvw)


def truth_heading(truth):
    """Heading (rad, unwrapped) from the truth quaternions."""
    qw, qx, qy, qz = (truth[k] for k in ("qw", "qx", "qy", "qz"))
    return np.unwrap(np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))


class Sticks:
    """MAVSDK's manual control input, resent every 50 ms of wall time as
    its example does (PX4 takes sticks as lost after COM_RC_LOSS_T)."""

    def __init__(self, manual):
        self.manual = manual
        self.x, self.y, self.z, self.r = 0.0, 0.0, 0.5, 0.0
        self._task = None

    async def __aenter__(self):
        async def send():
            while True:
                await self.manual.set_manual_control_input(self.x, self.y, self.z, self.r)
                await asyncio.sleep(0.05)

        await self.manual.set_manual_control_input(self.x, self.y, self.z, self.r)
        self._task = asyncio.create_task(send())
        return self

    async def __aexit__(self, *exc):
        self._task.cancel()

    def set(self, x=0.0, y=0.0, z=0.5, r=0.0):
        self.x, self.y, self.z, self.r = x, y, z, r
