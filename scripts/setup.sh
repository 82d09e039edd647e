#!/usr/bin/env bash
# Installs what building and testing mpscast needs beyond the Rust toolchain: the
# NetCDF C library (libnetcdf-dev, linked by the netcdf crate) and HDF5 (libhdf5-dev),
# ncdump (netcdf-bin, used by the tests), pkg-config, a C compiler when `cc` is
# missing, kill (procps) when missing, and python3-venv when `python3 -m venv` is
# missing (the real-reader checks); with MPSCAST_MPI=1, OpenMPI and libclang too.
# Debian/Ubuntu; uses sudo when not root.
set -euo pipefail
need=()
dpkg -s libnetcdf-dev >/dev/null 2>&1 || need+=(libnetcdf-dev)
# HDF5's headers and library, which the netcdf crate's HDF5 build script looks for
# itself (Debian's libnetcdf-dev depends on it; named here so as not to rely on that)
dpkg -s libhdf5-dev >/dev/null 2>&1 || need+=(libhdf5-dev)
dpkg -s netcdf-bin >/dev/null 2>&1 || need+=(netcdf-bin)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
# the Rust toolchain links through the system C compiler (and netcdf-sys's build script
# probes with it)
command -v cc >/dev/null 2>&1 || need+=(gcc libc6-dev)
# the signal tests (tests/restart.rs, tests/hostile.rs) run the kill program, not the
# shell's builtin, and tests/mpi/run.sh runs pkill; Debian's procps has both, and a
# slim image may not
{ type -P kill && type -P pkill; } >/dev/null 2>&1 || need+=(procps)
# tests/readers/run.sh makes a throw-away virtual environment for the Python readers.
# Debian's python3 has the venv module but not ensurepip, without which creating one
# fails, so the test is ensurepip (python3-venv brings it, and python3 if missing)
python3 -c 'import ensurepip, venv' >/dev/null 2>&1 || need+=(python3-venv)
# with MPSCAST_MPI=1 (tests/mpi/run.sh, the `mpi` build): OpenMPI's mpirun and its
# library, and libclang, which the mpi crate's bindings are generated with
if [ "${MPSCAST_MPI:-0}" = 1 ]; then
  command -v mpirun >/dev/null 2>&1 || need+=(openmpi-bin)
  dpkg -s libopenmpi-dev >/dev/null 2>&1 || need+=(libopenmpi-dev)
  dpkg -s libclang-dev >/dev/null 2>&1 || need+=(libclang-dev)
fi
if [ ${#need[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${need[*]}" >&2
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
fi
