//! The PX4 simulator protocol's messages (PX4 `simulator_mavlink`; DESIGN
//! §7): HIL_SENSOR, HIL_GPS and HIL_STATE_QUATERNION out, HIL_ACTUATOR_CONTROLS
//! in. This is the MAVLink boundary: SI units, FRD and NED inside, the
//! message's units (hPa, gauss, °C, degE7, mm, cm/s, cdeg, mG) here only.

use mavlink::dialects::common::{
    BATTERY_STATUS_DATA, HIL_ACTUATOR_CONTROLS_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA,
    HIL_STATE_QUATERNION_DATA, HilSensorUpdatedFlags, MavBatteryFunction, MavBatteryType,
    MavModeFlag,
};

use crate::battery::PowerReading;

use crate::environment::atmosphere::G0;
use crate::environment::geodesy::LocalFrame;
use crate::physics::State;
use crate::sensors::SensorFrame;
use crate::sensors::baro::BaroSample;
use crate::sensors::gps::GpsSample;

/// `fields_updated` groups; PX4 takes a group only with all its bits.
pub const ACCEL_BITS: u32 = 0x007;
pub const GYRO_BITS: u32 = 0x038;
pub const MAG_BITS: u32 = 0x1C0;
/// Absolute pressure, pressure altitude and temperature (bits 9, 11, 12).
pub const BARO_BITS: u32 = 0x1A00;
pub const DIFF_PRESSURE_BITS: u32 = 0x400;

const PA_PER_HPA: f64 = 100.0;
const KELVIN_AT_ZERO_C: f64 = 273.15;

/// The most recent sample of every sensor, for messages that must carry all
/// groups (the freewheel phase, before PX4 has started).
#[derive(Debug, Clone, Default)]
pub struct Latest {
    pub mag: Option<nalgebra::Vector3<f64>>,
    pub baro: Option<BaroSample>,
    pub airspeed_pa: Option<f64>,
}

impl Latest {
    pub fn update(&mut self, frame: &SensorFrame) {
        self.mag = frame.mag.or(self.mag);
        self.baro = frame.baro.or(self.baro);
        self.airspeed_pa = frame.airspeed_pa.or(self.airspeed_pa);
    }
}

/// HIL_SENSOR (id 0) of a frame. With `all_groups`, every group is sent
/// from the latest samples and flagged (PX4's start-up waits for all of
/// them); otherwise a group's bits are set only when the frame carries a new
/// sample of it.
pub fn hil_sensor(frame: &SensorFrame, latest: &Latest, all_groups: bool) -> HIL_SENSOR_DATA {
    let mut bits = ACCEL_BITS | GYRO_BITS;
    let mag = frame.mag.or(if all_groups { latest.mag } else { None });
    let baro = frame.baro.or(if all_groups { latest.baro } else { None });
    let diff = frame
        .airspeed_pa
        .or(if all_groups { latest.airspeed_pa } else { None });
    let mut m = HIL_SENSOR_DATA {
        time_usec: frame.time_us,
        xacc: frame.imu.accel.x as f32,
        yacc: frame.imu.accel.y as f32,
        zacc: frame.imu.accel.z as f32,
        xgyro: frame.imu.gyro.x as f32,
        ygyro: frame.imu.gyro.y as f32,
        zgyro: frame.imu.gyro.z as f32,
        id: 0,
        ..HIL_SENSOR_DATA::DEFAULT
    };
    m.fields_updated = HilSensorUpdatedFlags::empty();
    if let Some(b) = mag.or(latest.mag) {
        m.xmag = b.x as f32;
        m.ymag = b.y as f32;
        m.zmag = b.z as f32;
        if mag.is_some() {
            bits |= MAG_BITS;
        }
    }
    if let Some(b) = baro.or(latest.baro) {
        m.abs_pressure = (b.pressure_pa / PA_PER_HPA) as f32;
        m.pressure_alt = b.pressure_altitude_m as f32;
        m.temperature = (b.temperature_k - KELVIN_AT_ZERO_C) as f32;
        if baro.is_some() {
            bits |= BARO_BITS;
        }
    }
    if let Some(d) = diff.or(latest.airspeed_pa) {
        m.diff_pressure = (d / PA_PER_HPA) as f32;
        if diff.is_some() {
            bits |= DIFF_PRESSURE_BITS;
        }
    }
    m.fields_updated = HilSensorUpdatedFlags::from_bits_truncate(bits);
    m
}

