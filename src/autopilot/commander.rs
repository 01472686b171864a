//! The commander: arming, flight modes, the landed state and the
//! failsafes, as PX4's commander and its failsafe framework decide them
//! (`src/modules/commander/Commander.cpp`, `failsafe/failsafe.cpp`,
//! `HealthAndArmingChecks/`, `ModeUtil/mode_requirements.cpp`).
//!
//! Modes ([`Px4Mode::FLOWN`]): the stick modes MANUAL, ALTCTL, STABILIZED
//! and POSCTL need sticks that keep coming (MANUAL_CONTROL, PX4's
//! `mode_req_manual_control`); OFFBOARD needs an offboard stream
//! (`mode_req_offboard_signal`); HOLD, MISSION, RTL, LAND, TAKEOFF, ORBIT
//! and FOLLOW_TARGET are automatic. A mode that cannot run is refused with
//! PX4's "Switching to <mode> is currently not available" and the reason;
//! RTL, LAND, ORBIT and FOLLOW_TARGET cannot be armed in
//! (`mode_req_prevent_arming`).
//!
//! Failsafes: data-link loss, battery, geofence, and the two streams:
//! offboard loss in OFFBOARD (COM_OBL_RC_ACT) and stick loss
//! (NAV_RCL_ACT, except in the modes COM_RCL_EXCEPT names, and not if the
//! sticks were already missing at arming). A failsafe's mode falls back
//! as PX4's does when it cannot run: Position → Altitude → Stabilized
//! (these need sticks) → Hold → Return → Land (`FailsafeBase::getSelectedAction`).
//!
//! The commander only decides; it hands the decision to guidance as a
//! [`Transition`] that the next control period carries out (requests arrive
//! between periods, without the navigation state).

use std::time::Duration;

use mavlink::dialects::common::MavSeverity;

use super::orbit;
use super::{GeoPoint, LandedState, Outcome, Px4Mode, Request, SpeedKind};

/// What guidance is to start doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Transition {
    /// Hold where the ship can stop, or at a reposition target.
    Hold(Option<Reposition>),
    Takeoff {
        alt_msl_m: f64,
    },
    /// Fly the mission, from an item or where it was.
    Mission(Option<u16>),
    Rtl,
    Land,
    Idle,
    /// A stick mode or OFFBOARD: the setpoint comes from the streams.
    External,
    /// Circle a point (MAV_CMD_DO_ORBIT); `None`: around here, at the
    /// default radius and speed.
    Orbit(Option<OrbitRequest>),
    Follow,
}

/// A MAV_CMD_DO_ORBIT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitRequest {
    pub centre: GeoPoint,
    /// Signed: positive clockwise; `None` keeps the present one.
    pub radius_m: Option<f64>,
    pub speed_mps: Option<f64>,
}

/// A DO_MOTOR_TEST to start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorTest {
    pub channel: usize,
    /// 0 to 1.
    pub thrust: f32,
    pub duration: Duration,
}

/// A DO_REPOSITION target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reposition {
    pub target: GeoPoint,
    pub speed_mps: Option<f32>,
    pub yaw_deg: Option<f32>,
}

/// What a decision reads of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Situation {
    /// The estimator's pre-arm verdict and why not.
    pub estimator_healthy: bool,
    pub gps_ok: bool,
    /// State of charge, if a power module reports.
    pub battery: Option<f32>,
    pub battery_low_thr: f32,
    pub home_known: bool,
    pub mission_items: usize,
    /// Home (or, before home, here) + MIS_TAKEOFF_ALT: the lowest takeoff.
    pub takeoff_alt_msl: Option<f64>,
    /// MIS_TAKEOFF_ALT, for the words of a raised takeoff.
    pub takeoff_height_m: f32,
    /// The estimator has a local position (the position-controlled modes).
    pub position_ok: bool,
    /// Sticks keep coming (COM_RC_LOSS_T, COM_RC_IN_MODE).
    pub sticks: bool,
    /// An offboard stream keeps coming (COM_OF_LOSS_T).
    pub offboard: bool,
}

/// Failsafe conditions, each latched while it lasts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Failsafes {
    pub link_lost: bool,
    pub battery: BatteryLevel,
    pub fence: bool,
    pub offboard_lost: bool,
    pub sticks_lost: bool,
}

impl Failsafes {
    pub fn any(&self) -> bool {
        self.link_lost
            || self.fence
            || self.battery >= BatteryLevel::Critical
            || self.offboard_lost
            || self.sticks_lost
    }
}

/// PX4's battery warning levels (`battery_status.warning`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum BatteryLevel {
    #[default]
    Ok,
    Low,
    Critical,
    Emergency,
}

impl BatteryLevel {
    /// The level of a state of charge for the thresholds BAT_LOW_THR,
    /// BAT_CRIT_THR, BAT_EMERGEN_THR.
    pub fn of(remaining: f32, low: f32, critical: f32, emergency: f32) -> Self {
        if !remaining.is_finite() {
            BatteryLevel::Ok
        } else if remaining <= emergency {
            BatteryLevel::Emergency
        } else if remaining <= critical {
            BatteryLevel::Critical
        } else if remaining <= low {
            BatteryLevel::Low
        } else {
            BatteryLevel::Ok
        }
    }
}

