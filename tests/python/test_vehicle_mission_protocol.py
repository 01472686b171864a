"""The mission protocol done by hand with pymavlink, as a ground station
does it: round trips of the three plan types, the legacy messages, and one
test per MAV_MISSION_RESULT the vehicle can give, each followed by a
download showing that the plan stored before is intact."""

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from vehicle import (ACCEPTED, FENCE, MISSION, RALLY, Timeout, assert_same_items, download, fence, item_int,
                     mission_ack_name, mixed_mission, rally, serve_upload, start, upload, waypoints)


def with_baseline(daemons, dirigible, tmp_path, instance):
    """A vehicle holding a 10-item mission, and an API link to it."""
    v = start(daemons, dirigible, tmp_path, instance)
    link = v.api()
    link.heard_from()
    baseline = mixed_mission(v, 10)
    ack, _ = upload(link, v, baseline)
    assert ack.type == ACCEPTED, mission_ack_name(ack.type)
    return v, link, baseline


def upload_three_of(link, v, count):
    """Starts uploading `count` waypoints and sends the first three, up to
    the request for item 3; returns the items."""
    items = waypoints(v, count)
    link.send(mavlink.MAVLink_mission_count_message(v.system_id, 1, count, MISSION))
    for seq in range(3):
        assert link.wait("MISSION_REQUEST_INT", link.for_me).seq == seq
        link.send(items[seq])
    assert link.wait("MISSION_REQUEST_INT", link.for_me).seq == 3
    return items


def assert_intact(link, v, baseline):
    assert_same_items(download(link, v, MISSION), baseline)


def test_round_trips_of_every_plan_type_by_hand(daemons, dirigible, tmp_path):
    v = start(daemons, dirigible, tmp_path, 36)
    with v.api() as link:
        link.heard_from()
        plans = {MISSION: mixed_mission(v, 50), FENCE: fence(v), RALLY: rally(v)}
        for kind, items in plans.items():
            ack, stats = upload(link, v, items, kind)
            assert ack.type == ACCEPTED, mission_ack_name(ack.type)
            assert stats == {"requests": len(items), "resends": 0}, stats
        for kind, items in plans.items():
            assert_same_items(download(link, v, kind), items)
        # MISSION_CURRENT counts the new mission.
        current = link.wait("MISSION_CURRENT", lambda m: m.total == 50, timeout=3.0)
        print(f"after the upload: {current}")

        # The legacy download: MISSION_REQUEST answered with float MISSION_ITEMs in degrees.
        link.send(mavlink.MAVLink_mission_request_list_message(v.system_id, 1, MISSION))
        assert link.wait("MISSION_COUNT", link.for_me).count == 50
        link.send(mavlink.MAVLink_mission_request_message(v.system_id, 1, 1, MISSION))
        legacy = link.wait("MISSION_ITEM", lambda m: m.seq == 1)
        sent = plans[MISSION][1]
        assert legacy.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT and legacy.command == sent.command
        assert math.isclose(legacy.x, sent.x * 1e-7, abs_tol=2e-6) and math.isclose(legacy.y, sent.y * 1e-7, abs_tol=1e-6)
        assert legacy.z == sent.z
        link.send(mavlink.MAVLink_mission_ack_message(v.system_id, 1, ACCEPTED, MISSION))

        # Clearing one type leaves the others; MAV_MISSION_TYPE_ALL clears all.
        link.send(mavlink.MAVLink_mission_clear_all_message(v.system_id, 1, RALLY))
        assert link.wait("MISSION_ACK", link.for_me).type == ACCEPTED
        assert download(link, v, RALLY) == [] and len(download(link, v, FENCE)) == len(plans[FENCE])
        link.send(mavlink.MAVLink_mission_clear_all_message(v.system_id, 1, mavlink.MAV_MISSION_TYPE_ALL))
        assert link.wait("MISSION_ACK", link.for_me).type == ACCEPTED
        assert download(link, v, MISSION) == [] and download(link, v, FENCE) == []
        assert link.wait("MISSION_CURRENT", lambda m: m.total == 65535, timeout=3.0)

        # An upload of 0 items clears too.
        assert upload(link, v, plans[MISSION][:5])[0].type == ACCEPTED
        assert upload(link, v, [])[0].type == ACCEPTED
        assert download(link, v, MISSION) == []


