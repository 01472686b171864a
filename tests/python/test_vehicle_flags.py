"""Every bit of the bitflags fields a ground station decodes, read by
pymavlink from `dirigible run` and matched against what the vehicle is: a
healthy airship on the ground, disarmed then armed, in Hold (HEARTBEAT,
SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE, GPS_RAW_INT, ESTIMATOR_STATUS),
the build's commit in AUTOPILOT_VERSION, and SYS_STATUS once a barometer
failure is injected (its health bit alone clears)."""

import struct
import subprocess
import time

from pymavlink.dialects.v20 import common as mavlink

from dirigible_daemon import ROOT
from vehicle import start

# The sensors the cloudship carries (SYS_STATUS present and enabled), all
# healthy at rest once the estimator has settled; PREARM_CHECK's health is
# "ready to arm".
CARRIED = {"3D_GYRO", "3D_ACCEL", "3D_MAG", "ABSOLUTE_PRESSURE", "DIFFERENTIAL_PRESSURE", "GPS", "AHRS",
           "PREARM_CHECK"}


def flags(enum_name, value):
    """{name without the enum's prefix: bit set} for each flag of `enum_name`."""
    out = {}
    for bit, entry in mavlink.enums[enum_name].items():
        if entry.name.endswith("_ENUM_END") or bit == 0:
            continue
        out[entry.name] = bool(value & bit)
    return out


def sys_status_name(name):
    for prefix in ("MAV_SYS_STATUS_SENSOR_", "MAV_SYS_STATUS_"):
        if name.startswith(prefix):
            return name[len(prefix):]
    return name


def vehicle_message(link, kind, pred=None, timeout=5.0):
    return link.wait(kind, lambda m: m.get_srcComponent() == 1 and (pred is None or pred(m)), timeout=timeout)


def settled(link, v, timeout=30.0):
    """The first SYS_STATUS with every carried sensor healthy."""
    want = {n for n in CARRIED}
    deadline = time.monotonic() + timeout / v.speed + 10.0
    while True:
        s = vehicle_message(link, "SYS_STATUS")
        healthy = {sys_status_name(n) for n, on in flags("MAV_SYS_STATUS_SENSOR", s.onboard_control_sensors_health)
                   .items() if on}
        if want <= healthy or time.monotonic() > deadline:
            return s