/// A failsafe's action, as NAV_DLL_ACT, GF_ACTION and COM_LOW_BAT_ACT
/// number theirs (each differently).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    None,
    Warn,
    /// Fly on in a stick mode (Position, Altitude or Stabilized), if the
    /// sticks are there.
    Sticks(Px4Mode),
    Hold,
    Return,
    Land,
    /// Flight termination: the motors stop (PX4 cuts its outputs).
    Terminate,
}

impl Action {
    /// NAV_DLL_ACT: 0 none, 1 hold, 2 return, 3 land, 5 terminate,
    /// 6 lockdown (outputs off, as terminate here).
    pub fn of_link_loss(v: i32) -> Self {
        match v {
            1 => Action::Hold,
            2 => Action::Return,
            3 => Action::Land,
            5 | 6 => Action::Terminate,
            _ => Action::None,
        }
    }

    /// COM_OBL_RC_ACT: 0 Position, 1 Altitude, 2 Stabilized, 3 Return,
    /// 4 Land, 5 Hold, 6 Terminate, 7 Disarm (as terminate here).
    pub fn of_offboard_loss(v: i32) -> Self {
        match v {
            1 => Action::Sticks(Px4Mode::ALTCTL),
            2 => Action::Sticks(Px4Mode::STABILIZED),
            3 => Action::Return,
            4 => Action::Land,
            5 => Action::Hold,
            6 | 7 => Action::Terminate,
            _ => Action::Sticks(Px4Mode::POSCTL),
        }
    }

    /// GF_ACTION: 0 none, 1 warn, 2 hold, 3 return, 4 terminate, 5 land.
    pub fn of_fence(v: i32) -> Self {
        match v {
            1 => Action::Warn,
            2 => Action::Hold,
            3 => Action::Return,
            4 => Action::Terminate,
            5 => Action::Land,
            _ => Action::None,
        }
    }

    /// COM_LOW_BAT_ACT at a battery level: 0 warn; 2 land at critical;
    /// 3 return at critical and land at emergency (PX4 `failsafe.cpp`,
    /// `checkStateAndMode` battery section). Low only ever warns.
    pub fn of_battery(v: i32, level: BatteryLevel) -> Self {
        match (level, v) {
            (BatteryLevel::Ok, _) => Action::None,
            (BatteryLevel::Low, _) | (_, 0) => Action::Warn,
            (BatteryLevel::Critical, 3) => Action::Return,
            (BatteryLevel::Critical | BatteryLevel::Emergency, 2 | 3) => Action::Land,
            _ => Action::Warn,
        }
    }

    fn words(self) -> &'static str {
        match self {
            Action::None | Action::Warn => "",
            Action::Sticks(Px4Mode::ALTCTL) => ", switching to Altitude",
            Action::Sticks(Px4Mode::STABILIZED) => ", switching to Stabilized",
            Action::Sticks(_) => ", switching to Position",
            Action::Hold => ", holding",
            Action::Return => ", returning to launch",
            Action::Land => ", landing",
            Action::Terminate => ", terminating flight",
        }
    }
}

/// Arming, modes, landed state and failsafes.
#[derive(Debug, Clone, PartialEq)]
pub struct CommanderState {
    pub armed: bool,
    pub mode: Px4Mode,
    pub landed: LandedState,
    pub failsafes: Failsafes,
    /// When the ship last touched down (for COM_DISARM_LAND).
    landed_at: Option<Duration>,
    /// When the ship armed, as first seen by [`CommanderState::auto_disarm`]
    /// (for COM_DISARM_PRFLT).
    armed_at: Option<Duration>,
    /// Since it armed, a task asked it up or it left the ground (PX4
    /// `_have_taken_off_since_arming`, see [`CommanderState::auto_disarm`]).
    taken_off: bool,
    pending: Option<Transition>,
    /// What a SetMode(MISSION) or a mission item change asked of guidance.
    pending_current: Option<u16>,
    pending_speed: Option<(SpeedKind, Option<f32>)>,
    pending_home: Option<Option<GeoPoint>>,
    pending_roi: Option<Option<GeoPoint>>,
    pending_motor_test: Option<MotorTest>,
    /// The geofence is checked (DO_FENCE_ENABLE; on at boot).
    pub fence_enabled: bool,
    /// STATUSTEXTs to send, drained each period.
    texts: Vec<(MavSeverity, String)>,
    /// A mode was ever asked for: until then, sticks appearing while
    /// disarmed put the vehicle in POSCTL, as PX4 does
    /// (`Commander::manualControlCheck`).
    mode_chosen: bool,
}

impl Default for CommanderState {
    fn default() -> Self {
        Self::new()
    }
}