def test_upload_with_legacy_mission_items(daemons, dirigible, tmp_path):
    """A peer that refuses MISSION_REQUEST_INT gets MISSION_REQUESTs and may
    answer with float MISSION_ITEMs (PX4 switches so too)."""
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 37)
    link.send(mavlink.MAVLink_mission_count_message(v.system_id, 1, 2, MISSION))
    first = link.wait("MISSION_REQUEST_INT", link.for_me)
    assert first.seq == 0
    link.send(mavlink.MAVLink_mission_ack_message(v.system_id, 1, mavlink.MAV_MISSION_UNSUPPORTED, MISSION))
    for seq in range(2):
        req = link.wait("MISSION_REQUEST", link.for_me)
        assert req.seq == seq
        link.send(mavlink.MAVLink_mission_item_message(
            v.system_id, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT, int(seq == 0), 1,
            0.0, 3.0, 0.0, float("nan"), 47.3981 + seq * 1e-3, 8.5461, 30.0 + seq, MISSION))
    assert link.wait("MISSION_ACK", link.for_me).type == ACCEPTED
    got = download(link, v, MISSION)
    # Degrees as float32, then degE7.
    as_f32 = lambda deg: struct.unpack("<f", struct.pack("<f", deg))[0]
    want = [(round(as_f32(47.3981 + seq * 1e-3) * 1e7), round(as_f32(8.5461) * 1e7), 30.0 + seq) for seq in range(2)]
    assert [(m.x, m.y, m.z) for m in got] == want
    assert got[0].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    link.close()


def bad_items(v, case):
    """A 5-item upload whose item 2 is wrong in one way."""
    items = waypoints(v, 5)
    bad = dict(
        unsupported_command=item_int(v, 2, mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_FRAME_MISSION,
                                     (5.0, 1500.0, 0.0, 0.0), 0, 0, 0.0),
        fence_item_in_mission=item_int(v, 2, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_FRAME_GLOBAL_INT,
                                       (50.0, 0.0, 0.0, 0.0)),
        local_frame=item_int(v, 2, frame=mavlink.MAV_FRAME_LOCAL_NED),
        waypoint_without_position_frame=item_int(v, 2, frame=mavlink.MAV_FRAME_MISSION),
        negative_hold_time=item_int(v, 2, params=(-1.0, 2.0, 0.0, 0.0)),
        negative_acceptance_radius=item_int(v, 2, params=(0.0, -3.0, 0.0, 0.0)),
        latitude_beyond_the_pole=item_int(v, 2, x=910000000),
        longitude_beyond_180=item_int(v, 2, y=-1810000000),
        altitude_nan=item_int(v, 2, z=float("nan")),
        jump_to_itself=item_int(v, 2, mavlink.MAV_CMD_DO_JUMP, mavlink.MAV_FRAME_MISSION, (2.0, 1.0, 0.0, 0.0), 0, 0, 0.0),
        jump_beyond_the_end=item_int(v, 2, mavlink.MAV_CMD_DO_JUMP, mavlink.MAV_FRAME_MISSION, (9.0, 1.0, 0.0, 0.0),
                                     0, 0, 0.0),
        negative_loiter_time=item_int(v, 2, mavlink.MAV_CMD_NAV_LOITER_TIME, params=(-5.0, 0.0, 0.0, 0.0)),
        speed_type_7=item_int(v, 2, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION,
                              (7.0, 3.0, -1.0, 0.0), 0, 0, 0.0),
        negative_speed=item_int(v, 2, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION,
                                (1.0, -4.0, -1.0, 0.0), 0, 0, 0.0),
    )[case]
    items[2] = bad
    return items


