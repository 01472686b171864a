#!/usr/bin/env python3
"""Writes the QGroundControl .plan files of this folder around the default
home (PX4's SITL home in Zurich, 47.397742 N, 8.545594 E, 488 m), so their
geometry is exact and reproducible: `python3 missions/make_plans.py`.

The files are plain QGroundControl plans (file version 1, mission version 2,
survey complex item version 5), which QGroundControl opens and MAVSDK's
`mission_raw.import_qgroundcontrol_mission` reads."""

import json
import math
import pathlib

HOME = (47.397742, 8.545594, 488.0)
HERE = pathlib.Path(__file__).resolve().parent

# MAV_CMD and MAV_FRAME numbers (MAVLink common.xml).
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME = 16, 17, 19
NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF = 20, 21, 22
DO_JUMP, DO_CHANGE_SPEED = 177, 178
FRAME_MISSION, FRAME_RELATIVE_ALT = 2, 3

# WGS-84 radii of curvature at the home latitude, for metre offsets.
A, E2 = 6378137.0, 6.69437999014e-3
_s = math.sin(math.radians(HOME[0]))
R_N = A * (1 - E2) / (1 - E2 * _s * _s) ** 1.5
R_E = A / math.sqrt(1 - E2 * _s * _s) * math.cos(math.radians(HOME[0]))


def offset(north_m, east_m):
    """Latitude and longitude `north_m`, `east_m` from home (rounded to the
    1e-7 degree of MISSION_ITEM_INT)."""
    return (round(HOME[0] + math.degrees(north_m / R_N), 7),
            round(HOME[1] + math.degrees(east_m / R_E), 7))


class Plan:
    def __init__(self):
        self.items = []

    def add(self, command, params=(0, 0, 0, None), at=None, alt=0.0, frame=FRAME_RELATIVE_ALT):
        # QGroundControl numbers items from 1 in doJumpId.
        jump_id = len(self.items) + 1
        lat, lon = offset(*at) if at is not None else (0, 0)
        item = {
            "autoContinue": True,
            "command": command,
            "doJumpId": jump_id,
            "frame": frame,
            "params": list(params) + ([lat, lon, alt] if at is not None else [0, 0, alt]),
            "type": "SimpleItem",
        }
        if frame == FRAME_RELATIVE_ALT and at is not None:
            item.update({"Altitude": alt, "AltitudeMode": 1, "AMSLAltAboveTerrain": None})
        self.items.append(item)
        return jump_id

    def json(self, fence=None):
        return {
            "fileType": "Plan",
            "groundStation": "QGroundControl",
            "version": 1,
            "mission": {
                "cruiseSpeed": 4,
                "hoverSpeed": 4,
                "firmwareType": 12,  # MAV_AUTOPILOT_PX4
                "vehicleType": 7,  # MAV_TYPE_AIRSHIP
                "globalPlanAltitudeMode": 1,
                "plannedHomePosition": list(HOME),
                "items": self.items,
                "version": 2,
            },
            "geoFence": {"circles": [], "polygons": fence or [], "version": 2},
            "rallyPoints": {"points": [], "version": 2},
        }


def write(name, plan_json):
    path = HERE / name
    path.write_text(json.dumps(plan_json, indent=4) + "\n")
    print(f"wrote {path.relative_to(HERE.parent)}")


def takeoff_hover_land():
    """Take off to 20 m, hold 60 s over home, land there."""
    p = Plan()
    p.add(NAV_TAKEOFF, (0, 0, 0, None), at=(0, 0), alt=20.0)
    p.add(NAV_LOITER_TIME, (60, 0, 0, None), at=(0, 0), alt=20.0)
    p.add(NAV_LAND, (0, 0, 0, None), at=(0, 0), alt=0.0)
    return p.json()


# The square's corners (north, east), 100 m legs, home at its south-west
# side's middle so the first leg starts 50 m out.
SQUARE = [(50.0, -50.0), (50.0, 50.0), (-50.0, 50.0), (-50.0, -50.0)]


