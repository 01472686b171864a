//! Guidance: where to fly now. Turns the commander's task (hold, takeoff,
//! mission, return, land) and the stored mission into a [`Setpoint`] for the
//! controllers, and reports what it reached.
//!
//! Geometry is in the estimator's local NED frame; mission items are taken
//! there through the estimator's origin. Item semantics follow PX4's
//! navigator (`src/modules/navigator/mission_block.cpp`, `mission.cpp`,
//! `rtl.cpp`) where an airship can do the same:
//! - NAV_WAYPOINT: the leg from the previous waypoint is followed (a point
//!   ahead on the leg is aimed at, which takes out the cross-track error);
//!   reached within param2 (else NAV_ACC_RAD), widened for fly-through
//!   waypoints to the distance at which the turn onto the next leg must
//!   begin (PX4's fixed-wing navigator does the same with its L1 turn
//!   distance); param1 > 0 holds there that long.
//! - NAV_LOITER_UNLIM / NAV_LOITER_TIME: an airship hovers instead of
//!   orbiting, so these hold the point (forever / param1 seconds).
//!   NAV_LOITER_TURNS orbits param1 turns at radius param3 (sign:
//!   clockwise > 0), else NAV_LOITER_RAD, as [`Circle`] flies it.
//! - Besides the mission and its returns, guidance flies the orbit of
//!   MAV_CMD_DO_ORBIT and the follow point of FOLLOW_TARGET
//!   ([`super::follow_target`]).
//! - NAV_DELAY holds where the ship is for param1 s; DO_CHANGE_SPEED sets
//!   the cruise (types 0, 1) or the climb and sink limits (2, 3);
//!   DO_JUMP jumps to param1 param2 times, each jump item counting its own
//!   jumps (PX4 `do_jump_mission_item`), a jump onto itself included.
//! - NAV_TAKEOFF climbs to the item's altitude where the ship is; NAV_LAND
//!   flies to the point (or lands where it is, lat = lon = 0) and lands;
//!   NAV_RETURN_TO_LAUNCH returns and lands at home like the RTL mode.
//! - Positions of 0°, 0° mean "here" and an altitude that is not a number
//!   means "this height", as PX4 reads them.
//!
//! Landing: hold the point, sink at up to AS_SINK_MAX to 5 m above home's
//! height (the only ground height known), then at AS_LAND_SPD; touch-down is
//! a descent commanded but no vertical motion for 2 s, which is how PX4's
//! land detector sees ground contact (`MulticopterLandDetector`: low
//! vertical speed while the controller asks to descend).

use std::time::Duration;

use mavlink::dialects::common::{MavCmd, MissionState};
use nalgebra::{Vector2, Vector3};

use super::GeoPoint;
use super::control::{Navigation, Setpoint, Vertical, sqrt_controller, wrap_pi};
use super::follow_target::FollowPoint;
use super::orbit::{Circle, Steering};
use super::params::Params;
use super::plan::{ItemFrame, MissionItem, Plan};
use crate::environment::geodesy::{Geodetic, LocalFrame};

/// Height above home below which a landing sinks at AS_LAND_SPD only, m:
/// more than the height estimate's error and PX4's MPC_LAND_ALT2 (5 m).
pub const LAND_SLOW_HEIGHT: f64 = 5.0;
/// Touch-down: vertical speed below this for [`LANDED_TIME`], m/s.
const LANDED_SPEED: f64 = 0.1;
const LANDED_TIME: Duration = Duration::from_secs(2);
/// A takeoff's or a return's climb is done this close to its altitude, m;
/// the hold that follows settles on the altitude itself.
const ALT_REACHED: f64 = 1.0;
/// Most plain items (DO_*) processed in one update: a DO_JUMP onto itself
/// repeats forever without hanging the loop.
const ITEMS_PER_UPDATE: usize = 16;
/// Closer to the region of interest than this (m, over the ground), its
/// bearing is no direction: the hold keeps its own heading.
const ROI_MIN_DISTANCE: f64 = 1.0;
/// Shortest look-ahead along a leg, m.
const MIN_LOOKAHEAD: f64 = 5.0;

/// What guidance tells the commander.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// A mission item was reached (MISSION_ITEM_REACHED).
    Reached(u16),
    /// The takeoff altitude was reached.
    TakeoffDone,
    /// On the ground after a landing.
    Landed,
    /// A mission's DO_SET_HOME: `None` is here.
    SetHome(Option<GeoPoint>),
}

/// Everything guidance reads in one update.
pub struct Context<'a> {
    pub now: Duration,
    pub nav: &'a Navigation,
    /// The estimator's local frame.
    pub frame: &'a LocalFrame,
    /// Home in the local frame, and its height above mean sea level.
    pub home: Vector3<f64>,
    pub home_alt_msl: f64,
    pub params: &'a Params,
    pub plan: &'a Plan,
    /// The rally points a return may go to instead of home (RTL_TYPE).
    pub rally: &'a Plan,
    /// The controllers' braking authority: forward acceleration, m/s², the
    /// largest yaw rate, rad/s, and the yaw acceleration the heading loop
    /// plans with, rad/s² (for turn radii).
    pub brake_accel: f64,
    pub yaw_rate_max: f64,
    pub yaw_accel: f64,
    /// The controller's steerable air speed, m/s (orbits are cut to it).
    pub airspeed_max: f64,
    /// Where FOLLOW_TARGET wants the ship, once the target has reported.
    pub follow: Option<FollowPoint>,
    /// Hull length, m: a ship cannot put its centre more precisely than
    /// about half its length, the circle it swings through as it turns
    /// about its pivot point, so arrival at home and holds counts within
    /// that if NAV_ACC_RAD is smaller.
    pub hull_length: f64,
}

