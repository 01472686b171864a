"""Acceptance 5: the failsafes. The API client goes silent → RTL after
COM_DL_LOSS_T; the vehicle leaves an uploaded geofence → RTL; the battery
runs low → RTL. Each judged by the modes the vehicle reports to a passive
ground-station listener. A ground station keeps the wall clock whatever
the speed factor, so the link-loss timeout is wall-clock seconds."""

import asyncio
import time

import numpy as np
from mavsdk.plugins.mission_raw import MissionItem

from mission_flight import HOME, ROOT, SUB_RTL, Geodesy, between, take_off


def in_rtl(gcs, clock="vehicle"):
    """(time, main, sub) of the first change into RTL, or None."""
    return next(((t, main, sub) for t, (main, sub), _ in gcs.modes(clock) if sub == SUB_RTL), None)


def test_api_link_loss_returns_to_launch(mission_run, mavsdk_fly, fly_plan_module):
    run = mission_run(instance=16)
    loss_timeout = 5

    async def fly_then_go_silent(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await vehicle.param.set_param_int("NAV_DLL_ACT", 2)
        await vehicle.param.set_param_int("COM_DL_LOSS_T", loss_timeout)
        await fly_plan_module.wait_armable(vehicle, run.wall_timeout(60))
        await take_off(vehicle, 15.0, run.wall_timeout(120))
        # Leaving the context closes MAVSDK: no more heartbeats.

    mavsdk_fly(fly_then_go_silent, run.wall_timeout(300))
    silent_from = time.monotonic()
    t_rtl, _, _ = run.gcs.wait_for(lambda gcs: in_rtl(gcs, "wall"), 3 * loss_timeout,
                                   "RTL after the link loss")
    delay = t_rtl - silent_from
    print(f"API silent, RTL {delay:.2f} s of wall time later (COM_DL_LOSS_T {loss_timeout} s)")
    texts = [text for _, text in run.gcs.statustexts()]
    print("STATUSTEXT:", texts)
    assert loss_timeout - 0.5 <= delay <= loss_timeout + 2.0
    assert "no connection to the ground station" in "".join(texts)


def test_geofence_breach_returns_to_launch(mission_run, mavsdk_fly, fly_plan_module):
    run = mission_run(instance=17)
    radius = 40.0
    geo = Geodesy(*HOME[:2])

    async def breach(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await vehicle.param.set_param_int("GF_ACTION", 3)
        fence = MissionItem(seq=0, frame=0, command=5003, current=1, autocontinue=0,
                            param1=radius, param2=0.0, param3=0.0, param4=0.0,
                            x=round(HOME[0] * 1e7), y=round(HOME[1] * 1e7), z=0.0, mission_type=1)
        await vehicle.mission.upload_geofence([fence])
        await fly_plan_module.wait_armable(vehicle, run.wall_timeout(60))
        await take_off(vehicle, 15.0, run.wall_timeout(120))
        # NAV_FENCE_CIRCLE_INCLUSION (5003) above; now go 100 m north, through it.
        lat = HOME[0] + np.degrees(100.0 / geo.r_n)
        await vehicle.action.goto_location(lat, HOME[1], HOME[2] + 15.0, 0.0)
        await fly_plan_module.wait_landed(vehicle, run.wall_timeout(400))

    try:
        mavsdk_fly(breach, run.wall_timeout(600))
    finally:
        print("modes:", run.gcs.modes())
        print("STATUSTEXT:", run.gcs.statustexts())
    t_rtl, _, _ = in_rtl(run.gcs)
    # The breach's moment is its STATUSTEXT's: the mode is seen in the next
    # HEARTBEAT, up to a second (4 m at cruise speed) later.
    t_breach = next(t for t, text in run.gcs.statustexts() if "geofence breached" in text)
    truth = run.truth()
    dist = np.hypot(truth["n_m"], truth["e_m"])
    after = between(truth, t_rtl, truth["t_s"][-1])
    at_breach = dist[truth["t_s"] <= t_breach].max()
    print(f"breach at {t_breach:.2f} s, {at_breach:.1f} m from home; RTL seen at {t_rtl:.1f} s; "
          f"farthest from home {dist.max():.1f} m (fence {radius} m); landed {dist[-1]:.1f} m from home")
    assert t_breach <= t_rtl
    assert at_breach <= radius + 2.0
    assert dist.max() < radius + 15.0 and dist[after][-1] < 5.0


def test_low_battery_returns_to_launch(mission_run, mavsdk_fly, fly_plan_module, tmp_path):
    # The cloudship with a small pack plugged in at a quarter charge: its
    # voltage tells the autopilot so, and the critical level (BAT_CRIT_THR,
    # 7 %) comes within a couple of minutes of hovering.
    text = (ROOT / "sitl" / "models" / "cloudship.toml").read_text()
    assert "capacity_mah = 5000.0" in text
    model = tmp_path / "cloudship_small_pack.toml"
    model.write_text(text.replace("capacity_mah = 5000.0",
                                  "capacity_mah = 300.0\ninitial_charge = 0.25"))
    run = mission_run(instance=18, model=str(model))
    start = {}

    async def fly_until_low(mavsdk):
        vehicle = await fly_plan_module.connect(mavsdk, run.api_url)
        await vehicle.param.set_param_float("BAT1_CAPACITY", 300.0)
        await vehicle.param.set_param_int("COM_LOW_BAT_ACT", 3)
        await fly_plan_module.wait_armable(vehicle, run.wall_timeout(60))
        async for battery in vehicle.telemetry.subscribe_battery():
            start["remaining"] = battery.remaining_percent
            break
        await take_off(vehicle, 15.0, run.wall_timeout(120))
        await fly_plan_module.wait_landed(vehicle, run.wall_timeout(600))

    mavsdk_fly(fly_until_low, run.wall_timeout(900))
    t_rtl, _, _ = in_rtl(run.gcs)
    battery = [(t, m.battery_remaining) for t, m in run.gcs.of("BATTERY_STATUS")]
    at_rtl = next(r for t, r in battery if t >= t_rtl - 0.5)
    texts = "".join(text for _, text in run.gcs.statustexts())
    truth = run.truth()
    home_error = np.hypot(truth["n_m"][-1], truth["e_m"][-1])
    print(f"battery {start['remaining']:.0f} % at arming; RTL at {t_rtl:.1f} s with {at_rtl} % "
          f"left; landed {home_error:.1f} m from home")
    assert 20 <= start["remaining"] <= 30
    assert at_rtl <= 8 and "critical battery" in texts
    assert home_error < 5.0
