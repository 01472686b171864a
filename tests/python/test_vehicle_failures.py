"""Failure injection over MAVLink (MAV_CMD_INJECT_FAILURE), as MAVSDK's
`failure` plugin sends it: refused while SYS_FAILURE_EN is 0, then a GPS
switched off drops the fix the vehicle reports within 0.5 s of simulated time
and brings it back on OK; what the simulator does not model is UNSUPPORTED.
A second API client (pymavlink) watches GPS_RAW_INT, timed by the vehicle's
clock."""

import asyncio
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from vehicle import mavsdk_system, run_async, start

FIX_3D = mavlink.GPS_FIX_TYPE_3D_FIX


class Watch:
    """Every message of a link, received in a thread of its own, with the
    vehicle's time of the newest stamped one (s)."""

    def __init__(self, link):
        self.link = link
        self.lock = threading.Lock()
        self.gps = []  # (wall time received, GPS_RAW_INT)
        self.sim_s = None
        self.stop = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop:
            for m in self.link.recv(0.05):
                if m.get_srcComponent() != 1:
                    continue
                with self.lock:
                    if m.get_type() == "GPS_RAW_INT":
                        self.gps.append((time.monotonic(), m))
                    if self.link.sim_ms is not None:
                        self.sim_s = self.link.sim_ms / 1000.0

    def now(self):
        with self.lock:
            return self.sim_s

    def gps_after(self, wall, pred, timeout=20.0):
        """The first GPS_RAW_INT received after wall time `wall` for which
        `pred` holds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                for t, m in self.gps:
                    if t > wall and pred(m):
                        return m
            time.sleep(0.02)
        raise AssertionError("no such GPS_RAW_INT")

    def close(self):
        self.stop = True
        self.thread.join()


def test_mavsdk_switches_the_gps_off_and_on(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.failure import FailureAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.plugins.failure import FailureError, FailureResult, FailureType, FailureUnit

    v = start(daemons, dirigible, tmp_path, 57)
    watch = None

    async def body():
        nonlocal watch
        # MAVSDK first: it listens where the API link sends and answers the
        # vehicle, which then keeps serving it beside the second client.
        async with mavsdk_system(v) as system:
            failure, param = FailureAsync(system), ParamAsync(system)
            link = v.api_client()
            # Refused over the wire while disabled (MAVSDK itself refuses
            # early, having read the parameter).
            link.heard_from()
            ack = link.command(v, mavlink.MAV_CMD_INJECT_FAILURE, mavlink.FAILURE_UNIT_SENSOR_GPS,
                               mavlink.FAILURE_TYPE_OFF, 0)
            assert ack.result == mavlink.MAV_RESULT_DENIED
            watch = Watch(link)
            try:
                await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
                raise AssertionError("injected while SYS_FAILURE_EN = 0")
            except FailureError as e:
                assert e.result == FailureResult.DISABLED, e.result
            await param.set_param_int("SYS_FAILURE_EN", 1)
            assert await param.get_param_int("SYS_FAILURE_EN") == 1
            # MAVSDK's plugin reads SYS_FAILURE_EN when it is made
            # (`FailureImpl::enable`); its own set does not reach it.
            failure = FailureAsync(system)
            await asyncio.to_thread(watch.gps_after, 0.0, lambda m: m.fix_type >= FIX_3D, 60.0)

            latencies = []
            for kind, fixed in ((FailureType.OFF, False), (FailureType.OK, True)):
                # The vehicle's time now is at least that of the newest
                # message heard: the latency measured is an upper bound.
                sent_wall, sent_sim = time.monotonic(), watch.now()
                await failure.inject(FailureUnit.SENSOR_GPS, kind, 0)
                m = await asyncio.to_thread(
                    watch.gps_after, sent_wall, lambda m: (m.fix_type >= FIX_3D) == fixed)
                latency = m.time_usec / 1e6 - sent_sim
                latencies.append(latency)
                print(f"GPS {kind.name}: fix type {m.fix_type}, satellites {m.satellites_visible}, "
                      f"{latency:.3f} s (vehicle time) after the command")
                assert 0.0 <= latency <= 0.5, latency

            # What the simulator does not model.
            for unit, kind in ((FailureUnit.SENSOR_GPS, FailureType.GARBAGE),
                               (FailureUnit.SENSOR_ACCEL, FailureType.OFF),
                               (FailureUnit.SYSTEM_BATTERY, FailureType.OFF)):
                try:
                    await failure.inject(unit, kind, 0)
                    raise AssertionError(f"{unit.name} {kind.name} accepted")
                except FailureError as e:
                    assert e.result == FailureResult.UNSUPPORTED, (unit, kind, e.result)

    try:
        run_async(body(), timeout=120.0)
    finally:
        if watch is not None:
            watch.close()
            watch.link.close()
