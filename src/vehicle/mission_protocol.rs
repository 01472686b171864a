//! The mission protocol (mavlink-devguide `en/services/mission.md`) for the
//! three plan types, missions, geofences and rally points, over the
//! [`MissionStore`] guidance reads them from.
//!
//! Upload: MISSION_COUNT → MISSION_REQUEST_INT(0) ↔ MISSION_ITEM_INT(0) … →
//! MISSION_ACK. Items are checked as they arrive; the new plan replaces the
//! stored one only once the last item is in, so an upload that fails, is
//! cancelled or stops halfway leaves the old plan untouched ("Mission update
//! must be robust"). Download: MISSION_REQUEST_LIST → MISSION_COUNT, then
//! MISSION_REQUEST_INT (or the legacy MISSION_REQUEST) ↔ MISSION_ITEM_INT
//! (or MISSION_ITEM, as asked) until the peer's MISSION_ACK; a download
//! serves a copy of the plan taken at its start, so an upload finishing
//! meanwhile cannot mix two plans.
//!
//! Choices where the spec leaves room:
//! - Uploads are accepted while flying, also of the mission being flown, as
//!   PX4 does; the plan's `id` changes, which tells guidance to restart.
//! - One upload at a time: a MISSION_COUNT from another partner while one
//!   runs gets MAV_MISSION_DENIED ("not accepting mission commands from this
//!   communication partner"). The same partner sending a new MISSION_COUNT
//!   starts over.
//! - Partial uploads and downloads (MISSION_WRITE_PARTIAL_LIST,
//!   MISSION_REQUEST_PARTIAL_LIST) are refused with MAV_MISSION_UNSUPPORTED:
//!   the spec does not standardise them and atomic replacement excludes them.
// Input from files and the network reaches this module: no unwrap, expect,
// panic or unchecked indexing outside its tests (issue 18).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::indexing_slicing,
        clippy::panic
    )
)]
// MISSION_ITEM, MISSION_REQUEST and MISSION_SET_CURRENT are deprecated in
// the MAVLink definitions but still sent by ground stations (QGroundControl,
// MAVSDK) and must be answered; the `_INT` frames are deprecated in favour
// of their plain names in COMMAND_INT, yet MAVSDK only accepts downloaded
// waypoints in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (`mission_impl.cpp`).
#![allow(deprecated)]

use std::time::Duration;

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_CURRENT_DATA, MISSION_ITEM_DATA,
    MISSION_ITEM_INT_DATA, MISSION_ITEM_REACHED_DATA, MISSION_REQUEST_DATA,
    MISSION_REQUEST_INT_DATA, MavMessage, MavMissionResult, MavMissionType, MavSeverity,
    MissionState,
};

use super::mission_items::{
    Incoming, check_plan, check_reach, empty_circles, float_frame, int_frame, mission_type,
    plan_type, validate,
};
use super::reach::Reach;
use super::status_text::push_status;
use super::{Identity, Outgoing, Route, Sender};
use crate::autopilot::plan::{ItemFrame, MissionItem, MissionStore, Plan, PlanType};
use crate::autopilot::{Commander, Outcome, Px4Mode, Request, VehicleStatus};

/// Spec, "Timeouts and Retries": the vehicle re-requests an item after
/// 250 ms and gives up after 5 retries.
pub const ITEM_TIMEOUT: Duration = Duration::from_millis(250);
pub const MAX_RETRIES: u8 = 5;
/// A download nobody continues is forgotten after this (PX4's
/// MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT, `mavlink_mission.h`).
pub const DOWNLOAD_TIMEOUT: Duration = Duration::from_secs(5);
/// MAV_COMP_ID_MISSIONPLANNER: PX4 also takes mission messages addressed to
/// it (`CHECK_SYSID_COMPID_MISSION`).
const MISSION_PLANNER: u8 = 190;

/// MISSION_ITEM_REACHED, sent to every link when guidance reaches an item.
pub fn reached(seq: u16) -> MavMessage {
    MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq })
}

/// MISSION_CURRENT with the plan ids and the mission_state extension that
/// MAVSDK reads to tell a finished mission (`mission_impl.cpp`).
pub fn mission_current(seq: u16, vehicle: &VehicleStatus, store: &MissionStore) -> MavMessage {
    let count = store.mission().items.len() as u16;
    // PX4 counts takeoff and land as part of flying a mission
    // (`MavlinkMissionManager::update_mission_state`): 1 active, 2 suspended.
    let active = [Px4Mode::MISSION, Px4Mode::TAKEOFF, Px4Mode::LAND].contains(&vehicle.mode);
    MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
        seq,
        // PX4 sends UINT16_MAX for "no mission".
        total: if count == 0 { u16::MAX } else { count },
        mission_state: if count == 0 {
            MissionState::MISSION_STATE_NO_MISSION
        } else {
            vehicle.mission_state
        },
        mission_mode: if active { 1 } else { 2 },
        mission_id: store.mission().id,
        fence_id: store.fence().id,
        rally_points_id: store.rally().id,
    })
}

/// Sets the current mission item through the commander (MISSION_SET_CURRENT
/// and MAV_CMD_DO_SET_MISSION_CURRENT). On success, the MISSION_CURRENT to
/// broadcast at once: MAVSDK waits for one with the new seq
/// (`SetCurrentWorkItem` in `mavlink_mission_transfer_client.cpp`).
pub fn set_current(
    seq: u16,
    vehicle: &VehicleStatus,
    store: &MissionStore,
    commander: &mut dyn Commander,
) -> Result<MavMessage, String> {
    let count = store.mission().items.len();
    if usize::from(seq) >= count {
        return Err(format!(
            "Mission item {seq} is not in the mission ({count} items)"
        ));
    }
    match commander.request(Request::SetMissionCurrent(seq)) {
        Outcome::Accepted | Outcome::InProgress => Ok(mission_current(seq, vehicle, store)),
        Outcome::Denied(reason) | Outcome::Failed(reason) => Err(reason),
        Outcome::Unsupported => Err("Setting the current mission item is not supported".into()),
    }
}
#[derive(Debug)]
struct Upload {
    partner: Sender,
    plan: PlanType,
    count: u16,
    items: Vec<MissionItem>,
    current: u16,
    /// Request with the legacy MISSION_REQUEST: the partner answered
    /// MISSION_REQUEST_INT with MAV_MISSION_UNSUPPORTED (PX4 switches the
    /// same way, `handle_mission_ack`).
    legacy: bool,
    requested_at: Duration,
    retries: u8,
}

#[derive(Debug)]
struct Download {
    partner: Sender,
    plan: PlanType,
    snapshot: Plan,
    current: u16,
    touched: Duration,
}

/// The last upload that completed, so a repeat of its final item (our
/// MISSION_ACK was lost) is answered with the same ACK (PX4 does the same).
#[derive(Debug)]
struct Completed {
    partner: Sender,
    plan: PlanType,
    count: u16,
    id: u32,
}

/// The mission protocol on every link, over one [`MissionStore`].
#[derive(Debug)]
pub struct MissionServer {
    identity: Identity,
    store: MissionStore,
    upload: Option<Upload>,
    downloads: Vec<Download>,
    completed: Option<Completed>,
}

impl MissionServer {
    pub fn new(identity: Identity) -> Self {
        MissionServer {
            identity,
            store: MissionStore::default(),
            upload: None,
            downloads: Vec::new(),
            completed: None,
        }
    }

    pub fn store(&self) -> &MissionStore {
        &self.store
    }

    /// The plans, to set them directly in other modules' tests.
    #[cfg(test)]
    pub(crate) fn store_mut(&mut self) -> &mut MissionStore {
        &mut self.store
    }