impl Context<'_> {
    fn xy(&self) -> Vector2<f64> {
        self.nav.position.xy()
    }

    fn f(&self, name: &str) -> f64 {
        f64::from(self.params.float(name))
    }

    /// How close in height a position item counts as reached, m: PX4's
    /// `Navigator::get_altitude_acceptance_radius` (NAV_MC_ALT_RAD for the
    /// vehicles that hover, an airship among them).
    fn alt_acceptance(&self) -> f64 {
        self.f("NAV_MC_ALT_RAD")
    }

    /// A global point in the local frame.
    pub fn local(&self, p: &GeoPoint) -> Vector3<f64> {
        self.frame
            .geodetic_to_ned(&Geodetic::from_degrees(p.lat_deg, p.lon_deg, p.alt_msl_m))
    }

    /// A target in the local frame, flown at its altitude above mean sea
    /// level wherever it is: north and east from the geodesy, down from the
    /// altitude alone (the local frame's down is the tangent plane's, which
    /// falls below the Earth's curve by d²/2R, 2 m at 5 km).
    pub fn point(&self, p: &GeoPoint) -> Vector3<f64> {
        local_point(self.frame, self.home.z, self.home_alt_msl, p)
    }

    /// The default horizontal speed: MPC_XY_CRUISE within MPC_XY_VEL_MAX.
    pub fn cruise(&self) -> f64 {
        self.limit_speed(self.f("MPC_XY_CRUISE"))
    }

    /// A speed within (0.1, MPC_XY_VEL_MAX) m/s.
    fn limit_speed(&self, v: f64) -> f64 {
        v.clamp(0.1, self.f("MPC_XY_VEL_MAX").max(0.1))
    }

    /// What the circle guidance steers with.
    pub fn steering(&self) -> Steering {
        Steering {
            radial_gain: self.f("AS_XY_P"),
            heading_gain: self.f("AS_YAW_P"),
            yaw_rate_max: self.yaw_rate_max,
            airspeed_max: self.airspeed_max,
        }
    }

    /// Where an item is in the local frame; 0°, 0° is here, a non-finite
    /// altitude (or a frame without one) this height.
    fn item_position(&self, item: &MissionItem) -> Vector3<f64> {
        let here = self.nav.position;
        let alt = match item.frame {
            ItemFrame::Global if item.z.is_finite() => Some(f64::from(item.z)),
            ItemFrame::GlobalRelativeAlt if item.z.is_finite() => {
                Some(self.home_alt_msl + f64::from(item.z))
            }
            _ => None,
        };
        if item.frame == ItemFrame::Mission {
            return here;
        }
        let down = alt.map_or(here.z, |a| self.home.z - (a - self.home_alt_msl));
        if item.x == 0 && item.y == 0 {
            return Vector3::new(here.x, here.y, down);
        }
        let p = self.local(&GeoPoint {
            lat_deg: item.lat_deg(),
            lon_deg: item.lon_deg(),
            alt_msl_m: self.home_alt_msl,
        });
        Vector3::new(p.x, p.y, down)
    }

    fn acceptance(&self, item: &MissionItem) -> f64 {
        let p2 = f64::from(item.params[1]);
        if p2.is_finite() && p2 > 0.0 {
            p2
        } else {
            self.f("NAV_ACC_RAD")
        }
    }
}

/// A target in the local frame, at its altitude above mean sea level:
/// north and east from the geodesy, down from the altitude against home's
/// (`home_down` local, `home_alt_msl`), see [`Context::point`].
pub fn local_point(
    frame: &LocalFrame,
    home_down: f64,
    home_alt_msl: f64,
    p: &GeoPoint,
) -> Vector3<f64> {
    let ne = frame.geodetic_to_ned(&Geodetic::from_degrees(p.lat_deg, p.lon_deg, home_alt_msl));
    Vector3::new(ne.x, ne.y, home_down - (p.alt_msl_m - home_alt_msl))
}

/// What the ship is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// On the ground or disarmed: no setpoint.
    Idle,
    Hold(Hold),
    Takeoff {
        xy: Vector2<f64>,
        down: f64,
    },
    Mission,
    Return(Return),
    Land(Landing),
    /// MAV_CMD_DO_ORBIT.
    Orbit(Circle),
    /// FOLLOW_TARGET: the follow point from [`Context::follow`]; until
    /// the target reports, this hold.
    Follow(Hold),
    /// The setpoint comes from elsewhere (sticks, offboard).
    External,
}

/// Fly to a point (from where the hold began) and stay there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    pub from: Vector2<f64>,
    pub target: Vector3<f64>,
    pub yaw: Option<f64>,
    pub speed: Option<f64>,
}

/// A return: climb, cruise at the return altitude to the destination
/// (home or a rally point, chosen when it starts), descend, land there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Return {
    Climb {
        xy: Vector2<f64>,
        down: f64,
        to: Destination,
    },
    Cruise {
        from: Vector2<f64>,
        down: f64,
        to: Destination,
    },
    Descend(Destination),
    Land(Landing),
}

/// Where a return lands: home, or a rally point at its altitude (PX4's
/// `RTL::_destination`, whose altitude the descent is measured from).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Destination {
    /// North, east and down of the point, local frame.
    pub point: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    pub xy: Vector2<f64>,
    still_since: Option<Duration>,
    pub touched_down: bool,
}

impl Landing {
    pub fn at(xy: Vector2<f64>) -> Self {
        Landing {
            xy,
            still_since: None,
            touched_down: false,
        }
    }

    /// The setpoint, and whether the ship has just touched down.
    fn update(&mut self, ctx: &Context) -> (Setpoint, bool) {
        let height = ctx.home.z - ctx.nav.position.z;
        let land_speed = ctx.f("AS_LAND_SPD");
        let sink = if height > LAND_SLOW_HEIGHT {
            land_speed
                + sqrt_controller(
                    height - LAND_SLOW_HEIGHT,
                    ctx.f("AS_ALT_P"),
                    ctx.brake_accel,
                )
        } else {
            land_speed
        };
        let mut sp = hold_at(ctx, &Vector3::new(self.xy.x, self.xy.y, 0.0), None);
        sp.vertical = Vertical::Climb(-sink);
        let still = ctx.nav.velocity.z.abs() < LANDED_SPEED && height < LAND_SLOW_HEIGHT;
        self.still_since = if still {
            self.still_since.or(Some(ctx.now))
        } else {
            None
        };
        let now_down = !self.touched_down
            && self
                .still_since
                .is_some_and(|t| ctx.now.saturating_sub(t) >= LANDED_TIME);
        if now_down {
            self.touched_down = true;
        }
        (sp, now_down)
    }
}

/// Progress through the stored mission.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionRunner {
    plan_id: u32,
    current: usize,
    /// Jumps made by each DO_JUMP item so far.
    jumps: Vec<u16>,
    /// Where the current leg starts: the last position item reached.
    leg_from: Option<Vector3<f64>>,
    /// When the current item was reached, while it holds (param1, loiter
    /// time, delay).
    arrived: Option<Duration>,
    orbit: Option<Orbit>,
    landing: Option<Landing>,
    rtl: Option<Return>,
    started: bool,
    finished: bool,
    /// Where to hold after the end.
    end_hold: Option<Vector3<f64>>,
    cruise: Option<f64>,
    climb: Option<f64>,
    sink: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Orbit {
    last_angle: f64,
    turned: f64,
}

impl MissionRunner {
    fn new() -> Self {
        MissionRunner {
            plan_id: 0,
            current: 0,
            jumps: Vec::new(),
            leg_from: None,
            arrived: None,
            orbit: None,
            landing: None,
            rtl: None,
            started: false,
            finished: false,
            end_hold: None,
            cruise: None,
            climb: None,
            sink: None,
        }
    }

    /// Starts `plan` afresh at `first`.
    fn restart(&mut self, plan: &Plan, first: usize) {
        self.plan_id = plan.id;
        self.jumps.clear();
        self.jumps.resize(plan.items.len(), 0);
        self.cruise = None;
        self.climb = None;
        self.sink = None;
        self.started = false;
        self.go_to(first, None);
    }

