"""Three clients at once, as in the field: a ground station on UDP 14550,
MAVSDK on the API link's 14540+N and a second API client sending to
14580+N. Each hears the vehicle, gets telemetry and gets its own answers;
a MAVLink 1 peer is answered in MAVLink 1."""

import asyncio
import json
import math
import time

from pymavlink.dialects.v20 import common as mavlink

from vehicle import first, mavsdk_system, rate_hz, run_async, start


def three_clients(v, body):
    """Runs `body(system, gcs, api2)` with MAVSDK connected first (a vehicle
    link answers whoever spoke, so MAVSDK's udpin must be heard from before
    another client takes the API link's attention)."""

    async def main():
        async with mavsdk_system(v) as system:
            with v.gcs() as gcs, v.api_client(system_id=200, component_id=191) as api2:
                gcs.heard_from()
                api2.send_heartbeat()
                api2.heard_from()
                await body(system, gcs, api2)

    run_async(main())


def test_three_clients_hear_the_vehicle_and_command_it(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mavlink_direct import MavlinkMessage

    v = start(daemons, dirigible, tmp_path, 37)

    async def body(system, gcs, api2):
        loop = asyncio.get_running_loop()
        telemetry = TelemetryAsync(system)
        euler = await first(telemetry.subscribe_attitude_euler(), lambda e: not math.isnan(e.roll_deg), 5.0)
        health = await first(telemetry.subscribe_health(), lambda h: h.is_gyrometer_calibration_ok, 5.0)
        print(f"MAVSDK: attitude {euler}, health {health}")
        assert abs(euler.roll_deg) < 30 and abs(euler.pitch_deg) < 30

        def pymavlink_side():
            seen = {}
            for name, link in (("GCS", gcs), ("API 2", api2)):
                hb = link.heard_from()
                att = link.wait("ATTITUDE")
                status = link.wait("SYS_STATUS")
                assert hb.type == mavlink.MAV_TYPE_AIRSHIP and hb.get_srcSystem() == v.system_id
                assert status.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
                seen[name] = (att.time_boot_ms, link.sim_ms)
            # The GCS asks for AUTOPILOT_VERSION; only it gets the answer.
            gcs.command_long(v, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            gcs.wait("AUTOPILOT_VERSION")
            ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_REQUEST_MESSAGE)
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED and (ack.target_system, ack.target_component) == (255, 190)
            # The second API client sets VFR_HUD to 20 Hz on the API link.
            before = {"GCS": rate_hz(gcs, "VFR_HUD"), "API": rate_hz(api2, "VFR_HUD")}
            api2.command_long(v, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 50_000)
            ack = api2.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and api2.for_me(m))
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED and (ack.target_system, ack.target_component) == (200, 191)
            after = {"GCS": rate_hz(gcs, "VFR_HUD"), "API": rate_hz(api2, "VFR_HUD")}
            return seen, before, after

        seen, before, after = await loop.run_in_executor(None, pymavlink_side)
        print(f"ATTITUDE seen (time_boot_ms, sim ms): {seen}; VFR_HUD Hz before {before}, after {after}")
        assert abs(before["GCS"] - 4.0) < 0.6 and abs(before["API"] - 10.0) < 1.0
        assert abs(after["GCS"] - 4.0) < 0.6, "a rate set on the API link changed the GCS link"
        assert abs(after["API"] - 20.0) < 1.5

        # MAVSDK gets its own ACK, addressed to it, and sees the new rate too.
        direct = MavlinkDirectAsync(system)
        ack = await direct.send_command(MavlinkMessage(
            message_name="COMMAND_LONG", target_system_id=v.system_id, target_component_id=1,
            fields_json=json.dumps({"target_system": v.system_id, "target_component": 1,
                                    "command": mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, "confirmation": 0,
                                    "param1": mavlink.MAVLINK_MSG_ID_VFR_HUD, "param2": 0, "param3": 0, "param4": 0,
                                    "param5": 0, "param6": 0, "param7": 0})))
        fields = json.loads(ack.fields_json)
        print(f"MAVSDK's ACK: {fields}")
        assert fields["result"] == mavlink.MAV_RESULT_ACCEPTED
        assert (fields["target_system"], fields["target_component"]) == (245, 190)

        def interval_reply():
            return api2.wait("MESSAGE_INTERVAL", lambda m: m.message_id == mavlink.MAVLINK_MSG_ID_VFR_HUD, timeout=3.0)

        reply = await loop.run_in_executor(None, interval_reply)
        assert reply.interval_us == 50_000

    three_clients(v, body)
    err = v.daemon.stop()
    line = [ln for ln in err.splitlines() if "stopped at" in ln][-1]
    print(line)
    assert "GCS link: frames in 0 " not in line and "API link: frames in 0 " not in line


def test_three_clients_get_position_telemetry(daemons, dirigible, tmp_path):
    """GLOBAL_POSITION_INT, which needs the estimator's position and home."""
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    v = start(daemons, dirigible, tmp_path, 38)

    async def body(system, gcs, api2):
        telemetry = TelemetryAsync(system)
        position = await first(telemetry.subscribe_position(), lambda p: not math.isnan(p.latitude_deg),
                               30.0 / v.speed + 5.0)
        print(f"MAVSDK position {position}")
        assert abs(position.latitude_deg - 47.397742) < 1e-4 and abs(position.longitude_deg - 8.545594) < 1e-4

        def pymavlink_side():
            return [link.wait("GLOBAL_POSITION_INT", timeout=30.0 / v.speed + 5.0) for link in (gcs, api2)]

        for pos in await asyncio.get_running_loop().run_in_executor(None, pymavlink_side):
            assert abs(pos.lat - 473977420) < 1000 and abs(pos.lon - 85455940) < 1500

    three_clients(v, body)


def test_mavlink1_peer_is_answered_in_mavlink1(daemons, dirigible, tmp_path):
    """A peer heard only in MAVLink 1 gets MAVLink 1 frames (magic 0xFE),
    until it sends a MAVLink 2 frame."""
    import socket

    from pymavlink.dialects.v10 import common as mavlink1

    v = start(daemons, dirigible, tmp_path, 27)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.5)
    vehicle = ("127.0.0.1", v.api_local_port)
    v1 = mavlink1.MAVLink(None, srcSystem=250, srcComponent=190)
    v2 = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)

    def magics(seconds=0.6):
        seen = {}
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, _ = s.recvfrom(65535)
            except socket.timeout:
                continue
            seen[data[0]] = seen.get(data[0], 0) + 1
        return seen

    try:
        s.sendto(mavlink1.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(v1), vehicle)
        as_v1 = magics()
        s.sendto(mavlink1.MAVLink_param_request_read_message(v.system_id, 1, b"SYS_AUTOSTART", -1).pack(v1), vehicle)
        reply = None
        end = time.monotonic() + 2.0
        parser = mavlink1.MAVLink(None)
        while reply is None and time.monotonic() < end:
            data, _ = s.recvfrom(65535)
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "PARAM_VALUE":
                    reply = m
        s.sendto(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(v2), vehicle)
        magics(0.2)
        as_v2 = magics()
    finally:
        s.close()
    print(f"frames by magic while MAVLink 1: {as_v1}; after a MAVLink 2 frame: {as_v2}; {reply}")
    assert as_v1 and set(as_v1) == {0xFE}
    assert reply is not None and reply.param_value != 0
    assert as_v2 and set(as_v2) == {0xFD}