impl CommanderState {
    pub fn new() -> Self {
        CommanderState {
            armed: false,
            mode: Px4Mode::HOLD,
            landed: LandedState::OnGround,
            failsafes: Failsafes::default(),
            landed_at: None,
            armed_at: None,
            taken_off: false,
            pending: None,
            pending_current: None,
            pending_speed: None,
            pending_home: None,
            pending_roi: None,
            pending_motor_test: None,
            fence_enabled: true,
            texts: Vec::with_capacity(8),
            mode_chosen: false,
        }
    }

    pub fn take_transition(&mut self) -> Option<Transition> {
        self.pending.take()
    }

    pub fn take_mission_current(&mut self) -> Option<u16> {
        self.pending_current.take()
    }

    pub fn take_speed(&mut self) -> Option<(SpeedKind, Option<f32>)> {
        self.pending_speed.take()
    }

    pub fn take_home(&mut self) -> Option<Option<GeoPoint>> {
        self.pending_home.take()
    }

    pub fn take_roi(&mut self) -> Option<Option<GeoPoint>> {
        self.pending_roi.take()
    }

    pub fn take_motor_test(&mut self) -> Option<MotorTest> {
        self.pending_motor_test.take()
    }

    pub fn drain_texts(&mut self) -> std::vec::Drain<'_, (MavSeverity, String)> {
        self.texts.drain(..)
    }

    pub fn say(&mut self, severity: MavSeverity, text: impl Into<String>) {
        self.texts.push((severity, text.into()));
    }

    fn in_air(&self) -> bool {
        self.landed != LandedState::OnGround
    }

    /// Answers a request; the transition follows at the next period.
    pub fn request(&mut self, request: Request, s: &Situation) -> Outcome {
        match request {
            Request::Arm { force } => self.arm(force, s),
            Request::Disarm { force } => {
                if !self.armed {
                    return Outcome::Accepted;
                }
                if self.in_air() && !force {
                    // PX4 refuses a disarm in flight unless forced.
                    return Outcome::Denied("Disarming denied: not landed".into());
                }
                self.disarm("Disarmed by command");
                Outcome::Accepted
            }
            Request::Takeoff { alt_msl_m } => {
                if !self.armed {
                    return Outcome::Denied("Takeoff denied: disarmed".into());
                }
                if !alt_msl_m.is_finite() {
                    return Outcome::Denied("Takeoff denied: no altitude".into());
                }
                // A takeoff below home + MIS_TAKEOFF_ALT (MAVProxy's
                // `takeoff 15` is 15 m above mean sea level, possibly under
                // the ground) is raised to it and said, as PX4's navigator
                // did ("Using minimum takeoff altitude", MIS_TAKEOFF_ALT
                // being the minimum takeoff altitude); today's
                // `Takeoff::set_takeoff_position` (navigator/takeoff.cpp)
                // likewise never takes off lower than where the vehicle is,
                // and says so critically ("Already higher than takeoff
                // altitude").
                let alt_msl_m = match s.takeoff_alt_msl {
                    Some(lowest) if alt_msl_m < lowest => {
                        self.say(
                            MavSeverity::MAV_SEVERITY_CRITICAL,
                            format!(
                                "Using minimum takeoff altitude: {:.1} m",
                                s.takeoff_height_m
                            ),
                        );
                        lowest
                    }
                    _ => alt_msl_m,
                };
                self.set(Px4Mode::TAKEOFF, Transition::Takeoff { alt_msl_m });
                Outcome::Accepted
            }
            Request::Land => {
                self.set(Px4Mode::LAND, Transition::Land);
                Outcome::Accepted
            }
            Request::ReturnToLaunch => self.rtl(s),
            Request::SetMode(mode) => self.set_mode(mode, s),
            Request::Reposition {
                target,
                speed_mps,
                yaw_deg,
            } => {
                if !(target.lat_deg.is_finite()
                    && target.lon_deg.is_finite()
                    && target.alt_msl_m.is_finite())
                {
                    return Outcome::Denied("Reposition denied: invalid target".into());
                }
                if !self.armed {
                    return Outcome::Denied("Reposition denied: disarmed".into());
                }
                self.set(
                    Px4Mode::HOLD,
                    Transition::Hold(Some(Reposition {
                        target,
                        speed_mps,
                        yaw_deg,
                    })),
                );
                Outcome::Accepted
            }
            Request::ChangeSpeed { kind, speed_mps } => {
                self.pending_speed = Some((kind, speed_mps));
                Outcome::Accepted
            }
            Request::MissionStart { first, .. } => {
                // PX4 starts at param1 and ignores the last item.
                if s.mission_items == 0 {
                    return Outcome::Denied("Mission start denied: no mission".into());
                }
                self.set(Px4Mode::MISSION, Transition::Mission(Some(first)));
                Outcome::Accepted
            }
            Request::SetHome { position } => {
                self.pending_home = Some(position);
                Outcome::Accepted
            }
            Request::SetMissionCurrent(seq) => {
                self.pending_current = Some(seq);
                Outcome::Accepted
            }
            Request::Orbit {
                centre,
                radius_m,
                speed_mps,
            } => {
                if let Some(why) = missing_requirement(Px4Mode::ORBIT, s) {
                    return Outcome::Denied(not_available(Px4Mode::ORBIT, why));
                }
                if let Some(r) = radius_m
                    && !(orbit::RADIUS_MIN..=orbit::RADIUS_MAX).contains(&r.abs())
                {
                    // PX4's words (`FlightTaskOrbit::applyCommandParameters`).
                    return Outcome::Denied("Orbit radius limit exceeded".into());
                }
                self.mode_chosen = true;
                self.set(
                    Px4Mode::ORBIT,
                    Transition::Orbit(Some(OrbitRequest {
                        centre,
                        radius_m,
                        speed_mps,
                    })),
                );
                Outcome::Accepted
            }
            Request::Roi(roi) => {
                self.pending_roi = Some(roi);
                Outcome::Accepted
            }
            // No fence check while disabled; a breach being flagged ends
            // with it (the failsafe runs again if the ship is still out
            // when the fence comes back).
            Request::FenceEnable(on) => {
                self.fence_enabled = on;
                Outcome::Accepted
            }
            // PX4 (`Commander::handle_command_motor_test`, removed in 1.14
            // with the move to ACTUATOR_TEST, whose rule is the same):
            // denied while armed. On the ground too: a disarmed ship aloft
            // (a terminated flight) is no place for a motor test.
            Request::MotorTest {
                channel,
                thrust,
                duration,
            } => {
                if self.armed {
                    return Outcome::Denied("Motor test denied: armed".into());
                }
                if self.in_air() {
                    return Outcome::Denied("Motor test denied: not landed".into());
                }
                self.pending_motor_test = Some(MotorTest {
                    channel,
                    thrust,
                    duration,
                });
                Outcome::Accepted
            }
        }
    }

    /// Sticks came while disarmed and no mode was ever chosen: POSCTL, the
    /// mode a pilot with sticks starts in (PX4 `manualControlCheck`).
    pub fn sticks_appeared(&mut self) {
        if !self.armed && !self.mode_chosen && self.mode != Px4Mode::POSCTL {
            self.mode_chosen = true;
            self.set(Px4Mode::POSCTL, Transition::External);
        }
    }

    /// The pilot moved the sticks in an automatic mode or OFFBOARD
    /// (COM_RC_OVERRIDE): POSCTL, unless the battery's critical reaction
    /// is flying (PX4 excepts it).
    pub fn stick_takeover(&mut self, override_bits: i32) {
        let allowed = (self.mode.is_auto() && override_bits & 1 != 0)
            || (self.mode == Px4Mode::OFFBOARD && override_bits & 2 != 0);
        if allowed && self.armed && self.in_air() && self.failsafes.battery < BatteryLevel::Critical
        {
            self.set(Px4Mode::POSCTL, Transition::External);
            self.say(
                MavSeverity::MAV_SEVERITY_INFO,
                "Pilot took over using sticks",
            );
        }
    }

    fn set(&mut self, mode: Px4Mode, t: Transition) {
        self.mode = mode;
        self.pending = Some(t);
    }

    fn rtl(&mut self, s: &Situation) -> Outcome {
        if let Some(why) = missing_requirement(Px4Mode::RTL, s) {
            return Outcome::Denied(not_available(Px4Mode::RTL, why));
        }
        self.set(Px4Mode::RTL, Transition::Rtl);
        Outcome::Accepted
    }

    fn set_mode(&mut self, mode: Px4Mode, s: &Situation) -> Outcome {
        self.mode_chosen = true;
        if !Px4Mode::FLOWN.contains(&mode) {
            return Outcome::Denied(format!(
                "{} mode ({}/{}) is not supported by this airship",
                mode.name(),
                mode.main,
                mode.sub
            ));
        }
        if let Some(why) = missing_requirement(mode, s) {
            return Outcome::Denied(not_available(mode, why));
        }
        if mode == Px4Mode::TAKEOFF {
            // Checked above: the takeoff altitude is known.
            let alt_msl_m = s.takeoff_alt_msl.unwrap_or(f64::NAN);
            return self.request(Request::Takeoff { alt_msl_m }, s);
        }
        if self.mode != mode {
            let transition = match mode {
                Px4Mode::HOLD => Transition::Hold(None),
                Px4Mode::MISSION => Transition::Mission(None),
                Px4Mode::RTL => Transition::Rtl,
                Px4Mode::LAND => Transition::Land,
                Px4Mode::ORBIT => Transition::Orbit(None),
                Px4Mode::FOLLOW_TARGET => Transition::Follow,
                // The stick modes and OFFBOARD.
                _ => Transition::External,
            };
            self.set(mode, transition);
        }
        Outcome::Accepted
    }

    /// PX4's pre-arm checks that apply here; `force` (MAVLink's 21196)
    /// skips them.
    fn arm(&mut self, force: bool, s: &Situation) -> Outcome {
        if self.armed {
            return Outcome::Accepted;
        }
        if !force {
            if let Some(reason) = prearm_failure(s) {
                return Outcome::Denied(format!("Arming denied: {reason}"));
            }
            if self.in_air() {
                return Outcome::Denied("Arming denied: not landed".into());
            }
            if self.mode.prevents_arming() {
                return Outcome::Denied(format!(
                    "Arming denied: {} mode not suitable for arming",
                    self.mode.name()
                ));
            }
        }
        self.armed = true;
        self.landed_at = None;
        self.armed_at = None;
        self.taken_off = false;
        self.say(MavSeverity::MAV_SEVERITY_INFO, "Armed");
        Outcome::Accepted
    }

    pub fn disarm(&mut self, why: &str) {
        if self.armed {
            self.armed = false;
            self.say(MavSeverity::MAV_SEVERITY_INFO, why);
        }
        self.pending = Some(Transition::Idle);
        self.landed_at = None;
        self.armed_at = None;
        if self.mode != Px4Mode::HOLD {
            // PX4 falls back to a hold-like mode once landed and disarmed,
            // so a later arm does not fly off on the old task.
            self.mode = Px4Mode::HOLD;
        }
    }

    /// Guidance reports a touch-down.
    pub fn touched_down(&mut self, now: Duration) {
        if self.landed != LandedState::OnGround {
            self.say(MavSeverity::MAV_SEVERITY_INFO, "Landing detected");
        }
        self.landed = LandedState::OnGround;
        self.landed_at = Some(now);
    }

    /// The landed state from height above the ground while armed and flying
    /// a task, for a takeoff (PX4 also leaves "landed" on climbing away).
    pub fn update_landed(&mut self, height_m: f64, climbing_task: bool, landing_task: bool) {
        // A slow ship (the 52 m skyship) may need more than
        // COM_DISARM_PRFLT to rise a metre: asked up, it is taking off.
        self.taken_off |= self.armed && climbing_task;
        match self.landed {
            LandedState::OnGround if self.armed && climbing_task && height_m > 1.0 => {
                self.landed = if self.mode == Px4Mode::TAKEOFF {
                    LandedState::Takeoff
                } else {
                    LandedState::InAir
                };
                self.landed_at = None;
                self.taken_off = true;
            }
            LandedState::Takeoff if self.mode != Px4Mode::TAKEOFF => {
                self.landed = LandedState::InAir;
            }
            LandedState::InAir if landing_task => self.landed = LandedState::Landing,
            LandedState::Landing if !landing_task => self.landed = LandedState::InAir,
            _ => {}
        }
    }

    /// PX4's auto-disarm (`Commander::handleAutoDisarm`): once the ship
    /// has taken off since arming, `land_s` (COM_DISARM_LAND; negative:
    /// never) after touch-down; if it never took off, `preflight_s`
    /// (COM_DISARM_PRFLT; zero or negative: never) after arming. PX4 adds
    /// COM_SPOOLUP_TIME to the latter, the time its motors take to spin
    /// up; these thrusters have none. Taking off starts when a task asks
    /// the ship up ([`CommanderState::update_landed`]): PX4's own airship
    /// land detector calls an armed airship airborne at once
    /// (`AirshipLandDetector::_get_landed_state`), which would never let
    /// the preflight timeout act on an airship left armed on the ground.
    pub fn auto_disarm(&mut self, now: Duration, land_s: f32, preflight_s: f32) {
        if !self.armed {
            return;
        }
        let armed_at = *self.armed_at.get_or_insert(now);
        let since = |t: Duration| now.saturating_sub(t).as_secs_f32();
        if self.taken_off {
            if let Some(t) = self.landed_at
                && self.landed == LandedState::OnGround
                && land_s >= 0.0
                && since(t) >= land_s
            {
                self.disarm("Disarmed after landing");
            }
        } else if preflight_s > 0.0 && since(armed_at) >= preflight_s {
            // PX4's words: "Disarmed by " + `arm_disarm_reason_str`.
            self.disarm("Disarmed by auto preflight disarming");
        }
    }

    /// Takes a failsafe's action once, when its condition begins.
    pub fn failsafe(&mut self, action: Action, what: &str, s: &Situation) {
        let action = self.possible(action, s);
        let text = format!("Failsafe: {what}{}", action.words());
        let severity = if action == Action::Warn {
            MavSeverity::MAV_SEVERITY_WARNING
        } else {
            MavSeverity::MAV_SEVERITY_CRITICAL
        };
        self.say(severity, text);
        if !self.armed || !self.in_air() {
            return;
        }
        match action {
            Action::None | Action::Warn => {}
            Action::Sticks(mode) => self.set(mode, Transition::External),
            Action::Hold => self.set(Px4Mode::HOLD, Transition::Hold(None)),
            Action::Return => {
                if s.home_known && self.mode != Px4Mode::LAND {
                    self.set(Px4Mode::RTL, Transition::Rtl);
                } else {
                    self.set(Px4Mode::LAND, Transition::Land);
                }
            }
            Action::Land => self.set(Px4Mode::LAND, Transition::Land),
            Action::Terminate => self.disarm("Flight terminated"),
        }
    }
}

