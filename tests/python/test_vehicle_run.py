"""`dirigible run` as a program: what it prints, how it stops on SIGINT or
at --duration, and what it leaves behind (the parameter file, a tlog that
pymavlink reads)."""

import re
import subprocess
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from vehicle import start


def test_endpoints_sigint_params_and_tlog(daemons, dirigible, tmp_path):
    tlog = tmp_path / "flight.tlog"
    params = tmp_path / "run.params.toml"
    v = start(daemons, dirigible, tmp_path, 22, "--tlog", str(tlog), params=params)
    banner = "".join(v.daemon.lines)
    print(banner)
    assert "ground station (QGroundControl, MAVProxy): udp 127.0.0.1:18592 -> 127.0.0.1:14550" in banner
    assert "API (MAVSDK): udp 127.0.0.1:14602 -> 127.0.0.1:14562; connect with udpin://0.0.0.0:14562" in banner
    assert f"parameters: {params}" in banner
    assert "system id 23" in banner and "speed 5x" in banner

    with v.api() as link:
        link.heard_from()
        link.send(mavlink.MAVLink_param_set_message(v.system_id, 1, b"MIS_TAKEOFF_ALT", 12.75,
                                                    mavlink.MAV_PARAM_TYPE_REAL32))
        echo = link.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
        assert echo.param_value == 12.75
        sim_at_stop = link.wait_sim()
    err = v.daemon.stop()
    print(f"stopped {v.daemon.stop_seconds:.2f} s after SIGINT, exit {v.daemon.returncode}\n{err.splitlines()[-1]}")
    assert v.daemon.returncode == 0
    assert v.daemon.stop_seconds < 3.0
    stopped = re.search(r"dirigible run: stopped at ([0-9.]+) s; GCS link: (.*); API link: frames in (\d+)", err)
    assert stopped, err
    assert float(stopped.group(1)) >= sim_at_stop and int(stopped.group(3)) >= 2

    assert "MIS_TAKEOFF_ALT = 12.75" in params.read_text()

    log = mavutil.mavlink_connection(str(tlog))
    kinds, ours, theirs, stamps = {}, 0, 0, []
    param_set = param_value = None
    while (m := log.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            continue
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
        stamps.append(m._timestamp)
        if m.get_type() == "HEARTBEAT":
            if m.get_srcSystem() == v.system_id and m.get_srcComponent() == 1:
                assert m.type == mavlink.MAV_TYPE_AIRSHIP
                ours += 1
            elif m.type == mavlink.MAV_TYPE_GCS:
                theirs += 1
        elif m.get_type() == "PARAM_SET":
            param_set = m
        elif m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT" and param_set is not None:
            param_value = m
    print(f"tlog: {sum(kinds.values())} messages, {ours} vehicle and {theirs} GCS heartbeats; "
          f"{dict(sorted(kinds.items(), key=lambda kv: -kv[1])[:8])}")
    assert ours >= 2 and theirs >= 1
    assert param_set is not None and param_set.param_value == 12.75 and param_set.param_id == "MIS_TAKEOFF_ALT"
    assert param_value is not None and param_value.param_value == 12.75
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] < 60


def test_duration_ends_the_run_by_itself(dirigible, cache_dir, tmp_path):
    t = time.monotonic()
    run = subprocess.run([dirigible, "run", "--instance", "23", "--params", str(tmp_path / "p.toml"),
                          "--speed-factor", "max", "--duration", "3"],
                         capture_output=True, text=True, timeout=60, env={"DIRIGIBLE_CACHE_DIR": cache_dir})
    elapsed = time.monotonic() - t
    print(f"exit {run.returncode} after {elapsed:.2f} s: {run.stderr.splitlines()[-1]}")
    assert run.returncode == 0
    assert "dirigible run: stopped at 3.000 s" in run.stderr
    # Nothing was set, so no parameter file is needed.
    assert not (tmp_path / "p.toml").exists()


def test_bad_options_are_refused(dirigible, cache_dir, tmp_path):
    for args, why in ((["--inject-loss", "1.5"], "inject-loss"), (["--speed-factor", "0"], "speed factor"),
                      (["--home", "95,8,400"], "home")):
        run = subprocess.run([dirigible, "run", "--instance", "24", "--params", str(tmp_path / "p.toml"), *args],
                             capture_output=True, text=True, timeout=30, env={"DIRIGIBLE_CACHE_DIR": cache_dir})
        print(f"{args}: exit {run.returncode}: {run.stderr.strip().splitlines()[-1] if run.stderr.strip() else ''}")
        assert run.returncode == 2, (args, run.stderr)
        assert why in run.stderr.lower()
