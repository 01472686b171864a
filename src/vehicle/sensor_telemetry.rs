//! The messages of the sensors and the estimator, as PX4's streams build
//! them (`src/modules/mavlink/streams/`): HIGHRES_IMU from what the
//! autopilot received of the IMU, magnetometer, barometer and pitot,
//! ESTIMATOR_STATUS from the estimator's report, VIBRATION (PX4's metrics,
//! `VIBRATION.hpp`), SYSTEM_TIME.

use mavlink::dialects::common::{
    ESTIMATOR_STATUS_DATA, EstimatorStatusFlags, HIGHRES_IMU_DATA, HighresImuUpdatedFlags,
    MavMessage, SYSTEM_TIME_DATA, VIBRATION_DATA,
};

use crate::autopilot::VehicleStatus;

/// HIGHRES_IMU with `fields_updated` set for the groups that came after
/// `since_us` (every group ever received when `None`), as PX4's
/// `HIGHRES_IMU.hpp` flags the groups updated since its last message.
pub fn highres_imu(v: &VehicleStatus, since_us: Option<u64>) -> Option<MavMessage> {
    use HighresImuUpdatedFlags as F;
    let imu = &v.imu;
    imu.accel_us?;
    let new = |t: Option<u64>| t.is_some_and(|t| since_us.is_none_or(|s| t > s));
    let mut fields = F::empty();
    let groups = [
        (
            imu.accel_us,
            F::HIGHRES_IMU_UPDATED_XACC | F::HIGHRES_IMU_UPDATED_YACC | F::HIGHRES_IMU_UPDATED_ZACC,
        ),
        (
            imu.gyro_us,
            F::HIGHRES_IMU_UPDATED_XGYRO
                | F::HIGHRES_IMU_UPDATED_YGYRO
                | F::HIGHRES_IMU_UPDATED_ZGYRO,
        ),
        (
            imu.mag_us,
            F::HIGHRES_IMU_UPDATED_XMAG | F::HIGHRES_IMU_UPDATED_YMAG | F::HIGHRES_IMU_UPDATED_ZMAG,
        ),
        (
            imu.baro_us,
            F::HIGHRES_IMU_UPDATED_ABS_PRESSURE
                | F::HIGHRES_IMU_UPDATED_PRESSURE_ALT
                | F::HIGHRES_IMU_UPDATED_TEMPERATURE,
        ),
        (imu.diff_pressure_us, F::HIGHRES_IMU_UPDATED_DIFF_PRESSURE),
    ];
    for (t, bits) in groups {
        fields.set(bits, new(t));
    }
    let [xacc, yacc, zacc] = imu.accel;
    let [xgyro, ygyro, zgyro] = imu.gyro;
    let [xmag, ymag, zmag] = imu.mag;
    Some(MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
        time_usec: imu.time_us,
        xacc,
        yacc,
        zacc,
        xgyro,
        ygyro,
        zgyro,
        xmag,
        ymag,
        zmag,
        abs_pressure: imu.abs_pressure_hpa,
        diff_pressure: imu.diff_pressure_hpa,
        pressure_alt: imu.pressure_alt_m,
        temperature: imu.temperature_c,
        fields_updated: fields,
        id: 0,
    }))
}