    fn go_to(&mut self, index: usize, leg_from: Option<Vector3<f64>>) {
        self.current = index;
        self.leg_from = leg_from;
        self.arrived = None;
        self.orbit = None;
        self.landing = None;
        self.rtl = None;
        self.finished = false;
        self.end_hold = None;
    }

    pub fn current(&self) -> u16 {
        self.current.min(usize::from(u16::MAX)) as u16
    }

    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The next position item after `index`, following DO_JUMPs as they
    /// would be taken, for turn anticipation.
    fn next_position(&self, plan: &Plan, index: usize) -> Option<usize> {
        let mut i = index + 1;
        let mut jumps_taken = [usize::MAX; 4];
        for _ in 0..ITEMS_PER_UPDATE {
            let item = plan.items.get(i)?;
            match item.command {
                MavCmd::MAV_CMD_NAV_WAYPOINT | MavCmd::MAV_CMD_NAV_LOITER_TO_ALT => {
                    return Some(i);
                }
                MavCmd::MAV_CMD_DO_JUMP => {
                    let (target, repeat) = jump_params(item);
                    let made = self.jumps.get(i).copied().unwrap_or(0);
                    let seen = jumps_taken.contains(&i);
                    if made < repeat && !seen && target < plan.items.len() {
                        if let Some(slot) = jumps_taken.iter_mut().find(|s| **s == usize::MAX) {
                            *slot = i;
                        }
                        i = target;
                    } else {
                        i += 1;
                    }
                }
                c if is_plain(c) => i += 1,
                _ => return None,
            }
        }
        None
    }
}

/// DO_JUMP's target and repeat count; nonsense (negative, NaN) is 0.
fn jump_params(item: &MissionItem) -> (usize, u16) {
    let target = item.params[0];
    let repeat = item.params[1];
    let target = if target.is_finite() && target >= 0.0 {
        target as usize
    } else {
        usize::MAX
    };
    let repeat = if repeat.is_finite() && repeat > 0.0 {
        repeat.min(f32::from(u16::MAX)) as u16
    } else {
        0
    };
    (target, repeat)
}

/// Items guidance does not fly to: they are done as soon as they are current.
fn is_plain(c: MavCmd) -> bool {
    use MavCmd::*;
    !matches!(
        c,
        MAV_CMD_NAV_WAYPOINT
            | MAV_CMD_NAV_LOITER_UNLIM
            | MAV_CMD_NAV_LOITER_TURNS
            | MAV_CMD_NAV_LOITER_TIME
            | MAV_CMD_NAV_LOITER_TO_ALT
            | MAV_CMD_NAV_LAND
            | MAV_CMD_NAV_TAKEOFF
            | MAV_CMD_NAV_RETURN_TO_LAUNCH
            | MAV_CMD_NAV_DELAY
    )
}

/// Guidance.
#[derive(Debug, Clone, PartialEq)]
pub struct Guidance {
    task: Task,
    mission: MissionRunner,
    /// DO_CHANGE_SPEED and reposition speeds outside a mission.
    cruise: Option<f64>,
    climb: Option<f64>,
    sink: Option<f64>,
    /// The region of interest (DO_SET_ROI_LOCATION), local NED.
    roi: Option<Vector3<f64>>,
}

impl Default for Guidance {
    fn default() -> Self {
        Self::new()
    }
}

impl Guidance {
    pub fn new() -> Self {
        Guidance {
            task: Task::Idle,
            mission: MissionRunner::new(),
            cruise: None,
            climb: None,
            sink: None,
            roi: None,
        }
    }

    /// DO_SET_ROI_LOCATION (`None`: DO_SET_ROI_NONE). PX4's navigator
    /// stores it as `vehicle_roi` (`navigator_main.cpp`) and a multicopter
    /// turns its yaw to it. An airship must face its air velocity when it
    /// moves, so the ROI is the heading of a hold: the controller keeps it
    /// once the ship is still through the air ([`Setpoint::yaw`]) and flies
    /// nose first into the wind or towards the hold point otherwise.
    pub fn set_roi(&mut self, roi: Option<Vector3<f64>>) {
        self.roi = roi;
    }

    pub fn task(&self) -> &Task {
        &self.task
    }

    pub fn mission(&self) -> &MissionRunner {
        &self.mission
    }

    pub fn idle(&mut self) {
        self.task = Task::Idle;
    }

    /// Hold at `target`, or where the ship can stop from its present speed.
    pub fn hold(&mut self, ctx: &Context, target: Option<Hold>) {
        let hold = target.unwrap_or_else(|| stopping_hold(ctx, ctx.nav.position.z));
        self.task = Task::Hold(hold);
    }

    /// A takeoff just done: hold where the ship can stop, at the takeoff's
    /// altitude rather than the one it has reached (within ALT_REACHED of
    /// it), as PX4's navigator turns the takeoff item into a loiter at the
    /// item's own altitude (`Takeoff::on_active`).
    pub fn hold_after_takeoff(&mut self, ctx: &Context) {
        let down = match self.task {
            Task::Takeoff { down, .. } => down,
            _ => ctx.nav.position.z,
        };
        self.task = Task::Hold(stopping_hold(ctx, down));
    }

    pub fn takeoff(&mut self, ctx: &Context, alt_msl: f64) {
        let down = ctx.home.z - (alt_msl - ctx.home_alt_msl);
        self.task = Task::Takeoff { xy: ctx.xy(), down };
    }

    pub fn land(&mut self, ctx: &Context) {
        self.task = Task::Land(Landing::at(ctx.xy()));
    }

    pub fn rtl(&mut self, ctx: &Context) {
        self.task = Task::Return(start_return(ctx));
    }

    pub fn orbit(&mut self, circle: Circle) {
        self.task = Task::Orbit(circle);
    }

    /// Follows the target; holds where the ship can stop until it reports.
    pub fn follow(&mut self, ctx: &Context) {
        self.task = Task::Follow(stopping_hold(ctx, ctx.nav.position.z));
    }

    /// The setpoint comes from the sticks or an offboard stream.
    pub fn external(&mut self) {
        self.task = Task::External;
    }

    /// Flies the mission from `first` (`None`: where it was, or from the
    /// start if it had finished or the plan changed).
    pub fn mission_start(&mut self, ctx: &Context, first: Option<u16>) {
        let m = &mut self.mission;
        match first {
            Some(i) => m.restart(ctx.plan, usize::from(i)),
            None if m.plan_id != ctx.plan.id || m.finished => {
                m.restart(ctx.plan, usize::from(ctx.plan.current))
            }
            // Resuming: the leg starts where the ship is.
            None => m.go_to(m.current, None),
        }
        self.task = Task::Mission;
    }

    /// MISSION_SET_CURRENT: the next item to fly to.
    pub fn set_current(&mut self, plan: &Plan, seq: u16) {
        if self.mission.plan_id != plan.id {
            self.mission.restart(plan, usize::from(seq));
        } else {
            self.mission.go_to(usize::from(seq), None);
        }
    }