def test_each_flag_matches_the_vehicle(daemons, dirigible, tmp_path):
    v = start(daemons, dirigible, tmp_path, 54)
    with v.api() as link:
        link.heard_from()
        s = settled(link, v)
        for field in ("present", "enabled", "health"):
            got = flags("MAV_SYS_STATUS_SENSOR", getattr(s, f"onboard_control_sensors_{field}"))
            for name, on in got.items():
                assert on == (sys_status_name(name) in CARRIED), f"SYS_STATUS {field} {name}: {on}"
            extended = getattr(s, f"onboard_control_sensors_{field}_extended")
            for name, on in flags("MAV_SYS_STATUS_SENSOR_EXTENDED", extended).items():
                assert not on, f"SYS_STATUS {field}_extended claims {name}"
        print(f"SYS_STATUS present {s.onboard_control_sensors_present:#x} health "
              f"{s.onboard_control_sensors_health:#x}, extended {s.onboard_control_sensors_present_extended:#x}")

        b = vehicle_message(link, "BATTERY_STATUS")
        print(f"BATTERY_STATUS fault_bitmask {b.fault_bitmask:#x}, charge_state {b.charge_state}, mode {b.mode}, "
              f"remaining {b.battery_remaining} %")
        for name, on in flags("MAV_BATTERY_FAULT", b.fault_bitmask).items():
            assert not on, f"a healthy pack reports {name}"
        assert b.charge_state == mavlink.MAV_BATTERY_CHARGE_STATE_OK and b.battery_remaining > 50
        assert b.mode == mavlink.MAV_BATTERY_MODE_UNKNOWN

        g = vehicle_message(link, "GPS_RAW_INT")
        print(f"GPS_RAW_INT fix {g.fix_type}, alt {g.alt} mm, alt_ellipsoid {g.alt_ellipsoid} mm")
        assert g.fix_type >= mavlink.GPS_FIX_TYPE_3D_FIX
        # The simulated world's geoid is its ellipsoid: no separation.
        assert g.alt_ellipsoid == g.alt and abs(g.alt / 1000.0 - 488.0) < 5.0

        # A settled estimate on the ground with GPS: attitude, velocity and
        # position in every sense but above ground (no terrain estimate);
        # no constant-position mode, no glitch, no accelerometer error.
        es = vehicle_message(link, "ESTIMATOR_STATUS")
        settled_estimate = {"ESTIMATOR_ATTITUDE", "ESTIMATOR_VELOCITY_HORIZ", "ESTIMATOR_VELOCITY_VERT",
                            "ESTIMATOR_POS_HORIZ_REL", "ESTIMATOR_POS_HORIZ_ABS", "ESTIMATOR_POS_VERT_ABS",
                            "ESTIMATOR_PRED_POS_HORIZ_REL", "ESTIMATOR_PRED_POS_HORIZ_ABS"}
        print(f"ESTIMATOR_STATUS flags {es.flags:#x}, ratios vel {es.vel_ratio:.2f} pos {es.pos_horiz_ratio:.2f} "
              f"vert {es.pos_vert_ratio:.2f} mag {es.mag_ratio:.2f}")
        for name, on in flags("ESTIMATOR_STATUS_FLAGS", es.flags).items():
            assert on == (name in settled_estimate), f"ESTIMATOR_STATUS {name}: {on}"

        e = vehicle_message(link, "EXTENDED_SYS_STATE")
        assert (e.vtol_state, e.landed_state) == (mavlink.MAV_VTOL_STATE_UNDEFINED,
                                                  mavlink.MAV_LANDED_STATE_ON_GROUND)

        # HOLD (AUTO_LOITER): automatic, guided, stabilised, PX4 custom mode.
        auto = {"MAV_MODE_FLAG_CUSTOM_MODE_ENABLED", "MAV_MODE_FLAG_AUTO_ENABLED", "MAV_MODE_FLAG_GUIDED_ENABLED",
                "MAV_MODE_FLAG_STABILIZE_ENABLED"}
        for arm in (False, True):
            if arm:
                ack = link.command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                assert ack.result == mavlink.MAV_RESULT_ACCEPTED
            hb = vehicle_message(link, "HEARTBEAT", lambda m: bool(m.base_mode & 128) == arm)
            assert hb.custom_mode == (4 << 16) | (3 << 24), f"{hb.custom_mode:#x}: not AUTO_LOITER"
            want = auto | ({"MAV_MODE_FLAG_SAFETY_ARMED"} if arm else set())
            for name, on in flags("MAV_MODE_FLAG", hb.base_mode).items():
                assert on == (name in want), f"HEARTBEAT base_mode {name}: {on} (armed {arm})"
            assert hb.system_status == (mavlink.MAV_STATE_ACTIVE if arm else mavlink.MAV_STATE_STANDBY)
            print(f"HEARTBEAT armed {arm}: base_mode {hb.base_mode:#x}, system_status {hb.system_status}")

        link.command_long(v, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        av = vehicle_message(link, "AUTOPILOT_VERSION")

        # The barometer off (SYS_FAILURE_EN first, as PX4): still present
        # and enabled, no longer healthy; every other bit as before.
        enable = struct.unpack("<f", struct.pack("<i", 1))[0]
        link.send(mavlink.MAVLink_param_set_message(v.system_id, 1, b"SYS_FAILURE_EN", enable,
                                                    mavlink.MAV_PARAM_TYPE_INT32))
        link.wait("PARAM_VALUE", lambda m: m.param_id == "SYS_FAILURE_EN")
        ack = link.command(v, mavlink.MAV_CMD_INJECT_FAILURE, mavlink.FAILURE_UNIT_SENSOR_BARO,
                           mavlink.FAILURE_TYPE_OFF, 0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        before = s
        deadline = time.monotonic() + 10.0
        while True:
            s = vehicle_message(link, "SYS_STATUS")
            health = flags("MAV_SYS_STATUS_SENSOR", s.onboard_control_sensors_health)
            if not health["MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE"] or time.monotonic() > deadline:
                break
        print(f"barometer off: SYS_STATUS health {s.onboard_control_sensors_health:#x}")
        assert not health["MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE"]
        for field in ("present", "enabled"):
            assert getattr(s, f"onboard_control_sensors_{field}") == getattr(before, f"onboard_control_sensors_{field}")
        old_health = flags("MAV_SYS_STATUS_SENSOR", before.onboard_control_sensors_health)
        changed = {n for n in health if health[n] != old_health[n]}
        assert changed <= {"MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE", "MAV_SYS_STATUS_PREARM_CHECK"}, changed
    # PX4's layout: the hash's first 10 hex digits in bytes 7..3, the
    # vendor version (none) in 2..0.
    custom = bytes(av.flight_custom_version)
    assert custom == bytes(av.middleware_custom_version) and custom[:3] == b"\0\0\0"
    prefix = custom[3:][::-1].hex()
    print(f"AUTOPILOT_VERSION flight_custom_version {custom.hex()}: commit {prefix}")
    inside = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--git-dir"], capture_output=True).returncode == 0
    if inside:
        # The commit built is one of this repository's (HEAD may have moved since).
        assert prefix != "0" * 10
        found = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", f"{prefix}^{{commit}}"],
                               capture_output=True, text=True)
        assert found.returncode == 0, f"{prefix} is no commit of {ROOT}"
