"""`dirigible sim` against a pymavlink stand-in for PX4 SITL (the sensors/HIL
issue's acceptance 1–6): freewheel then lockstep over TCP and UDP, sensor
values at rest, the channel map, deformation in the IMU, disarmed controls,
reconnects, garbage, and the tlog."""

import datetime
import math
import os
import random
import socket
import struct
import subprocess
import time

import numpy as np
import pytest
from pygeomag import GeoMag
from pymavlink import mavutil

from dirigible_daemon import ROOT, free_port
from px4_standin import Px4StandIn, body_velocity, isa_pressure_hpa, metres_between

HOME = (47.397742, 8.545594, 488.0)
ACCEL, GYRO, MAG, BARO, DIFF = 0x007, 0x038, 0x1C0, 0x1A00, 0x400


def start_tcp(daemons, dirigible, *extra):
    port = free_port()
    d = daemons([dirigible, "sim", "--tcp", f"127.0.0.1:{port}", "--speed-factor", "max", *extra], "waiting for PX4")
    return d, f"tcp:127.0.0.1:{port}"


def scenario(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text('model = "cloudship"\nduration_s = 1.0\n' + text)
    return str(path)


def check_at_rest(px4):
    """Freewheel, then 4 s of lockstep at rest; checks of acceptance 1."""
    freewheel = [px4.sensor() for _ in range(20)]
    assert all(s.fields_updated & 0x1FFF == 0x1FFF for s in freewheel), "freewheel carries all groups"
    assert all(b.time_usec - a.time_usec == 4000 for a, b in zip(freewheel, freewheel[1:]))

    sensors, gps, truth = [], [], []

    def other(m):
        (gps if m.get_type() == "HIL_GPS" else truth).append(m)

    px4.lockstep(4.0, on_sensor=sensors.append, on_other=other)
    steps = {b.time_usec - a.time_usec for a, b in zip(sensors, sensors[1:])}
    assert steps == {4000}, steps
    span_s = (sensors[-1].time_usec - sensors[0].time_usec) * 1e-6

    # Every group complete or absent; rates from the bits, over the second
    # half: the first sensors answered can still be freewheel ones (all
    # groups) that waited in the socket while the stand-in read the others.
    bits = [s.fields_updated for s in sensors]
    for group in (ACCEL, GYRO, MAG, BARO, DIFF):
        assert all(b & group in (0, group) for b in bits)
    assert all(b & (ACCEL | GYRO) == ACCEL | GYRO for b in bits)
    half = len(sensors) // 2
    bits, span_s = bits[half:], (sensors[-1].time_usec - sensors[half].time_usec) * 1e-6
    gps = [g for g in gps if g.time_usec >= sensors[half].time_usec]
    mag_rate = sum(1 for b in bits if b & MAG) / span_s
    baro_rate = sum(1 for b in bits if b & BARO) / span_s
    gps_rate = len(gps) / span_s
    print(f"rates: IMU 250 Hz, mag {mag_rate:.1f} Hz, baro {baro_rate:.1f} Hz, GPS {gps_rate:.1f} Hz (simulated time)")
    assert abs(mag_rate - 100) < 3 and abs(baro_rate - 50) < 2 and abs(gps_rate - 10) < 0.6

    settled = sensors[len(sensors) // 4:]
    acc = np.array([(s.xacc, s.yacc, s.zacc) for s in settled]).mean(axis=0)
    gyr = np.array([(s.xgyro, s.ygyro, s.zgyro) for s in settled]).mean(axis=0)
    pressure = np.mean([s.abs_pressure for s in settled if s.fields_updated & BARO])
    mag = np.array([(s.xmag, s.ymag, s.zmag) for s in settled if s.fields_updated & MAG]).mean(axis=0)
    isa = isa_pressure_hpa(HOME[2])
    now = datetime.datetime.now(datetime.timezone.utc)
    year = now.year + (now.timetuple().tm_yday - 1) / 365.25
    wmm = GeoMag(coefficients_file="wmm/WMM_2025.COF").calculate(glat=HOME[0], glon=HOME[1], alt=HOME[2] / 1000.0, time=year)
    field = np.array([wmm.x, wmm.y, wmm.z]) * 1e-5  # nT → gauss
    fix = gps[-1]
    offset = metres_between(HOME[0], HOME[1], fix.lat * 1e-7, fix.lon * 1e-7)
    print(f"at rest: accel {acc.round(3)} m/s², gyro {gyr.round(4)} rad/s, pressure {pressure:.2f} hPa (ISA {isa:.2f}), "
          f"mag {mag.round(4)} G (WMM {field.round(4)}), GPS {offset:.2f} m from home, alt {fix.alt / 1000:.2f} m, fix {fix.fix_type}")
    assert np.all(np.abs(acc - [0.0, 0.0, -9.81]) < 0.05)
    assert np.all(np.abs(gyr) < 0.005)
    assert abs(pressure - isa) < 0.5
    # Level and heading north on the ground: the sensor axes are NED's.
    assert np.linalg.norm(mag - field) < 0.01 * np.linalg.norm(field)
    assert fix.fix_type == 3 and offset < 3.0 and abs(fix.alt / 1000 - HOME[2]) < 4.0


def test_tcp_freewheel_lockstep_and_sensors_at_rest(daemons, dirigible):
    d, url = start_tcp(daemons, dirigible)
    px4 = Px4StandIn(url)
    check_at_rest(px4)
    px4.close()


def test_udp_sends_first_then_lockstep(daemons, dirigible):
    port = free_port(socket.SOCK_DGRAM)
    # PX4's `simulator_mavlink start -u PORT` binds PORT and answers the first sender.
    px4 = Px4StandIn(f"udpin:127.0.0.1:{port}")
    daemons([dirigible, "sim", "--udp", f"127.0.0.1:{port}", "--speed-factor", "max"], "sending to PX4")
    check_at_rest(px4)
    px4.close()


def test_controls_move_the_airship_as_the_channel_map_says(daemons, dirigible, tmp_path):
    # Airborne, so that nothing but the thrusters act.
    s = scenario(tmp_path, "[initial]\nposition_ned_m = [0.0, 0.0, -30.0]\n[environment]\nground = false\n")
    d, url = start_tcp(daemons, dirigible, "--scenario", s)
    px4 = Px4StandIn(url)
    px4.sensor()

    def run(controls, seconds):
        last = {}
        px4.lockstep(seconds, controls=controls, armed=True, on_other=lambda m: last.__setitem__(m.get_type(), m))
        return last["HIL_STATE_QUATERNION"]

    # Forward thrust (ch0 starboard, ch1 port): +x body velocity.
    t = run([0.6, 0.6, 0.0, 0.0], 3.0)
    u, v, w = body_velocity(t)
    print(f"forward thrust: body velocity ({u:.2f}, {v:.2f}, {w:.2f}) m/s")
    assert u > 0.5 and abs(v) < 0.2 * u
    # Tilt up (ch2 positive): the thrust turns upward and the airship climbs.
    alt0 = t.alt
    t = run([0.6, 0.6, 0.5, 0.0], 4.0)
    print(f"tilt up: altitude {alt0 / 1000:.2f} → {t.alt / 1000:.2f} m")
    assert t.alt > alt0 + 500
    # Tail thruster (ch3 positive, thrust to port at the tail): nose right, yaw rate > 0.
    t = run([0.0, 0.0, 0.0, 0.8], 2.0)
    print(f"tail thrust: yaw rate {t.yawspeed:.3f} rad/s")
    assert t.yawspeed > 0.02
    px4.close()


def dominant_peak(signal, rate, around, width):
    """Frequency of the largest spectral peak within ±width of `around` and
    its height over the spectrum's median there."""
    x = np.asarray(signal) - np.mean(signal)
    n = 8 * len(x)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x)), n))
    freq = np.fft.rfftfreq(n, 1.0 / rate)
    band = (freq > around * (1 - width)) & (freq < around * (1 + width))
    near = (freq > around * 0.5) & (freq < around * 1.5)
    k = np.argmax(np.where(band, spectrum, 0.0))
    return freq[k], spectrum[k] / np.median(spectrum[near])


