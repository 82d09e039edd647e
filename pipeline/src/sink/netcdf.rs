//! The NetCDF-4 result file (design §7): dimensions `time` (unlimited), `particle`
//! (capacity: the initial particles plus all the inflow will emit; a particle's id is
//! its index) and `spatial`; CF attributes; the case's YAML as a global attribute.
//! A particle not alive at a frame holds the fill value there.

use std::path::{Path, PathBuf};

use crate::config::ProbeSpec;
use crate::probes::Reading;
use crate::series::SeriesValue;
use crate::table::{Kind, ParticleTable};

/// NetCDF's default fill values (NC_FILL_DOUBLE, NC_FILL_BYTE).
pub const FILL_F64: f64 = 9.969_209_968_386_869e36;
pub const FILL_I8: i8 = -127;

#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    #[error("{path}: NetCDF error: {cause}")]
    Netcdf { path: PathBuf, cause: netcdf::Error },
    #[error("{path}: {message}")]
    Mismatch { path: PathBuf, message: String },
}

/// Whether another process holds a lock on `path` that keeps this one from opening
/// it (`for_writing`: any lock; else a write lock). HDF5 locks a file it opens
/// (flock: shared to read, exclusive to write), and its own refusal says only "HDF
/// error"; this test lets the caller say which program to close instead.
pub fn locked_by_another(path: &Path, for_writing: bool) -> bool {
    let Ok(f) = std::fs::File::open(path) else {
        return false;
    };
    let r = if for_writing {
        f.try_lock()
    } else {
        f.try_lock_shared()
    };
    matches!(r, Err(std::fs::TryLockError::WouldBlock))
}

/// Deflate (level 1, with shuffle) in chunks of one frame for a variable over
/// `time`: fill values and slowly varying fields pack to a fraction, and a frame
/// reads as one chunk.
fn compress(v: &mut netcdf::VariableMut, capacity: usize, dim: usize) -> Result<(), netcdf::Error> {
    let dims: Vec<String> = v.dimensions().iter().map(|d| d.name()).collect();
    if dims.first().map(String::as_str) != Some("time") {
        return Ok(());
    }
    let chunk: Vec<usize> = dims
        .iter()
        .map(|d| match d.as_str() {
            "time" => 1,
            "spatial" => dim,
            _ => capacity.max(1),
        })
        .collect();
    v.set_chunking(&chunk)?;
    v.set_compression(1, true)
}

/// Metadata written once when the file is created.
pub struct FileInfo<'a> {
    pub capacity: usize,
    pub dim: usize,
    pub config_text: &'a str,
    pub config_file: &'a str,
    pub overrides: &'a str,
    pub run_id: &'a str,
    pub title: &'a str,
    pub materials: &'a [String],
    /// The time series' columns (their values are the initial state's).
    pub series: &'a [SeriesValue],
    pub probes: &'a [ProbeSpec],
}

/// An open result file.
pub struct NetcdfSink {
    file: netcdf::FileMut,
    path: PathBuf,
    capacity: usize,
    dim: usize,
}

/// A text attribute of the root group, stored as NC_CHAR or as a single NC_STRING.
pub fn text_attribute(file: &netcdf::File, name: &str) -> Option<String> {
    text_of(file.attribute(name)?)
}

fn text_of(a: netcdf::Attribute) -> Option<String> {
    match a.value().ok()? {
        netcdf::AttributeValue::Str(s) => Some(s),
        netcdf::AttributeValue::Strs(mut v) if v.len() == 1 => v.pop(),
        _ => None,
    }
}

/// How many f64 variables over (time, particle) a frame holds.
pub const FRAME_FLOAT_VARIABLES: usize = FLOAT_VARS.len();

const FLOAT_VARS: &[(&str, &str, &str, Option<&str>)] = &[
    ("pressure", "Pa", "pressure", None),
    // CF has no standard name for the temperature of a metal or mold particle
    ("temperature", "K", "temperature", None),
    ("solid_fraction", "1", "solid volume fraction", None),
    ("density", "kg m-3", "density", None),
    ("enthalpy", "J kg-1", "specific enthalpy (0 at 0 K)", None),
    ("r0", "m", "particle size (m/rho)^(1/d)", None),
];