    /// DO_CHANGE_SPEED outside the mission's own items.
    pub fn change_speed(&mut self, kind: super::SpeedKind, speed: Option<f32>) {
        let s = speed.map(f64::from).filter(|s| s.is_finite() && *s > 0.0);
        match kind {
            super::SpeedKind::Air | super::SpeedKind::Ground => {
                self.cruise = s;
                self.mission.cruise = s;
            }
            super::SpeedKind::Climb => self.climb = s,
            super::SpeedKind::Descent => self.sink = s,
        }
    }

    /// MISSION_CURRENT's seq and mission_state, for `mission_active` (the
    /// commander is in MISSION mode).
    pub fn mission_status(&self, plan: &Plan, mission_active: bool) -> (u16, MissionState) {
        let m = &self.mission;
        if plan.items.is_empty() {
            return (0, MissionState::MISSION_STATE_NO_MISSION);
        }
        if m.plan_id != plan.id {
            return (plan.current, MissionState::MISSION_STATE_NOT_STARTED);
        }
        let seq = m.current().min(plan.items.len().saturating_sub(1) as u16);
        let state = if m.finished {
            MissionState::MISSION_STATE_COMPLETE
        } else if !m.started {
            MissionState::MISSION_STATE_NOT_STARTED
        } else if mission_active {
            MissionState::MISSION_STATE_ACTIVE
        } else {
            MissionState::MISSION_STATE_PAUSED
        };
        (seq, state)
    }

    fn cruise(&self, ctx: &Context) -> f64 {
        self.cruise
            .map_or_else(|| ctx.cruise(), |c| ctx.limit_speed(c))
    }

    /// The setpoint of this update; events go to `events`.
    pub fn update(&mut self, ctx: &Context, events: &mut Vec<Event>) -> Option<Setpoint> {
        if self.mission.plan_id != ctx.plan.id && self.task != Task::Mission {
            // A new plan: forget the progress through the old one.
            self.mission
                .restart(ctx.plan, usize::from(ctx.plan.current));
        }
        let cruise = self.cruise(ctx);
        let mut sp = match &mut self.task {
            Task::Idle => return None,
            Task::Hold(h) => {
                let speed = h.speed.unwrap_or(cruise);
                let to_roi = self
                    .roi
                    .map(|r| r.xy() - ctx.xy())
                    .filter(|d| d.norm() > ROI_MIN_DISTANCE);
                let yaw = to_roi.map(|d| d.y.atan2(d.x)).or(h.yaw);
                fly_to(ctx, h.from, &h.target, speed, true, yaw)
            }
            Task::Takeoff { xy, down } => {
                let target = Vector3::new(xy.x, xy.y, *down);
                let mut sp = hold_at(ctx, &target, None);
                sp.climb_max = Some(ctx.f("AS_TKO_SPD"));
                if (ctx.nav.position.z - *down).abs() < ALT_REACHED {
                    events.push(Event::TakeoffDone);
                }
                sp
            }
            Task::Return(r) => {
                let (sp, landed) = fly_return(ctx, r, cruise);
                if landed {
                    events.push(Event::Landed);
                }
                sp
            }
            Task::Land(l) => {
                let (sp, landed) = l.update(ctx);
                if landed {
                    events.push(Event::Landed);
                }
                sp
            }
            Task::Mission => self.fly_mission(ctx, events),
            Task::Orbit(c) => c.setpoint(ctx.nav, &ctx.steering()),
            Task::Follow(h) => match ctx.follow {
                Some(p) => track(ctx, &p),
                None => fly_to(ctx, h.from, &h.target, cruise, true, None),
            },
            Task::External => return None,
        };
        if let Some(c) = self.climb.or(self.mission.climb) {
            sp.climb_max = Some(sp.climb_max.map_or(c, |m| m.min(c)));
        }
        if let Some(s) = self.sink.or(self.mission.sink) {
            sp.sink_max = Some(sp.sink_max.map_or(s, |m| m.min(s)));
        }
        Some(sp)
    }

    fn fly_mission(&mut self, ctx: &Context, events: &mut Vec<Event>) -> Setpoint {
        let plan = ctx.plan;
        let m = &mut self.mission;
        if m.plan_id != plan.id {
            m.restart(plan, usize::from(plan.current));
        }
        m.started = true;
        let mission_cruise = m
            .cruise
            .or(self.cruise)
            .map_or_else(|| ctx.cruise(), |c| ctx.limit_speed(c));
        for _ in 0..ITEMS_PER_UPDATE {
            if m.finished {
                break;
            }
            let Some(item) = plan.items.get(m.current).copied() else {
                m.finished = true;
                break;
            };
            if let Some(sp) = step_item(ctx, m, &item, mission_cruise, events) {
                return sp;
            }
        }
        // The end (or too many plain items this update): hold.
        let here = ctx.nav.position;
        let target = *m.end_hold.get_or_insert(here);
        if m.landing.is_some_and(|l| l.touched_down) {
            // Landed at the end: stay on the ground.
            let mut sp = hold_at(ctx, &target, None);
            sp.vertical = Vertical::Climb(-ctx.f("AS_LAND_SPD"));
            return sp;
        }
        hold_at(ctx, &target, None)
    }
}