def impulse_response(daemons, dirigible, tmp_path, model):
    s = scenario(tmp_path, "[initial]\nposition_ned_m = [0.0, 0.0, -30.0]\n[environment]\nground = false\n", "impulse.toml")
    d, url = start_tcp(daemons, dirigible, "--scenario", s, "--model", model)
    px4 = Px4StandIn(url)
    px4.sensor()
    px4.lockstep(1.0, controls=[0.0] * 4, armed=True)
    # A 40 ms kick of full thrust, then 8 s of free response.
    px4.lockstep(0.04, controls=[1.0, 1.0, 0.0, 0.0], armed=True)
    acc = []
    px4.lockstep(8.0, controls=[0.0] * 4, armed=True, on_sensor=lambda m: acc.append(m.zacc))
    px4.close()
    d.stop()
    return acc


def test_the_hull_modes_reach_the_imu(daemons, dirigible, tmp_path):
    import json
    import subprocess

    info = json.loads(subprocess.run([dirigible, "model", "info", "--json"], check=True, capture_output=True, text=True).stdout)
    first = next(i for i, b in enumerate(info["dry_bending_fraction"]) if b > 0.5)
    bending = info["wet_frequencies_hz"][first]
    flexible = impulse_response(daemons, dirigible, tmp_path, "cloudship")
    f, height = dominant_peak(flexible, 250.0, bending, 0.02)
    print(f"flexible hull: IMU peak at {f:.3f} Hz, {height:.0f}× the floor; first wet bending mode {bending:.3f} Hz")
    assert abs(f / bending - 1) < 0.02 and height > 10

    rigid_model = tmp_path / "cloudship-rigid.toml"
    rigid_model.write_text((ROOT / "sitl/models/cloudship.toml").read_text().replace("elastic = 3", "elastic = 0"))
    rigid = impulse_response(daemons, dirigible, tmp_path, str(rigid_model))
    _, rigid_height = dominant_peak(rigid, 250.0, bending, 0.02)
    print(f"rigid hull: strongest line within 2 % of {bending:.3f} Hz is {rigid_height:.1f}× the floor")
    assert rigid_height < 5


