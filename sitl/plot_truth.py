#!/usr/bin/env python3
"""Turns a ground-truth CSV (`dirigible run --truth`, `dirigible sim
--truth`, `dirigible fly`) into one figure: the ground track, the altitude
and airspeed over time, and the elastic modes' amplitudes over time.

    python3 sitl/plot_truth.py truth.csv -o flight.png [--title TEXT]
"""

import argparse
import csv
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read(path):
    """The CSV's columns as float arrays by name."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader if row])
    if rows.size == 0:
        raise ValueError(f"{path}: no rows after the header")
    return {name: rows[:, i] for i, name in enumerate(header)}


def decimate(columns, most=20000):
    """At most `most` rows, evenly spaced: a 4 ms log of an hour is 900k rows."""
    n = len(columns["t_s"])
    step = max(1, n // most)
    return {k: v[::step] for k, v in columns.items()}


def figure(columns, title=None):
    c = decimate(columns)
    t = c["t_s"]
    modes = sorted((k for k in c if k.startswith("eta_")), key=lambda k: int(k[4:]))
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    track, alt, speed, modal = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]

    track.plot(c["e_m"], c["n_m"], lw=1.2)
    track.plot(c["e_m"][:1], c["n_m"][:1], "go", label="start")
    track.plot(c["e_m"][-1:], c["n_m"][-1:], "rs", label="end")
    track.set(xlabel="east (m)", ylabel="north (m)", title="ground track")
    track.set_aspect("equal", adjustable="datalim")
    track.grid(True, alpha=0.3)
    track.legend(loc="best")

    height = -c["d_m"]
    alt.plot(t, height, lw=1.2)
    alt.set(xlabel="time (s)", ylabel="height of the CG above home (m)", title="altitude")
    alt.grid(True, alpha=0.3)

    if "airspeed_mps" in c:
        speed.plot(t, c["airspeed_mps"], lw=1.0, label="airspeed")
    ground = np.hypot(*(np.gradient(c[k], t) for k in ("n_m", "e_m"))) if len(t) > 2 else t * 0
    speed.plot(t, ground, lw=1.0, label="ground speed")
    speed.set(xlabel="time (s)", ylabel="m/s", title="speed")
    speed.grid(True, alpha=0.3)
    speed.legend(loc="best")

    for k in modes:
        modal.plot(t, c[k], lw=0.8, label=f"mode {k[4:]}")
    modal.set(xlabel="time (s)", ylabel="modal amplitude η", title="elastic modes")
    modal.grid(True, alpha=0.3)
    if modes:
        modal.legend(loc="best")
    else:
        modal.text(0.5, 0.5, "rigid model (no elastic modes)", ha="center",
                   transform=modal.transAxes)
    if title:
        fig.suptitle(title)
    return fig


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("truth", help="ground-truth CSV")
    parser.add_argument("-o", "--output", default="truth.png", help="image file (default: %(default)s)")
    parser.add_argument("--title", help="figure title")
    args = parser.parse_args(argv)
    try:
        columns = read(args.truth)
    except (OSError, ValueError, StopIteration) as e:
        print(f"error: {args.truth}: {e}", file=sys.stderr)
        return 2
    missing = {"t_s", "n_m", "e_m", "d_m"} - columns.keys()
    if missing:
        print(f"error: {args.truth}: missing columns {sorted(missing)}", file=sys.stderr)
        return 2
    figure(columns, args.title).savefig(args.output, dpi=110)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