const RECORD_VARS: &[(&str, &str, &str)] = &[
    (
        "freezing_time",
        "s",
        "simulated time at which the particle froze",
    ),
    (
        "freezing_gradient",
        "K m-1",
        "temperature gradient magnitude G at freezing",
    ),
    (
        "freezing_cooling_rate",
        "K s-1",
        "cooling rate -dT/dt at freezing",
    ),
    (
        "niyama",
        "K0.5 s0.5 m-1",
        "Niyama criterion G / sqrt(cooling rate) at freezing",
    ),
];

impl NetcdfSink {
    /// Creates a new result file (fails if `path` exists).
    pub fn create(path: &Path, info: &FileInfo) -> Result<Self, SinkError> {
        let err = |source| SinkError::Netcdf {
            path: path.to_path_buf(),
            cause: source,
        };
        let mut opts = netcdf::Options::NOCLOBBER;
        opts.insert(netcdf::Options::NETCDF4);
        let mut f = netcdf::create_with(path, opts).map_err(err)?;
        f.add_unlimited_dimension("time").map_err(err)?;
        f.add_dimension("particle", info.capacity).map_err(err)?;
        f.add_dimension("spatial", info.dim).map_err(err)?;
        f.add_attribute("Conventions", "CF-1.8").map_err(err)?;
        f.add_attribute("title", info.title).map_err(err)?;
        f.add_attribute(
            "source",
            format!("mpscast {}", env!("CARGO_PKG_VERSION")).as_str(),
        )
        .map_err(err)?;
        f.add_attribute("mpscast_version", env!("CARGO_PKG_VERSION"))
            .map_err(err)?;
        f.add_attribute("featureType", "trajectory").map_err(err)?;
        f.add_attribute("config_yaml", info.config_text)
            .map_err(err)?;
        f.add_attribute("config_file", info.config_file)
            .map_err(err)?;
        f.add_attribute("config_overrides", info.overrides)
            .map_err(err)?;
        f.add_attribute("run_id", info.run_id).map_err(err)?;
        f.add_attribute("dimension", info.dim as i32).map_err(err)?;

        let mut v = f.add_variable::<f64>("time", &["time"]).map_err(err)?;
        v.put_attribute("units", "s").map_err(err)?;
        v.put_attribute("long_name", "simulated time")
            .map_err(err)?;
        v.put_attribute("standard_name", "time").map_err(err)?;
        v.put_attribute("axis", "T").map_err(err)?;

        // `particle` as a coordinate variable: xarray's sel(particle=id) selects by id
        let mut v = f
            .add_variable::<i32>("particle", &["particle"])
            .map_err(err)?;
        v.put_attribute("long_name", "particle id").map_err(err)?;
        let ids: Vec<i32> = (0..info.capacity as i32).collect();
        v.put_values(&ids, ..).map_err(err)?;
        let mut v = f.add_variable::<i32>("id", &["particle"]).map_err(err)?;
        v.put_attribute("long_name", "stable particle id")
            .map_err(err)?;
        v.put_attribute("cf_role", "trajectory_id").map_err(err)?;
        let ids: Vec<i32> = (0..info.capacity as i32).collect();
        v.put_values(&ids, ..).map_err(err)?;

        // `spatial` labelled x, y (, z): position.sel(spatial="x")
        let mut v = f
            .add_string_variable("spatial", &["spatial"])
            .map_err(err)?;
        v.put_attribute("long_name", "spatial axis (the last is vertical)")
            .map_err(err)?;
        for (a, name) in ["x", "y", "z"].iter().take(info.dim).enumerate() {
            v.put_string(name, [a]).map_err(err)?;
        }

        for (name, units, long) in [
            ("position", "m", "particle position"),
            ("velocity", "m s-1", "particle velocity"),
        ] {
            let mut v = f
                .add_variable::<f64>(name, &["time", "particle", "spatial"])
                .map_err(err)?;
            v.set_fill_value(FILL_F64).map_err(err)?;
            compress(&mut v, info.capacity, info.dim).map_err(err)?;
            v.put_attribute("units", units).map_err(err)?;
            v.put_attribute("long_name", long).map_err(err)?;
        }
        for (name, units, long, std) in FLOAT_VARS {
            let mut v = f
                .add_variable::<f64>(name, &["time", "particle"])
                .map_err(err)?;
            v.set_fill_value(FILL_F64).map_err(err)?;
            compress(&mut v, info.capacity, info.dim).map_err(err)?;
            v.put_attribute("units", *units).map_err(err)?;
            v.put_attribute("long_name", *long).map_err(err)?;
            if let Some(s) = std {
                v.put_attribute("standard_name", *s).map_err(err)?;
            }
        }
        let mut v = f
            .add_variable::<i8>("kind", &["time", "particle"])
            .map_err(err)?;
        v.set_fill_value(FILL_I8).map_err(err)?;
        compress(&mut v, info.capacity, info.dim).map_err(err)?;
        v.put_attribute("long_name", "particle kind").map_err(err)?;
        v.put_attribute(
            "flag_values",
            Kind::ALL.iter().map(|k| *k as i8).collect::<Vec<i8>>(),
        )
        .map_err(err)?;
        v.put_attribute(
            "flag_meanings",
            Kind::ALL.map(Kind::name).join(" ").as_str(),
        )
        .map_err(err)?;
        let mut v = f
            .add_variable::<i8>("material", &["particle"])
            .map_err(err)?;
        v.set_fill_value(FILL_I8).map_err(err)?;
        v.put_attribute("long_name", "material index")
            .map_err(err)?;
        v.put_attribute(
            "flag_values",
            (0..info.materials.len() as i8).collect::<Vec<i8>>(),
        )
        .map_err(err)?;
        let names: Vec<String> = info
            .materials
            .iter()
            .map(|m| m.replace(char::is_whitespace, "_"))
            .collect();
        v.put_attribute("flag_meanings", names.join(" ").as_str())
            .map_err(err)?;

        let mut v = f.add_variable::<f64>("mass", &["particle"]).map_err(err)?;
        v.set_fill_value(FILL_F64).map_err(err)?;
        v.put_attribute("units", if info.dim == 2 { "kg m-1" } else { "kg" })
            .map_err(err)?;
        v.put_attribute(
            "long_name",
            if info.dim == 2 {
                "particle mass per unit depth"
            } else {
                "particle mass"
            },
        )
        .map_err(err)?;
        for (name, units, long) in RECORD_VARS {
            let mut v = f.add_variable::<f64>(name, &["particle"]).map_err(err)?;
            v.set_fill_value(FILL_F64).map_err(err)?;
            v.put_attribute("units", *units).map_err(err)?;
            v.put_attribute("long_name", *long).map_err(err)?;
        }
        if !info.probes.is_empty() {
            f.add_dimension("probe", info.probes.len()).map_err(err)?;
            f.add_unlimited_dimension("probe_time").map_err(err)?;
            let mut v = f
                .add_variable::<f64>("probe_time", &["probe_time"])
                .map_err(err)?;
            v.put_attribute("units", "s").map_err(err)?;
            v.put_attribute("long_name", "simulated time of the probe samples")
                .map_err(err)?;
            let mut v = f.add_string_variable("probe", &["probe"]).map_err(err)?;
            v.put_attribute("long_name", "probe name").map_err(err)?;
            for (i, p) in info.probes.iter().enumerate() {
                v.put_string(&p.name, [i]).map_err(err)?;
            }
            let mut v = f
                .add_variable::<f64>("probe_position", &["probe", "spatial"])
                .map_err(err)?;
            v.put_attribute("units", "m").map_err(err)?;
            v.put_attribute("long_name", "probe position")
                .map_err(err)?;
            let at: Vec<f64> = info.probes.iter().flat_map(|p| p.at.clone()).collect();
            v.put_values(&at, ..).map_err(err)?;
            for (name, units, long) in [
                ("probe_temperature", "K", "temperature at the probe"),
                ("probe_solid_fraction", "1", "solid fraction at the probe"),
            ] {
                let mut v = f
                    .add_variable::<f64>(name, &["probe_time", "probe"])
                    .map_err(err)?;
                v.set_fill_value(FILL_F64).map_err(err)?;
                v.put_attribute("units", units).map_err(err)?;
                v.put_attribute("long_name", long).map_err(err)?;
            }
            let mut v = f
                .add_variable::<i32>("probe_particle", &["probe_time", "probe"])
                .map_err(err)?;
            v.set_fill_value(-1i32).map_err(err)?;
            v.put_attribute("long_name", "id of the particle nearest to the probe")
                .map_err(err)?;
        }
        for c in info.series {
            if f.variable(c.name).is_some() {
                return Err(SinkError::Mismatch {
                    path: path.to_path_buf(),
                    message: format!(
                        "two variables named `{}` (a time series column and another)",
                        c.name
                    ),
                });
            }
            let mut v = f.add_variable::<f64>(c.name, &["time"]).map_err(err)?;
            v.put_attribute("units", c.units.as_str()).map_err(err)?;
            v.put_attribute("long_name", c.long_name).map_err(err)?;
            v.put_attribute("mpscast_role", "series").map_err(err)?;
        }
        f.sync().map_err(err)?;
        Ok(NetcdfSink {
            file: f,
            path: path.to_path_buf(),
            capacity: info.capacity,
            dim: info.dim,
        })
    }

