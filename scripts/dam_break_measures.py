"""Compares two results of the speed reference case (configs/bench/dam_break_4773.yaml)
frame by frame: the surge front (largest x of liquid below y = 0.1 m, + r0/2) while it
runs to the right wall, and the column at the closed wall (liquid area in the strip
0 < x < 0.1 m over its width) while it falls. Prints the largest relative difference
of each (docs/notes.md, 2026-12-21).

Usage: python3 scripts/dam_break_measures.py REF.nc OTHER.nc [FRONT_UNTIL_S [COLUMN_UNTIL_S]]
Needs numpy and netCDF4 (pip install numpy netCDF4).
"""
import sys

import netCDF4
import numpy as np

R0 = 0.00625
LIQUID = 0  # the `kind` flag value of liquid


def series(path):
    ds = netCDF4.Dataset(path)
    out = []
    for k, t in enumerate(ds["time"][:]):
        p = np.ma.filled(ds["position"][k], np.nan)
        kind = np.ma.filled(ds["kind"][k], -1)
        x, y = p[kind == LIQUID, 0], p[kind == LIQUID, 1]
        front = np.max(x[y < 0.1]) + R0 / 2
        column = np.sum((x > 0) & (x < 0.1)) * R0 * R0 / 0.1
        out.append((t, front, column))
    return np.array(out)


def main():
    a, b = series(sys.argv[1]), series(sys.argv[2])
    front_until = float(sys.argv[3]) if len(sys.argv) > 3 else 0.36
    column_until = float(sys.argv[4]) if len(sys.argv) > 4 else 0.4
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    rel = np.abs(b[:, 1:] / a[:, 1:] - 1)
    f = rel[a[:, 0] <= front_until, 0].max()
    c = rel[a[:, 0] <= column_until, 1].max()
    print(f"front (t <= {front_until} s): {100 * f:.2f} %; column (t <= {column_until} s): {100 * c:.2f} %")


if __name__ == "__main__":
    main()
