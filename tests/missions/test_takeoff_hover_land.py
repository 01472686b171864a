"""Acceptance 1: take off to 20 m, hold 60 s, land — touch-down slower than
0.5 m/s, disarmed after landing, altitude within ±2 m while holding. Flown
from `missions/takeoff_hover_land.plan` through MAVSDK, judged on the
simulator's ground truth."""

import numpy as np

from mission_flight import between


def test_takeoff_hover_land(mission_run, mavsdk_fly, plans, fly_plan_module):
    run = mission_run(instance=11)
    log = []

    async def mission(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await fly_plan_module.fly(vehicle, str(plans / "takeoff_hover_land.plan"),
                                  run.wall_timeout(200), log.append)

    mavsdk_fly(mission, run.wall_timeout(300))
    reached = run.gcs.reached()
    modes = run.gcs.modes()
    truth = run.truth()

    # The takeoff item is reached at 20 m; the loiter item starts the hold.
    assert [seq for _, seq in reached][:2] == [0, 1], reached
    t_hold = reached[1][0]
    ground = -truth["d_m"][0]
    height = -truth["d_m"] - ground
    hold = between(truth, t_hold, t_hold + 60.0)
    err = height[hold] - 20.0
    print(f"hold {t_hold:.1f}..{t_hold + 60:.1f} s: height {height[hold].min():.2f}.."
          f"{height[hold].max():.2f} m above the start")

    # Touch-down: the fastest sink over the last half metre of the landing
    # (the NAV_LAND item, seq 2, current).
    t_land = next(t for t, m in run.gcs.of("MISSION_CURRENT") if m.seq == 2)
    sink = np.gradient(truth["d_m"], truth["t_s"])
    final = (truth["t_s"] >= t_land) & (height < 0.5)
    touchdown = sink[final].max()
    print(f"touch-down sink rate {touchdown:.3f} m/s")
    assert touchdown < 0.5

    # Disarmed on the ground at the end.
    last_mode = modes[-1]
    assert last_mode[2] is False, modes
    assert height[-1] < 0.3

    # The hold.
    assert hold.sum() > 10000
    assert np.abs(err).max() < 2.0
