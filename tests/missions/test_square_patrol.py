"""Acceptance 2, 6 and 7: the square patrol (four corners, 100 m legs, two
laps by DO_JUMP) with MISSION_ITEM_REACHED in order, the ground track
within 10 m of the legs, the mission reported finished, return and landing
within 5 m of home; the estimator against ground truth over it; and the
larger, softer skyship500 flying it with its elastic modes in the IMU."""

import json
import subprocess

import numpy as np
from pymavlink import mavutil

from mission_flight import (HOME, Geodesy, between, distance_to_polyline, euler_to_quat, interp,
                            quat_rotate, rms)

CORNERS = [(50.0, -50.0), (50.0, 50.0), (-50.0, 50.0), (-50.0, -50.0)]
# Items as uploaded: takeoff, five corners (the first again to close the
# lap), DO_JUMP back to item 2 once. Navigation items are reached in order.
EXPECTED_REACHED = [0, 1, 2, 3, 4, 5, 2, 3, 4, 5]


def fly_patrol(run, mavsdk_fly, plans, fly_plan_module, sim_seconds):
    async def mission(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await fly_plan_module.fly(vehicle, str(plans / "square_patrol.plan"),
                                  run.wall_timeout(sim_seconds), print)

    mavsdk_fly(mission, run.wall_timeout(sim_seconds * 1.5))


def mission_state_complete(gcs):
    """MISSION_CURRENT.mission_state MISSION_STATE_COMPLETE (5) was reported."""
    return any(m.mission_state == 5 for _, m in gcs.of("MISSION_CURRENT"))


def estimator_errors(run, truth, antenna_body):
    """RMS attitude (deg), horizontal and vertical (m) errors of what the
    vehicle reported (ATTITUDE, GLOBAL_POSITION_INT) against the truth of
    the point the estimator tracks (the GPS antenna; rigid lever arm)."""
    geo = Geodesy(*HOME[:2])
    att = run.gcs.of("ATTITUDE")
    t = np.array([tt for tt, _ in att])
    q_est = euler_to_quat(*(np.array([getattr(m, k) for _, m in att]) for k in ("roll", "pitch", "yaw")))
    q_true = np.stack([interp(truth, k, t) for k in ("qw", "qx", "qy", "qz")], -1)
    q_true /= np.linalg.norm(q_true, axis=1)[:, None]
    angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q_est * q_true, 1)), 0, 1)))

    pos = run.gcs.of("GLOBAL_POSITION_INT")
    tp = np.array([tt for tt, _ in pos])
    ne = np.array([geo.ne(m.lat * 1e-7, m.lon * 1e-7) for _, m in pos])
    alt = np.array([m.alt * 1e-3 for _, m in pos])
    q = np.stack([interp(truth, k, tp) for k in ("qw", "qx", "qy", "qz")], -1)
    arm = quat_rotate(q, antenna_body)
    true_ne = np.stack([interp(truth, "n_m", tp), interp(truth, "e_m", tp)], -1) + arm[:, :2]
    true_alt = interp(truth, "altitude_m", tp) - arm[:, 2]
    return rms(angle), rms(np.linalg.norm(ne - true_ne, axis=1)), rms(alt - true_alt)


def test_square_patrol_cloudship(mission_run, mavsdk_fly, plans, fly_plan_module):
    run = mission_run(instance=12)
    fly_patrol(run, mavsdk_fly, plans, fly_plan_module, sim_seconds=600)
    reached = run.gcs.reached()
    truth = run.truth()
    seqs = [s for _, s in reached]
    print("reached", seqs)
    assert seqs[: len(EXPECTED_REACHED)] == EXPECTED_REACHED
    assert mission_state_complete(run.gcs)

    # Ground track from the first corner to the end of the second lap.
    t0, t1 = reached[1][0], reached[len(EXPECTED_REACHED) - 1][0]
    on_legs = between(truth, t0, t1)
    ne = np.stack([truth["n_m"][on_legs], truth["e_m"][on_legs]], -1)
    off = distance_to_polyline(ne, CORNERS)
    print(f"track {t0:.0f}..{t1:.0f} s: largest distance from the legs {off.max():.2f} m, "
          f"RMS {rms(off):.2f} m")
    assert off.max() < 10.0

    # Home again, on the ground and disarmed.
    home_error = np.hypot(truth["n_m"][-1] - truth["n_m"][0], truth["e_m"][-1] - truth["e_m"][0])
    print(f"landed {home_error:.2f} m from the start")
    assert home_error < 5.0
    assert run.gcs.modes()[-1][2] is False

    # Acceptance 6: the estimator over the patrol.
    att, horiz, vert = estimator_errors(run, truth, antenna_body=[0.262, 0.0, 0.274])
    print(f"estimator RMS: attitude {att:.3f} deg, horizontal {horiz:.3f} m, altitude {vert:.3f} m")
    assert att < 2.0 and horiz < 3.0 and vert < 1.5


def imu_spectrum_peak(tlog, lo_hz, hi_hz):
    """The strongest frequency of the vertical specific force in HIL_SENSOR
    between lo_hz and hi_hz, and its height over the band's median."""
    conn = mavutil.mavlink_connection(str(tlog), dialect="common")
    z = []
    while True:
        m = conn.recv_match(type="HIL_SENSOR")
        if m is None:
            break
        z.append(m.zacc)
    z = np.asarray(z[len(z) // 4:])  # in flight
    z = (z - z.mean()) * np.hanning(len(z))
    spectrum = np.abs(np.fft.rfft(z))
    f = np.fft.rfftfreq(len(z), d=0.004)
    band = (f >= lo_hz) & (f <= hi_hz)
    i = np.argmax(spectrum[band])
    return f[band][i], spectrum[band][i] / np.median(spectrum[band])


def test_square_patrol_skyship500(mission_run, mavsdk_fly, plans, fly_plan_module, dirigible):
    info = json.loads(subprocess.run([dirigible, "model", "info", "--model", "skyship500", "--json"],
                                     check=True, capture_output=True, text=True).stdout)
    first_wet = info["wet_frequencies_hz"][0]
    run = mission_run(instance=13, model="skyship500")
    fly_patrol(run, mavsdk_fly, plans, fly_plan_module, sim_seconds=1200)
    reached = [s for _, s in run.gcs.reached()]
    truth = run.truth()
    print("reached", reached)
    assert reached[: len(EXPECTED_REACHED)] == EXPECTED_REACHED

    # The loops stay stable: bounded roll and pitch, no growing oscillation.
    att = run.gcs.of("ATTITUDE")
    roll = np.degrees([m.roll for _, m in att])
    pitch = np.degrees([m.pitch for _, m in att])
    rate = np.degrees([m.pitchspeed for _, m in att])
    third = len(rate) // 3
    print(f"roll max {np.abs(roll).max():.1f} deg, pitch max {np.abs(pitch).max():.1f} deg, "
          f"pitch rate RMS {rms(rate[:third]):.3f} / {rms(rate[-third:]):.3f} deg/s")
    assert np.abs(roll).max() < 20 and np.abs(pitch).max() < 20
    assert rms(rate[-third:]) < 2 * rms(rate[:third]) + 0.1

    # The hull's first wet bending mode shows in the logged IMU.
    peak, prominence = imu_spectrum_peak(run.tlog_path, 0.5 * first_wet, 1.5 * first_wet)
    print(f"IMU peak {peak:.3f} Hz (first wet mode {first_wet:.3f} Hz), {prominence:.1f} x the band median")
    assert abs(peak - first_wet) < 0.05 * first_wet and prominence > 5
    assert truth["t_s"][-1] > 100
