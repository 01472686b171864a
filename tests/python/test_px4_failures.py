"""Failure injection and the ground-truth CSV of `dirigible sim`, measured
through the PX4 simulator protocol with the pymavlink stand-in for PX4:
GPS loss (HIL_GPS fix type), a stuck barometer (HIL_SENSOR abs_pressure), a
failed motor (HIL_STATE_QUATERNION), each from `--fail` and from a scenario
file's `[[failure]]` table, and `--truth FILE.csv` against
HIL_STATE_QUATERNION. Every run is bounded: `--speed-factor max` and a
`--duration` longer than the stand-in's lockstep."""

import csv
import math

import numpy as np
import pytest

from dirigible_daemon import free_port
from px4_standin import Px4StandIn

HOME = (47.397742, 8.545594, 488.0)
BARO = 0x1A00

AIRBORNE = "[initial]\nposition_ned_m = [0.0, 0.0, -30.0]\n[environment]\nground = false\n"
ON_GROUND = "[initial]\non_ground = true\n"

# The failures under test, as `--fail` arguments and as `[[failure]]` tables.
GPS_LOSS = ("gps-loss@2..4", '[[failure]]\nkind = "gps_loss"\nstart_s = 2.0\nend_s = 4.0\n')
STUCK_BARO = ("stuck:baro@3", '[[failure]]\nkind = "stuck"\nsensor = "baro"\nstart_s = 3.0\n')
MOTOR_0 = ("motor:0@1", '[[failure]]\nkind = "motor"\nchannel = 0\nstart_s = 1.0\n')


def start(daemons, dirigible, tmp_path, initial, failure=None, source="cli", extra=(), duration=30.0):
    """`dirigible sim` over TCP with the scenario `initial`, the failure
    given on the command line or in the scenario file; a connected stand-in."""
    text = 'model = "cloudship"\nduration_s = 1.0\n' + initial
    args = []
    if failure is not None:
        if source == "cli":
            args += ["--fail", failure[0]]
        else:
            text += failure[1]
    path = tmp_path / f"scenario-{source}.toml"
    path.write_text(text)
    port = free_port()
    d = daemons(
        [dirigible, "sim", "--tcp", f"127.0.0.1:{port}", "--speed-factor", "max", "--duration", str(duration),
         "--home", ",".join(map(str, HOME)), "--seed", "3", "--scenario", str(path), *args, *extra],
        "waiting for PX4",
    )
    return d, Px4StandIn(f"tcp:127.0.0.1:{port}")


def fly(px4, seconds, controls, armed=True):
    """Lockstep for `seconds`: the HIL_SENSOR, HIL_GPS and HIL_STATE_QUATERNION seen."""
    seen = {"HIL_SENSOR": [], "HIL_GPS": [], "HIL_STATE_QUATERNION": []}

    def keep(m):
        if m.get_type() in seen:
            seen[m.get_type()].append(m)

    px4.lockstep(seconds, controls=controls, armed=armed, on_sensor=seen["HIL_SENSOR"].append, on_other=keep)
    return seen


@pytest.mark.parametrize("source", ["cli", "scenario"])
def test_gps_loss_drops_the_fix_for_its_window(daemons, dirigible, tmp_path, source):
    d, px4 = start(daemons, dirigible, tmp_path, ON_GROUND, GPS_LOSS, source)
    gps = fly(px4, 6.0, [0.0] * 4, armed=False)["HIL_GPS"]
    px4.close()
    d.stop()

    def t(m):
        return m.time_usec * 1e-6

    before = [m for m in gps if t(m) < 2.0]
    during = [m for m in gps if 2.0 <= t(m) < 4.0]
    after = [m for m in gps if t(m) >= 4.0]
    first_lost = min(t(m) for m in gps if m.fix_type < 2)
    first_back = min(t(m) for m in after if m.fix_type == 3)
    print(f"[{source}] HIL_GPS: {len(before)} fixes before 2 s (fix types {sorted({m.fix_type for m in before})}), "
          f"{len(during)} in 2–4 s (fix types {sorted({m.fix_type for m in during})}, "
          f"satellites {sorted({m.satellites_visible for m in during})}, eph {sorted({m.eph for m in during})} cm), "
          f"{len(after)} after (fix types {sorted({m.fix_type for m in after})}); "
          f"fix lost at {first_lost:.3f} s, back at {first_back:.3f} s")
    # The receiver keeps reporting at 10 Hz, without a fix in the window.
    assert len(during) >= 19 and len(before) >= 15 and len(after) >= 19
    assert all(m.fix_type == 3 and m.satellites_visible > 0 for m in before + after)
    assert all(m.fix_type == 0 and m.satellites_visible == 0 for m in during)
    assert 2.0 <= first_lost < 2.11 and 4.0 <= first_back < 4.11
    # The fix that comes back is where the airship is (on the ground at home).
    e = 6378137.0 * math.radians(after[-1].lon * 1e-7 - HOME[1]) * math.cos(math.radians(HOME[0]))
    n = 6378137.0 * math.radians(after[-1].lat * 1e-7 - HOME[0])
    assert math.hypot(n, e) < 3.0