def square_patrol():
    """Take off, fly to the first corner and round the 100 m square twice:
    after closing the first lap, one DO_JUMP (repeat 1) goes back to the
    leg to the second corner. The script then returns to launch."""
    p = Plan()
    p.add(NAV_TAKEOFF, (0, 0, 0, None), at=(0, 0), alt=20.0)
    # Fly-through corners: hold 0 s, acceptance radius 5 m.
    for corner in SQUARE + SQUARE[:1]:
        p.add(NAV_WAYPOINT, (0, 5, 0, None), at=corner, alt=20.0)
    # DO_JUMP param1 is the target's sequence number as uploaded (MAVSDK's
    # import passes it through): 2, the second corner. param2: repeats.
    p.add(DO_JUMP, (2, 1, 0, 0), frame=FRAME_MISSION)
    return p.json()


def survey():
    """A lawnmower survey of a 150 m x 90 m field north-east of home, as
    QGroundControl's survey tool saves it: a complex item whose generated
    transects are in TransectStyleComplexItem.Items."""
    p = Plan()
    p.add(NAV_TAKEOFF, (0, 0, 0, None), at=(0, 0), alt=25.0)
    p.add(DO_CHANGE_SPEED, (1, 3, -1, 0), frame=FRAME_MISSION)
    spacing, width, south, west = 30.0, 150.0, 20.0, 20.0
    transects = []
    for k in range(4):
        north = south + k * spacing
        ends = [(north, west), (north, west + width)]
        if k % 2:
            ends.reverse()
        for end in ends:
            lat, lon = offset(*end)
            transects.append({
                "autoContinue": True, "command": NAV_WAYPOINT, "doJumpId": 0,
                "frame": FRAME_RELATIVE_ALT, "params": [0, 5, 0, None, lat, lon, 25.0],
                "type": "SimpleItem",
            })
    seq0 = len(p.items) + 1
    for i, t in enumerate(transects):
        t["doJumpId"] = seq0 + i
    polygon = [list(offset(n, e)) for n, e in
               [(south, west), (south, west + width),
                (south + 3 * spacing, west + width), (south + 3 * spacing, west)]]
    p.items.append({
        "type": "ComplexItem",
        "complexItemType": "survey",
        "version": 5,
        "angle": 90,
        "entryLocation": 0,
        "flyAlternateTransects": False,
        "splitConcavePolygons": False,
        "polygon": polygon,
        "TransectStyleComplexItem": {
            "version": 2,
            "Items": transects,
            "CameraShots": 0,
            "CameraTriggerInTurnAround": True,
            "HoverAndCapture": False,
            "Refly90Degrees": False,
            "TurnAroundDistance": 10,
            "VisualTransectPoints": [list(offset(*e)) for e in
                                     [(south + k * spacing, west + (width if (k % 2) ^ j else 0))
                                      for k in range(4) for j in range(2)]],
            "CameraCalc": {"version": 1, "CameraName": "Manual (no camera specs)",
                           "DistanceToSurface": 25, "DistanceToSurfaceRelative": True,
                           "AdjustedFootprintSide": spacing, "AdjustedFootprintFrontal": 25},
        },
    })
    p.add(NAV_RETURN_TO_LAUNCH, (0, 0, 0, 0), frame=FRAME_MISSION)
    return p.json()


STATION = (0.0, 0.0)


def station_keeping():
    """Take off and hold the point 20 m above home (nose into the wind) for
    five minutes, then return and land."""
    p = Plan()
    p.add(NAV_TAKEOFF, (0, 0, 0, None), at=(0, 0), alt=20.0)
    p.add(NAV_LOITER_TIME, (300, 0, 0, None), at=STATION, alt=20.0)
    p.add(NAV_RETURN_TO_LAUNCH, (0, 0, 0, 0), frame=FRAME_MISSION)
    return p.json()


if __name__ == "__main__":
    write("takeoff_hover_land.plan", takeoff_hover_land())
    write("square_patrol.plan", square_patrol())
    write("survey.plan", survey())
    write("station_keeping.plan", station_keeping())