impl CommanderState {
    /// The action, or what PX4's failsafe falls back to when its mode
    /// cannot run: the stick modes without sticks hold
    /// (`FailsafeBase::getSelectedAction`).
    fn possible(&self, action: Action, s: &Situation) -> Action {
        match action {
            Action::Sticks(_) if !s.sticks => Action::Hold,
            a => a,
        }
    }
}

/// What a mode needs that is missing, in the words of PX4's mode checks
/// (`HealthAndArmingChecks/checks/modeCheck.cpp`); `None`: it can run.
pub fn missing_requirement(mode: Px4Mode, s: &Situation) -> Option<&'static str> {
    let position = matches!(
        mode,
        Px4Mode::ALTCTL
            | Px4Mode::POSCTL
            | Px4Mode::STABILIZED
            | Px4Mode::ORBIT
            | Px4Mode::FOLLOW_TARGET
            | Px4Mode::RTL
    );
    if mode.needs_sticks() && !s.sticks {
        Some("no manual control input")
    } else if mode == Px4Mode::OFFBOARD && !s.offboard {
        Some("no offboard signal")
    } else if mode == Px4Mode::MISSION && s.mission_items == 0 {
        Some("no valid mission available")
    } else if matches!(mode, Px4Mode::RTL | Px4Mode::FOLLOW_TARGET) && !s.home_known {
        Some("home position not set")
    } else if mode == Px4Mode::TAKEOFF && s.takeoff_alt_msl.is_none() {
        Some("no valid altitude estimate")
    } else if position && !s.position_ok {
        Some("no valid position estimate")
    } else {
        None
    }
}

