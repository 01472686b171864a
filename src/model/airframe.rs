//! What the flight code needs besides the inertia and stiffness: where the
//! forces act and how those points move with the modes — cross-flow strips of
//! the hull, fins, thrusters and tilt servos, ground contact points — all in
//! the body frame (from the CG) with their modal rows (the paper's "useful
//! nodes", eq. 22).

use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};

use super::attachments::FinGeometry;
use super::hull::HullMesh;
use super::profile::Profile;
use super::reduced::PatchRows;
use crate::config::{AeroSpec, GroundSpec, LoadedModel, SensorsSpec};

/// A point rigidly attached to the hull (through a patch) with its rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MountPoint {
    /// Undeformed position, body frame (from the CG).
    pub position: Vector3<f64>,
    /// 3 × n: displacement per unit modal coordinate.
    pub translation: DMatrix<f64>,
    /// 3 × n: small rotation per unit modal coordinate.
    pub rotation: DMatrix<f64>,
}

impl MountPoint {
    fn on_patch(patch: &PatchRows, position: Vector3<f64>) -> Self {
        Self {
            translation: patch.point_rows(&position),
            rotation: patch.rotation.clone(),
            position,
        }
    }
}

/// A slice of the hull for cross-flow drag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Strip {
    /// Axis point at the middle of the strip; translation rows are the mean
    /// of the mesh nodes in the strip, rotation rows unused (zero).
    pub point: MountPoint,
    pub length: f64,
    pub diameter: f64,
}

/// A fin as a lifting surface at its aerodynamic centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fin {
    pub name: String,
    /// Quarter-chord point of the mean chord at the planform's centroid.
    pub point: MountPoint,
    /// Unit vector along the span, body frame.
    pub span_dir: Vector3<f64>,
    pub area: f64,
    pub lift_slope: f64,
    /// Effective aspect ratio (doubled by the hull acting as a reflection plane).
    pub aspect_ratio: f64,
    pub stall_rad: f64,
    pub cd0: f64,
}

/// A motor with its propeller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Thruster {
    pub name: String,
    pub channel: usize,
    pub point: MountPoint,
    /// Thrust direction at zero tilt, body frame, unit.
    pub direction: Vector3<f64>,
    pub max_thrust: f64,
    pub reversible: bool,
    pub time_constant: f64,
    pub torque_per_thrust: f64,
    /// Index into [`Airframe::tilt_servos`] and the tilt axis (unit, body frame).
    pub tilt: Option<(usize, Vector3<f64>)>,
}

/// A tilt servo, shared by every thruster on its channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TiltServo {
    pub channel: usize,
    /// Tilt at a command of +1.
    pub max_rad: f64,
    pub rate_rad_s: f64,
}

/// The sensors' mount points and their noise settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorMounts {
    pub spec: SensorsSpec,
    pub imu: MountPoint,
    pub mag: MountPoint,
    pub baro: MountPoint,
    pub gps: MountPoint,
    /// The pitot and its axis (body frame, unit).
    pub airspeed: Option<(MountPoint, Vector3<f64>)>,
}

/// Everything the forces and sensors need, resolved from the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Airframe {
    pub strips: Vec<Strip>,
    pub fins: Vec<Fin>,
    pub thrusters: Vec<Thruster>,
    pub tilt_servos: Vec<TiltServo>,
    pub contacts: Vec<MountPoint>,
    pub aero: AeroSpec,
    pub ground: GroundSpec,
    pub sensors: Option<SensorMounts>,
}

impl Airframe {
    /// The thrusters' output channels in file order: PX4's MOTOR1, MOTOR2, …
    /// (the cloudship's: PWM_MAIN_FUNC 101, 102, 103 on channels 0, 1, 3).
    pub fn motor_channels(&self) -> Vec<usize> {
        self.thrusters.iter().map(|t| t.channel).collect()
    }

