"""Three clients at once, as in the field: a ground station on UDP 14550,
MAVSDK on the API link's 14540+N and a second API client sending to
14580+N. Each hears the vehicle, gets telemetry and gets its own answers."""

import asyncio
import json

from pymavlink.dialects.v20 import common as mavlink

import math

from vehicle import first, mavsdk_system, run_async, start


def rate_hz(link, kind, sim_seconds=4.0):
    """How often `kind` arrives per second of simulated time."""
    link.wait(kind, timeout=3.0)
    start_ms = link.sim_ms
    n = 0
    while link.sim_ms - start_ms < sim_seconds * 1000:
        link.wait(kind, timeout=3.0)
        n += 1
    return n / ((link.sim_ms - start_ms) / 1000.0)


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

    v = start(daemons, dirigible, tmp_path, 15)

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

    v = start(daemons, dirigible, tmp_path, 16)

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