/// One update of the current item: its setpoint while it is being flown,
/// `None` once it is done (the runner has moved on).
fn step_item(
    ctx: &Context,
    m: &mut MissionRunner,
    item: &MissionItem,
    cruise: f64,
    events: &mut Vec<Event>,
) -> Option<Setpoint> {
    use MavCmd::*;
    let seq = m.current();
    let here = ctx.nav.position;
    let advance = |m: &mut MissionRunner, from: Option<Vector3<f64>>| {
        let next = m.current + 1;
        m.go_to(next, from);
        if next >= ctx.plan.items.len() {
            m.finished = true;
        }
    };
    match item.command {
        MAV_CMD_NAV_WAYPOINT | MAV_CMD_NAV_LOITER_TO_ALT => {
            let target = ctx.item_position(item);
            let from = m.leg_from.unwrap_or(here).xy();
            let hold_s = f64::from(item.params[0]);
            let hold_s = if hold_s.is_finite() {
                hold_s.max(0.0)
            } else {
                0.0
            };
            let next = m.next_position(ctx.plan, m.current);
            let stops = hold_s > 0.0 || next.is_none();
            // No closer than half a hull, the circle a ship swings through
            // as it turns (`Context::hull_length`).
            let radius = ctx.acceptance(item).max(0.5 * ctx.hull_length);
            let mut speed = cruise;
            if !stops && let Some(n) = next.and_then(|n| ctx.plan.items.get(n)) {
                // A corner is turned within the acceptance radius, as PX4's
                // multicopter trajectory slows for it (`FlightTaskAuto`,
                // `_getMaxXYSpeed`: the speed at the waypoint from which the
                // turn fits the acceptance radius): the turn onto the next
                // leg starts R tan(Δχ/2) before the corner, R = V/r, so the
                // ship arrives no faster than r · radius / tan(Δχ/2). The
                // rate r is the lesser of AS_YAWR_MAX and the peak of a
                // turn through Δχ at the planned yaw acceleration α, √(α Δχ).
                let after = ctx.item_position(n);
                let leg_in = (target - Vector3::new(from.x, from.y, target.z)).xy();
                let leg_out = (after - target).xy();
                if leg_in.norm() > 1.0 && leg_out.norm() > 1.0 {
                    let turn = wrap_pi(leg_out.y.atan2(leg_out.x) - leg_in.y.atan2(leg_in.x));
                    let rate = ctx
                        .yaw_rate_max
                        .min((ctx.yaw_accel.max(0.0) * turn.abs()).sqrt());
                    let half = (0.5 * turn.abs()).tan();
                    if half > 1e-6 {
                        // Never slower over the ground than the wind blows:
                        // slower, the ship is carried off round the corner
                        // (the speed loop keeps the same floor).
                        let wind = ctx.nav.wind_ne.map_or(0.0, |w| w.norm());
                        let corner = (rate * radius / half).max(wind).max(0.1);
                        let to_corner = (target.xy() - here.xy()).norm();
                        speed =
                            speed.min((corner * corner + 2.0 * ctx.brake_accel * to_corner).sqrt());
                    }
                }
            }
            // In 3-D, as PX4's `MissionBlock::is_mission_item_reached_or_completed`:
            // over the point and at its height, so that a waypoint above
            // the last is not reported (nor left) while the ship still climbs.
            let altitude_ok = (here.z - target.z).abs() < ctx.alt_acceptance();
            if m.arrived.is_none() && (here.xy() - target.xy()).norm() <= radius && altitude_ok {
                m.arrived = Some(ctx.now);
                events.push(Event::Reached(seq));
            }
            if let Some(t) = m.arrived {
                if ctx.now.saturating_sub(t).as_secs_f64() >= hold_s {
                    advance(m, Some(target));
                    return None;
                }
                return Some(hold_at(ctx, &target, yaw_of(item)));
            }
            Some(fly_to(ctx, from, &target, speed, stops, yaw_of(item)))
        }
        MAV_CMD_NAV_LOITER_UNLIM | MAV_CMD_NAV_LOITER_TIME => {
            let target = ctx.item_position(item);
            let from = m.leg_from.unwrap_or(here).xy();
            if m.arrived.is_none()
                && (here.xy() - target.xy()).norm() <= ctx.acceptance(item)
                && (here.z - target.z).abs() < ctx.alt_acceptance()
            {
                m.arrived = Some(ctx.now);
                events.push(Event::Reached(seq));
            }
            if let (Some(t), MAV_CMD_NAV_LOITER_TIME) = (m.arrived, item.command) {
                let wait = f64::from(item.params[0]);
                if !(wait.is_finite() && ctx.now.saturating_sub(t).as_secs_f64() < wait) {
                    advance(m, Some(target));
                    return None;
                }
            }
            Some(fly_to(ctx, from, &target, cruise, true, None))
        }
        MAV_CMD_NAV_LOITER_TURNS => {
            let centre = ctx.item_position(item);
            let p3 = f64::from(item.params[2]);
            let radius = if p3.is_finite() && p3.abs() >= 1.0 {
                p3.abs()
            } else {
                ctx.f("NAV_LOITER_RAD")
            };
            // NaN (no direction given) turns clockwise, as a positive radius.
            let clockwise = p3.is_nan() || p3 >= 0.0;
            let turns = f64::from(item.params[0]);
            let turns = if turns.is_finite() {
                turns.max(0.0)
            } else {
                0.0
            };
            let rel = here.xy() - centre.xy();
            let angle = rel.y.atan2(rel.x);
            let on_circle = (rel.norm() - radius).abs() <= ctx.acceptance(item).max(0.1 * radius);
            match &mut m.orbit {
                Some(o) => {
                    let d = wrap_pi(angle - o.last_angle);
                    o.turned += if clockwise { d } else { -d };
                    o.last_angle = angle;
                }
                None if on_circle => {
                    m.orbit = Some(Orbit {
                        last_angle: angle,
                        turned: 0.0,
                    });
                    events.push(Event::Reached(seq));
                }
                None => {}
            }
            if m.orbit
                .is_some_and(|o| o.turned >= turns * std::f64::consts::TAU)
            {
                advance(m, Some(here));
                return None;
            }
            let circle = Circle {
                centre,
                radius,
                clockwise,
                speed: cruise,
            };
            Some(circle.setpoint(ctx.nav, &ctx.steering()))
        }
        MAV_CMD_NAV_DELAY => {
            let start = *m.arrived.get_or_insert(ctx.now);
            let wait = f64::from(item.params[0]);
            if !(wait.is_finite() && ctx.now.saturating_sub(start).as_secs_f64() < wait) {
                advance(m, m.leg_from);
                return None;
            }
            let point = *m.end_hold.get_or_insert(here);
            Some(hold_at(ctx, &point, None))
        }
        MAV_CMD_NAV_TAKEOFF => {
            let target = ctx.item_position(item);
            let xy = m.leg_from.unwrap_or(here).xy();
            if (here.z - target.z).abs() < ALT_REACHED {
                events.push(Event::Reached(seq));
                advance(m, Some(Vector3::new(here.x, here.y, target.z)));
                return None;
            }
            m.leg_from.get_or_insert(here);
            let mut sp = hold_at(ctx, &Vector3::new(xy.x, xy.y, target.z), None);
            sp.climb_max = Some(ctx.f("AS_TKO_SPD"));
            Some(sp)
        }
        MAV_CMD_NAV_LAND => {
            let target = ctx.item_position(item);
            let from = m.leg_from.unwrap_or(here).xy();
            if m.landing.is_none() && (here.xy() - target.xy()).norm() <= ctx.acceptance(item) {
                m.landing = Some(Landing::at(target.xy()));
            }
            match &mut m.landing {
                Some(l) if l.touched_down => {
                    let mut sp = hold_at(ctx, &target, None);
                    sp.vertical = Vertical::Climb(-ctx.f("AS_LAND_SPD"));
                    Some(sp)
                }
                Some(l) => {
                    let (sp, down) = l.update(ctx);
                    if down {
                        events.push(Event::Reached(seq));
                        events.push(Event::Landed);
                        let landing = *l;
                        advance(m, Some(here));
                        m.landing = Some(landing);
                        return None;
                    }
                    Some(sp)
                }
                None => {
                    let level = Vector3::new(target.x, target.y, here.z);
                    Some(fly_to(ctx, from, &level, cruise, true, None))
                }
            }
        }
        MAV_CMD_NAV_RETURN_TO_LAUNCH => {
            let r = m.rtl.get_or_insert_with(|| start_return(ctx));
            let (sp, landed) = fly_return(ctx, r, cruise);
            if landed {
                events.push(Event::Reached(seq));
                events.push(Event::Landed);
                let landing = match m.rtl {
                    Some(Return::Land(l)) => Some(l),
                    _ => None,
                };
                advance(m, Some(here));
                m.landing = landing;
                return None;
            }
            Some(sp)
        }
        MAV_CMD_DO_JUMP => {
            let (target, repeat) = jump_params(item);
            let i = m.current;
            let made = m.jumps.get(i).copied().unwrap_or(u16::MAX);
            let from = m.leg_from;
            if made < repeat && target < ctx.plan.items.len() {
                if let Some(j) = m.jumps.get_mut(i) {
                    *j += 1;
                }
                m.go_to(target, from);
            } else {
                advance(m, from);
            }
            None
        }
        MAV_CMD_DO_CHANGE_SPEED => {
            let speed = f64::from(item.params[1]);
            let speed = (speed.is_finite() && speed > 0.0).then_some(speed);
            let reset = item.params[1] == -2.0;
            let kind = item.params[0];
            if speed.is_some() || reset {
                match kind {
                    2.0 => m.climb = speed,
                    3.0 => m.sink = speed,
                    _ => m.cruise = speed,
                }
            }
            let from = m.leg_from;
            advance(m, from);
            None
        }
        MAV_CMD_DO_SET_HOME => {
            let position = if item.params[0] == 1.0 || !item.z.is_finite() {
                None
            } else {
                let alt = match item.frame {
                    ItemFrame::GlobalRelativeAlt => ctx.home_alt_msl + f64::from(item.z),
                    _ => f64::from(item.z),
                };
                Some(GeoPoint {
                    lat_deg: item.lat_deg(),
                    lon_deg: item.lon_deg(),
                    alt_msl_m: alt,
                })
            };
            events.push(Event::SetHome(position));
            let from = m.leg_from;
            advance(m, from);
            None
        }
        // Payload and any other plain items: nothing to do on an airship
        // without a camera or gimbal.
        _ => {
            let from = m.leg_from;
            advance(m, from);
            None
        }
    }
}

