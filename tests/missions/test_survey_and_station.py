"""Acceptance 3 and 4: the lawnmower survey imported from a QGroundControl
.plan (a survey complex item) through MAVSDK flies to completion; station
keeping in a 3 m/s wind with Dryden turbulence (W20 = 2 m/s, the intensity
MIL-F-8785C gives a 2 m/s wind at 20 ft) stays within 15 m of the point for
five minutes."""

import numpy as np

from mission_flight import between


def test_survey_plan_flies_to_completion(mission_run, mavsdk_fly, plans, fly_plan_module):
    run = mission_run(instance=14)
    imported = []

    async def mission(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        data = await vehicle.mission.import_qgroundcontrol_mission(str(plans / "survey.plan"))
        imported.extend(data.mission_items)
        await fly_plan_module.fly(vehicle, str(plans / "survey.plan"), run.wall_timeout(900), print)

    mavsdk_fly(mission, run.wall_timeout(1200))
    reached = [s for _, s in run.gcs.reached()]
    truth = run.truth()
    # Takeoff, speed change, eight transect ends, return: every navigation
    # item reached in order.
    nav = [i for i, item in enumerate(imported) if item.command in (16, 20, 21, 22)]
    print(f"{len(imported)} items imported; reached {reached}")
    assert len(imported) == 11
    assert [s for s in reached if s in nav] == nav
    home_error = np.hypot(truth["n_m"][-1] - truth["n_m"][0], truth["e_m"][-1] - truth["e_m"][0])
    print(f"landed {home_error:.2f} m from the start")
    assert home_error < 5.0


def test_station_keeping_in_wind(mission_run, mavsdk_fly, plans, fly_plan_module):
    run = mission_run(instance=15, scenario=plans / "wind_3mps.toml")

    async def mission(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await fly_plan_module.fly(vehicle, str(plans / "station_keeping.plan"),
                                  run.wall_timeout(900), print)

    mavsdk_fly(mission, run.wall_timeout(1200))
    reached = run.gcs.reached()
    truth = run.truth()
    # The loiter item (seq 1) starts the five minutes at the station, the
    # point 20 m above where the airship took off.
    t_station = next(t for t, s in reached if s == 1)
    window = between(truth, t_station, t_station + 300.0)
    station = np.array([truth["n_m"][0], truth["e_m"][0]])
    ne = np.stack([truth["n_m"][window], truth["e_m"][window]], -1)
    off = np.linalg.norm(ne - station, axis=1)
    wind = np.hypot(truth["wind_n_mps"][window], truth["wind_e_mps"][window])
    print(f"station {t_station:.0f}..{t_station + 300:.0f} s: wind {wind.mean():.2f} m/s mean, "
          f"{wind.max():.2f} max; distance from the point max {off.max():.2f} m, "
          f"mean {off.mean():.2f} m")
    assert window.sum() > 50000 and off.max() < 15.0