    /// Resolves the model file's parts, fins and thrusters against the mesh
    /// and the patches' modal rows (`patches` in the order of
    /// `Attachments::patches`: parts with their own patch, then fins).
    pub fn build(
        model: &LoadedModel,
        profile: &Profile,
        mesh: &HullMesh,
        node_rows: &dyn Fn(usize) -> DMatrix<f64>,
        patches: &[PatchRows],
        cg: &Vector3<f64>,
    ) -> Self {
        let file = &model.file;
        let patch_of = |name: &str| -> &PatchRows {
            let host = file
                .parts
                .iter()
                .find(|p| p.name == name)
                .and_then(|p| p.attach_to.as_deref())
                .unwrap_or(name);
            patches
                .iter()
                .find(|p| p.name == host)
                .expect("validated attachment")
        };
        let n = patches
            .first()
            .map_or_else(|| node_rows(0).ncols(), |p| p.translation.ncols());

        let strips = strips(profile, mesh, node_rows, file.aero.strips, n, cg);

        let fins = file
            .fins
            .iter()
            .map(|spec| {
                let g = FinGeometry::new(spec, profile);
                let aspect_ratio = 2.0 * g.span * g.span / g.area;
                // Helmbold's lift slope of a low-aspect-ratio wing.
                let helmbold = std::f64::consts::TAU * aspect_ratio
                    / (2.0 + (aspect_ratio.powi(2) + 4.0).sqrt());
                let mut ac = g.centroid;
                ac.x += 0.25 * g.mean_chord;
                Fin {
                    name: spec.name.clone(),
                    point: MountPoint::on_patch(patch_of(&spec.name), ac - cg),
                    span_dir: g.span_dir,
                    area: g.area,
                    lift_slope: spec.lift_slope_per_rad.unwrap_or(helmbold),
                    aspect_ratio,
                    stall_rad: spec.stall_deg.to_radians(),
                    cd0: spec.cd0,
                }
            })
            .collect();

        let mut tilt_servos: Vec<TiltServo> = Vec::new();
        let thrusters = file
            .thrusters
            .iter()
            .map(|spec| {
                let tilt = spec.tilt.as_ref().map(|t| {
                    let index = tilt_servos
                        .iter()
                        .position(|s| s.channel == t.channel)
                        .unwrap_or_else(|| {
                            tilt_servos.push(TiltServo {
                                channel: t.channel,
                                max_rad: t.max_deg.to_radians(),
                                rate_rad_s: t.rate_deg_s.to_radians(),
                            });
                            tilt_servos.len() - 1
                        });
                    (index, Vector3::from(t.axis).normalize())
                });
                Thruster {
                    name: spec.name.clone(),
                    channel: spec.channel,
                    point: MountPoint::on_patch(
                        patch_of(&spec.on),
                        Vector3::from(spec.position_m) - cg,
                    ),
                    direction: Vector3::from(spec.direction).normalize(),
                    max_thrust: spec.max_thrust_n,
                    reversible: spec.reversible,
                    time_constant: spec.time_constant_s,
                    torque_per_thrust: spec.torque_per_thrust_m,
                    tilt,
                }
            })
            .collect();

        let mut contacts = Vec::new();
        for part in &file.parts {
            for c in &part.contact_points_m {
                contacts.push(MountPoint::on_patch(
                    patch_of(&part.name),
                    Vector3::from(*c) - cg,
                ));
            }
        }
        for fin in &file.fins {
            for c in &fin.contact_points_m {
                contacts.push(MountPoint::on_patch(
                    patch_of(&fin.name),
                    Vector3::from(*c) - cg,
                ));
            }
        }
        let sensors = file.sensors.as_ref().map(|spec| {
            let mount =
                |on: &str, p: &[f64; 3]| MountPoint::on_patch(patch_of(on), Vector3::from(*p) - cg);
            SensorMounts {
                imu: mount(&spec.imu.on, &spec.imu.position_m),
                mag: mount(&spec.mag.on, &spec.mag.position_m),
                baro: mount(&spec.baro.on, &spec.baro.position_m),
                gps: mount(&spec.gps.on, &spec.gps.position_m),
                airspeed: spec.airspeed.as_ref().map(|a| {
                    (
                        mount(&a.on, &a.position_m),
                        Vector3::from(a.direction).normalize(),
                    )
                }),
                spec: spec.clone(),
            }
        });
        Self {
            strips,
            fins,
            thrusters,
            tilt_servos,
            contacts,
            aero: file.aero.clone(),
            ground: file.ground.clone(),
            sensors,
        }
    }
}

/// Equal-length strips along the hull; each strip's rows are the mean
/// translation rows of the mesh nodes it contains (or of the nearest ring).
fn strips(
    profile: &Profile,
    mesh: &HullMesh,
    node_rows: &dyn Fn(usize) -> DMatrix<f64>,
    count: usize,
    n: usize,
    cg: &Vector3<f64>,
) -> Vec<Strip> {
    let length = profile.length();
    let dx = length / count as f64;
    (0..count)
        .map(|i| {
            let (s0, s1) = (i as f64 * dx, (i + 1) as f64 * dx);
            let s_mid = 0.5 * (s0 + s1);
            let x_mid = 0.5 * length - s_mid;
            let mut rings: Vec<&super::hull::Ring> = mesh
                .rings
                .iter()
                .filter(|r| r.s >= s0 && r.s < s1)
                .collect();
            if rings.is_empty() {
                let nearest = mesh
                    .rings
                    .iter()
                    .min_by(|a, b| (a.s - s_mid).abs().total_cmp(&(b.s - s_mid).abs()))
                    .expect("mesh has rings");
                rings.push(nearest);
            }
            let mut translation = DMatrix::zeros(3, n);
            let mut count_nodes = 0.0;
            for ring in rings {
                for node in ring.first..ring.first + ring.count {
                    translation += node_rows(node);
                    count_nodes += 1.0;
                }
            }
            Strip {
                point: MountPoint {
                    position: Vector3::new(x_mid, 0.0, 0.0) - cg,
                    translation: translation / count_nodes,
                    rotation: DMatrix::zeros(3, n),
                },
                length: dx,
                diameter: 2.0 * profile.radius(s_mid),
            }
        })
        .collect()
}
