"""Several airships in one world, as PX4's multi-vehicle SITL: `dirigible
run --count 3` serves instances 0, 1 and 2. Three MAVSDK clients, one on
each of 14540, 14541 and 14542, fly three missions at once; the ground
station hears three heartbeats, system ids 1, 2 and 3; the three truth
files are three separate flights, in one wind field."""

import asyncio

import numpy as np
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw import MissionItem
from pymavlink.dialects.v20 import common as mavlink

import fly_plan
from mission_flight import HOME, GcsListener, Geodesy, read_truth

SPEED = 10.0
COUNT = 3
# Vehicle i flies its mission's waypoint this far east of its own home, so
# that each truth file tells which client flew it.
EAST_M = [30.0, 40.0, 50.0]
HEIGHT_M = 10.0
# A steady wind from the west and a discrete gust from the south at 20 s:
# no turbulence, so every airship meets exactly the same air at the same time.
SCENARIO = """model = "cloudship"
duration_s = 1.0
seed = 3
[initial]
on_ground = true
[environment.wind]
speed_mps = 1.0
from_deg = 270.0
gusts = [{ start_s = 20.0, duration_s = 10.0, amplitude_ned_mps = [1.0, 0.0, 0.0] }]
"""
# MAV_FRAME_GLOBAL_RELATIVE_ALT_INT; NAV_TAKEOFF, NAV_WAYPOINT, NAV_LAND.
FRAME, TAKEOFF, WAYPOINT, LAND = 6, 22, 16, 21


def mission(home, east_m):
    """Take off at home, fly `east_m` east of it, land there."""
    geo = Geodesy(home.latitude_deg, home.longitude_deg)
    lat, lon = round(home.latitude_deg * 1e7), round(home.longitude_deg * 1e7)
    east = round((home.longitude_deg + np.degrees(east_m / geo.r_e)) * 1e7)
    nan = float("nan")
    return [MissionItem(0, FRAME, TAKEOFF, 1, 1, 0.0, 0.0, 0.0, nan, lat, lon, HEIGHT_M, 0),
            MissionItem(1, FRAME, WAYPOINT, 0, 1, 0.0, 0.0, 0.0, nan, lat, east, HEIGHT_M, 0),
            MissionItem(2, FRAME, LAND, 0, 1, 0.0, 0.0, 0.0, nan, lat, east, 0.0, 0)]


async def fly_one(instance, timeout_s):
    """One user's script: connect to 14540 + instance, upload, fly, land."""
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        vehicle = await fly_plan.connect(mavsdk, f"udpin://0.0.0.0:{14540 + instance}")
        await fly_plan.wait_armable(vehicle, timeout_s)
        async for home in vehicle.telemetry.subscribe_home():
            break
        await vehicle.mission.upload_mission(mission(home, EAST_M[instance]))
        await vehicle.action.arm()
        await vehicle.mission.start_mission()
        await fly_plan.wait_finished(vehicle, 3, timeout_s, lambda text: print(instance, text))
        await fly_plan.wait_landed(vehicle, timeout_s)
        return home


def test_three_airships_fly_three_missions_at_once(dirigible, daemons, tmp_path):
    scenario = tmp_path / "world.toml"
    scenario.write_text(SCENARIO)
    truth = tmp_path / "truth.csv"
    gcs = GcsListener()
    daemon = daemons([dirigible, "run", "--count", str(COUNT), "--instance", "0",
                      "--speed-factor", str(SPEED), "--home", ",".join(map(str, HOME)),
                      "--scenario", str(scenario), "--truth", str(truth),
                      "--params", str(tmp_path / "params.toml")], "Ctrl-C stops")
    try:
        # A guard against a hang, for a machine three times slower than SPEED.
        timeout_s = 60.0 + 6.0 * 400.0 / SPEED

        async def all_three():
            return await asyncio.gather(*(fly_one(i, timeout_s) for i in range(COUNT)))

        homes = asyncio.run(asyncio.wait_for(all_three(), 1.5 * timeout_s))
    finally:
        stderr = daemon.stop()
        gcs.close()
    assert daemon.returncode == 0, stderr

    # Three heartbeats on the ground station's port, system ids 1, 2, 3,
    # and each vehicle reported its own mission's items reached in order.
    with gcs._lock:
        heard = [m for _, _, m in gcs.messages]
    # (The port hears every vehicle on the machine: the airships are ours.)
    systems = sorted({m.get_srcSystem() for m in heard
                      if m.get_type() == "HEARTBEAT" and m.type == mavlink.MAV_TYPE_AIRSHIP})
    print("heartbeats from system ids", systems)
    assert systems == [1, 2, 3]
    for sid in systems:
        reached = [m.seq for m in heard
                   if m.get_type() == "MISSION_ITEM_REACHED" and m.get_srcSystem() == sid]
        print(f"system {sid} reached {reached}")
        assert reached[:3] == [0, 1, 2]

    # Three separate flights: each from its own start in a line north of
    # home, up to the mission's height, through its own waypoint east of its
    # home, and back on the ground.
    flights = [read_truth(tmp_path / f"truth.{i}.csv") for i in range(COUNT)]
    starts = np.array([(f["n_m"][0], f["e_m"][0]) for f in flights])
    spacing = np.diff(starts[:, 0])
    print("starts (n, e) m:", starts.round(2).tolist())
    assert np.allclose(spacing, spacing[0], atol=0.01) and spacing[0] > 5.0
    geo = Geodesy(*HOME[:2])
    for i, (f, home) in enumerate(zip(flights, homes)):
        home_n, home_e = geo.ne(home.latitude_deg, home.longitude_deg)
        top = f["d_m"][0] - f["d_m"].min()
        closest = np.hypot(f["n_m"] - home_n, f["e_m"] - (home_e + EAST_M[i])).min()
        print(f"vehicle {i}: home {home_n:.2f} N {home_e:.2f} E, climbed {top:.2f} m, "
              f"passed {closest:.2f} m from its waypoint {EAST_M[i]:.0f} m east of home, "
              f"landed {f['e_m'][-1] - home_e:.2f} m east and {f['n_m'][-1] - home_n:.2f} m north "
              f"of home")
        assert abs(home_n - starts[i, 0]) < 5.0
        assert abs(top - HEIGHT_M) < 2.0
        assert closest < 3.0
        assert abs(f["d_m"][-1] - f["d_m"][0]) < 0.2

    # One wind field: the same air at the same time for all three, gust
    # included.
    rows = min(len(f["t_s"]) for f in flights)
    for f in flights[1:]:
        assert np.array_equal(f["t_s"][:rows], flights[0]["t_s"][:rows])
        for column in ("wind_n_mps", "wind_e_mps", "wind_d_mps"):
            assert np.array_equal(f[column][:rows], flights[0][column][:rows]), column
    t = flights[0]["t_s"][:rows]
    print(f"{rows} rows in common, {t[-1]:.1f} s; wind identical in all three")
    gust = flights[0]["wind_n_mps"][:rows][(t > 24.0) & (t < 26.0)]
    assert gust.size > 0 and gust.min() > 0.9, "the gust blew"