    /// Reopens a run's result to continue it from a checkpoint at `time` that wrote
    /// `frames` frames: checks that the file belongs to `run_id` and was made from
    /// `config_text`, and drops the frames and probe samples after the checkpoint's
    /// (they belong to the run the resumed one replaces; `keep_frames`).
    pub fn reopen(
        path: &Path,
        run_id: &str,
        config_text: &str,
        capacity: usize,
        dim: usize,
        frames: usize,
        time: f64,
    ) -> Result<Self, SinkError> {
        let err = |source| SinkError::Netcdf {
            path: path.to_path_buf(),
            cause: source,
        };
        let mismatch = |message: String| SinkError::Mismatch {
            path: path.to_path_buf(),
            message,
        };
        if locked_by_another(path, true) {
            return Err(mismatch("another program has it open (HDF5 locks a file it opens): close it there (xarray: `ds.close()`; ParaView: delete its reader), then resume".into()));
        }
        let mut f = netcdf::append(path).map_err(err)?;
        let found = text_attribute(&f, "run_id").unwrap_or_default();
        if found != run_id {
            return Err(mismatch(format!(
                "belongs to run `{found}`, the checkpoint to run `{run_id}`"
            )));
        }
        if text_attribute(&f, "config_yaml").as_deref() != Some(config_text) {
            return Err(mismatch("its case (`config_yaml`) differs from the case in the checkpoint: one of them was edited; resume a checkpoint of this result's run".into()));
        }
        if f.dimension_len("particle") != Some(capacity) || f.dimension_len("spatial") != Some(dim)
        {
            return Err(mismatch(
                "particle or spatial dimension differs from the checkpoint".into(),
            ));
        }
        // the probe samples up to the checkpoint's time, which is a sample's time
        let samples = match f.variable("probe_time") {
            Some(v) => {
                let t: Vec<f64> = v.get_values(..).map_err(err)?;
                t.iter().take_while(|&&x| x <= time).count()
            }
            None => 0,
        };
        if f.dimension_len("time").unwrap_or(0) > frames
            || f.dimension_len("probe_time").unwrap_or(0) > samples
        {
            f.close().map_err(err)?;
            Self::keep_frames(path, frames, samples)?;
            f = netcdf::append(path).map_err(err)?;
        }
        Ok(NetcdfSink {
            file: f,
            path: path.to_path_buf(),
            capacity,
            dim,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of frames in the file.
    pub fn frames(&self) -> usize {
        self.file.dimension_len("time").unwrap_or(0)
    }

    /// Writes frame `index` (overwriting a frame already there) and the freezing
    /// records, then syncs so that the file is readable whatever happens next.
    pub fn write_frame(
        &mut self,
        index: usize,
        time: f64,
        t: &ParticleTable,
        series: &[SeriesValue],
    ) -> Result<(), SinkError> {
        let path = self.path.clone();
        let err = |source| SinkError::Netcdf {
            path: path.clone(),
            cause: source,
        };
        let cap = self.capacity;
        let d = self.dim;
        if t.next_id as usize > cap {
            return Err(SinkError::Mismatch {
                path: self.path.clone(),
                message: format!(
                    "particle id {} exceeds the file's capacity {cap}",
                    t.next_id - 1
                ),
            });
        }
        let rows = || t.id.iter().enumerate().map(|(row, &id)| (row, id as usize));
        let put_vec =
            |f: &mut netcdf::FileMut, name: &str, col: &[f64]| -> Result<(), netcdf::Error> {
                let mut buf = vec![FILL_F64; cap * d];
                for (row, id) in rows() {
                    buf[id * d..(id + 1) * d].copy_from_slice(&col[row * d..(row + 1) * d]);
                }
                f.variable_mut(name)
                    .expect("variable")
                    .put_values(&buf, [index..index + 1, 0..cap, 0..d])
            };
        let put = |f: &mut netcdf::FileMut, name: &str, col: &[f64]| -> Result<(), netcdf::Error> {
            let mut buf = vec![FILL_F64; cap];
            for (row, id) in rows() {
                buf[id] = col[row];
            }
            f.variable_mut(name)
                .expect("variable")
                .put_values(&buf, [index..index + 1, 0..cap])
        };
        let put_i8 = |f: &mut netcdf::FileMut,
                      name: &str,
                      col: &dyn Fn(usize) -> i8|
         -> Result<(), netcdf::Error> {
            let mut buf = vec![FILL_I8; cap];
            for (row, id) in rows() {
                buf[id] = col(row);
            }
            f.variable_mut(name)
                .expect("variable")
                .put_values(&buf, [index..index + 1, 0..cap])
        };
        let f = &mut self.file;
        f.variable_mut("time")
            .expect("time")
            .put_values(&[time], [index..index + 1])
            .map_err(err)?;
        for c in series {
            let v = f.variable_mut(c.name).ok_or_else(|| SinkError::Mismatch {
                path: path.clone(),
                message: format!(
                    "no time series variable `{}` (the file was made by another build)",
                    c.name
                ),
            })?;
            let mut v = v;
            v.put_values(&[c.value], [index..index + 1]).map_err(err)?;
        }
        put_vec(f, "position", &t.position).map_err(err)?;
        put_vec(f, "velocity", &t.velocity).map_err(err)?;
        put(f, "pressure", &t.pressure).map_err(err)?;
        put(f, "temperature", &t.temperature).map_err(err)?;
        put(f, "solid_fraction", &t.solid_fraction).map_err(err)?;
        put(f, "density", &t.density).map_err(err)?;
        put(f, "enthalpy", &t.enthalpy).map_err(err)?;
        put(f, "r0", &t.r0).map_err(err)?;
        put_i8(f, "kind", &|r| t.kind[r] as i8).map_err(err)?;
        // a particle's material is set at its birth: a record like its mass
        let v = f.variable("material").expect("material");
        let mut mat: Vec<i8> = v.get_values(0..cap).map_err(err)?;
        for (row, id) in rows() {
            mat[id] = t.material[row] as i8;
        }
        f.variable_mut("material")
            .expect("material")
            .put_values(&mat, 0..cap)
            .map_err(err)?;
        // Per-particle records: kept up to date at every frame, so they are complete
        // in an interrupted run's file too. Removed particles keep their last values.
        let mut per = |name: &str, value: &dyn Fn(usize) -> f64| -> Result<(), netcdf::Error> {
            let v = f.variable_mut(name).expect("variable");
            let mut buf: Vec<f64> = v.get_values(0..cap)?;
            for (row, id) in rows() {
                let x = value(row);
                buf[id] = if x.is_finite() { x } else { FILL_F64 };
            }
            f.variable_mut(name)
                .expect("variable")
                .put_values(&buf, 0..cap)
        };
        per("mass", &|r| t.mass[r]).map_err(err)?;
        per("freezing_time", &|r| t.freeze_time[r]).map_err(err)?;
        per("freezing_gradient", &|r| t.freeze_gradient[r]).map_err(err)?;
        per("freezing_cooling_rate", &|r| t.freeze_cooling_rate[r]).map_err(err)?;
        per("niyama", &|r| {
            t.freeze_gradient[r] / t.freeze_cooling_rate[r].sqrt()
        })
        .map_err(err)?;
        self.file.sync().map_err(err)?;
        Ok(())
    }

    /// Keeps the first `frames` frames (and `samples` probe samples) of the result
    /// at `path` and drops the later ones (a run resumed from an earlier checkpoint;
    /// the frames after it belong to the run it replaces). NetCDF cannot shorten a dimension, so the file is copied
    /// with the time dimension cut to a file beside it, which then replaces it: an
    /// interruption at any moment leaves the old file or the new one, whole.
    fn keep_frames(path: &Path, frames: usize, samples: usize) -> Result<(), SinkError> {
        let err = |source| SinkError::Netcdf {
            path: path.to_path_buf(),
            cause: source,
        };
        let old = netcdf::open(path).map_err(err)?;
        if old.dimension_len("time").unwrap_or(0) <= frames
            && old.dimension_len("probe_time").unwrap_or(0) <= samples
        {
            return Ok(());
        }
        let tmp = path.with_extension("nc.cut");
        let _ = std::fs::remove_file(&tmp);
        let mut opts = netcdf::Options::NOCLOBBER;
        opts.insert(netcdf::Options::NETCDF4);
        let mut new = netcdf::create_with(&tmp, opts).map_err(err)?;
        for d in old.dimensions() {
            if d.is_unlimited() {
                new.add_unlimited_dimension(&d.name()).map_err(err)?;
            } else {
                new.add_dimension(&d.name(), d.len()).map_err(err)?;
            }
        }
        for a in old.attributes() {
            new.add_attribute(a.name(), a.value().map_err(err)?)
                .map_err(err)?;
        }
        for v in old.variables() {
            let dims: Vec<String> = v.dimensions().iter().map(|d| d.name()).collect();
            let names: Vec<&str> = dims.iter().map(String::as_str).collect();
            let mut nv = new
                .add_variable_with_type(&v.name(), &names, &v.vartype())
                .map_err(err)?;
            let (cap, d) = (
                old.dimension_len("particle").unwrap_or(1),
                old.dimension_len("spatial").unwrap_or(1),
            );
            compress(&mut nv, cap, d).map_err(err)?;
            for a in v.attributes() {
                nv.put_attribute(a.name(), a.value().map_err(err)?)
                    .map_err(err)?;
            }
        }
        for v in old.variables() {
            let ext: Vec<netcdf::Extent> = v
                .dimensions()
                .iter()
                .map(|d| {
                    if d.name() == "probe_time" {
                        (0..samples).into()
                    } else if d.is_unlimited() {
                        (0..frames).into()
                    } else {
                        (0..d.len()).into()
                    }
                })
                .collect();
            let mut nv = new.variable_mut(&v.name()).expect("copied variable");
            use netcdf::types::{FloatType, IntType, NcVariableType as T};
            match v.vartype() {
                T::Float(FloatType::F64) => {
                    let x: Vec<f64> = v.get_values(ext.as_slice()).map_err(err)?;
                    nv.put_values(&x, ext.as_slice()).map_err(err)?;
                }
                T::Int(IntType::I32) => {
                    let x: Vec<i32> = v.get_values(ext.as_slice()).map_err(err)?;
                    nv.put_values(&x, ext.as_slice()).map_err(err)?;
                }
                T::Int(IntType::I8) => {
                    let x: Vec<i8> = v.get_values(ext.as_slice()).map_err(err)?;
                    nv.put_values(&x, ext.as_slice()).map_err(err)?;
                }
                T::String if ext.len() == 1 => {
                    for i in 0..v.len() {
                        let x = v.get_string([i]).map_err(err)?;
                        nv.put_string(&x, [i]).map_err(err)?;
                    }
                }
                other => {
                    return Err(SinkError::Mismatch {
                        path: path.to_path_buf(),
                        message: format!(
                        "variable `{}` has type {other:?}, which an mpscast result does not hold",
                        v.name()
                    ),
                    })
                }
            }
        }
        new.close().map_err(err)?;
        old.close().map_err(err)?;
        std::fs::rename(&tmp, path).map_err(|e| SinkError::Mismatch {
            path: path.to_path_buf(),
            message: format!("cannot replace it with its first {frames} frames: {e}"),
        })
    }

    /// Writes probe sample `index` (overwriting one already there).
    pub fn write_probes(
        &mut self,
        index: usize,
        time: f64,
        readings: &[Reading],
    ) -> Result<(), SinkError> {
        let path = self.path.clone();
        let err = |source| SinkError::Netcdf {
            path: path.clone(),
            cause: source,
        };
        let n = readings.len();
        let f = &mut self.file;
        let fin = |x: f64| if x.is_finite() { x } else { FILL_F64 };
        f.variable_mut("probe_time")
            .expect("probe_time")
            .put_values(&[time], [index..index + 1])
            .map_err(err)?;
        let temp: Vec<f64> = readings.iter().map(|r| fin(r.temperature)).collect();
        let fs: Vec<f64> = readings.iter().map(|r| fin(r.solid_fraction)).collect();
        let id: Vec<i32> = readings.iter().map(|r| r.particle).collect();
        f.variable_mut("probe_temperature")
            .expect("probe_temperature")
            .put_values(&temp, [index..index + 1, 0..n])
            .map_err(err)?;
        f.variable_mut("probe_solid_fraction")
            .expect("probe_solid_fraction")
            .put_values(&fs, [index..index + 1, 0..n])
            .map_err(err)?;
        f.variable_mut("probe_particle")
            .expect("probe_particle")
            .put_values(&id, [index..index + 1, 0..n])
            .map_err(err)?;
        Ok(())
    }

    /// Number of probe samples in the file.
    pub fn probe_samples(&self) -> usize {
        self.file.dimension_len("probe_time").unwrap_or(0)
    }

    /// The probe samples as CSV: time, then each probe's temperature, solid
    /// fraction and nearest particle; empty cells where a probe read nothing.
    pub fn probes_csv(&self) -> Result<Option<String>, SinkError> {
        let err = |source| SinkError::Netcdf {
            path: self.path.clone(),
            cause: source,
        };
        let Some(names_v) = self.file.variable("probe") else {
            return Ok(None);
        };
        let names: Vec<String> = (0..names_v.len())
            .map(|i| names_v.get_string([i]))
            .collect::<Result<_, _>>()
            .map_err(err)?;
        let get = |name: &str| -> Result<Vec<f64>, SinkError> {
            self.file
                .variable(name)
                .expect("probe variable")
                .get_values(..)
                .map_err(err)
        };
        let time = get("probe_time")?;
        let temp = get("probe_temperature")?;
        let fs = get("probe_solid_fraction")?;
        let id: Vec<i32> = self
            .file
            .variable("probe_particle")
            .expect("probe_particle")
            .get_values(..)
            .map_err(err)?;
        let mut s = String::from("time [s]");
        for n in &names {
            s.push_str(&format!(
                ",{n} temperature [K],{n} solid_fraction [1],{n} particle"
            ));
        }
        s.push('\n');
        let cell = |x: f64| {
            if x == FILL_F64 {
                String::new()
            } else {
                format!("{x}")
            }
        };
        let k = names.len();
        for (r, t) in time.iter().enumerate() {
            s.push_str(&format!("{t}"));
            for p in 0..k {
                let i = r * k + p;
                let idc = if id[i] < 0 {
                    String::new()
                } else {
                    id[i].to_string()
                };
                s.push_str(&format!(",{},{},{idc}", cell(temp[i]), cell(fs[i])));
            }
            s.push('\n');
        }
        Ok(Some(s))
    }

    /// The time series in the file, every frame: `time`, then the columns in the
    /// order they were made (name, units, values).
    pub fn series(&self) -> Result<Vec<(String, String, Vec<f64>)>, SinkError> {
        let err = |source| SinkError::Netcdf {
            path: self.path.clone(),
            cause: source,
        };
        let mut out = vec![];
        for v in self.file.variables() {
            let role = v.attribute("mpscast_role").and_then(text_of);
            if v.name() != "time" && role.as_deref() != Some("series") {
                continue;
            }
            let units = v.attribute("units").and_then(text_of).unwrap_or_default();
            let x: Vec<f64> = v.get_values(..).map_err(err)?;
            out.push((v.name(), units, x));
        }
        Ok(out)
    }

    /// Flushes what is written to disk.
    pub fn sync(&mut self) -> Result<(), SinkError> {
        self.file.sync().map_err(|source| SinkError::Netcdf {
            path: self.path.clone(),
            cause: source,
        })
    }

    /// Flushes and closes the file.
    pub fn close(self) -> Result<(), SinkError> {
        let path = self.path.clone();
        self.file.close().map_err(|source| SinkError::Netcdf {
            path,
            cause: source,
        })
    }
}
