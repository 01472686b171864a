"""Return to a rally point, as PX4's default RTL_TYPE 0: the ship 70 m east
of home with a rally point 40 m east returns to the rally point, the
closer of the two, and lands there; with RTL_TYPE 2 (a return that ignores
rally points) the same return lands at home."""

import asyncio

import numpy as np
import pytest
from mavsdk.plugins.mission_raw import MissionItem

from mission_flight import HOME, Geodesy, take_off

# MAV_CMD_NAV_RALLY_POINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_MISSION_TYPE_RALLY.
RALLY_POINT, FRAME, RALLY = 5100, 6, 2


@pytest.mark.parametrize("rtl_type,lands_east_m", [(0, 40.0), (2, 0.0)])
def test_return_lands_at_the_closest_rally_point(mission_run, mavsdk_fly, fly_plan_module, rtl_type,
                                                 lands_east_m):
    run = mission_run(instance=27 + rtl_type)
    geo = Geodesy(*HOME[:2])

    def lon_east(east_m):
        return round((HOME[1] + np.degrees(east_m / geo.r_e)) * 1e7)

    async def fly(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await vehicle.param.set_param_int("RTL_TYPE", rtl_type)
        await vehicle.mission.upload_rally_points([
            MissionItem(0, FRAME, RALLY_POINT, 0, 0, 0.0, 0.0, 0.0, 0.0,
                        round(HOME[0] * 1e7), lon_east(40.0), 0.0, RALLY)])
        await fly_plan_module.wait_armable(vehicle, run.wall_timeout(60))
        await take_off(vehicle, 15.0, run.wall_timeout(120))
        await vehicle.action.goto_location(HOME[0], HOME[1] + np.degrees(70.0 / geo.r_e), HOME[2] + 15.0,
                                           float("nan"))

        async def east_of_home():
            async for p in vehicle.telemetry.subscribe_position():
                if geo.ne(p.latitude_deg, p.longitude_deg)[1] > 67.0:
                    return

        await asyncio.wait_for(east_of_home(), run.wall_timeout(200))
        await vehicle.action.return_to_launch()
        await fly_plan_module.wait_landed(vehicle, run.wall_timeout(400))

    mavsdk_fly(fly, run.wall_timeout(900))
    truth = run.truth()
    north, east = truth["n_m"][-1], truth["e_m"][-1]
    print(f"RTL_TYPE {rtl_type}: landed at {north:.2f} N {east:.2f} E (expected {lands_east_m:.0f} m east); "
          f"farthest east {truth['e_m'].max():.1f} m")
    assert truth["e_m"].max() > 65.0
    assert np.hypot(north, east - lands_east_m) < 5.0
