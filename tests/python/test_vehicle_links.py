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