fn yaw_of(item: &MissionItem) -> Option<f64> {
    let y = f64::from(item.params[3]);
    y.is_finite().then(|| y.to_radians())
}

/// A hold at height `down` where the ship can stop from its present speed.
fn stopping_hold(ctx: &Context, down: f64) -> Hold {
    let v = ctx.nav.velocity.xy();
    let stop = v * v.norm() / (2.0 * ctx.brake_accel.max(1e-3));
    let p = ctx.nav.position;
    Hold {
        from: ctx.xy(),
        target: Vector3::new(p.x + stop.x, p.y + stop.y, down),
        yaw: None,
        speed: None,
    }
}

/// Hold a point: a ground velocity towards it from which the ship can
/// still stop there (AS_XY_P near it), no faster than the cruise speed.
pub fn hold_at(ctx: &Context, target: &Vector3<f64>, yaw: Option<f64>) -> Setpoint {
    let velocity_ne = hold_velocity(
        &target.xy(),
        &ctx.xy(),
        ctx.f("AS_XY_P"),
        ctx.brake_accel,
        ctx.f("MPC_XY_CRUISE"),
    );
    Setpoint {
        velocity_ne,
        vertical: Vertical::Down(target.z),
        yaw,
        heading: None,
        climb_max: None,
        sink_max: None,
    }
}

/// The ground velocity that holds `target` from `here`: towards it at the
/// speed from which a deceleration `accel` still stops there (gain `k`
/// near it), no faster than `speed_max`.
pub fn hold_velocity(
    target: &Vector2<f64>,
    here: &Vector2<f64>,
    k: f64,
    accel: f64,
    speed_max: f64,
) -> Vector2<f64> {
    let err = target - here;
    let d = err.norm();
    let speed = sqrt_controller(d, k, accel).min(speed_max).max(0.0);
    if d > 1e-6 {
        err * (speed / d)
    } else {
        Vector2::zeros()
    }
}

/// Track a moving point: hold it, with its velocity fed forward, no faster
/// than MPC_XY_VEL_MAX.
fn track(ctx: &Context, p: &FollowPoint) -> Setpoint {
    let max = ctx.f("MPC_XY_VEL_MAX");
    let mut v = hold_velocity(
        &p.position.xy(),
        &ctx.xy(),
        ctx.f("AS_XY_P"),
        ctx.brake_accel,
        max,
    ) + p.velocity_ne;
    if v.norm() > max {
        v *= max / v.norm();
    }
    Setpoint {
        velocity_ne: v,
        ..Setpoint::still(p.position.z)
    }
}

/// Follow the leg `from` → `target` at `speed`, aiming at a point ahead on
/// the leg (cross-track correction); `stop`: slow down to stop at the end.
pub fn fly_to(
    ctx: &Context,
    from: Vector2<f64>,
    target: &Vector3<f64>,
    speed: f64,
    stop: bool,
    yaw: Option<f64>,
) -> Setpoint {
    let p = ctx.xy();
    let b = target.xy();
    let leg = b - from;
    let length = leg.norm();
    let to_end = (b - p).norm();
    let aim = if length > 1.0 {
        let t = leg / length;
        let along = (p - from).dot(&t);
        let lookahead = (ctx.f("AS_XTRACK_T") * speed).max(MIN_LOOKAHEAD);
        from + t * (along + lookahead).clamp(0.0, length)
    } else {
        b
    };
    let dir = aim - p;
    let mut v = speed;
    if stop {
        v = v.min(sqrt_controller(to_end, ctx.f("AS_XY_P"), ctx.brake_accel));
    }
    let velocity_ne = if dir.norm() > 1e-6 {
        dir * (v / dir.norm())
    } else {
        Vector2::zeros()
    };
    if to_end < 1e-3 {
        return hold_at(ctx, target, yaw);
    }
    Setpoint {
        velocity_ne,
        vertical: Vertical::Down(target.z),
        yaw,
        heading: None,
        climb_max: None,
        sink_max: None,
    }
}

/// Where a return goes, by RTL_TYPE (PX4 `rtl.cpp`, `RTL::findRtlDestination`;
/// the Return mode's documentation): 0 and 3, the closest of home and the
/// rally points; 1, the closest rally point, else home; 2 and 4 (the
/// mission-path returns, flown here as direct ones), home; 5, the closest
/// rally point, else `None`: land where it is. Mission landing patterns
/// (DO_LAND_START) are not among the destinations.
fn return_destination(ctx: &Context) -> Option<Destination> {
    let here = ctx.xy();
    let home = Destination { point: ctx.home };
    let closest_rally = ctx
        .rally
        .items
        .iter()
        .filter(|item| item.frame != ItemFrame::Mission)
        .map(|item| Destination {
            point: ctx.item_position(item),
        })
        .min_by(|a, b| {
            let d = |p: &Destination| (p.point.xy() - here).norm();
            d(a).total_cmp(&d(b))
        });
    let distance = |d: &Destination| (d.point.xy() - here).norm();
    match ctx.params.int("RTL_TYPE") {
        1 => Some(closest_rally.unwrap_or(home)),
        2 | 4 => Some(home),
        5 => closest_rally,
        _ => Some(match closest_rally {
            Some(r) if distance(&r) < distance(&home) => r,
            _ => home,
        }),
    }
}

