//! The commander: arming, flight modes, the landed state and the
//! failsafes, as PX4's commander and its failsafe framework decide them
//! (`src/modules/commander/Commander.cpp`, `failsafe/failsafe.cpp`,
//! `HealthAndArmingChecks/`), for a vehicle with no RC: every mode is an
//! automatic one.
//!
//! Modes: HOLD (AUTO/LOITER) and POSCTL both hold position (there are no
//! sticks to fly POSCTL with, so it behaves as a hold and says so), MISSION,
//! RTL, LAND, TAKEOFF. MANUAL, ALTCTL, STABILIZED, ACRO need sticks and
//! OFFBOARD a setpoint stream this vehicle does not take: those are denied.
//!
//! The commander only decides; it hands the decision to guidance as a
//! [`Transition`] that the next control period carries out (requests arrive
//! between periods, without the navigation state).

use std::time::Duration;

use mavlink::dialects::common::MavSeverity;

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
    pub takeoff_alt_msl: Option<f64>,
}

/// Failsafe conditions, each latched while it lasts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Failsafes {
    pub link_lost: bool,
    pub battery: BatteryLevel,
    pub fence: bool,
}

impl Failsafes {
    pub fn any(&self) -> bool {
        self.link_lost || self.fence || self.battery >= BatteryLevel::Critical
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
    pending: Option<Transition>,
    /// What a SetMode(MISSION) or a mission item change asked of guidance.
    pending_current: Option<u16>,
    pending_speed: Option<(SpeedKind, Option<f32>)>,
    pending_home: Option<Option<GeoPoint>>,
    /// STATUSTEXTs to send, drained each period.
    texts: Vec<(MavSeverity, String)>,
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
            pending: None,
            pending_current: None,
            pending_speed: None,
            pending_home: None,
            texts: Vec::with_capacity(8),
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
        }
    }

    fn set(&mut self, mode: Px4Mode, t: Transition) {
        self.mode = mode;
        self.pending = Some(t);
    }

    fn rtl(&mut self, s: &Situation) -> Outcome {
        if !s.home_known {
            return Outcome::Denied("Return denied: no home position".into());
        }
        self.set(Px4Mode::RTL, Transition::Rtl);
        Outcome::Accepted
    }

    fn set_mode(&mut self, mode: Px4Mode, s: &Situation) -> Outcome {
        match mode {
            Px4Mode::HOLD | Px4Mode::POSCTL => {
                if self.mode != mode {
                    self.set(mode, Transition::Hold(None));
                }
                Outcome::Accepted
            }
            Px4Mode::MISSION => {
                if s.mission_items == 0 {
                    return Outcome::Denied("Mission mode denied: no mission".into());
                }
                if self.mode != Px4Mode::MISSION {
                    self.set(Px4Mode::MISSION, Transition::Mission(None));
                }
                Outcome::Accepted
            }
            Px4Mode::RTL => self.rtl(s),
            Px4Mode::LAND => {
                self.set(Px4Mode::LAND, Transition::Land);
                Outcome::Accepted
            }
            Px4Mode::TAKEOFF => match s.takeoff_alt_msl {
                Some(alt_msl_m) => self.request(Request::Takeoff { alt_msl_m }, s),
                None => Outcome::Denied("Takeoff denied: no position estimate".into()),
            },
            other => Outcome::Denied(format!(
                "Mode {}/{} is not supported by this airship",
                other.main, other.sub
            )),
        }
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
        }
        self.armed = true;
        self.landed_at = None;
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
        match self.landed {
            LandedState::OnGround if self.armed && climbing_task && height_m > 1.0 => {
                self.landed = if self.mode == Px4Mode::TAKEOFF {
                    LandedState::Takeoff
                } else {
                    LandedState::InAir
                };
                self.landed_at = None;
            }
            LandedState::Takeoff if self.mode != Px4Mode::TAKEOFF => {
                self.landed = LandedState::InAir;
            }
            LandedState::InAir if landing_task => self.landed = LandedState::Landing,
            LandedState::Landing if !landing_task => self.landed = LandedState::InAir,
            _ => {}
        }
    }

    /// Disarms COM_DISARM_LAND seconds after touch-down (negative: never).
    pub fn auto_disarm(&mut self, now: Duration, disarm_after_s: f32) {
        if !(self.armed && self.landed == LandedState::OnGround && disarm_after_s >= 0.0) {
            return;
        }
        if let Some(t) = self.landed_at
            && now.saturating_sub(t).as_secs_f32() >= disarm_after_s
        {
            self.disarm("Disarmed after landing");
        }
    }

    /// Takes a failsafe's action once, when its condition begins.
    pub fn failsafe(&mut self, action: Action, what: &str, s: &Situation) {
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
    fn auto_disarm_waits_com_disarm_land() {
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.update_landed(5.0, true, false);
        c.touched_down(Duration::from_secs(100));
        c.auto_disarm(Duration::from_millis(101_900), 2.0);
        assert!(c.armed);
        c.auto_disarm(Duration::from_millis(102_000), 2.0);
        assert!(!c.armed);
        // −1: never.
        let mut c = CommanderState::new();
        c.request(Request::Arm { force: false }, &ok());
        c.touched_down(Duration::ZERO);
        c.auto_disarm(Duration::from_secs(1000), -1.0);
        assert!(c.armed);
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