def climb(daemons, dirigible, tmp_path, failure, source):
    """Tilt-up thrust for 8 s from 30 m: baro samples and truth messages."""
    d, px4 = start(daemons, dirigible, tmp_path, AIRBORNE, failure, source)
    px4.sensor()
    seen = fly(px4, 8.0, [0.6, 0.6, 0.5, 0.0])
    px4.close()
    d.stop()
    baro = [(s.time_usec * 1e-6, s.abs_pressure) for s in seen["HIL_SENSOR"] if s.fields_updated & BARO == BARO]
    truth = [(m.time_usec * 1e-6, m.alt * 1e-3) for m in seen["HIL_STATE_QUATERNION"]]
    return np.array(baro), np.array(truth)


@pytest.mark.parametrize("source", ["cli", "scenario"])
def test_stuck_baro_holds_its_pressure_while_the_airship_climbs(daemons, dirigible, tmp_path, source):
    baro, truth = climb(daemons, dirigible, tmp_path, STUCK_BARO, source)
    free, stuck = baro[baro[:, 0] < 3.0], baro[baro[:, 0] >= 3.0]
    alt_at = lambda t: np.interp(t, truth[:, 0], truth[:, 1])  # noqa: E731
    climbed_free = alt_at(free[-1, 0]) - alt_at(free[0, 0])
    climbed_stuck = alt_at(stuck[-1, 0]) - alt_at(stuck[0, 0])
    # Before the failure the pressure follows the climb (ISA: about −0.118 hPa/m here).
    slope = np.polyfit([alt_at(t) for t in free[:, 0]], free[:, 1], 1)[0]
    print(f"[{source}] baro: {len(free)} samples before 3 s over a {climbed_free:.2f} m climb "
          f"(slope {slope:.4f} hPa/m, {free[0, 1]:.3f} → {free[-1, 1]:.3f} hPa); {len(stuck)} samples after, "
          f"spread {np.ptp(stuck[:, 1]):.6f} hPa at {stuck[0, 1]:.3f} hPa over a {climbed_stuck:.2f} m climb")
    assert climbed_free > 0.3 and -0.14 < slope < -0.10
    # Stuck: still reported at 50 Hz, the value frozen at the last sample before 3 s.
    assert len(stuck) >= 5 * 50 - 2
    assert climbed_stuck > 2.0
    assert np.ptp(stuck[:, 1]) == 0.0
    assert stuck[0, 1] == free[-1, 1]


@pytest.mark.parametrize("source", ["cli", "scenario"])
def test_failed_motor_shows_in_the_ground_truth(daemons, dirigible, tmp_path, source):
    def run(failure):
        d, px4 = start(daemons, dirigible, tmp_path, AIRBORNE, failure, source)
        px4.sensor()
        # Half the thrust of the other tests: faster, the bare hull pitches
        # up within seconds (nothing stabilises it without PX4's controller).
        seen = fly(px4, 5.0, [0.3, 0.3, 0.0, 0.0])
        px4.close()
        d.stop()
        return {m.time_usec: (m.yawspeed, m.vx * 0.01, m.vy * 0.01) for m in seen["HIL_STATE_QUATERNION"]}

    healthy, failed = run(None), run(MOTOR_0)
    # Each run enters lockstep after its own stretch of freewheeling: compare at equal simulated times.
    common = sorted(set(healthy) & set(failed))
    healthy = np.array([[t * 1e-6, *healthy[t]] for t in common])
    failed = np.array([[t * 1e-6, *failed[t]] for t in common])
    early = healthy[:, 0] < 1.0
    late = healthy[:, 0] > 2.5
    speed = lambda a: np.hypot(a[:, 2], a[:, 3])  # noqa: E731
    print(f"[{source}] yaw rate: both motors {np.abs(healthy[:, 1]).max():.4f} rad/s at most; "
          f"starboard motor failed at 1 s: {failed[late, 1].mean():.4f} rad/s mean after 2.5 s, "
          f"{np.abs(failed[early, 1]).max():.1e} rad/s at most before 1 s; "
          f"ground speed at {healthy[-1, 0]:.2f} s {speed(healthy)[-1]:.2f} vs {speed(failed)[-1]:.2f} m/s")
    # Straight until the failure; then the port motor alone turns the nose right.
    assert np.abs(failed[early, 1]).max() < 1e-3 and np.abs(healthy[:, 1]).max() < 5e-3
    assert failed[late, 1].mean() > 0.2
    assert speed(failed)[-1] < 0.8 * speed(healthy)[-1]


