"""Uploads a mission to the vehicle at 127.0.0.1:PORT with pymavlink, as a
ground station does (MISSION_COUNT, MISSION_REQUEST_INT <-> MISSION_ITEM_INT,
MISSION_ACK), downloads it again and checks the two agree.

Prints one line per downloaded item, "seq command x y z"; exits non-zero
with a reason on any protocol failure.
"""

import os
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
TIMEOUT_S = 3


def fail(reason):
    print(reason, file=sys.stderr)
    sys.exit(1)


def expect(conn, kinds):
    message = conn.recv_match(type=kinds, blocking=True, timeout=TIMEOUT_S)
    if message is None:
        fail(f"no {kinds} within {TIMEOUT_S} s")
    return message


def main(port):
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
    )
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    heartbeat = expect(conn, "HEARTBEAT")
    if (heartbeat.type, heartbeat.autopilot) != (mavlink.MAV_TYPE_AIRSHIP, mavlink.MAV_AUTOPILOT_PX4):
        fail(f"not a PX4 airship: {heartbeat}")

    relative = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [
        (relative, mavlink.MAV_CMD_NAV_WAYPOINT, 473977420 + 900 * i, 85455940, 20.0 + i)
        for i in range(3)
    ] + [(mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0)]

    conn.mav.mission_count_send(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
    while True:
        message = expect(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"])
        if message.get_type() == "MISSION_ACK":
            if message.type != mavlink.MAV_MISSION_ACCEPTED:
                fail(f"upload refused: {message}")
            break
        if message.get_type() != "MISSION_REQUEST_INT":
            fail(f"legacy request from a vehicle that advertises MISSION_INT: {message}")
        frame, command, x, y, z = items[message.seq]
        conn.mav.mission_item_int_send(
            1, 1, message.seq, frame, command, int(message.seq == 0), 1,
            0.0, 2.0, 0.0, 0.0, x, y, z, mavlink.MAV_MISSION_TYPE_MISSION,
        )

    conn.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
    count = expect(conn, "MISSION_COUNT")
    if count.count != len(items):
        fail(f"download count {count.count}, uploaded {len(items)}")
    for seq in range(count.count):
        conn.mav.mission_request_int_send(1, 1, seq, mavlink.MAV_MISSION_TYPE_MISSION)
        item = expect(conn, "MISSION_ITEM_INT")
        if item.seq != seq:
            fail(f"asked for item {seq}, got {item.seq}")
        if (item.frame, item.command, item.x, item.y, item.z) != items[seq]:
            fail(f"item {seq} came back as {item}, uploaded {items[seq]}")
        print(seq, item.command, item.x, item.y, item.z)
    conn.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)


if __name__ == "__main__":
    main(int(sys.argv[1]))
