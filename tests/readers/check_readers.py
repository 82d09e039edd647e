"""Checks one mpscast result folder with the real readers: VTK (the .vtu frames of
the .pvd series), xarray and netCDF4 (result.nc), and ncdump -h. Prints one line per
check and a closing 'N passed, N failed' line; exits non-zero on any failure."""
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import netCDF4
import vtk
import xarray as xr
from vtk.util.numpy_support import vtk_to_numpy

run = Path(sys.argv[1])
passed, failed = 0, 0


def check(name, ok, detail=""):
    global passed, failed
    if ok:
        passed += 1
        print(f"ok   {name}")
    else:
        failed += 1
        print(f"FAIL {name} {detail}")


# --- the PVD collection (plain VTK has no PVD reader: that class is ParaView's; the
# collection is a list of DataSet elements) and each VTU through VTK's reader
pvd = ET.parse(run / "result.pvd").getroot()
sets = pvd.find("Collection").findall("DataSet")
pvd_times = np.array([float(s.get("timestep")) for s in sets])
ds = xr.open_dataset(run / "result.nc")
check("pvd lists one dataset per NetCDF frame", len(sets) == ds.sizes["time"], f"{len(sets)} vs {ds.sizes['time']}")
check("pvd times equal the NetCDF times", np.allclose(pvd_times, ds.time.values, rtol=1e-12, atol=0), f"{pvd_times} vs {ds.time.values}")
expected_arrays = {"velocity", "pressure", "temperature", "solid_fraction", "density", "enthalpy", "r0", "kind", "material", "id", "niyama"}
frames = []
for s in sets:
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(str(run / s.get("file")))
    r.Update()
    grid = r.GetOutput()
    pd = grid.GetPointData()
    names = {pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())}
    frames.append((grid, pd, names))
check("every VTU opens in VTK with points", all(g.GetNumberOfPoints() > 0 for g, _, _ in frames))
check("every VTU has the per-particle arrays", all(expected_arrays <= n for _, _, n in frames), str(frames[0][2]))
check("vertex cells, one per point", all(g.GetNumberOfCells() == g.GetNumberOfPoints() for g, _, _ in frames))
fd = frames[0][0].GetFieldData().GetAbstractArray("material_names")
vtk_names = [fd.GetValue(i) for i in range(fd.GetNumberOfValues())] if fd else None
nc_names = ds.material.attrs.get("flag_meanings", "").split()
check("VTU field data names the materials as the NetCDF flags do", vtk_names == nc_names, f"{vtk_names} vs {nc_names}")

# --- xarray: named dimensions, units, one particle through time
check("dimensions time, particle, spatial", set(ds.position.dims) == {"time", "particle", "spatial"}, str(ds.position.dims))
check("units", ds.temperature.attrs.get("units") == "K" and ds.position.attrs.get("units") == "m" and ds.time.attrs.get("units") == "s")
check("standard_name only where CF has one", ds.time.attrs.get("standard_name") == "time" and "standard_name" not in ds.temperature.attrs)
check("fill values mask to NaN", all("_FillValue" in ds[v].encoding for v in ["temperature", "position", "freezing_time"]))
check("particle is a coordinate (ids)", "particle" in ds.coords and (ds.particle.values == np.arange(ds.sizes["particle"])).all())
one = ds.temperature.sel(particle=100)
check("ds.temperature.sel(particle=i) follows one particle", one.dims == ("time",) and np.isfinite(one.values).all())
check("kind decodes with flag_meanings", ds.kind.attrs.get("flag_meanings") == "liquid solid mold air")
check("freezing records over particle", ds.freezing_time.dims == ("particle",) and ds.niyama.dims == ("particle",))
check("material is a record over particle", ds.material.dims == ("particle",))
check("spatial is labelled x, y", list(ds.spatial.values) == ["x", "y"], str(ds.spatial.values))
check("ds.sel(time=...) finds a frame at an output time", float(ds.sel(time=20.0).time) == 20.0)
check("the time series is over time", ds.metal_solid_fraction.dims == ("time",) and "units" in ds.metal_solid_fraction.attrs)
check("frames are deflated", ds.temperature.encoding.get("zlib") is True or ds.temperature.encoding.get("compression") == "zlib", str(ds.temperature.encoding))
series = (run / "series.csv").read_text().splitlines()
check("series.csv has a row per frame", len(series) == ds.sizes["time"] + 1, str(len(series)))

# --- the same values in both files for the last frame
grid, pd, _ = frames[-1]
ids = vtk_to_numpy(pd.GetArray("id"))
k = len(sets) - 1
for var in ["temperature", "pressure", "solid_fraction", "r0"]:
    vt = vtk_to_numpy(pd.GetArray(var))
    nc = ds[var].isel(time=k).values[ids]
    check(f"{var}: VTU equals NetCDF at the last frame", np.array_equal(vt, nc))
pts = vtk_to_numpy(grid.GetPoints().GetData())
ncpos = ds.position.isel(time=k).values[ids]
check("positions: VTU equals NetCDF", np.array_equal(pts[:, : ncpos.shape[1]], ncpos))

# --- netCDF4 and ncdump
with netCDF4.Dataset(run / "result.nc") as f:
    check("netCDF4 reads the global attributes", "config_yaml" in f.ncattrs() and f.getncattr("Conventions") == "CF-1.8")
    check("time is unlimited", f.dimensions["time"].isunlimited())
out = subprocess.run(["ncdump", "-h", str(run / "result.nc")], capture_output=True, text=True)
check("ncdump -h shows the header", out.returncode == 0 and "double temperature(time, particle)" in out.stdout)

print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