/// HIL_GPS of a fix: degE7, mm, cm, cm/s, cdeg.
pub fn hil_gps(fix: &GpsSample, time_us: u64) -> HIL_GPS_DATA {
    let v = fix.velocity_ned;
    let ground = v.x.hypot(v.y);
    // Course over ground is undefined when standing still (65535: unknown).
    let cog = if ground > 0.1 {
        ((v.y.atan2(v.x).to_degrees() + 360.0) % 360.0 * 100.0).round() as u16 % 36000
    } else {
        u16::MAX
    };
    let cm = |x: f64| (x * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
    HIL_GPS_DATA {
        time_usec: time_us,
        fix_type: fix.fix_type,
        lat: (fix.lat_deg * 1e7).round() as i32,
        lon: (fix.lon_deg * 1e7).round() as i32,
        alt: (fix.alt_m * 1e3).round() as i32,
        eph: (fix.eph_m * 100.0).round().min(65534.0) as u16,
        epv: (fix.epv_m * 100.0).round().min(65534.0) as u16,
        vel: (ground * 100.0).round().min(65534.0) as u16,
        vn: cm(v.x),
        ve: cm(v.y),
        vd: cm(v.z),
        cog,
        satellites_visible: fix.satellites,
        id: 0,
        yaw: 0,
    }
}

/// HIL_STATE_QUATERNION: the ground truth at the CG (attitude body→NED,
/// body rates, WGS-84 position, NED velocity, specific force in mG).
pub fn hil_state_quaternion(
    state: &State,
    local: &LocalFrame,
    accel_body: &nalgebra::Vector3<f64>,
    time_us: u64,
) -> HIL_STATE_QUATERNION_DATA {
    let q = state.attitude.quaternion();
    let geo = local.ned_to_geodetic(&state.position);
    let v = state.attitude.transform_vector(&state.velocity);
    let air = (state.velocity - state.attitude.inverse_transform_vector(&state.wind)).norm();
    let cm = |x: f64| (x * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16;
    let mg = |x: f64| {
        (x * 1000.0 / G0)
            .round()
            .clamp(i16::MIN as f64, i16::MAX as f64) as i16
    };
    HIL_STATE_QUATERNION_DATA {
        time_usec: time_us,
        attitude_quaternion: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        rollspeed: state.rates.x as f32,
        pitchspeed: state.rates.y as f32,
        yawspeed: state.rates.z as f32,
        lat: (geo.lat_deg() * 1e7).round() as i32,
        lon: (geo.lon_deg() * 1e7).round() as i32,
        alt: (geo.alt_m * 1e3).round() as i32,
        vx: cm(v.x),
        vy: cm(v.y),
        vz: cm(v.z),
        ind_airspeed: (air * 100.0).round().min(65534.0) as u16,
        true_airspeed: (air * 100.0).round().min(65534.0) as u16,
        xacc: mg(accel_body.x),
        yacc: mg(accel_body.y),
        zacc: mg(accel_body.z),
    }
}

/// The power module's reading as the autopilot's link carries it: a
/// BATTERY_STATUS with only the pack voltage (voltages[0], mV) and current
/// (cA) set; the autopilot derives the rest. PX4's simulator protocol has no
/// power message (PX4 simulates its battery itself), so only `dirigible run`
/// sends this.
pub fn power_module(reading: &PowerReading) -> BATTERY_STATUS_DATA {
    let mut voltages = [u16::MAX; 10];
    voltages[0] = (reading.voltage_v * 1e3).round().clamp(0.0, 65534.0) as u16;
    BATTERY_STATUS_DATA {
        voltages,
        current_battery: (reading.current_a * 100.0).round().clamp(-1.0, 32767.0) as i16,
        current_consumed: -1,
        energy_consumed: -1,
        battery_remaining: -1,
        temperature: i16::MAX,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        ..BATTERY_STATUS_DATA::DEFAULT
    }
}

/// Voltage (V) and current (A) of a power-module BATTERY_STATUS; None when
/// either is unknown.
pub fn power_reading(m: &BATTERY_STATUS_DATA) -> Option<(f32, f32)> {
    (m.voltages[0] != u16::MAX && m.current_battery >= 0).then(|| {
        (
            f32::from(m.voltages[0]) * 1e-3,
            f32::from(m.current_battery) * 1e-2,
        )
    })
}

/// Actuator controls as the airship takes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controls {
    pub outputs: [f64; 16],
    /// MAV_MODE_FLAG_SAFETY_ARMED in `mode`: without it PX4 is disarmed and
    /// the simulator gives no thrust.
    pub armed: bool,
    /// MAV_MODE_FLAG_TEST_ENABLED in `mode`: the embedded autopilot runs a
    /// motor test (DO_MOTOR_TEST) while disarmed, and the motor it drives
    /// spins. PX4 never sets it, so under PX4 disarmed stays thrustless.
    pub motor_test: bool,
    /// `flags` bit 0: PX4 runs in lockstep.
    pub lockstep: bool,
}

/// Why a HIL_ACTUATOR_CONTROLS was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum BadControls {
    NotFinite { channel: usize, value: f32 },
    OutOfRange { channel: usize, value: f32 },
}

impl std::fmt::Display for BadControls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BadControls::NotFinite { channel, value } => write!(f, "control {channel} is {value}"),
            BadControls::OutOfRange { channel, value } => {
                write!(f, "control {channel} = {value} is outside [−1, 1]")
            }
        }
    }
}

