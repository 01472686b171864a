"""Missions, geofences and rally points through MAVSDK (the mission_raw,
mission and geofence plugins): uploads come back bit-exact, and clearing
leaves nothing to download."""

import math

from vehicle import (FENCE, MISSION, RALLY, assert_same_items, download, fence, mavsdk_system, mixed_mission, rally,
                     run_async, start, to_mavsdk)


def test_mission_raw_50_items_round_trip_bit_exact(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    v = start(daemons, dirigible, tmp_path, 9)
    items = mixed_mission(v, 50)

    async def body():
        async with mavsdk_system(v) as system:
            raw = MissionRawAsync(system)
            await raw.upload_mission(to_mavsdk(items))
            got = await raw.download_mission()
            assert_same_items(got, items)
            print(f"{len(got)} items: {sorted({i.command for i in got})} commands, frames {sorted({i.frame for i in got})}")

    run_async(body())
    # What a second client reads is the same plan.
    with v.api_client() as link:
        link.send_heartbeat()
        link.heard_from()
        assert_same_items(download(link, v, MISSION), items)


def test_mission_plugin_round_trip(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    v = start(daemons, dirigible, tmp_path, 35)
    plan = [
        MissionItem(47.3980, 8.5460, 20.0, 5.0, False, loiter_time_s=3.0, acceptance_radius_m=4.0, yaw_deg=90.0,
                    camera_action=MissionItem.CameraAction.NONE, vehicle_action=MissionItem.VehicleAction.NONE),
        MissionItem(47.3990, 8.5470, 25.0, 6.0, True, acceptance_radius_m=6.0,
                    camera_action=MissionItem.CameraAction.NONE, vehicle_action=MissionItem.VehicleAction.NONE),
        MissionItem(47.3995, 8.5450, 30.0, 4.0, False, loiter_time_s=10.0, acceptance_radius_m=3.0, yaw_deg=-45.0,
                    camera_action=MissionItem.CameraAction.NONE, vehicle_action=MissionItem.VehicleAction.NONE),
        MissionItem(47.3978, 8.5456, 15.0, 3.0, True, acceptance_radius_m=5.0,
                    camera_action=MissionItem.CameraAction.NONE, vehicle_action=MissionItem.VehicleAction.NONE),
    ]

    async def body():
        async with mavsdk_system(v) as system:
            mission = MissionAsync(system)
            await mission.set_return_to_launch_after_mission(True)
            await mission.upload_mission(MissionPlan(plan))
            got = (await mission.download_mission()).mission_items
            assert len(got) == len(plan)
            for i, (g, s) in enumerate(zip(got, plan)):
                print(f"item {i}: {g}")
                assert abs(g.latitude_deg - s.latitude_deg) < 1e-7 and abs(g.longitude_deg - s.longitude_deg) < 1e-7
                assert math.isclose(g.relative_altitude_m, s.relative_altitude_m, abs_tol=1e-4)
                assert math.isclose(g.speed_m_s, s.speed_m_s, abs_tol=1e-4)
                assert g.is_fly_through == s.is_fly_through
                assert math.isclose(g.acceptance_radius_m, s.acceptance_radius_m, abs_tol=1e-4)
                if not s.is_fly_through:
                    assert math.isclose(g.loiter_time_s, s.loiter_time_s, abs_tol=1e-4)
                if not math.isnan(s.yaw_deg):
                    assert math.isclose(g.yaw_deg, s.yaw_deg, abs_tol=1e-4)
            assert await mission.get_return_to_launch_after_mission()

    run_async(body())


def test_fence_and_rally_round_trips_through_mavsdk(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.plugins.geofence import Circle, FenceType, GeofenceData, Point, Polygon

    v = start(daemons, dirigible, tmp_path, 33)
    fence_items, rally_items = fence(v), rally(v)

    async def body():
        async with mavsdk_system(v) as system:
            raw = MissionRawAsync(system)
            await raw.upload_geofence(to_mavsdk(fence_items))
            await raw.upload_rally_points(to_mavsdk(rally_items))
            assert_same_items(await raw.download_geofence(), fence_items)
            assert_same_items(await raw.download_rallypoints(), rally_items)

            # The geofence plugin's own shapes.
            geofence = GeofenceAsync(system)
            square = Polygon([Point(47.39, 8.54), Point(47.39, 8.55), Point(47.40, 8.55), Point(47.40, 8.54)],
                             FenceType.INCLUSION)
            circle = Circle(Point(47.3975, 8.5455), 12.5, FenceType.EXCLUSION)
            await geofence.upload_geofence(GeofenceData([square], [circle]))
            got = await geofence.download_geofence()
            print(f"geofence: {got}")
            assert len(got.polygons) == 1 and len(got.circles) == 1
            assert [(round(p.latitude_deg, 6), round(p.longitude_deg, 6)) for p in got.polygons[0].points] == \
                [(47.39, 8.54), (47.39, 8.55), (47.40, 8.55), (47.40, 8.54)]
            assert got.polygons[0].fence_type == FenceType.INCLUSION
            assert got.circles[0].fence_type == FenceType.EXCLUSION
            assert math.isclose(got.circles[0].radius, 12.5, abs_tol=1e-4)
            # The rally points were not touched by the fence upload.
            assert_same_items(await raw.download_rallypoints(), rally_items)

    run_async(body())


def test_clearing_leaves_nothing_to_download(daemons, dirigible, tmp_path):
    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    v = start(daemons, dirigible, tmp_path, 34)
    items, fence_items, rally_items = mixed_mission(v, 12), fence(v), rally(v)

    async def body():
        async with mavsdk_system(v) as system:
            raw = MissionRawAsync(system)
            await raw.upload_mission(to_mavsdk(items))
            await raw.upload_geofence(to_mavsdk(fence_items))
            await raw.upload_rally_points(to_mavsdk(rally_items))
            assert len(await raw.download_mission()) == 12
            await raw.clear_mission()
            assert len(await raw.download_mission()) == 0
            # Only the mission went.
            assert_same_items(await raw.download_geofence(), fence_items)
            await GeofenceAsync(system).clear_geofence()
            assert len(await raw.download_geofence()) == 0
            assert_same_items(await raw.download_rallypoints(), rally_items)

    run_async(body())
    with v.api_client() as link:
        link.send_heartbeat()
        link.heard_from()
        assert download(link, v, MISSION) == [] and download(link, v, FENCE) == []
        assert len(download(link, v, RALLY)) == 3
