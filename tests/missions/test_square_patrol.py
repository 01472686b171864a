"""Acceptance 2, 6 and 7: the square patrol (four corners, 100 m legs, two
laps by DO_JUMP) with MISSION_ITEM_REACHED in order, the ground track
within 10 m of the legs, the mission reported finished, return and landing
within 5 m of home; the estimator against ground truth over it; and the
larger, softer skyship500 flying it with its elastic modes in the IMU."""

import json
import subprocess

import numpy as np
from pymavlink import mavutil

from mission_flight import (HOME, Geodesy, between, distance_to_segments, euler_to_quat, interp,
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

    # Each corner reported reached within NAV_ACC_RAD (5 m) + 1 m of it, by
    # the position the vehicle itself reported then (GLOBAL_POSITION_INT):
    # the turn is flown inside the acceptance radius, not begun early. The
    # truth's distance adds the estimate's error (printed).
    geo = Geodesy(*HOME[:2])
    reported = [(t, geo.ne(m.lat * 1e-7, m.lon * 1e-7)) for t, m in run.gcs.of("GLOBAL_POSITION_INT")]
    for t, seq in reached[1:len(EXPECTED_REACHED)]:
        corner = CORNERS[(seq - 1) % len(CORNERS)]
        _, (n, e) = min(reported, key=lambda r: abs(r[0] - t))
        own = np.hypot(n - corner[0], e - corner[1])
        d = np.hypot(interp(truth, "n_m", t) - corner[0], interp(truth, "e_m", t) - corner[1])
        print(f"item {seq} reached at {t:.1f} s, {own:.2f} m from its corner by the vehicle's position, "
              f"{float(d):.2f} m in truth")
        assert own <= 5.0 + 1.0

    # Ground track from the top of the climb to the end of the second lap,
    # against every leg flown: the approach from the takeoff point to the
    # first corner, and the square's sides.
    t0, t1 = reached[0][0], reached[len(EXPECTED_REACHED) - 1][0]
    on_legs = between(truth, t0, t1)
    ne = np.stack([truth["n_m"][on_legs], truth["e_m"][on_legs]], -1)
    start = (truth["n_m"][0], truth["e_m"][0])
    legs = [(start, CORNERS[0])] + list(zip(CORNERS, CORNERS[1:] + CORNERS[:1]))
    off = distance_to_segments(ne, legs)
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


def imu_spectra(tlog, from_s):
    """Amplitude spectra of the vertical specific force and the pitch rate
    in the HIL_SENSOR messages of a tlog from `from_s` of simulated time on
    (the takeoff item reached: in flight), with their frequencies.

    The whole flight, not its second half as before: a periodogram's peak
    over its median is a noisy statistic (the flight follows the client's
    wall clock), and over the half it ranged 4.4–7.9 for the first wet mode
    in eight runs, two of them under the 5 asserted. Over the whole flight a
    persistent mode gathers twice the record: 6.1–7.5 in three runs of this
    build, 8.8–9.8 in two of the one before, whose controllers shook the
    hull more."""
    conn = mavutil.mavlink_connection(str(tlog), dialect="common")
    samples = []
    while True:
        m = conn.recv_match(type="HIL_SENSOR")
        if m is None:
            break
        if m.time_usec * 1e-6 >= from_s:
            samples.append((m.zacc, m.ygyro))
    x = np.asarray(samples)
    x = (x - x.mean(axis=0)) * np.hanning(len(x))[:, None]
    return np.fft.rfftfreq(len(x), d=0.004), np.abs(np.fft.rfft(x, axis=0))


def test_square_patrol_skyship500(mission_run, mavsdk_fly, plans, fly_plan_module, dirigible):
    info = json.loads(subprocess.run([dirigible, "model", "info", "--model", "skyship500", "--json"],
                                     check=True, capture_output=True, text=True).stdout)
    run = mission_run(instance=13, model="skyship500")
    fly_patrol(run, mavsdk_fly, plans, fly_plan_module, sim_seconds=1200)
    reached = [s for _, s in run.gcs.reached()]
    run.stop()  # flushes the tlog read below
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

    # The hull's first two wet modes stand out in the logged IMU: a peak
    # within 2 % of each, well above the spectrum's level around it.
    airborne = run.gcs.reached()[0][0]  # the takeoff item
    f, spectra = imu_spectra(run.tlog_path, airborne)
    band = (f > 0.3) & (f < 3.0)
    for mode_hz in info["wet_frequencies_hz"][:2]:
        near = np.abs(f - mode_hz) <= 0.02 * mode_hz
        for channel, name in ((0, "vertical accel"), (1, "pitch rate")):
            s = spectra[:, channel]
            peak = f[near][np.argmax(s[near])]
            prominence = s[near].max() / np.median(s[band])
            print(f"wet mode {mode_hz:.3f} Hz: {name} peak at {peak:.3f} Hz, "
                  f"{prominence:.1f} x the 0.3-3 Hz median")
        best = max(spectra[near, c].max() / np.median(spectra[band, c]) for c in (0, 1))
        assert best > 5, f"wet mode {mode_hz} Hz not visible in the IMU"