/// ESTIMATOR_STATUS (PX4 `ESTIMATOR_STATUS.hpp`); no terrain estimate
/// (hagl_ratio 0, POS_VERT_AGL clear), no accelerometer error detected.
pub fn estimator_status(v: &VehicleStatus) -> MavMessage {
    use EstimatorStatusFlags as F;
    let e = &v.estimator;
    let mut flags = F::empty();
    for (on, bit) in [
        (e.attitude, F::ESTIMATOR_ATTITUDE),
        (e.velocity_horiz, F::ESTIMATOR_VELOCITY_HORIZ),
        (e.velocity_vert, F::ESTIMATOR_VELOCITY_VERT),
        (
            e.pos_horiz_rel,
            F::ESTIMATOR_POS_HORIZ_REL | F::ESTIMATOR_PRED_POS_HORIZ_REL,
        ),
        (
            e.pos_horiz_abs,
            F::ESTIMATOR_POS_HORIZ_ABS | F::ESTIMATOR_PRED_POS_HORIZ_ABS,
        ),
        (e.pos_vert_abs, F::ESTIMATOR_POS_VERT_ABS),
        (false, F::ESTIMATOR_POS_VERT_AGL),
        (e.const_pos_mode, F::ESTIMATOR_CONST_POS_MODE),
        (e.gps_glitch, F::ESTIMATOR_GPS_GLITCH),
        (false, F::ESTIMATOR_ACCEL_ERROR),
    ] {
        flags.set(bit, on);
    }
    MavMessage::ESTIMATOR_STATUS(ESTIMATOR_STATUS_DATA {
        time_usec: v.imu.time_us,
        vel_ratio: e.vel_ratio,
        pos_horiz_ratio: e.pos_horiz_ratio,
        pos_vert_ratio: e.pos_vert_ratio,
        mag_ratio: e.mag_ratio,
        hagl_ratio: 0.0,
        tas_ratio: e.tas_ratio,
        pos_horiz_accuracy: e.pos_horiz_accuracy,
        pos_vert_accuracy: e.pos_vert_accuracy,
        flags,
    })
}

/// VIBRATION as PX4 fills it: x the coning metric, y the gyro's and z the
/// accelerometer's high-frequency vibration (not the MAVLink definition's
/// "vibration levels", as `VIBRATION.hpp` says); no clipping is modelled.
pub fn vibration(v: &VehicleStatus) -> MavMessage {
    let [vibration_x, vibration_y, vibration_z] = v.imu.vibration;
    MavMessage::VIBRATION(VIBRATION_DATA {
        time_usec: v.imu.time_us,
        vibration_x,
        vibration_y,
        vibration_z,
        clipping_0: 0,
        clipping_1: 0,
        clipping_2: 0,
    })
}

/// SYSTEM_TIME: the Unix time (µs, 0 unknown) and the time since boot, as
/// PX4 SITL sends them (`SYSTEM_TIME.hpp`: CLOCK_REALTIME, which lockstep
/// leaves to the host, and the simulated time since boot).
pub fn system_time(unix_us: u64, boot_ms: u32) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: unix_us,
        time_boot_ms: boot_ms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::{EstimatorReport, ImuView};

    #[test]
    fn highres_imu_flags_the_groups_new_since_the_last_one() {
        let mut v = VehicleStatus::default();
        assert_eq!(highres_imu(&v, None), None, "nothing received yet");
        v.imu = ImuView {
            time_us: 8_000,
            accel: [0.1, 0.2, -9.8],
            accel_us: Some(8_000),
            gyro_us: Some(8_000),
            mag_us: Some(4_000),
            baro_us: Some(8_000),
            ..ImuView::default()
        };
        let Some(MavMessage::HIGHRES_IMU(m)) = highres_imu(&v, Some(4_000)) else {
            panic!()
        };
        assert_eq!(
            m.fields_updated.bits(),
            0x1a3f,
            "accel, gyro, baro; not mag, pitot"
        );
        assert_eq!((m.time_usec, m.zacc), (8_000, -9.8));
        let Some(MavMessage::HIGHRES_IMU(all)) = highres_imu(&v, None) else {
            panic!()
        };
        assert_eq!(all.fields_updated.bits(), 0x1bff, "all but the pitot");
    }

    #[test]
    fn estimator_flags_follow_the_report() {
        let mut v = VehicleStatus::default();
        let MavMessage::ESTIMATOR_STATUS(s) = estimator_status(&v) else {
            unreachable!()
        };
        assert!(s.flags.is_empty());
        v.estimator = EstimatorReport {
            attitude: true,
            pos_horiz_abs: true,
            gps_glitch: true,
            pos_horiz_ratio: 1.5,
            ..EstimatorReport::default()
        };
        let MavMessage::ESTIMATOR_STATUS(s) = estimator_status(&v) else {
            unreachable!()
        };
        assert_eq!(s.flags.bits(), 1 | 16 | 512 | 1024);
        assert_eq!(s.pos_horiz_ratio, 1.5);
    }
}