@pytest.mark.parametrize("instance, case, result", [
    (38, "unsupported_command", mavlink.MAV_MISSION_UNSUPPORTED),
    (39, "fence_item_in_mission", mavlink.MAV_MISSION_UNSUPPORTED),
    (18, "local_frame", mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    (19, "waypoint_without_position_frame", mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    (20, "negative_hold_time", mavlink.MAV_MISSION_INVALID_PARAM1),
    (21, "negative_acceptance_radius", mavlink.MAV_MISSION_INVALID_PARAM2),
    (22, "latitude_beyond_the_pole", mavlink.MAV_MISSION_INVALID_PARAM5_X),
    (23, "longitude_beyond_180", mavlink.MAV_MISSION_INVALID_PARAM6_Y),
    (24, "altitude_nan", mavlink.MAV_MISSION_INVALID_PARAM7),
    (25, "jump_to_itself", mavlink.MAV_MISSION_INVALID_PARAM1),
    (26, "jump_beyond_the_end", mavlink.MAV_MISSION_INVALID_PARAM1),
    (27, "negative_loiter_time", mavlink.MAV_MISSION_INVALID_PARAM1),
    (28, "speed_type_7", mavlink.MAV_MISSION_INVALID_PARAM1),
    (29, "negative_speed", mavlink.MAV_MISSION_INVALID_PARAM2),
])
def test_bad_item_is_refused_and_the_old_mission_kept(daemons, dirigible, tmp_path, instance, case, result):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, instance)
    with link:
        ack, stats = upload(link, v, bad_items(v, case))
        severity, text = link.wait_text(lambda t: "kept" in t)
        print(f"{case}: {mission_ack_name(ack.type)} after {stats['requests']} requests; {text!r}")
        assert severity == mavlink.MAV_SEVERITY_WARNING
        assert ack.type == result, f"{mission_ack_name(ack.type)}, expected {mission_ack_name(result)}"
        # Refused at the bad item, the third one requested.
        assert stats["requests"] == 3
        assert_intact(link, v, baseline)


@pytest.mark.parametrize("kind, capacity", [(MISSION, 500), (FENCE, 100), (RALLY, 50)])
def test_count_above_capacity_is_no_space(daemons, dirigible, tmp_path, kind, capacity):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 30 + kind)
    with link:
        ack, stats = upload(link, v, waypoints(v, capacity + 1, kind), kind)
        assert ack.type == mavlink.MAV_MISSION_NO_SPACE, mission_ack_name(ack.type)
        assert ack.mission_type == kind and stats["requests"] == 0
        assert_intact(link, v, baseline)
        # The capacity itself fits (a fence of plain vertices: one polygon).
        if kind == FENCE:
            items = [item_int(v, i, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_FRAME_GLOBAL_INT,
                              (float(capacity), 0.0, 0.0, 0.0), 473977420 + 10 * i, 85455940, 0.0, mission_type=FENCE)
                     for i in range(capacity)]
        elif kind == RALLY:
            items = [item_int(v, i, mavlink.MAV_CMD_NAV_RALLY_POINT, params=(0.0, 0.0, 0.0, 0.0), z=10.0 + i,
                              mission_type=RALLY) for i in range(capacity)]
        else:
            items = waypoints(v, capacity)
        ack, _ = upload(link, v, items, kind)
        assert ack.type == ACCEPTED, mission_ack_name(ack.type)


def test_download_beyond_the_count_is_invalid_sequence(daemons, dirigible, tmp_path):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 34)
    with link:
        link.send(mavlink.MAVLink_mission_request_list_message(v.system_id, 1, MISSION))
        assert link.wait("MISSION_COUNT", link.for_me).count == 10
        link.send(mavlink.MAVLink_mission_request_int_message(v.system_id, 1, 10, MISSION))
        ack = link.wait({"MISSION_ACK", "MISSION_ITEM_INT"}, link.for_me)
        assert ack.get_type() == "MISSION_ACK", ack
        assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_ack_name(ack.type)
        assert_intact(link, v, baseline)


def test_out_of_sequence_item_is_requested_again(daemons, dirigible, tmp_path):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 35)
    with link:
        items = upload_three_of(link, v, 6)
        # Item 5 instead of 3: dropped, 3 asked for at once.
        link.send(items[5])
        again = link.wait("MISSION_REQUEST_INT", link.for_me, timeout=1.0)
        assert again.seq == 3
        # A late copy of item 2 needs no answer.
        link.send(items[2])
        try:
            extra = link.wait({"MISSION_REQUEST_INT", "MISSION_ACK"}, link.for_me, timeout=0.03)
            assert extra.get_type() == "MISSION_REQUEST_INT" and extra.seq == 3, extra
        except Timeout:
            pass
        for seq in range(3, 6):
            link.send(items[seq])
            if seq < 5:
                assert link.wait("MISSION_REQUEST_INT", lambda m, seq=seq: link.for_me(m) and m.seq == seq + 1)
        assert link.wait("MISSION_ACK", link.for_me).type == ACCEPTED
        assert_same_items(download(link, v, MISSION), items)