# WGS-84, as the simulator's geodesy (TR8350.2).
A_WGS84 = 6378137.0
F_WGS84 = 1.0 / 298.257223563
E2 = F_WGS84 * (2.0 - F_WGS84)


def ecef(lat_deg, lon_deg, alt_m):
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = A_WGS84 / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
    return np.array([
        (n + alt_m) * math.cos(lat) * math.cos(lon),
        (n + alt_m) * math.cos(lat) * math.sin(lon),
        (n * (1.0 - E2) + alt_m) * math.sin(lat),
    ])


def ned_from_geodetic(lat_deg, lon_deg, alt_m, home=HOME):
    lat, lon = math.radians(home[0]), math.radians(home[1])
    d = ecef(lat_deg, lon_deg, alt_m) - ecef(*home)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    r = np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])
    return r @ d


def test_truth_csv_agrees_with_hil_state_quaternion(daemons, dirigible, tmp_path):
    truth_csv = tmp_path / "truth.csv"
    d, px4 = start(daemons, dirigible, tmp_path, AIRBORNE, extra=["--truth", str(truth_csv)])
    px4.sensor()
    # Forward, then climbing and turning: all three coordinates move.
    seen = fly(px4, 3.0, [0.8, 0.8, 0.0, 0.0])
    more = fly(px4, 4.0, [0.8, 0.8, 0.5, 0.8])
    px4.close()
    d.stop()
    messages = {m.time_usec: m for m in seen["HIL_STATE_QUATERNION"] + more["HIL_STATE_QUATERNION"]}

    with truth_csv.open() as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    expected = "t_s,n_m,e_m,d_m,qw,qx,qy,qz,u_mps,v_mps,w_mps,p_radps,q_radps,r_radps".split(",")
    assert header[: len(expected)] == expected
    modes = [c for c in header[len(expected):] if c.startswith("eta_")]
    assert modes == [f"eta_{j}" for j in range(1, len(modes) + 1)] and len(modes) >= 1
    assert all(len(r) == len(header) for r in rows)

    position_errors, attitude_errors, matched = [], [], 0
    travelled = np.zeros(3)
    first = None
    for r in rows:
        t_us = round(float(r[0]) * 1e6)
        m = messages.get(t_us)
        if m is None:
            continue
        matched += 1
        csv_ned = np.array([float(x) for x in r[1:4]])
        msg_ned = ned_from_geodetic(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)
        position_errors.append(np.abs(csv_ned - msg_ned).max())
        q_csv = np.array([float(x) for x in r[4:8]])
        attitude_errors.append(np.abs(q_csv - np.array(m.attitude_quaternion)).max())
        first = csv_ned if first is None else first
        travelled = np.maximum(travelled, np.abs(csv_ned - first))
    worst = max(position_errors)
    print(f"truth CSV: {len(rows)} rows, {len(modes)} modal columns, {matched} matched to HIL_STATE_QUATERNION by time; "
          f"position differs by {worst * 100:.2f} cm at most (mean {np.mean(position_errors) * 100:.2f} cm) "
          f"over a path spanning N {travelled[0]:.2f} m, E {travelled[1]:.2f} m, D {travelled[2]:.2f} m; "
          f"quaternion within {max(attitude_errors):.1e}")
    assert matched >= 0.95 * len(messages) and matched > 1500
    assert travelled[0] > 2.0 and travelled[2] > 0.5
    assert worst < 0.1
    assert max(attitude_errors) < 1e-5
