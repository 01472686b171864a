"""sitl/campaign.py: Monte-Carlo campaigns on Ray (issue 17, parts 1 and 2).

The draws, the campaign file's errors, a mission's flown order and its
track error are checked without Ray. The Ray tests share one cluster, a
head and a worker started with `ray start` on 127.0.0.1 inside a private
network namespace (ray_sandbox.py): the 12-run wind sweep twice with
identical results, then resumed (acceptance 1); the same sweep on a local
Ray, as the campaign starts one without --address, gives the same results
(a campaign's results do not depend on the cluster); two square patrols
flown by MAVSDK in parallel on one machine, each on its own instance
(acceptance 3, the 20-mission campaign in small).
"""

import importlib.util
import json
import math
import shutil
import socket
import statistics
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image

from dirigible_daemon import ROOT
from ray_sandbox import make_sandbox

sys.path.insert(0, str(ROOT / "missions"))

import track_error  # noqa: E402

CAMPAIGNS = ROOT / "sitl" / "campaigns"


def load_module(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


campaign = load_module("campaign", ROOT / "sitl" / "campaign.py")


# ------------------------------------------------------------ without Ray


def test_draws_are_seeded_per_run_and_key_and_follow_their_laws(tmp_path):
    """Each draw depends on (seed, run, key) only; over 4000 runs the laws'
    moments match their closed forms (the truncated normal's mean and
    variance from the standard formulas, not from the code)."""
    c = campaign.load_campaign(CAMPAIGNS / "wind_dispersion.toml")
    c.runs = 4000
    draws = [c.values(i) for i in range(c.runs)]
    again = campaign.load_campaign(CAMPAIGNS / "wind_dispersion.toml")
    assert [again.values(i) for i in (0, 17, 3999)] == [draws[0], draws[17], draws[3999]]

    speed = np.array([d["environment.wind.speed_mps"] for d in draws])
    assert speed.min() >= 0.0 and speed.max() <= 6.0
    # Uniform on [0, 6]: mean 3, sd 6/√12; 4 standard errors.
    assert abs(speed.mean() - 3.0) < 4 * (6 / math.sqrt(12)) / math.sqrt(len(speed))
    assert abs(speed.std() - 6 / math.sqrt(12)) < 0.05

    # N(1.5, 0.75) truncated to [0, 4]: α = -2, β = 3.33.
    w20 = np.array([d["environment.wind.w20_mps"] for d in draws])
    assert w20.min() >= 0.0 and w20.max() <= 4.0
    mu, sd, a, b = 1.5, 0.75, (0 - 1.5) / 0.75, (4 - 1.5) / 0.75
    phi = statistics.NormalDist()
    z = phi.cdf(b) - phi.cdf(a)
    mean = mu + sd * (phi.pdf(a) - phi.pdf(b)) / z
    var = sd**2 * (1 + (a * phi.pdf(a) - b * phi.pdf(b)) / z - ((phi.pdf(a) - phi.pdf(b)) / z) ** 2)
    print(f"truncated normal: mean {w20.mean():.4f} (closed form {mean:.4f}), "
          f"sd {w20.std():.4f} ({math.sqrt(var):.4f})")
    assert abs(w20.mean() - mean) < 4 * math.sqrt(var / len(w20))
    assert abs(w20.std() - math.sqrt(var)) < 0.02
    assert all(d["environment.wind.exceedance_probability"] == 0.01 for d in draws)

    # A key added to the campaign leaves the other keys' draws as they were.
    text = (CAMPAIGNS / "wind_dispersion.toml").read_text()
    text = text.replace("[vary]\n", "[vary]\n\"environment.wind.down_mps\" = { uniform = [-0.5, 0.5] }\n")
    text = text.replace('"drift_base.toml"', f'"{CAMPAIGNS / "drift_base.toml"}"')
    (tmp_path / "more.toml").write_text(text)
    more = campaign.load_campaign(tmp_path / "more.toml")
    assert all(more.values(i)[k] == draws[i][k] for i in (0, 5, 99) for k in draws[0])


def test_choice_and_grid(tmp_path):
    """Weighted choices come up in their proportions; grid keys form a full
    factorial that every block of runs covers, the first key slowest."""
    (tmp_path / "c.toml").write_text(f"""
scenario = "{CAMPAIGNS / 'drift_base.toml'}"
runs = 3000
seed = 7
[vary]
"environment.wind.speed_mps" = {{ grid = [1.0, 2.0, 3.0] }}
"environment.wind.turbulence" = {{ choice = ["light", "moderate", "severe"], weights = [3, 1, 0] }}
"initial.position_ned_m.2" = {{ grid = [-100.0, -150.0] }}
"environment.wind.from_deg" = {{ uniform = [0.0, 360.0] }}
""")
    c = campaign.load_campaign(tmp_path / "c.toml")
    values = [c.values(i) for i in range(c.runs)]
    points = [(v["environment.wind.speed_mps"], v["initial.position_ned_m.2"]) for v in values[:6]]
    assert points == [(1.0, -100.0), (1.0, -150.0), (2.0, -100.0), (2.0, -150.0), (3.0, -100.0), (3.0, -150.0)]
    # The same grid point six runs later, with draws of its own.
    assert all(values[i]["environment.wind.from_deg"] != values[i + 6]["environment.wind.from_deg"]
               for i in range(6))
    turbulence = [v["environment.wind.turbulence"] for v in values]
    assert "severe" not in turbulence
    light = turbulence.count("light") / len(turbulence)
    assert abs(light - 0.75) < 4 * math.sqrt(0.75 * 0.25 / len(turbulence))
    scenario = c.spec(1).scenario_text
    assert "seed = 8" in scenario and "-150.0" in scenario and 'output = "flight.csv"' in scenario


@pytest.mark.parametrize("body, message", [
    ('runs = 10\n[vary]\n"a" = { grid = [1, 2, 3] }', "runs = 10 is not a multiple of the grid's 3 points"),
    ('[vary]\n"x" = { uniform = [2.0, 1.0] }', 'vary."x".uniform: low 2.0 above high 1.0'),
    ('[vary]\n"x" = { normal = [0.0, 0.0] }', "standard deviation must be > 0"),
    ('[vary]\n"x" = { uniform = [0, 1], grid = [1] }', "give exactly one of"),
    ('[vary]\n"seed" = { uniform = [0, 1] }', "the campaign sets `seed` in every run"),
    ('[vary]\n"initial.position_ned_m.3" = 1.0', "is an array of 3, `3` is no index of it"),
    ('[vary]\n"duration_s.x" = 1.0', "duration_s is a value, not a table or array"),
    ("rusn = 3", "unknown field(s) ['rusn']"),
    ('[mission]\nplan = "nowhere.plan"', "mission.plan nowhere.plan"),
])
def test_campaign_file_errors_name_the_file_and_key(tmp_path, body, message):
    path = tmp_path / "bad.toml"
    path.write_text(f'scenario = "{CAMPAIGNS / "drift_base.toml"}"\n{body}\n')
    with pytest.raises(campaign.CampaignError) as e:
        campaign.load_campaign(path)
    assert str(path) in str(e.value) and message in str(e.value), str(e.value)


def test_a_bad_campaign_is_refused_with_exit_code_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('scenario = "missing.toml"\n')
    out = subprocess.run([sys.executable, ROOT / "sitl" / "campaign.py", path, "--out", tmp_path / "out"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and f"error: {path}: scenario missing.toml" in out.stderr, out.stderr
    assert not (tmp_path / "out").exists()


def plan_items(plan):
    """A .plan's simple items as MAVSDK's MissionRaw items carry them."""
    items = json.loads(plan.read_text())["mission"]["items"]
    return [SimpleNamespace(command=it["command"], param1=it["params"][0] or 0, param2=it["params"][1] or 0,
                            x=round(it["params"][4] * 1e7), y=round(it["params"][5] * 1e7)) for it in items]


def test_square_patrol_is_flown_twice_round_by_its_do_jump():
    items = plan_items(ROOT / "missions" / "square_patrol.plan")
    assert track_error.mission_sequence(items) == [0, 1, 2, 3, 4, 5, 2, 3, 4, 5]
    # A DO_JUMP onto itself forever is refused, not followed forever.
    with pytest.raises(ValueError):
        track_error.flown_sequence([16, 177], [(0, 0), (1, 1e9)], limit=1000)


def test_track_error_of_a_track_beside_the_legs():
    """A track 3 m to the right of every leg of the patrol (from the top of
    the takeoff on) is 3 m from the legs at most; only near the end of the
    diagonal approach, where it passes outside the square, is the square's
    side nearer. The first leg starts where the takeoff ended."""
    items = plan_items(ROOT / "missions" / "square_patrol.plan")
    home = (47.397742, 8.545594)
    geo = track_error.Geodesy(*home)
    order = track_error.mission_sequence(items)
    corners = [geo.ne(items[i].x * 1e-7, items[i].y * 1e-7) for i in order[1:]]
    start = (2.0, -1.0)  # where the takeoff ended
    points, times, reached, t = [np.array(start)], [0.0], [(0.0, 0)], 0.0
    for seq, a, b in zip(order[1:], [start] + corners[:-1], corners):
        a, b = np.array(a), np.array(b)
        u = (b - a) / np.linalg.norm(b - a)
        right = np.array([-u[1], u[0]])  # north-east frame: right of the direction of travel
        for s in np.linspace(0.0, 1.0, 200)[1:]:
            t += 0.1
            points.append(a + s * (b - a) + 3.0 * right)
            times.append(t)
        reached.append((t, seq))
    p = np.array(points)
    truth = {"t_s": np.array(times), "n_m": p[:, 0], "e_m": p[:, 1]}
    e = track_error.track_error(truth, items, reached, home)
    print(f"rms {e.rms_m:.4f} m, max {e.max_m:.4f} m over {e.t0_s}..{e.t1_s} s")
    assert e.t0_s == 0.0 and e.t1_s == pytest.approx(t)
    assert e.max_m == pytest.approx(3.0, abs=0.02) and 2.8 < e.rms_m <= e.max_m
    # Only the reports that follow the plan count: a skipped corner ends the legs there.
    short = track_error.track_error(truth, items, reached[:3] + reached[4:], home)
    assert short.t1_s == reached[2][0]
    assert track_error.track_error(truth, items, reached[1:], home) is None


def test_reached_items_and_their_times_from_a_tlog(tmp_path):
    """MISSION_ITEM_REACHED of the vehicle in a tlog, at the time_boot_ms of
    its ATTITUDE before it: a report sent to two links counts once, frames of
    other systems do not count, a seq of 0 (a MAVLink 2 payload cut to one
    byte) is read as 0."""
    from pymavlink.dialects.v20 import common

    def encoder(system):
        mav = common.MAVLink(None, srcSystem=system, srcComponent=1)
        mav.robust_parsing = True
        return mav

    vehicle, other = encoder(3), encoder(245)
    frames = [(vehicle, vehicle.attitude_encode(1500, 0, 0, 0, 0, 0, 0)),
              (vehicle, vehicle.mission_item_reached_encode(0)), (vehicle, vehicle.mission_item_reached_encode(0)),
              (other, other.mission_item_reached_encode(7)), (other, other.attitude_encode(99000, 0, 0, 0, 0, 0, 0)),
              (vehicle, vehicle.attitude_encode(2750, 0, 0, 0, 0, 0, 0)),
              (vehicle, vehicle.mission_item_reached_encode(1))]
    with open(tmp_path / "f.tlog", "wb") as f:
        for k, (mav, msg) in enumerate(frames):
            f.write((1_700_000_000_000_000 + k).to_bytes(8, "big") + msg.pack(mav))
    assert len(frames[1][1].get_msgbuf()) == 12 + 1  # the payload cut to one byte
    assert track_error.reached_in_tlog(tmp_path / "f.tlog", 3) == [(1.5, 0), (2.75, 1)]


def test_instances_are_not_shared(monkeypatch, tmp_path):
    """Two runs on one machine hold two instances; an instance whose port
    something else holds is passed over."""
    monkeypatch.setattr(campaign.tempfile, "gettempdir", lambda: str(tmp_path))
    with campaign.Instance(start=0) as a, campaign.Instance(start=0) as b:
        assert a.number == campaign.INSTANCES[0] and b.number == campaign.INSTANCES[1]
        taken = campaign.INSTANCES[2]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 14540 + taken))
            with campaign.Instance(start=2) as c:
                assert c.number == campaign.INSTANCES[3]
    with campaign.Instance(start=0) as d:  # released again
        assert d.number == campaign.INSTANCES[0]
    # No instance's MAVSDK port is another's vehicle port or the GCS port.
    ports = [campaign.instance_ports(n) for n in campaign.INSTANCES]
    flat = [p for group in ports for p in group]
    assert len(set(flat)) == len(flat) and 14550 not in flat


def test_campaign_plot_draws_the_distributions(tmp_path):
    """sitl/campaign_plot.py on a results table: one panel per varied key
    and per output."""
    import pyarrow as pa

    rng = np.random.default_rng(3)
    n = 50
    speed = rng.uniform(0, 6, n)
    table = pa.table({"run": np.arange(n), "seed": 100 + np.arange(n),
                      "environment.wind.speed_mps": speed,
                      "environment.wind.from_deg": rng.uniform(0, 360, n),
                      "success": speed < 5, "final_n_m": rng.normal(0, 50, n),
                      "final_e_m": 60 * speed, "min_altitude_m": rng.normal(500, 3, n)})
    pq.write_table(table, tmp_path / "results.parquet")
    figure = tmp_path / "campaign.png"
    out = subprocess.run([sys.executable, ROOT / "sitl" / "campaign_plot.py", tmp_path / "results.parquet",
                          "-o", figure, "--outputs", "final_e_m,min_altitude_m"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    with Image.open(figure) as image:
        colours = len(image.convert("RGB").getcolors(maxcolors=1 << 24))
        print(f"{figure.name}: {image.size}, {colours} colours")
        assert colours > 50
    bad = subprocess.run([sys.executable, ROOT / "sitl" / "campaign_plot.py", tmp_path / "results.parquet",
                          "-o", figure, "--outputs", "final_x"], capture_output=True, text=True)
    assert bad.returncode == 2 and "final_x" in bad.stderr


# ---------------------------------------------------------------- on Ray


@pytest.fixture(scope="module")
def cluster(cache_dir, dirigible):
    """A Ray cluster of a head and one worker, 1 CPU each, on 127.0.0.1 in
    a private network namespace, shared by this module's Ray tests."""
    sandbox = make_sandbox(cache_dir, dirigible)
    try:
        print("cluster at", sandbox.start_cluster(workers=1))
        yield sandbox
    finally:
        sandbox.close()


def fly(sandbox, campaign_file, out, *extra, timeout=300):
    run = sandbox.campaign(campaign_file, "--out", out, *extra, timeout=timeout)
    print(run.stdout, run.stderr[-3000:])
    assert run.returncode == 0, run.stderr
    return run


def results(out):
    return (out / "results.csv").read_bytes(), pq.read_table(out / "results.parquet")


@pytest.fixture(scope="module")
def sweep_on_cluster(cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "first"
    fly(cluster, CAMPAIGNS / "wind_sweep.toml", out, "--address", cluster.address)
    return out


def test_wind_sweep_on_a_cluster(cluster, sweep_on_cluster, tmp_path):
    """Acceptance 1: 12 rows, the drift growing with the wind; the same
    campaign again gives the same bytes; called again on the same --out it
    flies nothing, and after losing runs it flies just those."""
    first = sweep_on_cluster
    csv, table = results(first)
    rows = table.to_pylist()
    assert [r["run"] for r in rows] == list(range(12)) and [r["seed"] for r in rows] == list(range(100, 112))
    assert all(r["success"] for r in rows)
    speed = np.array([r["environment.wind.speed_mps"] for r in rows])
    drift = np.hypot([r["final_n_m"] for r in rows], [r["final_e_m"] for r in rows])
    print("wind (m/s) and drift after 60 s (m):", ", ".join(f"{s:g}: {d:.1f}" for s, d in zip(speed, drift)))
    assert list(speed) == [float(i) for i in range(12)]
    assert np.all(np.diff(drift) > 0)
    # Started at rest, the ship cannot drift further than the air moved.
    assert np.all(drift[1:] < 60.0 * speed[1:] + drift[0])
    # The drift is along the wind: towards from_deg + 180°.
    heading = np.degrees(np.arctan2([r["final_e_m"] for r in rows], [r["final_n_m"] for r in rows]))
    downwind = np.array([r["environment.wind.from_deg"] for r in rows]) + 180.0
    off = (heading - downwind + 180.0) % 360.0 - 180.0
    assert np.all(np.abs(off[4:]) < 10.0), off
    nodes = {json.loads((first / "runs" / f"{i:05d}" / "run.json").read_text())["node"] for i in range(12)}
    assert len(nodes) == 2, "both nodes of the cluster fly runs"
    assert (first / "runs" / "00003" / "scenario.toml").is_file()
    assert (first / "runs" / "00003" / "flight.csv.gz").stat().st_size > 1000

    second = tmp_path / "second"
    fly(cluster, CAMPAIGNS / "wind_sweep.toml", second, "--address", cluster.address)
    csv2, table2 = results(second)
    assert csv2 == csv and table2.equals(table)

    stamps = {p: p.stat().st_mtime_ns for p in first.rglob("*")}
    third = fly(cluster, CAMPAIGNS / "wind_sweep.toml", first, "--address", cluster.address)
    assert "12 runs, all finished" in third.stdout and "nothing to fly" in third.stdout
    assert {p: p.stat().st_mtime_ns for p in first.rglob("*")} == stamps

    # Resumable: runs lost (or never finished) are flown again, only they.
    for i in (3, 8):
        shutil.rmtree(second / "runs" / f"{i:05d}")
    again = fly(cluster, CAMPAIGNS / "wind_sweep.toml", second, "--address", cluster.address)
    assert "10 finished" in again.stdout and "2 to fly" in again.stdout
    assert results(second)[0] == csv


def test_a_shipped_binary_flies_the_same_rows(cluster, sweep_on_cluster, tmp_path):
    """--ship-binary: the nodes run the binary sent in the job's runtime
    environment, not the one at its path, and fly the same rows. A smaller
    campaign of the same seed and keys draws the same values for its runs:
    its two rows are the sweep's first two."""
    text = (CAMPAIGNS / "wind_sweep.toml").read_text()
    text = text.replace("grid = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0]", "grid = [0.0, 1.0]")
    text = text.replace('"drift_base.toml"', f'"{CAMPAIGNS / "drift_base.toml"}"')
    (tmp_path / "two.toml").write_text(text)
    out = tmp_path / "shipped"
    fly(cluster, tmp_path / "two.toml", out, "--address", cluster.address, "--ship-binary")
    used = {json.loads((out / "runs" / f"{i:05d}" / "run.json").read_text())["binary"] for i in range(2)}
    print("binaries run:", used)
    assert all(b.endswith("/dirigible") and b != cluster.env["DIRIGIBLE_BIN"] for b in used)
    assert pq.read_table(out / "results.parquet").equals(results(sweep_on_cluster)[1].slice(0, 2))


def test_local_ray_gives_the_clusters_results(cache_dir, dirigible, sweep_on_cluster, tmp_path):
    """Without --address the campaign starts a local Ray (its own
    namespace here) and flies the same rows as the two-node cluster."""
    sandbox = make_sandbox(cache_dir, dirigible)
    try:
        fly(sandbox, CAMPAIGNS / "wind_sweep.toml", tmp_path / "local")
    finally:
        sandbox.close()
    assert results(tmp_path / "local")[0] == results(sweep_on_cluster)[0]


def test_patrol_missions_report_success_and_track_error(cluster, tmp_path):
    """Acceptance 3 in small: two square patrols flown at once through
    MAVSDK on the two nodes (one machine), each on its own instance and
    ports, one in calm air and one in a steady 2.5 m/s wind (no turbulence
    in either); each row says whether the mission succeeded and how far the
    ground truth kept from the legs. In calm air the patrol keeps within the
    10 m of the mission tests (tests/missions/test_square_patrol.py)."""
    text = (CAMPAIGNS / "patrol_wind.toml").read_text()
    text = text.replace("runs = 20", "runs = 2").replace("speed_factor = 20.0", 'speed_factor = "max"')
    text = text.replace("{ uniform = [0.0, 3.0] }", "{ grid = [0.0, 2.5] }")
    text = text.replace("[vary]\n", "[vary]\n\"environment.wind.w20_mps\" = 0.0\n")
    text = text.replace('"patrol_base.toml"', f'"{CAMPAIGNS / "patrol_base.toml"}"')
    text = text.replace('"../../missions/', f'"{ROOT / "missions"}/')
    (tmp_path / "patrol.toml").write_text(text)
    out = tmp_path / "out"
    fly(cluster, tmp_path / "patrol.toml", out, "--address", cluster.address, timeout=600)
    calm, windy = pq.read_table(out / "results.parquet").to_pylist()
    meta = [json.loads((out / "runs" / f"{i:05d}" / "run.json").read_text()) for i in range(2)]
    for r, m in zip((calm, windy), meta):
        print(f"run {r['run']}: wind {r['environment.wind.speed_mps']:.2f} m/s from "
              f"{r['environment.wind.from_deg']:.0f}°, instance {m['instance']}, success {r['success']} "
              f"{r['error']!r}, items {r['items_reached']}/{r['items_planned']}, track RMS {r['track_rms_m']:.2f} m, "
              f"max {r['track_max_m']:.2f} m over {r['legs_s']:.0f} s, {m['wall_s']:.0f} s wall")
        assert r["success"] == (r["error"] == "")
        assert r["items_planned"] == 10 and (r["items_reached"] == 10 or not r["success"])
        assert 0.0 < r["track_rms_m"] < r["track_max_m"]
        assert r["final_t_s"] > r["legs_s"]
    assert calm["success"] and calm["items_reached"] == 10
    assert calm["track_max_m"] < 10.0
    # Two square laps of 400 m at the 4 m/s cruise take 200 s at least.
    assert calm["legs_s"] > 800 / 4.0
    # Flown at once, they hold different instances. Whether they overlap is
    # the scheduler's and the machine's (a patrol takes 4–40 s of wall time):
    # the instance lock itself is `test_instances_are_not_shared`'s.
    (a, b) = meta
    overlap = a["started"] < b["started"] + b["wall_s"] and b["started"] < a["started"] + a["wall_s"]
    print(f"flown at once: {overlap}; instances {a['instance']}, {b['instance']}")
    assert not overlap or a["instance"] != b["instance"]
    # A failed mission keeps its telemetry log; a successful one does not.
    for r in (calm, windy):
        assert (out / "runs" / f"{r['run']:05d}" / "flight.tlog.gz").exists() == (not r["success"])


def test_a_mission_out_of_time_fails_with_its_reason(cluster, tmp_path):
    """A patrol given 90 s of simulated time is not flown: the row says so
    and why, and the run keeps its telemetry log."""
    text = (CAMPAIGNS / "patrol_wind.toml").read_text()
    text = text.replace("runs = 20", "runs = 1").replace("speed_factor = 20.0", 'speed_factor = "max"')
    text = text.replace("max_duration_s = 1200.0", "max_duration_s = 90.0")
    text = text.replace('"patrol_base.toml"', f'"{CAMPAIGNS / "patrol_base.toml"}"')
    text = text.replace('"../../missions/', f'"{ROOT / "missions"}/')
    (tmp_path / "short.toml").write_text(text)
    out = tmp_path / "out"
    fly(cluster, tmp_path / "short.toml", out, "--address", cluster.address)
    (row,) = pq.read_table(out / "results.parquet").to_pylist()
    print(row["error"], row["items_reached"], row["final_t_s"])
    assert not row["success"] and "not landed within 90 s of simulated time" in row["error"]
    assert 0 < row["items_reached"] < row["items_planned"] and row["final_t_s"] < 90.1
    assert (out / "runs" / "00000" / "flight.tlog.gz").stat().st_size > 1000
