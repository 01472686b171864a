"""Fences as ground stations upload them: MAVSDK's geofence plugin (a
polygon), the same polygon with a circle of no radius (which some tools
send for "no circle": accepted, ignored, said so) and a MAVProxy-style fence
(a return point, then the polygon). Each is accepted and its polygon holds:
leaving it returns the ship home (GF_ACTION 3)."""

import asyncio

import numpy as np
from mavsdk.plugins.geofence import FenceType, GeofenceData, Point, Polygon
from mavsdk.plugins.mission_raw import MissionItem

from mission_flight import HOME, SUB_RTL, Geodesy, take_off

# MAV_CMD_NAV_FENCE_RETURN_POINT, _POLYGON_VERTEX_INCLUSION, _CIRCLE_INCLUSION;
# MAV_FRAME_GLOBAL_INT; MAV_MISSION_TYPE_FENCE.
RETURN_POINT, VERTEX, CIRCLE, GLOBAL_INT, FENCE = 5000, 5001, 5003, 5, 1
HALF_SIDE_M = 40.0


def square(geo):
    """The corners of a square of 80 m about home, as (lat, lon)."""
    dlat = np.degrees(HALF_SIDE_M / geo.r_n)
    dlon = np.degrees(HALF_SIDE_M / geo.r_e)
    return [(HOME[0] + a * dlat, HOME[1] + b * dlon) for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))]


def breach_returns(run, mavsdk_fly, fly_plan_module, upload):
    """Uploads a fence with `upload(vehicle, geo)`, takes off, flies out
    of the square; the first change into Return, or None."""
    geo = Geodesy(*HOME[:2])

    async def fly(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await vehicle.param.set_param_int("GF_ACTION", 3)
        await upload(vehicle, geo)
        await fly_plan_module.wait_armable(vehicle, run.wall_timeout(60))
        await take_off(vehicle, 15.0, run.wall_timeout(120))
        await vehicle.action.goto_location(HOME[0] + np.degrees(80.0 / geo.r_n), HOME[1], HOME[2] + 15.0,
                                           float("nan"))
        deadline = asyncio.get_running_loop().time() + run.wall_timeout(120)
        while asyncio.get_running_loop().time() < deadline:
            if any(sub == SUB_RTL for _, (_, sub), _ in run.gcs.modes()):
                return
            await asyncio.sleep(0.2)

    mavsdk_fly(fly, run.wall_timeout(400))
    truth = run.truth()
    north = truth["n_m"].max()
    rtl = next((t for t, (_, sub), _ in run.gcs.modes() if sub == SUB_RTL), None)
    texts = [text for _, text in run.gcs.statustexts()]
    print(f"farthest north {north:.1f} m (fence at {HALF_SIDE_M:.0f} m); RTL at {rtl}; STATUSTEXT {texts}")
    return rtl, north, texts


def test_mavsdk_geofence_plugin_upload(mission_run, mavsdk_fly, fly_plan_module):
    run = mission_run(instance=31)

    async def upload(vehicle, geo):
        from mavsdk.asyncio.plugins.geofence import GeofenceAsync
        polygon = Polygon([Point(lat, lon) for lat, lon in square(geo)], FenceType.INCLUSION)
        await GeofenceAsync(vehicle.system).upload_geofence(GeofenceData([polygon], []))

    rtl, north, _ = breach_returns(run, mavsdk_fly, fly_plan_module, upload)
    assert rtl is not None and north < HALF_SIDE_M + 15.0


def test_a_fence_circle_of_no_radius_is_ignored_with_a_word(mission_run, mavsdk_fly, fly_plan_module):
    run = mission_run(instance=33)

    async def upload(vehicle, geo):
        corners = square(geo)
        items = [MissionItem(i, GLOBAL_INT, VERTEX, 0, 1, float(len(corners)), 0.0, 0.0, 0.0,
                             round(lat * 1e7), round(lon * 1e7), 0.0, FENCE)
                 for i, (lat, lon) in enumerate(corners)]
        items.append(MissionItem(len(items), GLOBAL_INT, CIRCLE, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, FENCE))
        await vehicle.mission.upload_geofence(items)

    rtl, north, texts = breach_returns(run, mavsdk_fly, fly_plan_module, upload)
    assert rtl is not None and north < HALF_SIDE_M + 15.0
    assert "Fence item 4: a circle of no radius, ignored" in texts


def test_mavproxy_fence_with_a_return_point(mission_run, mavsdk_fly, fly_plan_module):
    run = mission_run(instance=32)

    async def upload(vehicle, geo):
        corners = square(geo)
        items = [MissionItem(0, GLOBAL_INT, RETURN_POINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
                             round(HOME[0] * 1e7), round(HOME[1] * 1e7), 20.0, FENCE)]
        items += [MissionItem(1 + i, GLOBAL_INT, VERTEX, 0, 1, float(len(corners)), 0.0, 0.0, 0.0,
                              round(lat * 1e7), round(lon * 1e7), 0.0, FENCE)
                  for i, (lat, lon) in enumerate(corners)]
        await vehicle.mission.upload_geofence(items)

    rtl, north, _ = breach_returns(run, mavsdk_fly, fly_plan_module, upload)
    assert rtl is not None and north < HALF_SIDE_M + 15.0