/// PX4's refusal of a mode (`Commander::printRejectMode`) and the check
/// that failed (`ModeChecks`).
pub fn not_available(mode: Px4Mode, why: &str) -> String {
    format!(
        "Switching to {} is currently not available: {why}",
        mode.name()
    )
}

/// The first pre-arm check that fails, in PX4's words where it has them.
pub fn prearm_failure(s: &Situation) -> Option<&'static str> {
    if !s.gps_ok {
        Some("GPS fix too low")
    } else if !s.estimator_healthy {
        Some("estimator not ready")
    } else if s
        .battery
        .is_some_and(|r| r.is_nan() || r <= s.battery_low_thr)
    {
        Some("battery low")
    } else {
        None
    }
}

/// Whether a ground station has been silent longer than `timeout_s`
/// (PX4 counts only links that were once connected, so a vehicle with no
/// ground station ever does not trip it).
pub fn link_lost(last_heard: Option<Duration>, now: Duration, timeout_s: f64) -> bool {
    last_heard.is_some_and(|t| now.saturating_sub(t).as_secs_f64() > timeout_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok() -> Situation {
        Situation {
            estimator_healthy: true,
            gps_ok: true,
            battery: Some(0.9),
            battery_low_thr: 0.15,
            home_known: true,
            mission_items: 3,
            takeoff_alt_msl: Some(498.0),
            takeoff_height_m: 10.0,
            position_ok: true,
            sticks: false,
            offboard: false,
        }
    }

    #[test]
    fn arming_checks_and_takeoff_needs_arming() {
        let mut c = CommanderState::new();
        let bad = Situation {
            gps_ok: false,
            ..ok()
        };
        assert_eq!(
            c.request(Request::Arm { force: false }, &bad),
            Outcome::Denied("Arming denied: GPS fix too low".into())
        );
        let low = Situation {
            battery: Some(0.1),
            ..ok()
        };
        assert!(matches!(
            c.request(Request::Arm { force: false }, &low),
            Outcome::Denied(_)
        ));
        assert_eq!(
            c.request(Request::Takeoff { alt_msl_m: 500.0 }, &ok()),
            Outcome::Denied("Takeoff denied: disarmed".into())
        );
        assert_eq!(
            c.request(Request::Arm { force: true }, &bad),
            Outcome::Accepted
        );
        assert!(c.armed);
        assert_eq!(
            c.request(Request::Takeoff { alt_msl_m: 500.0 }, &ok()),
            Outcome::Accepted
        );
        assert_eq!(c.mode, Px4Mode::TAKEOFF);
        assert_eq!(
            c.take_transition(),
            Some(Transition::Takeoff { alt_msl_m: 500.0 })
        );
    }

    #[test]
    fn motor_tests_only_disarmed_on_the_ground_and_fence_switch() {
        let mut c = CommanderState::new();
        let test = Request::MotorTest {
            channel: 1,
            thrust: 0.3,
            duration: Duration::from_secs(2),
        };
        assert_eq!(c.request(test.clone(), &ok()), Outcome::Accepted);
        assert_eq!(
            c.take_motor_test(),
            Some(MotorTest {
                channel: 1,
                thrust: 0.3,
                duration: Duration::from_secs(2)
            })
        );
        c.request(Request::Arm { force: false }, &ok());
        assert_eq!(
            c.request(test.clone(), &ok()),
            Outcome::Denied("Motor test denied: armed".into())
        );
        c.update_landed(5.0, true, false);
        c.request(Request::Disarm { force: true }, &ok());
        assert_eq!(
            c.request(test, &ok()),
            Outcome::Denied("Motor test denied: not landed".into())
        );
        assert_eq!(c.take_motor_test(), None);

        assert!(c.fence_enabled, "on at boot");
        c.request(Request::FenceEnable(false), &ok());
        assert!(!c.fence_enabled);
        c.request(Request::FenceEnable(true), &ok());
        assert!(c.fence_enabled);
    }

    #[test]
    fn unsupported_modes_are_denied_and_disarm_in_air_needs_force() {
        let mut c = CommanderState::new();
        assert!(matches!(
            c.request(Request::SetMode(Px4Mode::MANUAL), &ok()),
            Outcome::Denied(_)
        ));
        assert!(matches!(
            c.request(Request::SetMode(Px4Mode::OFFBOARD), &ok()),
            Outcome::Denied(_)
        ));
        c.request(Request::Arm { force: false }, &ok());
        c.update_landed(5.0, true, false);
        assert_eq!(c.landed, LandedState::InAir);
        assert!(matches!(
            c.request(Request::Disarm { force: false }, &ok()),
            Outcome::Denied(_)
        ));
        assert_eq!(
            c.request(Request::Disarm { force: true }, &ok()),
            Outcome::Accepted
        );
        assert!(!c.armed);
    }

    #[test]
    fn stream_modes_need_their_streams_and_say_why_by_name() {
        let mut c = CommanderState::new();
        let with = |sticks, offboard| Situation {
            sticks,
            offboard,
            ..ok()
        };
        for (mode, name) in [
            (Px4Mode::POSCTL, "Position"),
            (Px4Mode::ALTCTL, "Altitude"),
            (Px4Mode::STABILIZED, "Stabilized"),
            (Px4Mode::MANUAL, "Manual"),
        ] {
            assert_eq!(
                c.request(Request::SetMode(mode), &with(false, true)),
                Outcome::Denied(format!(
                    "Switching to {name} is currently not available: no manual control input"
                ))
            );
            assert_eq!(
                c.request(Request::SetMode(mode), &with(true, false)),
                Outcome::Accepted
            );
            assert_eq!(
                (c.mode, c.take_transition()),
                (mode, Some(Transition::External))
            );
        }
        assert_eq!(
            c.request(Request::SetMode(Px4Mode::OFFBOARD), &with(true, false)),
            Outcome::Denied(
                "Switching to Offboard is currently not available: no offboard signal".into()
            )
        );
        assert_eq!(
            c.request(Request::SetMode(Px4Mode::OFFBOARD), &with(false, true)),
            Outcome::Accepted
        );
        // Return and Follow Target arm nothing: PX4 refuses to arm in them.
        c.request(Request::SetMode(Px4Mode::FOLLOW_TARGET), &ok());
        assert_eq!(
            c.request(Request::Arm { force: false }, &ok()),
            Outcome::Denied("Arming denied: Follow Target mode not suitable for arming".into())
        );
        assert!(matches!(
            c.request(Request::SetMode(Px4Mode::new(5, 0)), &ok()),
            Outcome::Denied(ref why) if why.starts_with("Acro mode")
        ));
    }

    #[test]
    fn stream_failsafes_fall_back_as_px4s_do() {
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.update_landed(20.0, true, false);
        c.take_transition();
        // Offboard lost, COM_OBL_RC_ACT 0 (Position): without sticks, Hold.
        c.failsafe(Action::of_offboard_loss(0), "no offboard signal", &ok());
        assert_eq!(c.mode, Px4Mode::HOLD);
        let texts: Vec<_> = c.drain_texts().map(|t| t.1).collect();
        assert_eq!(texts, ["Armed", "Failsafe: no offboard signal, holding"]);
        // With sticks, Position.
        let sticks = Situation {
            sticks: true,
            ..ok()
        };
        c.failsafe(Action::of_offboard_loss(0), "no offboard signal", &sticks);
        assert_eq!(
            (c.mode, c.take_transition()),
            (Px4Mode::POSCTL, Some(Transition::External))
        );
        assert_eq!(Action::of_offboard_loss(4), Action::Land);
        assert_eq!(Action::of_offboard_loss(7), Action::Terminate);
        // The pilot takes over an automatic mode with the sticks
        // (COM_RC_OVERRIDE bit 0), not OFFBOARD unless bit 1 is set.
        c.request(Request::SetMode(Px4Mode::HOLD), &sticks);
        c.stick_takeover(1);
        assert_eq!(c.mode, Px4Mode::POSCTL);
        c.request(
            Request::SetMode(Px4Mode::OFFBOARD),
            &Situation {
                offboard: true,
                ..sticks
            },
        );
        c.stick_takeover(1);
        assert_eq!(c.mode, Px4Mode::OFFBOARD);
        c.stick_takeover(3);
        assert_eq!(c.mode, Px4Mode::POSCTL);
    }

    #[test]
    fn sticks_put_a_fresh_vehicle_in_position_mode() {
        let mut c = CommanderState::new();
        c.sticks_appeared();
        assert_eq!(c.mode, Px4Mode::POSCTL);
        // Not once a mode was chosen.
        let mut c = CommanderState::new();
        c.request(Request::SetMode(Px4Mode::HOLD), &ok());
        c.sticks_appeared();
        assert_eq!(c.mode, Px4Mode::HOLD);
    }

    #[test]
    fn auto_disarm_waits_com_disarm_land() {
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.auto_disarm(Duration::from_secs(90), 2.0, 10.0);
        c.update_landed(5.0, true, false);
        c.touched_down(Duration::from_secs(100));
        // Flown: the preflight timeout no longer applies.
        c.auto_disarm(Duration::from_millis(101_900), 2.0, 10.0);
        assert!(c.armed);
        c.auto_disarm(Duration::from_millis(102_000), 2.0, 10.0);
        assert!(!c.armed);
        // −1: never.
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.update_landed(5.0, true, false);
        c.touched_down(Duration::ZERO);
        c.auto_disarm(Duration::from_secs(1000), -1.0, 10.0);
        assert!(c.armed);
    }

    #[test]
    fn auto_disarm_after_com_disarm_prflt_if_it_never_took_off() {
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.drain_texts().for_each(drop);
        c.auto_disarm(Duration::from_secs(50), 2.0, 10.0);
        c.auto_disarm(Duration::from_millis(59_900), 2.0, 10.0);
        assert!(c.armed);
        c.auto_disarm(Duration::from_secs(60), 2.0, 10.0);
        assert!(!c.armed);
        assert_eq!(
            c.drain_texts().map(|(_, t)| t).collect::<Vec<_>>(),
            ["Disarmed by auto preflight disarming"]
        );
        // Asked up (a takeoff) but still under a metre: taking off.
        c.request(Request::Arm { force: false }, &ok());
        c.auto_disarm(Duration::from_secs(60), 2.0, 10.0);
        c.update_landed(0.3, true, false);
        c.auto_disarm(Duration::from_secs(75), 2.0, 10.0);
        assert!(c.armed);
        c.disarm("test");
        // Armed again: the timeout starts afresh; 0 disables it.
        c.request(Request::Arm { force: false }, &ok());
        c.auto_disarm(Duration::from_secs(61), 2.0, 10.0);
        c.auto_disarm(Duration::from_secs(70), 2.0, 10.0);
        assert!(c.armed);
        c.auto_disarm(Duration::from_secs(500), 2.0, 0.0);
        assert!(c.armed);
    }

    #[test]
    fn a_takeoff_below_the_minimum_is_raised_to_it_and_said() {
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.drain_texts().for_each(drop);
        // MAVProxy's `takeoff 15`: 15 m above mean sea level, home at 488.
        assert_eq!(
            c.request(Request::Takeoff { alt_msl_m: 15.0 }, &ok()),
            Outcome::Accepted
        );
        assert_eq!(
            c.take_transition(),
            Some(Transition::Takeoff { alt_msl_m: 498.0 })
        );
        let texts: Vec<_> = c.drain_texts().collect();
        assert_eq!(
            texts,
            [(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "Using minimum takeoff altitude: 10.0 m".to_string()
            )]
        );
        // Above the minimum: as asked, silently.
        c.request(Request::Takeoff { alt_msl_m: 520.0 }, &ok());
        assert_eq!(
            c.take_transition(),
            Some(Transition::Takeoff { alt_msl_m: 520.0 })
        );
        assert_eq!(c.drain_texts().count(), 0);
    }

    #[test]
    fn failsafe_actions_and_timers() {
        assert!(!link_lost(None, Duration::from_secs(1000), 10.0));
        assert!(!link_lost(
            Some(Duration::from_secs(5)),
            Duration::from_secs(15),
            10.0
        ));
        assert!(link_lost(
            Some(Duration::from_secs(5)),
            Duration::from_millis(15_001),
            10.0
        ));
        assert_eq!(Action::of_link_loss(2), Action::Return);
        assert_eq!(Action::of_fence(2), Action::Hold);
        assert_eq!(
            Action::of_battery(3, BatteryLevel::Critical),
            Action::Return
        );
        assert_eq!(Action::of_battery(3, BatteryLevel::Emergency), Action::Land);
        assert_eq!(Action::of_battery(0, BatteryLevel::Emergency), Action::Warn);
        assert_eq!(
            BatteryLevel::of(0.06, 0.15, 0.07, 0.05),
            BatteryLevel::Critical
        );
        assert_eq!(
            BatteryLevel::of(f32::NAN, 0.15, 0.07, 0.05),
            BatteryLevel::Ok
        );

        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.update_landed(20.0, true, false);
        c.take_transition();
        c.failsafe(Action::Return, "no connection to the ground station", &ok());
        assert_eq!(c.mode, Px4Mode::RTL);
        assert_eq!(c.take_transition(), Some(Transition::Rtl));
        let texts: Vec<_> = c.drain_texts().map(|t| t.1).collect();
        assert!(texts.iter().any(|t| t.contains("returning")));
        // Without a home, a return becomes a landing.
        let mut c2 = c.clone();
        c2.failsafe(
            Action::Return,
            "x",
            &Situation {
                home_known: false,
                ..ok()
            },
        );
        assert_eq!(c2.mode, Px4Mode::LAND);
    }
}