/// The return's first phase: climb to RTL_RETURN_ALT above home if lower
/// (PX4 `rtl.cpp`: the return altitude is the higher of it and the present
/// one), then cruise to the destination; with none (RTL_TYPE 5 without
/// rally points), land where it is.
fn start_return(ctx: &Context) -> Return {
    let here = ctx.nav.position;
    let Some(to) = return_destination(ctx) else {
        return Return::Land(Landing::at(here.xy()));
    };
    let down = (ctx.home.z - ctx.f("RTL_RETURN_ALT")).min(here.z);
    if here.z - down > ALT_REACHED {
        Return::Climb {
            xy: here.xy(),
            down,
            to,
        }
    } else {
        Return::Cruise {
            from: here.xy(),
            down,
            to,
        }
    }
}

/// One update of a return; true once landed at its destination.
fn fly_return(ctx: &Context, r: &mut Return, cruise: f64) -> (Setpoint, bool) {
    let here = ctx.nav.position;
    match r {
        Return::Climb { xy, down, to } => {
            let target = Vector3::new(xy.x, xy.y, *down);
            if (here.z - *down).abs() < ALT_REACHED {
                *r = Return::Cruise {
                    from: here.xy(),
                    down: *down,
                    to: *to,
                };
            }
            (hold_at(ctx, &target, None), false)
        }
        Return::Cruise { from, down, to } => {
            let dest = to.point;
            let target = Vector3::new(dest.x, dest.y, *down);
            let sp = fly_to(ctx, *from, &target, cruise, true, None);
            let arrival = ctx.f("NAV_ACC_RAD").max(0.5 * ctx.hull_length);
            if (here.xy() - dest.xy()).norm() <= arrival {
                *r = Return::Descend(*to);
            }
            (sp, false)
        }
        Return::Descend(to) => {
            let dest = to.point;
            let descend_down = dest.z - ctx.f("RTL_DESCEND_ALT").max(0.0);
            let down = descend_down.max(here.z.min(descend_down));
            let target = Vector3::new(dest.x, dest.y, down);
            if here.z >= descend_down - ALT_REACHED {
                *r = Return::Land(Landing::at(dest.xy()));
            }
            (hold_at(ctx, &target, None), false)
        }
        Return::Land(l) => {
            if l.touched_down {
                let xy = l.xy;
                let mut sp = hold_at(ctx, &Vector3::new(xy.x, xy.y, here.z), None);
                sp.vertical = Vertical::Climb(-ctx.f("AS_LAND_SPD"));
                return (sp, false);
            }
            let (sp, down) = l.update(ctx);
            (sp, down)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::plan::{MissionStore, PlanType};
    use mavlink::dialects::common::MavCmd::*;
    use nalgebra::UnitQuaternion;

    const ORIGIN: (f64, f64, f64) = (47.397_742, 8.545_594, 488.0);

    fn frame() -> LocalFrame {
        LocalFrame::new(Geodetic::from_degrees(ORIGIN.0, ORIGIN.1, ORIGIN.2))
    }

    fn nav_at(n: f64, e: f64, down: f64) -> Navigation {
        Navigation {
            attitude: UnitQuaternion::identity(),
            position: Vector3::new(n, e, down),
            velocity: Vector3::zeros(),
            wind_ne: None,
            yaw_rate: 0.0,
        }
    }

    fn ctx<'a>(
        now_s: f64,
        nav: &'a Navigation,
        frame: &'a LocalFrame,
        params: &'a Params,
        plan: &'a Plan,
    ) -> Context<'a> {
        Context {
            now: Duration::from_secs_f64(now_s),
            nav,
            frame,
            home: Vector3::zeros(),
            home_alt_msl: ORIGIN.2,
            params,
            plan,
            rally: plan,
            brake_accel: 1.0,
            yaw_rate_max: 0.35,
            yaw_accel: 0.7,
            airspeed_max: 3.8,
            follow: None,
            hull_length: 4.7,
        }
    }

    /// An item `n`, `e` metres from the origin, `z` above it.
    fn at(command: MavCmd, params: [f32; 4], n: f64, e: f64, z: f32) -> MissionItem {
        let g = frame().ned_to_geodetic(&Vector3::new(n, e, 0.0));
        MissionItem {
            command,
            frame: ItemFrame::GlobalRelativeAlt,
            autocontinue: true,
            params,
            x: (g.lat_deg() * 1e7).round() as i32,
            y: (g.lon_deg() * 1e7).round() as i32,
            z,
        }
    }

    fn plain(command: MavCmd, params: [f32; 4]) -> MissionItem {
        MissionItem {
            command,
            frame: ItemFrame::Mission,
            autocontinue: true,
            params,
            x: 0,
            y: 0,
            z: 0.0,
        }
    }

    #[test]
    fn a_leg_is_followed_back_onto_its_line() {
        let (f, p, plan) = (frame(), Params::default(), Plan::default());
        // The northbound leg from home to 100 m north, at 4 m/s, from a
        // position north and east of home.
        let follow = |n: f64, e: f64, stop: bool| {
            let nav = nav_at(n, e, -20.0);
            let c = ctx(0.0, &nav, &f, &p, &plan);
            let end = Vector3::new(100.0, 0.0, -20.0);
            fly_to(&c, Vector2::zeros(), &end, 4.0, stop, None).velocity_ne
        };
        // 10 m east of the leg: the velocity turns back west.
        let v = follow(50.0, 10.0, false);
        assert!(v.x > 0.0 && v.y < 0.0);
        assert!((v.norm() - 4.0).abs() < 1e-9);
        // On the line, straight along it; and slowing to stop at its end.
        let v = follow(98.0, 0.0, true);
        assert!(v.y.abs() < 1e-9 && v.x < 1.0);
    }

    /// Runs a mission with the ship sitting at `nav` for `steps` seconds.
    fn run(plan: &Plan, nav: &Navigation, steps: usize) -> (Guidance, Vec<Event>) {
        let (f, p) = (frame(), Params::default());
        let mut g = Guidance::new();
        let mut events = Vec::new();
        g.mission_start(&ctx(0.0, nav, &f, &p, plan), None);
        for i in 0..steps {
            let c = ctx(i as f64, nav, &f, &p, plan);
            assert!(g.update(&c, &mut events).is_some());
        }
        (g, events)
    }

    #[test]
    fn a_waypoint_above_the_ship_is_reached_only_at_its_height() {
        // The ship over the waypoint, 15 m below it: not reached, and
        // asked to climb there; within NAV_MC_ALT_RAD of it: reached.
        let store = MissionStore::with_mission(vec![
            at(MAV_CMD_NAV_WAYPOINT, [0.0; 4], 0.0, 0.0, 25.0),
            at(MAV_CMD_NAV_WAYPOINT, [0.0; 4], 100.0, 0.0, 25.0),
        ]);
        let plan = store.mission();
        let (g, events) = run(plan, &nav_at(0.0, 0.0, -10.0), 5);
        assert!(events.is_empty(), "{events:?}");
        assert_eq!(g.mission_status(plan, true).0, 0);
        let alt_rad = f64::from(Params::default().float("NAV_MC_ALT_RAD"));
        let (_, events) = run(plan, &nav_at(0.0, 0.0, -25.0 + 1.5 * alt_rad), 3);
        assert!(events.is_empty(), "{events:?}");
        let (_, events) = run(plan, &nav_at(0.0, 0.0, -25.0 + 0.5 * alt_rad), 3);
        assert_eq!(events.first(), Some(&Event::Reached(0)));
    }

    #[test]
    fn a_return_goes_to_the_closest_of_home_and_the_rally_points_by_rtl_type() {
        let f = frame();
        let mission = Plan::default();
        let mut store = MissionStore::default();
        let rally = |n: f64, e: f64| {
            let mut item = at(MAV_CMD_NAV_RALLY_POINT, [0.0; 4], n, e, 0.0);
            item.autocontinue = false;
            item
        };
        store.set(
            PlanType::Rally,
            vec![rally(0.0, 40.0), rally(0.0, -60.0)],
            0,
        );
        let none = MissionStore::default();
        let nav = nav_at(0.0, 70.0, -30.0);
        let dest = |rtl_type: i32, rallies: &Plan| {
            let mut p = Params::default();
            p.set("RTL_TYPE", crate::autopilot::params::Value::Int(rtl_type))
                .unwrap();
            let mut c = ctx(0.0, &nav, &f, &p, &mission);
            c.rally = rallies;
            return_destination(&c).map(|d| d.point.xy())
        };
        let near = |v: Option<Vector2<f64>>, e: f64| {
            v.is_some_and(|v| (v - Vector2::new(0.0, e)).norm() < 0.01)
        };
        // 70 m east: the rally point 40 m east is 30 m off, home 70 m.
        assert!(near(dest(0, store.rally()), 40.0));
        assert!(near(dest(3, store.rally()), 40.0));
        assert!(near(dest(1, store.rally()), 40.0));
        assert!(near(dest(2, store.rally()), 0.0));
        assert!(near(dest(5, store.rally()), 40.0));
        // Without rally points: home, except 5, which lands where it is.
        assert!(near(dest(0, none.rally()), 0.0));
        assert!(near(dest(1, none.rally()), 0.0));
        assert_eq!(dest(5, none.rally()), None);
        // Nearer home than any rally point: home.
        let nav = nav_at(0.0, 10.0, -30.0);
        let p = Params::default();
        let mut c = ctx(0.0, &nav, &f, &p, &mission);
        c.rally = store.rally();
        assert!(return_destination(&c).is_some_and(|d| d.point.xy().norm() < 0.01));
    }

    #[test]
    fn do_jump_repeats_its_count_then_goes_on() {
        // A waypoint where the ship is, and a jump back to it twice.
        let store = MissionStore::with_mission(vec![
            at(MAV_CMD_NAV_WAYPOINT, [0.0; 4], 0.0, 0.0, 20.0),
            plain(MAV_CMD_DO_JUMP, [0.0, 2.0, 0.0, 0.0]),
        ]);
        let plan = store.mission();
        let (g, events) = run(plan, &nav_at(0.0, 0.0, -20.0), 10);
        assert_eq!(events, [Event::Reached(0); 3]);
        assert!(g.mission().finished());
        let (seq, state) = g.mission_status(plan, true);
        assert_eq!((seq, state), (1, MissionState::MISSION_STATE_COMPLETE));
    }

    #[test]
    fn a_jump_onto_itself_nan_altitudes_and_empty_plans_do_not_hang() {
        // Forever onto itself: bounded work per update, never finishing.
        let store =
            MissionStore::with_mission(vec![plain(MAV_CMD_DO_JUMP, [0.0, 1.0e9, 0.0, 0.0])]);
        let (g, events) = run(store.mission(), &nav_at(0.0, 0.0, -20.0), 5);
        assert!(events.is_empty() && !g.mission().finished());
        // Three times onto itself, then done.
        let store = MissionStore::with_mission(vec![plain(MAV_CMD_DO_JUMP, [0.0, 3.0, 0.0, 0.0])]);
        let (g, _) = run(store.mission(), &nav_at(0.0, 0.0, -20.0), 2);
        assert!(g.mission().finished());
        // A waypoint with no altitude is flown at this height.
        let store = MissionStore::with_mission(vec![at(
            MAV_CMD_NAV_WAYPOINT,
            [f32::NAN; 4],
            50.0,
            0.0,
            f32::NAN,
        )]);
        let (f, p) = (frame(), Params::default());
        let nav = nav_at(0.0, 0.0, -12.0);
        let mut g = Guidance::new();
        let c = ctx(0.0, &nav, &f, &p, store.mission());
        g.mission_start(&c, None);
        let sp = g.update(&c, &mut Vec::new()).expect("a setpoint");
        assert_eq!(sp.vertical, Vertical::Down(-12.0));
        assert!(sp.velocity_ne.x > 0.0);
        // No mission: a hold where it is.
        let empty = Plan::default();
        let (g, events) = run(&empty, &nav, 3);
        assert!(events.is_empty() && g.mission().finished());
        assert_eq!(
            g.mission_status(&empty, true).1,
            MissionState::MISSION_STATE_NO_MISSION
        );
    }

    #[test]
    fn touch_down_is_two_seconds_without_vertical_motion_low_down() {
        let (f, p, plan) = (frame(), Params::default(), Plan::default());
        let mut landing = Landing::at(Vector2::zeros());
        // Sinking at the landing speed: no touch-down.
        let mut nav = nav_at(0.0, 0.0, -2.0);
        nav.velocity.z = 0.25;
        for i in 0..50 {
            let (sp, down) = landing.update(&ctx(f64::from(i) * 0.1, &nav, &f, &p, &plan));
            assert!(!down);
            assert_eq!(sp.vertical, Vertical::Climb(-0.25));
        }
        // High up and still (a hover): no touch-down either.
        let still_high = nav_at(0.0, 0.0, -8.0);
        for i in 50..100 {
            assert!(
                !landing
                    .update(&ctx(f64::from(i) * 0.1, &still_high, &f, &p, &plan))
                    .1
            );
        }
        // Low and still: down after 2 s, reported once.
        let ground = nav_at(0.0, 0.0, -0.3);
        let mut reports = Vec::new();
        for i in 100..140 {
            if landing
                .update(&ctx(f64::from(i) * 0.1, &ground, &f, &p, &plan))
                .1
            {
                reports.push(i);
            }
        }
        assert_eq!(reports, [120]);
        assert!(landing.touched_down);
    }
}