def test_disarmed_controls_give_no_thrust_and_px4_can_reconnect(daemons, dirigible, tmp_path):
    s = scenario(tmp_path, "[initial]\nposition_ned_m = [0.0, 0.0, -30.0]\n[environment]\nground = false\n")
    d, url = start_tcp(daemons, dirigible, "--scenario", s)
    px4 = Px4StandIn(url)
    px4.sensor()
    last = {}
    px4.lockstep(3.0, controls=[1.0, 1.0, 0.0, 1.0], armed=False, on_other=lambda m: last.__setitem__(m.get_type(), m))
    u, v, w = body_velocity(last["HIL_STATE_QUATERNION"])
    # Armed, these controls give 5 m/s in 3 s; unarmed the airship only
    # sinks a little (it is 0.3 kg heavy), a few cm/s along its pitched axis.
    print(f"full controls without SAFETY_ARMED for 3 s: horizontal body speed {math.hypot(u, v):.4f} m/s")
    assert math.hypot(u, v) < 0.05
    px4.close()
    # PX4 restarted: a new connection, served without restarting the daemon.
    time.sleep(0.3)
    again = Px4StandIn(url)
    s1 = again.sensor()
    again.lockstep(1.0)
    s2 = again.sensor()
    assert s2.time_usec > s1.time_usec and d.alive()
    again.close()


def garbage(rng):
    """Random bytes, truncated and corrupted frames, unknown ids, huge lengths."""
    kind = rng.randrange(5)
    if kind == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
    good = mavutil.mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3).pack(mavutil.mavlink.MAVLink(None, srcSystem=9))
    good = bytearray(good)
    if kind == 1:
        return bytes(good[: rng.randrange(1, len(good))])
    if kind == 2:
        good[-1] ^= 0xFF
        return bytes(good)
    if kind == 3:
        good[7:10] = struct.pack("<I", 0xABCDEF)[:3]  # unknown message id
        return bytes(good)
    good[1] = 255  # claims a payload far longer than what follows
    return bytes(good)