/// Reads a HIL_ACTUATOR_CONTROLS; every control must be finite and in [−1, 1].
pub fn controls(m: &HIL_ACTUATOR_CONTROLS_DATA) -> Result<Controls, BadControls> {
    let mut outputs = [0.0; 16];
    for (channel, (&value, out)) in m.controls.iter().zip(outputs.iter_mut()).enumerate() {
        if !value.is_finite() {
            return Err(BadControls::NotFinite { channel, value });
        }
        // A little slack for rounding of saturated outputs.
        if value.abs() > 1.0 + 1e-4 {
            return Err(BadControls::OutOfRange { channel, value });
        }
        *out = f64::from(value).clamp(-1.0, 1.0);
    }
    Ok(Controls {
        outputs,
        armed: m.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        motor_test: m.mode.contains(MavModeFlag::MAV_MODE_FLAG_TEST_ENABLED),
        lockstep: m.flags.bits() & 1 != 0,
    })
}

/// Refused controls are counted; the last good ones are held for one
/// period, then the outputs go to zero until good controls come again.
#[derive(Debug, Clone, Default)]
pub struct ControlsGuard {
    last_good: Option<Controls>,
    held: u32,
    pub refused: u64,
}

impl ControlsGuard {
    /// The controls to fly this period given what arrived (None: nothing).
    pub fn accept(&mut self, received: Result<Controls, BadControls>) -> Controls {
        match received {
            Ok(c) => {
                self.last_good = Some(c);
                self.held = 0;
                c
            }
            Err(why) => {
                self.refused += 1;
                tracing::warn!(%why, refused = self.refused, "actuator controls refused");
                self.held += 1;
                match self.last_good {
                    Some(c) if self.held <= 1 => c,
                    _ => Controls {
                        outputs: [0.0; 16],
                        armed: false,
                        motor_test: false,
                        lockstep: true,
                    },
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn units_at_the_boundary() {
        let fix = GpsSample {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_m: 488.25,
            velocity_ned: Vector3::new(0.0, 3.0, -0.5),
            eph_m: 1.2,
            epv_m: 1.8,
            fix_type: 3,
            satellites: 10,
        };
        let m = hil_gps(&fix, 123);
        assert_eq!((m.lat, m.lon, m.alt), (473977420, 85455940, 488250));
        assert_eq!(
            (m.eph, m.epv, m.vel, m.vn, m.ve, m.vd),
            (120, 180, 300, 0, 300, -50)
        );
        // Due east: 90.00°.
        assert_eq!(m.cog, 9000);
        let frame = SensorFrame {
            time_us: 4000,
            imu: crate::sensors::imu::ImuSample {
                accel: Vector3::new(0.0, 0.0, -9.81),
                gyro: Vector3::zeros(),
            },
            mag: Some(Vector3::new(0.21, 0.01, 0.43)),
            baro: Some(BaroSample {
                pressure_pa: 95_500.0,
                temperature_k: 285.0,
                pressure_altitude_m: 500.0,
            }),
            airspeed_pa: None,
            gps: None,
        };
        let s = hil_sensor(&frame, &Latest::default(), false);
        assert!((s.abs_pressure - 955.0).abs() < 1e-3 && (s.temperature - 11.85).abs() < 1e-4);
        assert_eq!(
            s.fields_updated.bits(),
            ACCEL_BITS | GYRO_BITS | MAG_BITS | BARO_BITS
        );
    }

    #[test]
    fn power_module_units() {
        let m = power_module(&PowerReading {
            voltage_v: 15.237,
            current_a: 2.346,
        });
        assert_eq!((m.voltages[0], m.current_battery), (15237, 235));
        assert_eq!(m.voltages[1], u16::MAX);
        let (v, i) = power_reading(&m).unwrap();
        assert!((v - 15.237).abs() < 1e-4 && (i - 2.35).abs() < 1e-4);
        let unknown = BATTERY_STATUS_DATA {
            current_battery: -1,
            ..m
        };
        assert_eq!(power_reading(&unknown), None);
    }

    #[test]
    fn bad_controls_are_held_one_period_then_zeroed() {
        let mut guard = ControlsGuard::default();
        let good = Controls {
            outputs: [0.5; 16],
            armed: true,
            motor_test: false,
            lockstep: true,
        };
        assert_eq!(guard.accept(Ok(good)), good);
        let bad = || {
            Err(BadControls::NotFinite {
                channel: 0,
                value: f32::NAN,
            })
        };
        assert_eq!(guard.accept(bad()), good);
        let zero = guard.accept(bad());
        assert_eq!(zero.outputs, [0.0; 16]);
        assert!(!zero.armed);
        assert_eq!(guard.refused, 2);
        let mut m = HIL_ACTUATOR_CONTROLS_DATA::DEFAULT;
        m.controls[3] = 1.5;
        assert!(matches!(
            controls(&m),
            Err(BadControls::OutOfRange { channel: 3, .. })
        ));
        m.controls[3] = f32::INFINITY;
        assert!(matches!(
            controls(&m),
            Err(BadControls::NotFinite { channel: 3, .. })
        ));
    }
}