def test_second_partner_is_denied_during_an_upload(daemons, dirigible, tmp_path):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 36)
    with link, v.gcs(system_id=254) as other:
        items = waypoints(v, 4)
        link.send(mavlink.MAVLink_mission_count_message(v.system_id, 1, 4, MISSION))
        assert link.wait("MISSION_REQUEST_INT", link.for_me).seq == 0
        other.heard_from()
        # A MISSION_COUNT and an item from someone else meanwhile.
        other.send(mavlink.MAVLink_mission_count_message(v.system_id, 1, 2, MISSION))
        denied = other.wait("MISSION_ACK", other.for_me)
        assert denied.type == mavlink.MAV_MISSION_DENIED, mission_ack_name(denied.type)
        other.send(item_int(v, 0))
        denied = other.wait("MISSION_ACK", other.for_me)
        assert denied.type == mavlink.MAV_MISSION_DENIED, mission_ack_name(denied.type)
        # The first partner's upload goes on (the vehicle may have asked
        # for item 0 again meanwhile: it does after 250 ms).
        link.send(items[0])
        ack, stats = serve_upload(link, items)
        assert ack.type == ACCEPTED, mission_ack_name(ack.type)
        assert_same_items(download(link, v, MISSION), items)
        # The other side got no request of ours.
        assert not [m for m in other.recv(0.2) if m.get_type() == "MISSION_REQUEST_INT" and other.for_me(m)]


def test_silent_partner_is_asked_again_then_given_up(daemons, dirigible, tmp_path):
    """Spec, "Timeouts and Retries": the vehicle re-requests after 250 ms
    and gives up after 5 retries. The timeouts are about the partner, who
    keeps the wall clock whatever the speed factor: measured on it."""
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 37)
    with link:
        items = waypoints(v, 5)
        link.send(mavlink.MAVLink_mission_count_message(v.system_id, 1, 5, MISSION))
        for seq in range(2):
            assert link.wait("MISSION_REQUEST_INT", link.for_me).seq == seq
            link.send(items[seq])
        requests = []
        while True:
            m = link.wait({"MISSION_REQUEST_INT", "MISSION_ACK"}, link.for_me, timeout=3.0)
            if m.get_type() == "MISSION_ACK":
                ack_ms = time.monotonic() * 1e3
                break
            assert m.seq == 2
            requests.append(time.monotonic() * 1e3)
        gaps = [b - a for a, b in zip(requests, requests[1:])] + [ack_ms - requests[-1]]
        _, text = link.wait_text(lambda t: "timed out" in t)
        print(f"item 2 asked {len(requests)} times; gaps {[round(g) for g in gaps]} ms of wall time; "
              f"then {mission_ack_name(m.type)}; {text!r}")
        assert len(requests) == 6, "the request and 5 retries"
        assert all(abs(g - 250) <= 40 for g in gaps), gaps
        assert m.type == mavlink.MAV_MISSION_ERROR, mission_ack_name(m.type)
        # Too late now: the item is refused, the old mission stays.
        link.send(items[2])
        late = link.wait("MISSION_ACK", link.for_me)
        assert late.type == mavlink.MAV_MISSION_ERROR
        assert_intact(link, v, baseline)


def test_cancelled_upload_keeps_the_old_mission(daemons, dirigible, tmp_path):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 38)
    with link:
        items = upload_three_of(link, v, 5)
        link.send(mavlink.MAVLink_mission_ack_message(v.system_id, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, MISSION))
        # No more requests once cancelled (a retry would come after 250 ms of sim time).
        later = [m for m in link.recv(1.0) if m.get_type() == "MISSION_REQUEST_INT" and link.for_me(m)]
        assert later == [], later
        assert_intact(link, v, baseline)


def test_lost_final_ack_is_answered_again(daemons, dirigible, tmp_path):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 39)
    with link:
        items = waypoints(v, 3)
        ack, _ = upload(link, v, items)
        assert ack.type == ACCEPTED
        # As if that ACK was lost: the last item again.
        link.send(items[-1])
        again = link.wait("MISSION_ACK", link.for_me)
        assert again.type == ACCEPTED
        assert_same_items(download(link, v, MISSION), items)


def test_malformed_requests_are_answered(daemons, dirigible, tmp_path):
    """MAV_MISSION_TYPE_ALL is no plan to upload (INVALID); an item with no
    upload open, or of another plan type, is an ERROR; partial lists are
    UNSUPPORTED."""
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 9)
    with link:
        def answer(msg):
            link.send(msg)
            return link.wait("MISSION_ACK", link.for_me).type

        results = {
            "count of type ALL": answer(mavlink.MAVLink_mission_count_message(
                v.system_id, 1, 3, mavlink.MAV_MISSION_TYPE_ALL)),
            "item with no upload": answer(item_int(v, 0)),
            "write partial list": answer(mavlink.MAVLink_mission_write_partial_list_message(
                v.system_id, 1, 0, 2, MISSION)),
            "request partial list": answer(mavlink.MAVLink_mission_request_partial_list_message(
                v.system_id, 1, 0, 2, MISSION)),
        }
        link.send(mavlink.MAVLink_mission_count_message(v.system_id, 1, 3, MISSION))
        assert link.wait("MISSION_REQUEST_INT", link.for_me).seq == 0
        results["rally item in a mission upload"] = answer(item_int(v, 0, mavlink.MAV_CMD_NAV_RALLY_POINT,
                                                                    mission_type=RALLY))
        print({k: mission_ack_name(r) for k, r in results.items()})
        assert results == {
            "count of type ALL": mavlink.MAV_MISSION_INVALID,
            "item with no upload": mavlink.MAV_MISSION_ERROR,
            "write partial list": mavlink.MAV_MISSION_UNSUPPORTED,
            "request partial list": mavlink.MAV_MISSION_UNSUPPORTED,
            "rally item in a mission upload": mavlink.MAV_MISSION_ERROR,
        }
        assert_intact(link, v, baseline)