@pytest.mark.parametrize("transport", ["tcp", "udp"])
def test_garbage_is_counted_and_dropped(daemons, dirigible, transport):
    rng = random.Random(7)
    if transport == "tcp":
        d, url = start_tcp(daemons, dirigible)
        px4 = Px4StandIn(url)
        px4.sensor()
        # On a byte stream a run of bad bytes counts once, so each bad frame
        # is followed by a good one the decoder must find again.
        beat = mavutil.mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3).pack(mavutil.mavlink.MAVLink(None, srcSystem=9))
        for _ in range(10_000):
            px4.m.port.sendall(garbage(rng) + beat)
    else:
        port = free_port(socket.SOCK_DGRAM)
        px4 = Px4StandIn(f"udpin:127.0.0.1:{port}")
        d = daemons([dirigible, "sim", "--udp", f"127.0.0.1:{port}", "--speed-factor", "max"], "sending to PX4")
        host, sim_port = d.lines[-1].rsplit(" from ", 1)[1].strip().rsplit(":", 1)
        px4.sensor()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for i in range(10_000):
                s.sendto(garbage(rng), (host, int(sim_port)))
                # Paced so that the kernel's receive buffer does not overflow
                # (datagrams dropped there never reach the daemon to be counted).
                if i % 200 == 199:
                    time.sleep(0.01)
    # A valid lockstep exchange right after (the first half second also
    # takes up the freewheel messages queued while the garbage went out).
    steps = []
    px4.lockstep(0.5)
    px4.lockstep(1.0, on_sensor=steps.append)
    assert len(steps) >= 240 and d.alive()
    px4.close()
    err = d.stop()
    line = next(l for l in err.splitlines() if "link:" in l)
    print(line.strip())
    rejected = int(line.split("rejected ")[1].split()[0])
    assert rejected >= 10_000, line
    assert "panicked" not in err


def test_tlog_reads_back_in_order(daemons, dirigible, tmp_path):
    tlog = tmp_path / "flight.tlog"
    d, url = start_tcp(daemons, dirigible, "--tlog", str(tlog))
    px4 = Px4StandIn(url)
    px4.sensor()
    px4.lockstep(1.0)
    px4.close()
    d.stop()
    log = mavutil.mavlink_connection(str(tlog))
    kinds, sensor_times, last_stamp = [], [], 0.0
    while (m := log.recv_match()) is not None:
        kinds.append(m.get_type())
        assert m._timestamp >= last_stamp
        last_stamp = m._timestamp
        if m.get_type() == "HIL_SENSOR":
            sensor_times.append(m.time_usec)
    print(f"tlog: {len(kinds)} messages, {kinds.count('HIL_SENSOR')} HIL_SENSOR, {kinds.count('HIL_ACTUATOR_CONTROLS')} HIL_ACTUATOR_CONTROLS")
    assert kinds.count("HIL_SENSOR") > 250 and kinds.count("HIL_ACTUATOR_CONTROLS") > 240
    assert all(b > a for a, b in zip(sensor_times, sensor_times[1:]))
    # In lockstep each HIL_SENSOR is followed by PX4's answer before the next.
    tail = [k for k in kinds if k in ("HIL_SENSOR", "HIL_ACTUATOR_CONTROLS")][-200:]
    assert all(a != b for a, b in zip(tail, tail[1:]))


def test_a_taken_simulator_port_is_named_with_the_way_out(daemons, dirigible, cache_dir):
    port = free_port()
    daemons([dirigible, "sim", "--tcp", f"127.0.0.1:{port}"], "waiting for PX4")
    second = subprocess.run([dirigible, "sim", "--tcp", f"127.0.0.1:{port}", "--duration", "1"],
                            capture_output=True, text=True, timeout=120,
                            env=dict(os.environ, DIRIGIBLE_CACHE_DIR=cache_dir))
    print(second.stderr.strip())
    assert second.returncode == 1
    assert f"tcp 127.0.0.1:{port}, the simulator port of PX4 instance 0, is in use" in second.stderr
    assert "pass --instance N" in second.stderr
