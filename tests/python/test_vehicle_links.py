"""Where the vehicle's links send, as PX4's `mavlink start -t PARTNER -o
PORT`: a ground station at another address is served there; a busy port is
an error that names it and the way out; above instance 9 the API link goes
to 14549, PX4's rule. Every address here is loopback (127.0.0.0/8)."""

import os
import subprocess

from pymavlink.dialects.v20 import common as mavlink

from vehicle import READY, MavSocket, start


def from_vehicle(v):
    return lambda m: m.get_srcSystem() == v.system_id and m.get_srcComponent() == 1


def test_a_ground_station_at_another_address_is_served_there(daemons, dirigible, tmp_path):
    with MavSocket.listen(14550, host="127.0.0.2") as gcs:
        v = start(daemons, dirigible, tmp_path, 56, "--gcs-address", "127.0.0.2:14550")
        banner = "".join(v.daemon.lines)
        print(banner)
        assert "ground station (QGroundControl, MAVProxy): udp 127.0.0.1:18626 -> 127.0.0.2:14550" in banner
        beat = gcs.wait("HEARTBEAT", from_vehicle(v), timeout=10)
        print(f"heartbeat from system {beat.get_srcSystem()} at 127.0.0.2:14550")
        # It answers the ground station there: a command gets its ACK.
        gcs.send(mavlink.MAVLink_command_long_message(
            v.system_id, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
        ack = gcs.wait("COMMAND_ACK", lambda m: from_vehicle(v)(m)
                       and m.command == mavlink.MAV_CMD_REQUEST_MESSAGE, timeout=5, keep_others=True)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        gcs.wait("AUTOPILOT_VERSION", from_vehicle(v), timeout=5)


def test_a_partner_host_takes_both_links_and_ports_follow_px4_above_instance_9(daemons, dirigible, tmp_path):
    d = daemons([dirigible, "run", "--instance", "11", "--partner", "127.0.0.3", "--speed-factor", "5",
                 "--params", str(tmp_path / "p.toml")], READY)
    banner = "".join(d.lines)
    print(banner)
    assert "udp 127.0.0.1:18581 -> 127.0.0.3:14550" in banner
    # PX4: every instance above 9 sends its API link to 14549.
    assert "API (MAVSDK): udp 127.0.0.1:14591 -> 127.0.0.3:14549; connect with udpin://0.0.0.0:14549" in banner
    with MavSocket.listen(14549, host="127.0.0.3") as api:
        beat = api.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 12, timeout=10)
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_PX4


def test_a_second_vehicle_on_the_same_ports_is_told_which_port_and_what_to_do(daemons, dirigible, tmp_path,
                                                                              cache_dir):
    daemons([dirigible, "run", "--params", str(tmp_path / "first.toml"), "--speed-factor", "5"], READY)
    second = subprocess.run([dirigible, "run", "--params", str(tmp_path / "second.toml"), "--duration", "1"],
                            capture_output=True, text=True, timeout=120,
                            env=dict(os.environ, DIRIGIBLE_CACHE_DIR=cache_dir))
    print(second.stderr.strip().splitlines()[-1])
    assert second.returncode == 1
    assert "udp 127.0.0.1:18570, the ground-station link of instance 0, is in use" in second.stderr
    assert "pass --instance N" in second.stderr


def test_ground_stations_over_tcp_are_served_beside_the_udp_links(daemons, dirigible, tmp_path):
    """`--gcs-tcp`: two TCP clients at once (as QGroundControl's TCP link
    and `mavproxy.py --master tcp:`) each get the heartbeat and their own
    answers, while the UDP links go on."""
    from pymavlink import mavutil

    from dirigible_daemon import free_port

    port = free_port()
    v = start(daemons, dirigible, tmp_path, 58, "--gcs-tcp", f"127.0.0.1:{port}")
    banner = "".join(v.daemon.lines)
    assert f"ground stations over TCP: tcp 127.0.0.1:{port}" in banner
    clients = [mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=250 + i, source_component=190,
                                          dialect="common") for i in range(2)]
    try:
        for c in clients:
            beat = c.recv_match(type="HEARTBEAT", blocking=True, timeout=10,
                                condition=f"HEARTBEAT.get_srcSystem() == {v.system_id}")
            assert beat is not None and beat.autopilot == mavlink.MAV_AUTOPILOT_PX4
        for c in clients:
            c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            c.mav.param_request_read_send(v.system_id, 1, b"MIS_TAKEOFF_ALT", -1)
        for c in clients:
            value = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
            assert value is not None and value.param_id == "MIS_TAKEOFF_ALT"
            print(f"TCP client {c.mav.srcSystem}: MIS_TAKEOFF_ALT = {value.param_value}")
        with v.api() as api:
            api.wait("HEARTBEAT", lambda m: m.get_srcSystem() == v.system_id, timeout=10)
    finally:
        for c in clients:
            c.close()
    err = v.daemon.stop()
    stopped = [line for line in err.splitlines() if "stopped at" in line][-1]
    print(stopped)
    assert v.daemon.returncode == 0
