"""Missions over a lossy link: `--inject-loss 0.2` drops a fifth of the
datagrams each way on the vehicle's links. A 50-item mission still goes up
and comes back intact with MAVSDK and with a pymavlink ground station that
retries as QGroundControl does. A transfer that fails outright is retried
whole, as a user would; every attempt is counted and printed."""

import time

from vehicle import MISSION, Timeout, assert_same_items, download, mavsdk_system, mission_ack_name, mixed_mission, \
    run_async, start, to_mavsdk, upload

LOSS = "0.2"


def delivered_fraction(link, sim_seconds=3.0):
    """The share of the API link's 100 Hz ATTITUDE stream that arrives."""
    link.wait("ATTITUDE")
    first, n = link.sim_ms, 0
    while link.sim_ms - first < sim_seconds * 1000:
        link.wait("ATTITUDE", timeout=3.0)
        n += 1
    return n / ((link.sim_ms - first) / 10.0)


async def keep_trying(what, call, budget_s, log):
    """`call()` until it succeeds or `budget_s` of wall time is spent, the
    way a user presses "retry"; every attempt goes to `log`."""
    from mavsdk.plugins.mission_raw import MissionRawError

    deadline = time.monotonic() + budget_s
    n = 0
    while time.monotonic() < deadline:
        n += 1
        t = time.monotonic()
        try:
            result = await call()
            log.append(f"{what} attempt {n} ok in {time.monotonic() - t:.1f} s")
            return result
        except MissionRawError as e:
            log.append(f"{what} attempt {n} {e.result.name} after {time.monotonic() - t:.1f} s")
    raise AssertionError(f"no {what} within {budget_s} s: {log}")


def answered_every_request(tlog):
    """From the vehicle's tlog: every MISSION_REQUEST_INT it received was
    answered with that item (sent, whether or not the loss then dropped it)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog))
    pending, asked, answered = [], 0, 0
    while (m := log.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ITEM_INT"])) is not None:
        if m.get_type() == "MISSION_REQUEST_INT" and m.get_srcComponent() != 1:
            pending.append(m.seq)
            asked += 1
        elif m.get_type() == "MISSION_ITEM_INT" and m.get_srcComponent() == 1:
            assert pending and pending.pop(0) == m.seq, f"item {m.seq} sent unasked"
            answered += 1
    assert not pending, f"requests never answered: {pending}"
    return asked, answered


def test_mavsdk_uploads_over_20_percent_loss(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    v = start(daemons, dirigible, tmp_path, 39, "--inject-loss", LOSS, speed="1")
    items = mixed_mission(v, 50)
    log = []

    async def body():
        async with mavsdk_system(v, timeout=20.0) as system:
            await keep_trying("upload", lambda: MissionRawAsync(system).upload_mission(to_mavsdk(items)), 38.0, log)

    try:
        run_async(body(), timeout=45.0)
    finally:
        print("; ".join(log))
    # What is stored, read back by a ground station that retries.
    with v.api_client() as link:
        link.send_heartbeat()
        link.heard_from(timeout=5.0)
        assert_same_items(download(link, v, MISSION, step_timeout=0.3, retries=15), items)


def test_mavsdk_downloads_over_20_percent_loss(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    tlog = tmp_path / "loss.tlog"
    v = start(daemons, dirigible, tmp_path, 19, "--inject-loss", LOSS, "--tlog", str(tlog), speed="1")
    items = mixed_mission(v, 50)
    with v.api_client() as link:
        link.send_heartbeat()
        link.heard_from(timeout=5.0)
        ack, _ = upload(link, v, items, MISSION, step_timeout=0.3, retries=15)
        assert ack.type == 0, mission_ack_name(ack.type)
    log = []

    async def body():
        async with mavsdk_system(v, timeout=20.0) as system:
            got = await keep_trying("download", MissionRawAsync(system).download_mission, 42.0, log)
            assert_same_items(got, items)

    try:
        run_async(body(), timeout=50.0)
    finally:
        print("; ".join(log))
        v.daemon.stop()
        asked, answered = answered_every_request(tlog)
        print(f"the vehicle received {asked} MISSION_REQUEST_INTs and answered {answered}")


def test_pymavlink_mission_over_20_percent_loss(daemons, dirigible, tmp_path):
    v = start(daemons, dirigible, tmp_path, 18, "--inject-loss", LOSS, speed="1")
    items = mixed_mission(v, 50)
    with v.api() as link:
        link.heard_from(timeout=20.0)
        share = delivered_fraction(link)
        print(f"ATTITUDE delivered: {share:.1%}")
        assert 0.7 < share < 0.9, "the loss is injected"
        log = []
        t = time.monotonic()
        for n in range(1, 4):
            try:
                ack, stats = upload(link, v, items, MISSION, step_timeout=0.3, retries=15)
            except Timeout as e:
                log.append(f"upload attempt {n}: {e}")
                continue
            log.append(f"upload attempt {n}: {mission_ack_name(ack.type)}, {stats}")
            if ack.type == 0:
                break
        else:
            raise AssertionError(f"no upload in 3 attempts: {log}")
        up_s = time.monotonic() - t
        t = time.monotonic()
        got = download(link, v, MISSION, step_timeout=0.3, retries=15)
        print(f"{'; '.join(log)}; upload {up_s:.1f} s, download {time.monotonic() - t:.1f} s")
        assert_same_items(got, items)
