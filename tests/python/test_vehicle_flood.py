"""A client flooding the API link with 1000 COMMAND_LONGs a second for 10 s
neither stalls the simulation nor loses an answer: simulated time
(ATTITUDE.time_boot_ms) keeps the speed factor within 10 %, and every
command gets its COMMAND_ACK (on loopback nothing may be lost)."""

import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from vehicle import start

RATE_HZ = 1000
SECONDS = 10.0


def sim_rate(samples):
    """Least-squares slope of sim time against wall time: sim s per wall s."""
    n = len(samples)
    mw = sum(w for w, _ in samples) / n
    ms = sum(s for _, s in samples) / n
    num = sum((w - mw) * (s - ms) for w, s in samples)
    den = sum((w - mw) ** 2 for w, _ in samples)
    return num / den / 1000.0


def test_command_flood_keeps_time_and_gets_every_ack(daemons, dirigible, tmp_path):
    v = start(daemons, dirigible, tmp_path, 21, speed="5")
    with v.api_client(system_id=201, component_id=191) as link:
        link.send_heartbeat()
        link.heard_from()

        # The pace before the flood.
        before = []
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            for m in link.recv(0.1):
                if m.get_type() == "ATTITUDE":
                    before.append((time.monotonic(), m.time_boot_ms))

        total = int(RATE_HZ * SECONDS)
        sent = []

        def flood():
            t0 = time.monotonic()
            for i in range(total):
                due = t0 + i / RATE_HZ
                while (late := due - time.monotonic()) > 0:
                    time.sleep(min(late, 0.002))
                # Distinct commands: param2 (unused by AUTOPILOT_VERSION)
                # and the confirmation count up.
                link.send(mavlink.MAVLink_command_long_message(
                    v.system_id, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, i % 256,
                    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, float(i), 0, 0, 0, 0, 0))
            sent.append(time.monotonic() - t0)

        acks = versions = other_acks = 0
        during = []
        sender = threading.Thread(target=flood)
        flood_start = time.monotonic()
        sender.start()
        deadline = flood_start + SECONDS + 15.0
        while time.monotonic() < deadline and (sender.is_alive() or acks < total):
            for m in link.recv(0.05):
                kind = m.get_type()
                if kind == "COMMAND_ACK" and link.for_me(m):
                    if m.command == mavlink.MAV_CMD_REQUEST_MESSAGE and m.result == mavlink.MAV_RESULT_ACCEPTED:
                        acks += 1
                    else:
                        other_acks += 1
                elif kind == "AUTOPILOT_VERSION":
                    versions += 1
                elif kind == "ATTITUDE" and sender.is_alive():
                    during.append((time.monotonic(), m.time_boot_ms))
        sender.join()
        drained = time.monotonic() - flood_start
        # Anything late still counted.
        for m in link.recv(0.5):
            if m.get_type() == "COMMAND_ACK" and link.for_me(m) and m.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
                acks += 1

    err = v.daemon.stop()
    exit_line = [ln for ln in err.splitlines() if "stopped at" in ln][-1]
    rate_before, rate_during = sim_rate(before), sim_rate(during)
    print(f"sent {total} commands in {sent[0]:.2f} s; {acks} ACCEPTED ACKs, {other_acks} other ACKs, "
          f"{versions} AUTOPILOT_VERSIONs, all in by {drained:.2f} s; sim speed {rate_before:.2f}x before, "
          f"{rate_during:.2f}x during the flood ({len(during)} ATTITUDEs)\n{exit_line}")
    assert sent[0] < SECONDS * 1.1, "the flood itself kept its rate"
    assert acks == total and other_acks == 0
    assert versions == total
    assert abs(rate_during - v.speed) <= 0.1 * v.speed
    assert abs(rate_before - v.speed) <= 0.1 * v.speed
