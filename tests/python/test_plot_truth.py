"""sitl/plot_truth.py turns a truth CSV into the trajectory, altitude,
speed and modal-amplitude figure, and refuses a file that is not one."""

import subprocess
import sys

from PIL import Image

from dirigible_daemon import ROOT

SCENARIO = """model = "cloudship"
duration_s = 6.0
output = "truth.csv"
output_rate_hz = 100.0
[initial]
position_ned_m = [0.0, 0.0, -10.0]
[[actuators]]
t_s = 0.5
outputs = [0.6, 0.6, 0.4]
ramp_s = 0.5
"""


def test_plot_of_a_flight(dirigible, cache_dir, tmp_path):
    scenario = tmp_path / "climb.toml"
    scenario.write_text(SCENARIO)
    env = {"DIRIGIBLE_CACHE_DIR": cache_dir, "PATH": "/usr/bin:/bin"}
    subprocess.run([dirigible, "fly", str(scenario)], check=True, env=env, capture_output=True)
    figure = tmp_path / "flight.png"
    out = subprocess.run([sys.executable, str(ROOT / "sitl" / "plot_truth.py"), str(tmp_path / "truth.csv"),
                          "-o", str(figure), "--title", "climb"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    with Image.open(figure) as image:
        width, height = image.size
        colours = len(image.convert("RGB").getcolors(maxcolors=1 << 24))
    print(f"{figure.name}: {width} x {height} px, {colours} colours")
    assert (width, height) == (1320, 880) and colours > 50


def test_plot_refuses_a_file_without_positions(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,x\n0,1\n")
    out = subprocess.run([sys.executable, str(ROOT / "sitl" / "plot_truth.py"), str(bad),
                          "-o", str(tmp_path / "x.png")], capture_output=True, text=True)
    assert out.returncode == 2 and "missing columns" in out.stderr
