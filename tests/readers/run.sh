#!/usr/bin/env bash
# Real-reader checks of mpscast's results (issue 6): installs VTK, xarray and netCDF4
# from PyPI into a throw-away virtual environment, runs a short real case with
# NetCDF and VTU output, and checks the files with those readers and with ncdump.
# A reader that cannot be installed is a failure, not a skip.
set -euo pipefail
cd "$(dirname "$0")/../.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv" || { echo "readers: cannot create a Python virtual environment (python3-venv missing?)" >&2; exit 1; }
"$work/venv/bin/pip" install -q --disable-pip-version-check vtk xarray netCDF4 numpy \
  || { echo "readers: cannot install vtk, xarray, netCDF4 from PyPI" >&2; exit 1; }
command -v ncdump >/dev/null || { echo "readers: ncdump (Debian netcdf-bin) is not installed" >&2; exit 1; }
cargo build -q --bin mpscast
./target/debug/mpscast run --out "$work/run" --set 'output.format=[netcdf, vtu]' --set time.end=40 --set output.every=10 >/dev/null 2>&1
"$work/venv/bin/python" tests/readers/check_readers.py "$work/run"