    fn addressed(&self, system: u8, component: u8) -> bool {
        self.identity.addressed(
            system,
            if component == MISSION_PLANNER {
                0
            } else {
                component
            },
        )
    }

    /// Handles the mission messages; false for any other message.
    #[expect(
        clippy::too_many_arguments,
        reason = "each is a different thing the protocol reads or writes; a struct of them would be taken apart at once"
    )]
    pub fn handle(
        &mut self,
        now: Duration,
        from: Sender,
        message: &MavMessage,
        vehicle: &VehicleStatus,
        reach: &Reach,
        commander: &mut dyn Commander,
        out: &mut Vec<Outgoing>,
    ) -> bool {
        use MavMessage::*;
        match message {
            MISSION_COUNT(m) if self.addressed(m.target_system, m.target_component) => {
                self.count(now, from, m.count, m.mission_type, out);
            }
            MISSION_ITEM_INT(m) if self.addressed(m.target_system, m.target_component) => {
                self.item(now, from, &Incoming::from_int(m), reach, out);
            }
            MISSION_ITEM(m) if self.addressed(m.target_system, m.target_component) => {
                self.item(now, from, &Incoming::from_float(m), reach, out);
            }
            MISSION_REQUEST_LIST(m) if self.addressed(m.target_system, m.target_component) => {
                self.request_list(now, from, m.mission_type, vehicle, out);
            }
            MISSION_REQUEST_INT(m) if self.addressed(m.target_system, m.target_component) => {
                self.request_item(now, from, m.seq, m.mission_type, true, out);
            }
            MISSION_REQUEST(m) if self.addressed(m.target_system, m.target_component) => {
                self.request_item(now, from, m.seq, m.mission_type, false, out);
            }
            MISSION_ACK(m) if self.addressed(m.target_system, m.target_component) => {
                self.peer_ack(now, from, m.mavtype, m.mission_type, out);
            }
            MISSION_CLEAR_ALL(m) if self.addressed(m.target_system, m.target_component) => {
                self.clear(from, m.mission_type, out);
            }
            MISSION_SET_CURRENT(m) if self.addressed(m.target_system, m.target_component) => {
                // Spec, "Set Current Mission Item": success and failure are
                // both broadcast, as MISSION_CURRENT or STATUSTEXT.
                match set_current(m.seq, vehicle, &self.store, commander) {
                    Ok(current) => out.push(Outgoing::all(current)),
                    Err(reason) => {
                        push_status(out, Route::All, MavSeverity::MAV_SEVERITY_WARNING, &reason);
                    }
                }
            }
            MISSION_WRITE_PARTIAL_LIST(m)
                if self.addressed(m.target_system, m.target_component) =>
            {
                ack(
                    out,
                    from,
                    m.mission_type,
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    0,
                );
            }
            MISSION_REQUEST_PARTIAL_LIST(m)
                if self.addressed(m.target_system, m.target_component) =>
            {
                ack(
                    out,
                    from,
                    m.mission_type,
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    0,
                );
            }
            MISSION_COUNT(_)
            | MISSION_ITEM_INT(_)
            | MISSION_ITEM(_)
            | MISSION_REQUEST_LIST(_)
            | MISSION_REQUEST_INT(_)
            | MISSION_REQUEST(_)
            | MISSION_ACK(_)
            | MISSION_CLEAR_ALL(_)
            | MISSION_SET_CURRENT(_)
            | MISSION_WRITE_PARTIAL_LIST(_)
            | MISSION_REQUEST_PARTIAL_LIST(_) => {}
            _ => return false,
        }
        true
    }

    /// Re-requests items that did not come, gives up uploads after the
    /// retries, and forgets abandoned downloads.
    pub fn tick(&mut self, now: Duration, out: &mut Vec<Outgoing>) {
        if let Some(upload) = &mut self.upload
            && now.saturating_sub(upload.requested_at) >= ITEM_TIMEOUT
        {
            if upload.retries >= MAX_RETRIES {
                let reason = format!(
                    "{:?} upload timed out waiting for item {} of {}; the previous plan is kept",
                    upload.plan,
                    upload.items.len(),
                    upload.count
                );
                ack(
                    out,
                    upload.partner,
                    mission_type(upload.plan),
                    MavMissionResult::MAV_MISSION_ERROR,
                    0,
                );
                push_status(
                    out,
                    Route::Link(upload.partner.link),
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &reason,
                );
                self.upload = None;
            } else {
                upload.retries += 1;
                request(out, upload, now);
            }
        }
        self.downloads
            .retain(|d| now.saturating_sub(d.touched) < DOWNLOAD_TIMEOUT);
    }

    fn count(
        &mut self,
        now: Duration,
        from: Sender,
        count: u16,
        t: MavMissionType,
        out: &mut Vec<Outgoing>,
    ) {
        let Some(plan) = plan_type(t) else {
            ack(out, from, t, MavMissionResult::MAV_MISSION_INVALID, 0);
            return;
        };
        if let Some(upload) = &mut self.upload {
            if upload.partner != from {
                ack(out, from, t, MavMissionResult::MAV_MISSION_DENIED, 0);
                return;
            }
            if upload.plan == plan && upload.count == count && upload.items.is_empty() {
                // The same MISSION_COUNT again: our request was lost.
                request(out, upload, now);
                return;
            }
        }
        self.upload = None;
        if count > plan.capacity() {
            ack(out, from, t, MavMissionResult::MAV_MISSION_NO_SPACE, 0);
            return;
        }
        if count == 0 {
            // Spec: uploading an empty plan clears it.
            self.store.set(plan, Vec::new(), 0);
            self.completed = None;
            ack(out, from, t, MavMissionResult::MAV_MISSION_ACCEPTED, 0);
            return;
        }
        let upload = self.upload.insert(Upload {
            partner: from,
            plan,
            count,
            items: Vec::with_capacity(usize::from(count)),
            current: 0,
            legacy: false,
            requested_at: now,
            retries: 0,
        });
        request(out, upload, now);
    }

    fn item(
        &mut self,
        now: Duration,
        from: Sender,
        item: &Incoming,
        reach: &Reach,
        out: &mut Vec<Outgoing>,
    ) {
        let Some(upload) = &mut self.upload else {
            match &self.completed {
                Some(c)
                    if c.partner == from
                        && plan_type(item.mission_type) == Some(c.plan)
                        && item.seq + 1 == c.count =>
                {
                    ack(
                        out,
                        from,
                        item.mission_type,
                        MavMissionResult::MAV_MISSION_ACCEPTED,
                        c.id,
                    );
                }
                _ => ack(
                    out,
                    from,
                    item.mission_type,
                    MavMissionResult::MAV_MISSION_ERROR,
                    0,
                ),
            }
            return;
        };
        if upload.partner != from {
            ack(
                out,
                from,
                item.mission_type,
                MavMissionResult::MAV_MISSION_DENIED,
                0,
            );
            return;
        }
        if plan_type(item.mission_type) != Some(upload.plan) {
            let reason = format!(
                "Item {} is a {:?} item in a {:?} upload",
                item.seq, item.mission_type, upload.plan
            );
            self.fail(out, MavMissionResult::MAV_MISSION_ERROR, &reason);
            return;
        }
        let expected = upload.items.len() as u16;
        if item.seq != expected {
            // Spec: an out-of-sequence item is dropped and the expected one
            // re-requested. A late copy of the previous item needs nothing:
            // the request for the expected one is already out, and asking
            // again would make the sender count a retry.
            if item.seq + 1 != expected {
                request(out, upload, now);
            }
            return;
        }
        let checked = validate(upload.plan, upload.count, item)
            .and_then(|stored| check_reach(upload.plan, item.seq, &stored, reach).map(|()| stored));
        match checked {
            Err(rejection) => self.fail(out, rejection.result, &rejection.reason),
            Ok(stored) => {
                if item.current {
                    upload.current = item.seq;
                }
                upload.items.push(stored);
                upload.retries = 0;
                if upload.items.len() < usize::from(upload.count) {
                    request(out, upload, now);
                    return;
                }
                let Some(Upload {
                    partner,
                    plan,
                    count,
                    items,
                    current,
                    ..
                }) = self.upload.take()
                else {
                    return;
                };
                if let Err(rejection) = check_plan(plan, &items) {
                    refuse(out, partner, plan, rejection.result, &rejection.reason);
                    return;
                }
                // To every link, as PX4's log messages go.
                for seq in empty_circles(plan, &items) {
                    push_status(
                        out,
                        Route::All,
                        MavSeverity::MAV_SEVERITY_INFO,
                        &format!("Fence item {seq}: a circle of no radius, ignored"),
                    );
                }
                let id = self.store.set(plan, items, current);
                self.completed = Some(Completed {
                    partner,
                    plan,
                    count,
                    id,
                });
                ack(
                    out,
                    partner,
                    mission_type(plan),
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                    id,
                );
            }
        }
    }

    /// Ends the upload with an error; the stored plan is untouched.
    fn fail(&mut self, out: &mut Vec<Outgoing>, result: MavMissionResult, reason: &str) {
        if let Some(upload) = self.upload.take() {
            refuse(out, upload.partner, upload.plan, result, reason);
        }
    }

    fn request_list(
        &mut self,
        now: Duration,
        from: Sender,
        t: MavMissionType,
        vehicle: &VehicleStatus,
        out: &mut Vec<Outgoing>,
    ) {
        let Some(plan) = plan_type(t) else {
            ack(out, from, t, MavMissionResult::MAV_MISSION_INVALID, 0);
            return;
        };
        let snapshot = self.store.plan(plan).clone();
        let current = match plan {
            PlanType::Mission if usize::from(vehicle.mission_current) < snapshot.items.len() => {
                vehicle.mission_current
            }
            _ => snapshot.current,
        };
        out.push(Outgoing::to(
            from.link,
            MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count: snapshot.items.len() as u16,
                target_system: from.system_id,
                target_component: from.component_id,
                mission_type: t,
                opaque_id: snapshot.id,
            }),
        ));
        self.downloads.retain(|d| d.partner != from);
        if !snapshot.items.is_empty() {
            self.downloads.push(Download {
                partner: from,
                plan,
                snapshot,
                current,
                touched: now,
            });
        }
    }

    fn request_item(
        &mut self,
        now: Duration,
        from: Sender,
        seq: u16,
        t: MavMissionType,
        int: bool,
        out: &mut Vec<Outgoing>,
    ) {
        // A request outside a download is ignored, as PX4 does ("some OSDs
        // have buggy mission protocol implementations").
        let Some(i) = self
            .downloads
            .iter()
            .position(|d| d.partner == from && plan_type(t) == Some(d.plan))
        else {
            return;
        };
        let Some(download) = self.downloads.get_mut(i) else {
            return;
        };
        download.touched = now;
        let Some(item) = download.snapshot.items.get(usize::from(seq)) else {
            ack(
                out,
                from,
                t,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                0,
            );
            self.downloads.remove(i);
            return;
        };
        let current = u8::from(seq == download.current);
        let message = if int {
            MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                param1: item.params[0],
                param2: item.params[1],
                param3: item.params[2],
                param4: item.params[3],
                x: item.x,
                y: item.y,
                z: item.z,
                seq,
                command: item.command,
                target_system: from.system_id,
                target_component: from.component_id,
                frame: int_frame(item.frame),
                current,
                autocontinue: u8::from(item.autocontinue),
                mission_type: t,
            })
        } else {
            let (x, y) = match item.frame {
                ItemFrame::Mission => (item.x as f32, item.y as f32),
                _ => (item.lat_deg() as f32, item.lon_deg() as f32),
            };
            MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
                param1: item.params[0],
                param2: item.params[1],
                param3: item.params[2],
                param4: item.params[3],
                x,
                y,
                z: item.z,
                seq,
                command: item.command,
                target_system: from.system_id,
                target_component: from.component_id,
                frame: float_frame(item.frame),
                current,
                autocontinue: u8::from(item.autocontinue),
                mission_type: t,
            })
        };
        out.push(Outgoing::to(from.link, message));
    }

    /// A MISSION_ACK from the peer: the end of its download, or (during our
    /// upload from it) a cancellation or error, which ends the upload and
    /// keeps the stored plan (spec, "Canceling Operations").
    fn peer_ack(
        &mut self,
        now: Duration,
        from: Sender,
        result: MavMissionResult,
        t: MavMissionType,
        out: &mut Vec<Outgoing>,
    ) {
        if let Some(upload) = &mut self.upload
            && upload.partner == from
            && plan_type(t) == Some(upload.plan)
        {
            if result == MavMissionResult::MAV_MISSION_UNSUPPORTED && !upload.legacy {
                upload.legacy = true;
                request(out, upload, now);
            } else {
                self.upload = None;
            }
            return;
        }
        self.downloads
            .retain(|d| !(d.partner == from && plan_type(t) == Some(d.plan)));
    }

    fn clear(&mut self, from: Sender, t: MavMissionType, out: &mut Vec<Outgoing>) {
        let plans = match plan_type(t) {
            Some(plan) => vec![plan],
            None => PlanType::ALL.to_vec(),
        };
        for plan in plans {
            self.store.set(plan, Vec::new(), 0);
        }
        self.completed = None;
        ack(out, from, t, MavMissionResult::MAV_MISSION_ACCEPTED, 0);
    }
}

