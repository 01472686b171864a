//! What the flight software reports of the vehicle: attitude, position,
//! GPS, home, sensor health, battery, and the mission being flown. The
//! vehicle's telemetry is built from it (`vehicle::telemetry`).

use mavlink::dialects::common::{GpsFixType, MissionState};

use super::Px4Mode;

/// A point on the WGS-84 ellipsoid with its altitude above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_msl_m: f64,
}

/// The mean Earth radius PX4's `get_distance_to_next_waypoint` measures
/// with (`CONSTANTS_RADIUS_OF_EARTH`, `lib/geo`), m.
const EARTH_RADIUS_M: f64 = 6_371_000.0;

impl GeoPoint {
    /// The great-circle distance to `other` along the ground, m (haversine
    /// on the mean sphere, as PX4's `get_distance_to_next_waypoint`).
    pub fn distance_m(&self, other: &GeoPoint) -> f64 {
        let (lat1, lat2) = (self.lat_deg.to_radians(), other.lat_deg.to_radians());
        let dlat = lat2 - lat1;
        let dlon = (other.lon_deg - self.lon_deg).to_radians();
        let a = (dlat / 2.0).sin().powi(2) + lat1.cos() * lat2.cos() * (dlon / 2.0).sin().powi(2);
        2.0 * EARTH_RADIUS_M * a.sqrt().min(1.0).asin()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LandedState {
    #[default]
    OnGround,
    Takeoff,
    InAir,
    Landing,
}

/// Attitude of the body (FRD) in local NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// w, x, y, z; rotates body vectors into NED.
    pub quaternion: [f32; 4],
    /// Body rates about x, y, z in rad/s.
    pub rates: [f32; 3],
}

impl Default for Attitude {
    fn default() -> Self {
        Attitude {
            quaternion: [1.0, 0.0, 0.0, 0.0],
            rates: [0.0; 3],
        }
    }
}

impl Attitude {
    /// Roll, pitch, yaw (ZYX Euler angles) in rad.
    pub fn euler(&self) -> [f32; 3] {
        let [w, x, y, z] = self.quaternion;
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        [roll, pitch, yaw]
    }

    /// Heading in degrees, 0 to 360.
    pub fn heading_deg(&self) -> f32 {
        self.euler()[2].to_degrees().rem_euclid(360.0)
    }
}

/// The estimator's global position, once it has one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPosition {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_msl_m: f64,
    /// Above home.
    pub alt_rel_m: f64,
    pub velocity_ned: [f32; 3],
}

/// The estimator's position in its local NED frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    pub position_ned: [f32; 3],
    pub velocity_ned: [f32; 3],
}

/// What the GPS receiver reports (GPS_RAW_INT).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsStatus {
    pub fix_type: GpsFixType,
    pub satellites: u8,
    /// Horizontal and vertical position accuracy, m.
    pub eph_m: f32,
    pub epv_m: f32,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_msl_m: f64,
    pub speed_mps: f32,
    /// Course over ground, 0 to 360; `None` when unknown (at rest).
    pub course_deg: Option<f32>,
}

impl Default for GpsStatus {
    fn default() -> Self {
        GpsStatus {
            fix_type: GpsFixType::GPS_FIX_TYPE_NO_GPS,
            satellites: 0,
            eph_m: f32::NAN,
            epv_m: f32::NAN,
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_msl_m: 0.0,
            speed_mps: 0.0,
            course_deg: None,
        }
    }
}

/// The home position and where it is in the estimator's local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    pub position: GeoPoint,
    pub local_ned: [f32; 3],
}

/// One SYS_STATUS sensor group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sensor {
    pub present: bool,
    pub enabled: bool,
    pub healthy: bool,
}

impl Sensor {
    pub const OK: Sensor = Sensor {
        present: true,
        enabled: true,
        healthy: true,
    };
}

/// The SYS_STATUS sensor bits, which is all MAVSDK's health checks read
/// (`telemetry_impl.cpp`: calibration = gyro, accel, mag present and
/// healthy; global position ok = GPS bit; armable = PREARM_CHECK).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Health {
    pub gyro: Sensor,
    pub accel: Sensor,
    pub mag: Sensor,
    pub abs_pressure: Sensor,
    pub diff_pressure: Sensor,
    pub gps: Sensor,
    /// The attitude and position estimator.
    pub ahrs: Sensor,
    /// The commander's pre-arm checks pass.
    pub prearm_ok: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    pub voltage_v: f32,
    pub current_a: Option<f32>,
    /// State of charge, 0 to 1.
    pub remaining: Option<f32>,
    pub consumed_mah: f32,
    pub energy_consumed_j: f32,
}

impl Default for Battery {
    fn default() -> Self {
        Battery {
            voltage_v: 0.0,
            current_a: None,
            remaining: None,
            consumed_mah: 0.0,
            energy_consumed_j: 0.0,
        }
    }
}

/// The latest IMU, magnetometer, barometer and pitot values the flight
/// software received (HIL_SENSOR's fields and units, as PX4's HIGHRES_IMU
/// reports them), and when each group last came.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImuView {
    /// Time of the latest HIL_SENSOR, µs.
    pub time_us: u64,
    /// m/s², FRD.
    pub accel: [f32; 3],
    /// rad/s.
    pub gyro: [f32; 3],
    /// gauss.
    pub mag: [f32; 3],
    /// hPa.
    pub abs_pressure_hpa: f32,
    pub diff_pressure_hpa: f32,
    /// m.
    pub pressure_alt_m: f32,
    /// °C.
    pub temperature_c: f32,
    /// When each group last came, µs.
    pub accel_us: Option<u64>,
    pub gyro_us: Option<u64>,
    pub mag_us: Option<u64>,
    pub baro_us: Option<u64>,
    pub diff_pressure_us: Option<u64>,
    /// PX4's vibration metrics (VIBRATION x, y, z): coning, gyro, accel.
    pub vibration: [f32; 3],
}

