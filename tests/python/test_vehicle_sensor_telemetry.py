"""The sensor and estimator telemetry: MAVSDK's `set_rate_imu(100)` then
`imu()` gives HIGHRES_IMU at 100 Hz on the vehicle's clock (time_usec), and
the API link carries ESTIMATOR_STATUS, VIBRATION and SYSTEM_TIME."""

import time

from vehicle import mavsdk_system, run_async, start


def test_mavsdk_imu_at_the_rate_asked(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    v = start(daemons, dirigible, tmp_path, 58)

    async def body():
        async with mavsdk_system(v) as system:
            telemetry = TelemetryAsync(system)
            await telemetry.set_rate_imu(100.0)
            stamps = []
            async for imu in telemetry.subscribe_imu():
                stamps.append(imu.timestamp_us)
                # Settled after the request: count over 5 s of vehicle time.
                if len(stamps) > 20 and stamps[-1] - stamps[20] >= 5_000_000:
                    break
            return stamps[20:], imu

    stamps, last = run_async(body(), timeout=120.0)
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1e6)
    print(f"HIGHRES_IMU: {len(stamps)} in {(stamps[-1] - stamps[0]) / 1e6:.3f} s of vehicle time: {rate:.2f} Hz; "
          f"last accel {last.acceleration_frd.down_m_s2:.2f} m/s² down")
    assert abs(rate - 100.0) <= 10.0, rate
    # At rest the accelerometer reads about −g along down.
    assert abs(last.acceleration_frd.down_m_s2 + 9.81) < 1.0


def test_estimator_status_vibration_and_system_time(daemons, dirigible, tmp_path):
    v = start(daemons, dirigible, tmp_path, 59)
    with v.api() as link:
        link.heard_from()
        before = time.time()
        # The first goes out at boot (time_boot_ms 0); the next a second later.
        st = link.wait("SYSTEM_TIME", lambda m: m.time_boot_ms > 0, timeout=10.0)
        assert abs(st.time_unix_usec / 1e6 - before) < 5.0, (st.time_unix_usec, before)
        vib = link.wait("VIBRATION", timeout=10.0)
        print(f"VIBRATION {vib.vibration_x:.3g} {vib.vibration_y:.3g} {vib.vibration_z:.3g}")
        assert min(vib.vibration_x, vib.vibration_y, vib.vibration_z) >= 0.0
        assert vib.vibration_z > 0.0, "the accelerometer's noise is a vibration"
        est = link.wait("ESTIMATOR_STATUS", lambda m: m.flags & 1, timeout=30.0)
        print(f"ESTIMATOR_STATUS flags {est.flags:#x}, ratios vel {est.vel_ratio:.2f} pos {est.pos_horiz_ratio:.2f} "
              f"hgt {est.pos_vert_ratio:.2f} mag {est.mag_ratio:.2f}, accuracy {est.pos_horiz_accuracy:.2f} m")