/// The refusal of an upload: its MISSION_ACK and why, to the partner.
fn refuse(
    out: &mut Vec<Outgoing>,
    partner: Sender,
    plan: PlanType,
    result: MavMissionResult,
    reason: &str,
) {
    ack(out, partner, mission_type(plan), result, 0);
    let text = format!("{reason}; the previous {plan:?} plan is kept");
    push_status(
        out,
        Route::Link(partner.link),
        MavSeverity::MAV_SEVERITY_WARNING,
        &text,
    );
}

fn ack(
    out: &mut Vec<Outgoing>,
    to: Sender,
    t: MavMissionType,
    result: MavMissionResult,
    opaque_id: u32,
) {
    out.push(Outgoing::to(
        to.link,
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: to.system_id,
            target_component: to.component_id,
            mavtype: result,
            mission_type: t,
            opaque_id,
        }),
    ));
}

/// Asks the partner for the next item and restarts the item timeout.
fn request(out: &mut Vec<Outgoing>, upload: &mut Upload, now: Duration) {
    let seq = upload.items.len() as u16;
    let (target_system, target_component, mission_type) = (
        upload.partner.system_id,
        upload.partner.component_id,
        mission_type(upload.plan),
    );
    let message = if upload.legacy {
        MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
            seq,
            target_system,
            target_component,
            mission_type,
        })
    } else {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system,
            target_component,
            mission_type,
        })
    };
    upload.requested_at = now;
    out.push(Outgoing::to(upload.partner.link, message));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::Params;
    use crate::vehicle::testing::{API, FakeCommander, GCS, flying};
    use MavCmd::*;
    use MavFrame::*;
    use MavMissionResult::*;
    use MavMissionType::*;
    use mavlink::dialects::common::{
        MISSION_CLEAR_ALL_DATA, MISSION_REQUEST_LIST_DATA, MISSION_SET_CURRENT_DATA,
        MISSION_WRITE_PARTIAL_LIST_DATA,
    };
    use mavlink::dialects::common::{MavCmd, MavFrame};

    const MS: Duration = Duration::from_millis(1);

    struct Harness {
        server: MissionServer,
        vehicle: VehicleStatus,
        commander: FakeCommander,
        now: Duration,
    }

    impl Harness {
        fn new() -> Self {
            Harness {
                server: MissionServer::new(Identity::default()),
                vehicle: flying(),
                commander: FakeCommander::accepting(),
                now: Duration::ZERO,
            }
        }

        fn send(&mut self, from: Sender, message: MavMessage) -> Vec<Outgoing> {
            let mut out = Vec::new();
            assert!(self.server.handle(
                self.now,
                from,
                &message,
                &self.vehicle,
                &Reach::new(&self.vehicle, &Params::default()),
                &mut self.commander,
                &mut out
            ));
            out
        }

        fn tick(&mut self, dt: Duration) -> Vec<Outgoing> {
            self.now += dt;
            let mut out = Vec::new();
            self.server.tick(self.now, &mut out);
            out
        }

        /// Uploads `items` answering every request; returns the final ACK.
        fn upload(
            &mut self,
            from: Sender,
            t: MavMissionType,
            items: &[MISSION_ITEM_INT_DATA],
        ) -> MISSION_ACK_DATA {
            let mut out = self.send(from, count(items.len() as u16, t));
            loop {
                if let Some(ack) = acks(&out).pop() {
                    return ack;
                }
                let seqs = requested(&out);
                assert_eq!(seqs.len(), 1, "{out:?}");
                out = self.send(
                    from,
                    MavMessage::MISSION_ITEM_INT(items[usize::from(seqs[0])].clone()),
                );
            }
        }

        /// Downloads a plan over MISSION_REQUEST_INT; the items as received.
        fn download(
            &mut self,
            from: Sender,
            t: MavMissionType,
        ) -> (MISSION_COUNT_DATA, Vec<MISSION_ITEM_INT_DATA>) {
            let out = self.send(from, request_list(t));
            let MavMessage::MISSION_COUNT(c) = &out[0].message else {
                panic!("{out:?}")
            };
            let c = c.clone();
            let mut items = Vec::new();
            for seq in 0..c.count {
                let out = self.send(from, request_int(seq, t));
                let MavMessage::MISSION_ITEM_INT(item) = &out[0].message else {
                    panic!("{out:?}")
                };
                items.push(item.clone());
            }
            self.send(from, peer_ack(MAV_MISSION_ACCEPTED, t));
            (c, items)
        }
    }

    fn count(count: u16, mission_type: MavMissionType) -> MavMessage {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: 1,
            target_component: 1,
            mission_type,
            opaque_id: 0,
        })
    }

    fn request_list(mission_type: MavMissionType) -> MavMessage {
        MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type,
        })
    }

    fn request_int(seq: u16, mission_type: MavMissionType) -> MavMessage {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
            mission_type,
        })
    }

    fn peer_ack(mavtype: MavMissionResult, mission_type: MavMissionType) -> MavMessage {
        MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 1,
            target_component: 1,
            mavtype,
            mission_type,
            opaque_id: 0,
        })
    }

    fn item(
        seq: u16,
        command: MavCmd,
        frame: MavFrame,
        params: [f32; 4],
        x: i32,
        y: i32,
        z: f32,
    ) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            x,
            y,
            z,
            seq,
            command,
            target_system: 1,
            target_component: 1,
            frame,
            current: u8::from(seq == 0),
            autocontinue: 1,
            mission_type: MAV_MISSION_TYPE_MISSION,
        }
    }

    /// A waypoint as MAVSDK sends it (`convert_to_int_items`), yaw 0.
    fn wp(seq: u16, north_m: f32) -> MISSION_ITEM_INT_DATA {
        let x = 473_977_420 + (north_m * 90.0) as i32;
        item(
            seq,
            MAV_CMD_NAV_WAYPOINT,
            MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            [0.0, 3.0, 0.0, 0.0],
            x,
            85_455_940,
            20.0,
        )
    }

    fn typed(mut i: MISSION_ITEM_INT_DATA, t: MavMissionType) -> MISSION_ITEM_INT_DATA {
        i.mission_type = t;
        i
    }

    fn acks(out: &[Outgoing]) -> Vec<MISSION_ACK_DATA> {
        out.iter()
            .filter_map(|o| match &o.message {
                MavMessage::MISSION_ACK(a) => Some(a.clone()),
                _ => None,
            })
            .collect()
    }

    fn requested(out: &[Outgoing]) -> Vec<u16> {
        out.iter()
            .filter_map(|o| match &o.message {
                MavMessage::MISSION_REQUEST_INT(r) => Some(r.seq),
                _ => None,
            })
            .collect()
    }

    fn texts(out: &[Outgoing]) -> String {
        out.iter()
            .filter_map(|o| match &o.message {
                MavMessage::STATUSTEXT(s) => Some(s.text.to_str().unwrap().to_string()),
                _ => None,
            })
            .collect()
    }

    fn three_waypoints() -> Vec<MISSION_ITEM_INT_DATA> {
        vec![wp(0, 0.0), wp(1, 50.0), wp(2, 100.0)]
    }

    /// A harness holding a known mission, and that mission.
    fn with_mission() -> (Harness, MissionStore) {
        let mut h = Harness::new();
        let ack = h.upload(GCS, MAV_MISSION_TYPE_MISSION, &three_waypoints());
        assert_eq!(ack.mavtype, MAV_MISSION_ACCEPTED);
        let store = h.server.store().clone();
        (h, store)
    }

    #[test]
    fn upload_then_download_round_trip() {
        let mut h = Harness::new();
        let mut items = three_waypoints();
        items.push(item(
            3,
            MAV_CMD_DO_CHANGE_SPEED,
            MAV_FRAME_MISSION,
            [1.0, 5.0, -1.0, 0.0],
            0,
            0,
            0.0,
        ));
        items.push(item(
            4,
            MAV_CMD_NAV_RETURN_TO_LAUNCH,
            MAV_FRAME_MISSION,
            [0.0; 4],
            0,
            0,
            0.0,
        ));

        let out = h.send(GCS, count(5, MAV_MISSION_TYPE_MISSION));
        assert_eq!(requested(&out), [0]);
        let MavMessage::MISSION_REQUEST_INT(r) = &out[0].message else {
            unreachable!()
        };
        assert_eq!(
            (r.target_system, r.target_component, out[0].route),
            (255, 190, Route::Link(0))
        );
        for (seq, item) in items.iter().take(4).enumerate() {
            let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(item.clone()));
            assert_eq!(requested(&out), [seq as u16 + 1]);
        }
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(items[4].clone()));
        let [ack] = &acks(&out)[..] else {
            panic!("{out:?}")
        };
        assert_eq!(ack.mavtype, MAV_MISSION_ACCEPTED);
        let plan = h.server.store().mission().clone();
        assert_eq!(plan.items.len(), 5);
        assert_ne!(plan.id, 0);
        assert_eq!(ack.opaque_id, plan.id);
        assert_eq!(plan.items[1].frame, ItemFrame::GlobalRelativeAlt);
        assert!((plan.items[1].lat_deg() - (47.397742 + 4500.0e-7)).abs() < 1e-9);
        assert_eq!(plan.items[3].command, MAV_CMD_DO_CHANGE_SPEED);

        // Downloaded by another client on another link: the same items.
        let (c, got) = h.download(API, MAV_MISSION_TYPE_MISSION);
        assert_eq!((c.count, c.opaque_id, c.target_system), (5, plan.id, 245));
        for (sent, got) in items.iter().zip(&got) {
            assert_eq!(
                (got.seq, got.command, got.frame, got.x, got.y, got.z),
                (sent.seq, sent.command, sent.frame, sent.x, sent.y, sent.z)
            );
            assert_eq!(
                [got.param1, got.param2, got.param3, got.param4],
                [sent.param1, sent.param2, sent.param3, sent.param4]
            );
            assert_eq!((got.target_system, got.target_component), (245, 190));
        }
        assert_eq!(
            got.iter().map(|i| i.current).collect::<Vec<_>>(),
            [1, 0, 0, 0, 0]
        );
        assert!(
            h.server.downloads.is_empty(),
            "the peer's ACK ends the download"
        );
    }

    #[test]
    fn download_marks_the_item_being_flown_current() {
        let (mut h, _) = with_mission();
        h.vehicle.mission_current = 2;
        let (_, got) = h.download(GCS, MAV_MISSION_TYPE_MISSION);
        assert_eq!(got.iter().map(|i| i.current).collect::<Vec<_>>(), [0, 0, 1]);
    }

    #[test]
    fn legacy_float_messages_both_ways() {
        let mut h = Harness::new();
        // A waypoint in Seattle, for a negative longitude: no position to
        // measure NAV_TGT_MAX_DIST from.
        (h.vehicle.global, h.vehicle.home) = (None, None);
        let out = h.send(GCS, count(1, MAV_MISSION_TYPE_MISSION));
        assert_eq!(requested(&out), [0]);
        let float_item = MISSION_ITEM_DATA {
            param1: 0.0,
            param2: 2.0,
            param3: 0.0,
            param4: 90.0,
            x: 47.5,
            y: -122.25,
            z: 30.0,
            seq: 0,
            command: MAV_CMD_NAV_WAYPOINT,
            target_system: 1,
            target_component: 1,
            frame: MAV_FRAME_GLOBAL,
            current: 1,
            autocontinue: 1,
            mission_type: MAV_MISSION_TYPE_MISSION,
        };
        let out = h.send(GCS, MavMessage::MISSION_ITEM(float_item.clone()));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ACCEPTED);
        let stored = h.server.store().mission().items[0];
        assert_eq!(
            (stored.x, stored.y, stored.frame),
            (475_000_000, -1_222_500_000, ItemFrame::Global)
        );

        h.send(GCS, request_list(MAV_MISSION_TYPE_MISSION));
        let out = h.send(
            GCS,
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                seq: 0,
                target_system: 1,
                target_component: 1,
                mission_type: MAV_MISSION_TYPE_MISSION,
            }),
        );
        let MavMessage::MISSION_ITEM(got) = &out[0].message else {
            panic!("{out:?}")
        };
        assert_eq!(
            (got.x, got.y, got.frame, got.param4),
            (47.5, -122.25, MAV_FRAME_GLOBAL, 90.0)
        );
        // The same download answers MISSION_REQUEST_INT with the INT form.
        let out = h.send(GCS, request_int(0, MAV_MISSION_TYPE_MISSION));
        let MavMessage::MISSION_ITEM_INT(got) = &out[0].message else {
            panic!("{out:?}")
        };
        assert_eq!((got.x, got.frame), (475_000_000, MAV_FRAME_GLOBAL_INT));
    }

    #[test]
    fn every_refused_item_leaves_the_previous_mission() {
        let nan = f32::NAN;
        let g = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
        let (lat, lon) = (473_977_420, 85_455_940);
        #[rustfmt::skip]
        let cases: Vec<(MISSION_ITEM_INT_DATA, MavMissionResult)> = vec![
            (item(1, MAV_CMD_DO_SET_SERVO, MAV_FRAME_MISSION, [1.0, 1500.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_UNSUPPORTED),
            (item(1, MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, g, [50.0, 0.0, 0.0, 0.0], lat, lon, 0.0), MAV_MISSION_UNSUPPORTED),
            (item(1, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_LOCAL_NED, [0.0; 4], 10, 10, -5.0), MAV_MISSION_UNSUPPORTED_FRAME),
            (item(1, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, [0.0; 4], lat, lon, 5.0), MAV_MISSION_UNSUPPORTED_FRAME),
            (item(1, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_MISSION, [0.0; 4], lat, lon, 5.0), MAV_MISSION_UNSUPPORTED_FRAME),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], 900_000_001, lon, 5.0), MAV_MISSION_INVALID_PARAM5_X),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], lat, -1_800_000_001, 5.0), MAV_MISSION_INVALID_PARAM6_Y),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], lat, lon, nan), MAV_MISSION_INVALID_PARAM7),
            // Issue 18's holes: |i32::MIN| overflows an i32, a float altitude
            // far beyond the sky, infinite parameters.
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], lat, i32::MIN, 5.0), MAV_MISSION_INVALID_PARAM6_Y),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], i32::MIN, lon, 5.0), MAV_MISSION_INVALID_PARAM5_X),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], lat, lon, -1e38), MAV_MISSION_INVALID_PARAM7),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], lat, lon, f32::INFINITY), MAV_MISSION_INVALID_PARAM7),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0, 0.0, 0.0, f32::INFINITY], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM4),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [f32::INFINITY, 0.0, 0.0, 0.0], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_NAV_LOITER_TURNS, g, [1.0, 0.0, f32::NEG_INFINITY, 0.0], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM3),
            (item(1, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, [0.0, 1.0, 0.0, 0.0], 0, 0, 1e30), MAV_MISSION_INVALID_PARAM7),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [-1.0, 0.0, 0.0, 0.0], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0, -2.0, 0.0, 0.0], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM2),
            (item(1, MAV_CMD_NAV_LOITER_TIME, g, [nan, 0.0, 0.0, 0.0], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_NAV_LOITER_TURNS, g, [0.0, 0.0, 0.0, 0.0], lat, lon, 5.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_NAV_DELAY, MAV_FRAME_MISSION, [-1.0, 12.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, [3.0, 1.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, [1.0, 1.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, [0.5, 1.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, [0.0, -1.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_INVALID_PARAM2),
            (item(1, MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, [7.0, 5.0, -1.0, 0.0], 0, 0, nan), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, [1.0, -5.0, -1.0, 0.0], 0, 0, nan), MAV_MISSION_INVALID_PARAM2),
            (item(1, MAV_CMD_DO_SET_HOME, MAV_FRAME_MISSION, [2.0, 0.0, 0.0, 0.0], 0, 0, 0.0), MAV_MISSION_INVALID_PARAM1),
            (item(1, MAV_CMD_DO_SET_HOME, g, [0.0; 4], lat, lon, nan), MAV_MISSION_INVALID_PARAM7),
            // Beyond NAV_TGT_MAX_DIST (30 km): 0.3° north is 33 km; 1°, 1°.
            (item(1, MAV_CMD_NAV_WAYPOINT, g, [0.0; 4], lat + 3_000_000, lon, 5.0), MAV_MISSION_DENIED),
            (item(1, MAV_CMD_NAV_LOITER_TIME, g, [5.0, 0.0, 0.0, 0.0], 10_000_000, 10_000_000, 5.0), MAV_MISSION_DENIED),
        ];
        for (bad, expected) in cases {
            let (mut h, before) = with_mission();
            let what = format!("{:?} {:?}", bad.command, bad.frame);
            h.send(API, count(3, MAV_MISSION_TYPE_MISSION));
            let mut out = h.send(
                API,
                MavMessage::MISSION_ITEM_INT(typed(wp(0, 10.0), MAV_MISSION_TYPE_MISSION)),
            );
            assert_eq!(requested(&out), [1], "{what}");
            out = h.send(API, MavMessage::MISSION_ITEM_INT(bad));
            let acks = acks(&out);
            assert_eq!(acks.len(), 1, "{what}: {out:?}");
            assert_eq!(acks[0].mavtype, expected, "{what}: {}", texts(&out));
            assert_eq!(
                (acks[0].target_system, acks[0].target_component),
                (245, 190)
            );
            assert!(texts(&out).contains("Item 1"), "{what}: {}", texts(&out));
            assert_eq!(h.server.store(), &before, "{what}");
            assert!(h.server.upload.is_none(), "{what}");
        }
    }

    #[test]
    fn items_of_the_wrong_plan_type_are_refused() {
        let (mut h, before) = with_mission();
        h.send(GCS, count(2, MAV_MISSION_TYPE_MISSION));
        let out = h.send(
            GCS,
            MavMessage::MISSION_ITEM_INT(typed(wp(0, 0.0), MAV_MISSION_TYPE_FENCE)),
        );
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ERROR);
        assert_eq!(h.server.store(), &before);

        // A waypoint in a fence upload: a command the fence does not take.
        let out = h.send(GCS, count(1, MAV_MISSION_TYPE_FENCE));
        assert_eq!(requested(&out), [0]);
        let out = h.send(
            GCS,
            MavMessage::MISSION_ITEM_INT(typed(wp(0, 0.0), MAV_MISSION_TYPE_FENCE)),
        );
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_UNSUPPORTED);
        assert!(h.server.store().fence().items.is_empty());
    }

    #[test]
    fn a_mission_as_mavsdk_builds_it_is_accepted() {
        // NaN yaw, DO_CHANGE_SPEED with NaN param7, NAV_DELAY with -1 time
        // of day fields, gimbal control and a final RTL with NaN params
        // (`mission_impl.cpp`).
        let nan = f32::NAN;
        let mut first = wp(0, 0.0);
        first.param4 = nan;
        first.param2 = 1.0;
        let items = vec![
            first,
            item(
                1,
                MAV_CMD_DO_CHANGE_SPEED,
                MAV_FRAME_MISSION,
                [1.0, 3.0, -1.0, 0.0],
                0,
                0,
                nan,
            ),
            item(
                2,
                MAV_CMD_DO_MOUNT_CONTROL,
                MAV_FRAME_MISSION,
                [0.0, 0.0, 0.0, nan],
                0,
                0,
                2.0,
            ),
            item(
                3,
                MAV_CMD_NAV_DELAY,
                MAV_FRAME_MISSION,
                [5.0, -1.0, -1.0, -1.0],
                0,
                0,
                0.0,
            ),
            item(
                4,
                MAV_CMD_IMAGE_START_CAPTURE,
                MAV_FRAME_MISSION,
                [0.0, 0.0, 1.0, nan],
                0,
                0,
                nan,
            ),
            item(
                5,
                MAV_CMD_DO_JUMP,
                MAV_FRAME_MISSION,
                [0.0, 2.0, 0.0, 0.0],
                0,
                0,
                0.0,
            ),
            item(
                6,
                MAV_CMD_NAV_RETURN_TO_LAUNCH,
                MAV_FRAME_MISSION,
                [nan; 4],
                0,
                0,
                0.0,
            ),
        ];
        let mut h = Harness::new();
        assert_eq!(
            h.upload(API, MAV_MISSION_TYPE_MISSION, &items).mavtype,
            MAV_MISSION_ACCEPTED
        );
        assert_eq!(h.server.store().mission().items.len(), 7);
        assert!(h.server.store().mission().items[6].params[0].is_nan());
    }

    #[test]
    fn fence_and_rally_plans_are_kept_apart() {
        let (mut h, before) = with_mission();
        let g = MAV_FRAME_GLOBAL_INT;
        let fence: Vec<_> = (0..3)
            .map(|i| {
                typed(
                    item(
                        i,
                        MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                        g,
                        [3.0, 0.0, 0.0, 0.0],
                        473_977_420 + i32::from(i) * 1000,
                        85_455_940,
                        0.0,
                    ),
                    MAV_MISSION_TYPE_FENCE,
                )
            })
            .chain([typed(
                item(
                    3,
                    MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                    g,
                    [20.0, 0.0, 0.0, 0.0],
                    473_977_420,
                    85_455_940,
                    0.0,
                ),
                MAV_MISSION_TYPE_FENCE,
            )])
            .collect();
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &fence).mavtype,
            MAV_MISSION_ACCEPTED
        );
        let rally = [typed(
            item(
                0,
                MAV_CMD_NAV_RALLY_POINT,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                [0.0; 4],
                473_987_420,
                85_455_940,
                15.0,
            ),
            MAV_MISSION_TYPE_RALLY,
        )];
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_RALLY, &rally).mavtype,
            MAV_MISSION_ACCEPTED
        );
        let store = h.server.store();
        assert_eq!(store.mission(), before.mission());
        assert_eq!(
            (store.fence().items.len(), store.rally().items.len()),
            (4, 1)
        );
        let ids = [store.mission().id, store.fence().id, store.rally().id];
        assert!(ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2]);
        let (c, got) = h.download(API, MAV_MISSION_TYPE_FENCE);
        assert_eq!(
            (c.count, c.mission_type, got[3].command),
            (
                4,
                MAV_MISSION_TYPE_FENCE,
                MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            )
        );
        assert!(got.iter().all(|i| i.mission_type == MAV_MISSION_TYPE_FENCE));

        // A polygon needs three vertices, a circle a radius that is a
        // number and not negative; a circle of no radius is kept, ignored.
        let mut bad = fence.clone();
        bad[1].param1 = 2.0;
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &bad).mavtype,
            MAV_MISSION_INVALID_PARAM1
        );
        for radius in [-1.0, f32::NAN] {
            bad = fence.clone();
            bad[3].param1 = radius;
            assert_eq!(
                h.upload(GCS, MAV_MISSION_TYPE_FENCE, &bad).mavtype,
                MAV_MISSION_INVALID_PARAM1
            );
        }
        let mut empty = fence.clone();
        empty[3].param1 = 0.0;
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &empty).mavtype,
            MAV_MISSION_ACCEPTED
        );
        assert_eq!(h.server.store().fence().items.len(), 4);
        // A fence return point is kept; a second one is refused.
        let mut returning = fence.clone();
        returning[3].command = MAV_CMD_NAV_FENCE_RETURN_POINT;
        returning[3].param1 = 0.0;
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &returning[..])
                .mavtype,
            MAV_MISSION_ACCEPTED
        );
        let mut two = returning.clone();
        two.push(MISSION_ITEM_INT_DATA {
            seq: 4,
            ..returning[3].clone()
        });
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &two).mavtype,
            MAV_MISSION_INVALID
        );
        h.upload(GCS, MAV_MISSION_TYPE_FENCE, &fence);
        // A polygon that declares 3 vertices and sends 1 (then a circle),
        // or whose vertices disagree on their count, or more vertices than
        // the plan has items.
        let short: Vec<_> = [fence[0].clone(), fence[3].clone()]
            .into_iter()
            .enumerate()
            .map(|(i, mut v)| {
                v.seq = i as u16;
                v
            })
            .collect();
        let ack = h.upload(GCS, MAV_MISSION_TYPE_FENCE, &short);
        assert_eq!(ack.mavtype, MAV_MISSION_INVALID_PARAM1);
        bad = fence.clone();
        bad[2].param1 = 4.0;
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &bad).mavtype,
            MAV_MISSION_INVALID_PARAM1
        );
        let alone = [fence[0].clone()];
        assert_eq!(
            h.upload(GCS, MAV_MISSION_TYPE_FENCE, &alone).mavtype,
            MAV_MISSION_INVALID_PARAM1
        );
        // Two of three vertices, then circles: refused once all are in.
        let mut two = fence.clone();
        two[2] = fence[3].clone();
        two[2].seq = 2;
        let mut out = h.send(GCS, count(4, MAV_MISSION_TYPE_FENCE));
        for v in &two {
            out.extend(h.send(GCS, MavMessage::MISSION_ITEM_INT(v.clone())));
        }
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_INVALID_PARAM1);
        assert!(texts(&out).contains("declares"), "{}", texts(&out));
        assert_eq!(h.server.store().fence().items.len(), 4);
    }

    #[test]
    fn too_many_items_is_no_space_and_keeps_the_mission() {
        let (mut h, before) = with_mission();
        let out = h.send(GCS, count(501, MAV_MISSION_TYPE_MISSION));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_NO_SPACE);
        let out = h.send(GCS, count(101, MAV_MISSION_TYPE_FENCE));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_NO_SPACE);
        assert_eq!(h.server.store(), &before);
        assert!(requested(&out).is_empty() && h.server.upload.is_none());
        let out = h.send(GCS, count(5, MAV_MISSION_TYPE_ALL));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_INVALID);
    }

    #[test]
    fn an_empty_upload_or_a_clear_removes_plans() {
        let (mut h, _) = with_mission();
        let out = h.send(GCS, count(0, MAV_MISSION_TYPE_MISSION));
        assert_eq!(
            (acks(&out)[0].mavtype, acks(&out)[0].opaque_id),
            (MAV_MISSION_ACCEPTED, 0)
        );
        assert!(h.server.store().mission().items.is_empty());
        assert_eq!(h.server.store().mission().id, 0);

        h.upload(GCS, MAV_MISSION_TYPE_MISSION, &three_waypoints());
        let rally = [typed(
            item(
                0,
                MAV_CMD_NAV_RALLY_POINT,
                MAV_FRAME_GLOBAL_INT,
                [0.0; 4],
                1,
                1,
                500.0,
            ),
            MAV_MISSION_TYPE_RALLY,
        )];
        h.upload(GCS, MAV_MISSION_TYPE_RALLY, &rally);
        let clear = |t| {
            MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 0,
                mission_type: t,
            })
        };
        let out = h.send(GCS, clear(MAV_MISSION_TYPE_RALLY));
        assert_eq!(
            (acks(&out)[0].mavtype, acks(&out)[0].mission_type),
            (MAV_MISSION_ACCEPTED, MAV_MISSION_TYPE_RALLY)
        );
        assert_eq!(
            (
                h.server.store().mission().items.len(),
                h.server.store().rally().items.len()
            ),
            (3, 0)
        );
        let out = h.send(GCS, clear(MAV_MISSION_TYPE_ALL));
        assert_eq!(acks(&out)[0].mission_type, MAV_MISSION_TYPE_ALL);
        assert_eq!(h.server.store(), &MissionStore::default());
    }

    #[test]
    fn missing_items_are_re_requested_then_the_upload_gives_up() {
        let (mut h, before) = with_mission();
        h.send(GCS, count(3, MAV_MISSION_TYPE_MISSION));
        h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(0, 7.0)));
        // Nothing more arrives: item 1 is asked for again every 250 ms.
        assert!(h.tick(249 * MS).is_empty());
        for retry in 1..=MAX_RETRIES {
            let out = h.tick(if retry == 1 { MS } else { ITEM_TIMEOUT });
            assert_eq!(requested(&out), [1], "retry {retry}");
        }
        let out = h.tick(ITEM_TIMEOUT);
        assert!(requested(&out).is_empty());
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ERROR);
        assert!(texts(&out).contains("timed out"), "{}", texts(&out));
        assert_eq!(h.server.store(), &before);
        assert!(h.tick(ITEM_TIMEOUT).is_empty(), "given up for good");

        // An item arriving late gets an error: there is no upload anymore.
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(1, 7.0)));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ERROR);
    }

    #[test]
    fn an_answered_request_restarts_the_retry_count() {
        let mut h = Harness::new();
        h.send(GCS, count(3, MAV_MISSION_TYPE_MISSION));
        let items = three_waypoints();
        for (seq, item) in items.iter().enumerate() {
            // Four timeouts before each item: never five in a row.
            for _ in 0..4 {
                assert_eq!(requested(&h.tick(ITEM_TIMEOUT)), [seq as u16]);
            }
            h.send(GCS, MavMessage::MISSION_ITEM_INT(item.clone()));
        }
        assert_eq!(h.server.store().mission().items.len(), 3);
    }

    #[test]
    fn out_of_sequence_items_are_dropped_and_re_requested() {
        let mut h = Harness::new();
        let items = three_waypoints();
        h.send(GCS, count(3, MAV_MISSION_TYPE_MISSION));
        h.send(GCS, MavMessage::MISSION_ITEM_INT(items[0].clone()));
        // Item 2 before item 1: item 1 again.
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(items[2].clone()));
        assert_eq!((requested(&out), acks(&out).len()), (vec![1], 0));
        // A late copy of item 0: nothing, the request for 1 is out.
        assert!(
            h.send(GCS, MavMessage::MISSION_ITEM_INT(items[0].clone()))
                .is_empty()
        );
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(items[1].clone()));
        assert_eq!(requested(&out), [2]);
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(items[2].clone()));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ACCEPTED);
        let xs: Vec<i32> = h
            .server
            .store()
            .mission()
            .items
            .iter()
            .map(|i| i.x)
            .collect();
        assert_eq!(xs, items.iter().map(|i| i.x).collect::<Vec<_>>());
    }

    #[test]
    fn a_cancelled_upload_keeps_the_mission() {
        let (mut h, before) = with_mission();
        h.send(GCS, count(3, MAV_MISSION_TYPE_MISSION));
        h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(0, 1.0)));
        let out = h.send(
            GCS,
            peer_ack(MAV_MISSION_OPERATION_CANCELLED, MAV_MISSION_TYPE_MISSION),
        );
        assert!(out.is_empty(), "both sides go idle without a reply");
        assert!(h.server.upload.is_none());
        assert!(h.tick(ITEM_TIMEOUT).is_empty(), "no more requests");
        assert_eq!(h.server.store(), &before);
    }

    #[test]
    fn a_peer_that_refuses_request_int_gets_the_legacy_request() {
        let mut h = Harness::new();
        h.send(GCS, count(1, MAV_MISSION_TYPE_MISSION));
        let out = h.send(
            GCS,
            peer_ack(MAV_MISSION_UNSUPPORTED, MAV_MISSION_TYPE_MISSION),
        );
        assert!(
            matches!(&out[..], [Outgoing { message: MavMessage::MISSION_REQUEST(r), .. }] if r.seq == 0)
        );
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(0, 0.0)));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ACCEPTED);
    }

    #[test]
    fn a_second_partner_is_denied_while_an_upload_runs() {
        let (mut h, before) = with_mission();
        h.send(GCS, count(2, MAV_MISSION_TYPE_MISSION));
        let out = h.send(API, count(1, MAV_MISSION_TYPE_MISSION));
        assert_eq!(
            (acks(&out)[0].mavtype, out[0].route),
            (MAV_MISSION_DENIED, Route::Link(1))
        );
        let out = h.send(API, MavMessage::MISSION_ITEM_INT(wp(0, 0.0)));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_DENIED);
        assert_eq!(h.server.store(), &before);
        // The first upload goes on undisturbed.
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(0, 0.0)));
        assert_eq!(requested(&out), [1]);
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(1, 9.0)));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ACCEPTED);
        assert_eq!(h.server.store().mission().items.len(), 2);
    }

    #[test]
    fn a_repeated_count_re_requests_or_restarts() {
        let mut h = Harness::new();
        h.send(GCS, count(3, MAV_MISSION_TYPE_MISSION));
        // Our request was lost, the client sends its MISSION_COUNT again.
        let out = h.send(GCS, count(3, MAV_MISSION_TYPE_MISSION));
        assert_eq!(requested(&out), [0]);
        h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(0, 0.0)));
        // A new MISSION_COUNT from the same client after items: a new upload.
        let out = h.send(GCS, count(2, MAV_MISSION_TYPE_MISSION));
        assert_eq!(requested(&out), [0]);
        assert_eq!(
            h.server.upload.as_ref().map(|u| (u.count, u.items.len())),
            Some((2, 0))
        );
    }

    #[test]
    fn a_repeat_of_the_last_item_is_acknowledged_again() {
        let mut h = Harness::new();
        let first = h.upload(GCS, MAV_MISSION_TYPE_MISSION, &three_waypoints());
        // Our ACK was lost: the client sends the last item again.
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(2, 100.0)));
        let again = &acks(&out)[0];
        assert_eq!(
            (again.mavtype, again.opaque_id),
            (MAV_MISSION_ACCEPTED, first.opaque_id)
        );
        // Any other item outside an upload is an error.
        let out = h.send(GCS, MavMessage::MISSION_ITEM_INT(wp(1, 50.0)));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ERROR);
        let out = h.send(API, MavMessage::MISSION_ITEM_INT(wp(2, 100.0)));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_ERROR);
    }

    #[test]
    fn partial_lists_are_unsupported() {
        let (mut h, before) = with_mission();
        let out = h.send(
            GCS,
            MavMessage::MISSION_WRITE_PARTIAL_LIST(MISSION_WRITE_PARTIAL_LIST_DATA {
                start_index: 1,
                end_index: 2,
                target_system: 1,
                target_component: 1,
                mission_type: MAV_MISSION_TYPE_MISSION,
            }),
        );
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_UNSUPPORTED);
        assert_eq!(h.server.store(), &before);
    }

    #[test]
    fn download_edge_cases() {
        let (mut h, _) = with_mission();
        // A request outside a download is ignored, as PX4 does.
        assert!(
            h.send(GCS, request_int(0, MAV_MISSION_TYPE_MISSION))
                .is_empty()
        );
        h.send(GCS, request_list(MAV_MISSION_TYPE_MISSION));
        // The plan changes mid-download: the download goes on with the old.
        let old_x = h.server.store().mission().items[1].x;
        assert_eq!(
            h.upload(API, MAV_MISSION_TYPE_MISSION, &[wp(0, 500.0), wp(1, 600.0)])
                .mavtype,
            MAV_MISSION_ACCEPTED
        );
        let out = h.send(GCS, request_int(1, MAV_MISSION_TYPE_MISSION));
        let MavMessage::MISSION_ITEM_INT(got) = &out[0].message else {
            panic!("{out:?}")
        };
        assert_eq!(got.x, old_x);
        // Beyond the end: INVALID_SEQUENCE, and the download is over.
        let out = h.send(GCS, request_int(3, MAV_MISSION_TYPE_MISSION));
        assert_eq!(acks(&out)[0].mavtype, MAV_MISSION_INVALID_SEQUENCE);
        assert!(
            h.send(GCS, request_int(0, MAV_MISSION_TYPE_MISSION))
                .is_empty()
        );
        // An abandoned download is forgotten after 5 s.
        h.send(GCS, request_list(MAV_MISSION_TYPE_MISSION));
        h.tick(DOWNLOAD_TIMEOUT);
        assert!(
            h.send(GCS, request_int(0, MAV_MISSION_TYPE_MISSION))
                .is_empty()
        );
        // An empty plan: just the count.
        let out = h.send(GCS, request_list(MAV_MISSION_TYPE_RALLY));
        assert!(
            matches!(&out[..], [Outgoing { message: MavMessage::MISSION_COUNT(c), .. }] if c.count == 0 && c.opaque_id == 0)
        );
        assert!(h.server.downloads.is_empty());
    }

    #[test]
    fn set_current_goes_through_the_commander_and_is_broadcast() {
        let (mut h, _) = with_mission();
        let set = |seq| {
            MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
            })
        };
        let out = h.send(GCS, set(1));
        assert_eq!(h.commander.requests, [Request::SetMissionCurrent(1)]);
        let [
            Outgoing {
                route: Route::All,
                message: MavMessage::MISSION_CURRENT(c),
            },
        ] = &out[..]
        else {
            panic!("{out:?}")
        };
        assert_eq!(
            (c.seq, c.total, c.mission_id),
            (1, 3, h.server.store().mission().id)
        );

        let out = h.send(GCS, set(3));
        assert_eq!(h.commander.requests.len(), 1, "out of range: not asked");
        assert_eq!(out[0].route, Route::All);
        assert!(texts(&out).contains("not in the mission"));

        h.commander.answer = Outcome::Denied("Not in mission mode".into());
        let out = h.send(GCS, set(2));
        assert_eq!(texts(&out), "Not in mission mode");
    }

    #[test]
    fn messages_for_other_systems_are_ignored() {
        let mut h = Harness::new();
        let mut c = count(3, MAV_MISSION_TYPE_MISSION);
        if let MavMessage::MISSION_COUNT(m) = &mut c {
            m.target_system = 2;
        }
        assert!(h.send(GCS, c).is_empty());
        // Broadcast and the mission planner component are for us.
        let mut c = count(1, MAV_MISSION_TYPE_MISSION);
        if let MavMessage::MISSION_COUNT(m) = &mut c {
            m.target_system = 0;
            m.target_component = MISSION_PLANNER;
        }
        assert_eq!(requested(&h.send(GCS, c)), [0]);
    }

    #[test]
    fn mission_current_and_reached_messages() {
        let mut vehicle = flying();
        let empty = MissionStore::default();
        let MavMessage::MISSION_CURRENT(c) = mission_current(0, &vehicle, &empty) else {
            unreachable!()
        };
        assert_eq!(
            (c.total, c.mission_state, c.mission_id),
            (u16::MAX, MissionState::MISSION_STATE_NO_MISSION, 0)
        );

        let store = MissionStore::with_mission(vec![
            validate(PlanType::Mission, 1, &Incoming::from_int(&wp(0, 0.0))).unwrap(),
        ]);
        vehicle.mission_state = MissionState::MISSION_STATE_ACTIVE;
        let MavMessage::MISSION_CURRENT(c) = mission_current(0, &vehicle, &store) else {
            unreachable!()
        };
        assert_eq!(
            (c.total, c.mission_state, c.mission_mode),
            (1, MissionState::MISSION_STATE_ACTIVE, 1)
        );
        assert_eq!(c.mission_id, store.mission().id);
        vehicle.mode = Px4Mode::HOLD;
        let MavMessage::MISSION_CURRENT(c) = mission_current(0, &vehicle, &store) else {
            unreachable!()
        };
        assert_eq!(c.mission_mode, 2, "suspended");

        assert_eq!(
            reached(4),
            MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq: 4 })
        );
    }
}