/// What the estimator reports of itself (ESTIMATOR_STATUS).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EstimatorReport {
    pub attitude: bool,
    pub velocity_horiz: bool,
    pub velocity_vert: bool,
    /// A local and a global horizontal position.
    pub pos_horiz_rel: bool,
    pub pos_horiz_abs: bool,
    /// A height above mean sea level.
    pub pos_vert_abs: bool,
    /// Holding a constant position for want of aiding.
    pub const_pos_mode: bool,
    /// The latest GPS fix was rejected by its innovation check.
    pub gps_glitch: bool,
    /// Innovation test ratios (above 1: rejected).
    pub vel_ratio: f32,
    pub pos_horiz_ratio: f32,
    pub pos_vert_ratio: f32,
    pub mag_ratio: f32,
    pub tas_ratio: f32,
    /// 1-σ, m.
    pub pos_horiz_accuracy: f32,
    pub pos_vert_accuracy: f32,
}

/// What the services read of the vehicle each tick; the flight code fills it.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleStatus {
    pub armed: bool,
    pub mode: Px4Mode,
    pub landed: LandedState,
    /// A failsafe is active: the heartbeat reports MAV_STATE_CRITICAL.
    pub failsafe: bool,
    pub attitude: Attitude,
    pub global: Option<GlobalPosition>,
    pub local: Option<LocalPosition>,
    pub airspeed_mps: f32,
    /// Thrust command, 0 to 100 %.
    pub throttle_pct: f32,
    pub gps: GpsStatus,
    pub home: Option<Home>,
    pub health: Health,
    pub battery: Battery,
    /// The mission item guidance is flying to (or last flew to).
    pub mission_current: u16,
    pub mission_state: MissionState,
    /// The circle being flown in ORBIT (ORBIT_EXECUTION_STATUS).
    pub orbit: Option<OrbitStatus>,
    /// Which of [`Px4Mode::FLOWN`] can be switched to now: bit i for
    /// `FLOWN[i]` (AVAILABLE_MODES' "not user selectable" is its complement).
    pub selectable_modes: u32,
    pub imu: ImuView,
    pub estimator: EstimatorReport,
}

/// An orbit in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitStatus {
    pub centre: GeoPoint,
    /// m; positive clockwise (MAV_CMD_DO_ORBIT's sign).
    pub radius_m: f32,
}

impl Default for VehicleStatus {
    fn default() -> Self {
        VehicleStatus {
            armed: false,
            mode: Px4Mode::HOLD,
            landed: LandedState::OnGround,
            failsafe: false,
            attitude: Attitude::default(),
            global: None,
            local: None,
            airspeed_mps: 0.0,
            throttle_pct: 0.0,
            gps: GpsStatus::default(),
            home: None,
            health: Health::default(),
            battery: Battery::default(),
            mission_current: 0,
            mission_state: MissionState::MISSION_STATE_UNKNOWN,
            orbit: None,
            selectable_modes: 0,
            imu: ImuView::default(),
            estimator: EstimatorReport::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn great_circle_distances_on_the_mean_sphere() {
        use super::GeoPoint;
        let p = |lat_deg, lon_deg| GeoPoint {
            lat_deg,
            lon_deg,
            alt_msl_m: 0.0,
        };
        let quarter = std::f64::consts::FRAC_PI_2 * 6_371_000.0;
        // A quarter of the equator; pole to equator; nothing; a sixth of
        // the equator across the date line.
        assert!((p(0.0, 0.0).distance_m(&p(0.0, 90.0)) - quarter).abs() < 1e-6);
        assert!((p(90.0, 0.0).distance_m(&p(0.0, 123.0)) - quarter).abs() < 1e-6);
        assert_eq!(p(47.4, 8.5).distance_m(&p(47.4, 8.5)), 0.0);
        assert!((p(0.0, 150.0).distance_m(&p(0.0, -150.0)) - quarter * 2.0 / 3.0).abs() < 1e-6);
        // 5 km north of PX4's SITL home: 5000 m / R radians of latitude.
        let north = (5000.0 / 6_371_000.0_f64).to_degrees();
        assert!(
            (p(47.397742, 8.545594).distance_m(&p(47.397742 + north, 8.545594)) - 5000.0).abs()
                < 1e-6
        );
    }

    use super::*;

    #[test]
    fn attitude_heading_from_quaternion() {
        let yaw = 100f32.to_radians();
        let attitude = Attitude {
            quaternion: [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()],
            rates: [0.0; 3],
        };
        assert!((attitude.heading_deg() - 100.0).abs() < 1e-3);
        let west = Attitude {
            quaternion: [
                (-0.25 * std::f32::consts::PI).cos(),
                0.0,
                0.0,
                (-0.25 * std::f32::consts::PI).sin(),
            ],
            rates: [0.0; 3],
        };
        assert!((west.heading_deg() - 270.0).abs() < 1e-3);
    }
}