def test_current_item_out_of_range_is_refused(daemons, dirigible, tmp_path):
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 28)
    with link:
        link.command_long(v, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 10)
        ack = link.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT)
        _, text = link.wait_text(lambda t: "not in the mission" in t)
        print(f"DO_SET_MISSION_CURRENT 10 of 10: {mavlink.enums['MAV_RESULT'][ack.result].name}; {text!r}")
        assert ack.result == mavlink.MAV_RESULT_DENIED
        link.send(mavlink.MAVLink_mission_set_current_message(v.system_id, 1, 99))
        _, text = link.wait_text(lambda t: "99" in t)
        assert "not in the mission" in text
        assert_intact(link, v, baseline)


def test_current_item_is_set_and_broadcast(daemons, dirigible, tmp_path):
    """MAVSDK's set_current_mission_item (MISSION_SET_CURRENT, then a
    MISSION_CURRENT with the new seq) and DO_SET_MISSION_CURRENT."""
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    from vehicle import first, mavsdk_system, run_async

    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 29)
    link.close()

    async def body():
        async with mavsdk_system(v) as system:
            raw = MissionRawAsync(system)
            # MAVSDK checks the index against the mission it knows.
            assert len(await raw.download_mission()) == 10
            await raw.set_current_mission_item(4)
            await first(raw.subscribe_mission_progress(), lambda p: p.current == 4, 5.0)

    run_async(body())
    # UDP 14550 hears every vehicle on the machine: only this one's count.
    mine = v.system_id
    with v.gcs() as gcs:
        gcs.heard_from()
        assert gcs.wait("MISSION_CURRENT", lambda m: m.get_srcSystem() == mine, timeout=3.0).seq == 4
        gcs.command_long(v, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 6)
        ack = gcs.wait("COMMAND_ACK", lambda m: m.get_srcSystem() == mine
                       and m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, mavlink.enums["MAV_RESULT"][ack.result].name
        assert gcs.wait("MISSION_CURRENT", lambda m: m.get_srcSystem() == mine and m.seq == 6,
                        timeout=3.0).total == 10


def test_download_survives_a_ground_station_retrying_at_its_own_pace(daemons, dirigible, tmp_path):
    """MAVSDK asks for a download item again after 0.5 s of wall time, five
    times (`mavlink_mission_transfer_client.cpp`): a request that comes
    1.5 s after the previous one (two requests lost on the way) must still
    be answered, whatever the speed factor."""
    v, link, baseline = with_baseline(daemons, dirigible, tmp_path, 30)
    with link:
        link.send(mavlink.MAVLink_mission_request_list_message(v.system_id, 1, MISSION))
        assert link.wait("MISSION_COUNT", link.for_me).count == 10
        for seq in range(3):
            link.send(mavlink.MAVLink_mission_request_int_message(v.system_id, 1, seq, MISSION))
            assert link.wait("MISSION_ITEM_INT", lambda m, seq=seq: m.seq == seq and link.for_me(m)).seq == seq
        before = link.wait_sim()
        link.recv(1.5)
        after = link.wait_sim()
        link.send(mavlink.MAVLink_mission_request_int_message(v.system_id, 1, 3, MISSION))
        try:
            item = link.wait("MISSION_ITEM_INT", lambda m: m.seq == 3 and link.for_me(m), timeout=1.0)
        except Timeout:
            item = None
        print(f"request for item 3 after 1.5 s of wall time ({after - before:.1f} s of sim time at "
              f"{v.speed:g}x): {'answered' if item else 'ignored'}")
        assert item is not None, (f"a download paused {after - before:.1f} s of sim time (1.5 s of wall time) "
                                  f"was dropped")
        assert_same_items([item], baseline[3:4])
