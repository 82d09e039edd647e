//! Reading a result file (the NetCDF layout of design §7): frame times, one frame's
//! particles (rows of the particles alive in that frame), the freezing records and
//! the case the run was made from.

use std::path::Path;

use mpscast_pipeline::config::{load_str, parse_override, BoxSpec, Config};
use mpscast_pipeline::sink::netcdf::{locked_by_another, text_attribute, FILL_F64, FILL_I8};
use mpscast_pipeline::Kind;

use crate::PostError;

/// The particles alive in one frame (rows), with their stable ids.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub time: f64,
    pub dim: usize,
    pub id: Vec<usize>,
    pub kind: Vec<Kind>,
    pub material: Vec<u8>,
    /// Flat, `dim` per row.
    pub position: Vec<f64>,
    pub r0: Vec<f64>,
    pub temperature: Vec<f64>,
    pub solid_fraction: Vec<f64>,
}

impl Frame {
    pub fn pos(&self, i: usize) -> &[f64] {
        &self.position[i * self.dim..(i + 1) * self.dim]
    }
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}

/// The most voxels a field over a result may take (each takes an f64 of φ and a
/// label: 2^27 of them about 1.5 GB).
pub const MAX_VOXELS: usize = 1 << 27;

/// The probes' samples: sample k of probe p at `[k * names.len() + p]`; NaN where
/// a probe read nothing.
#[derive(Clone, Debug)]
pub struct Probes {
    pub names: Vec<String>,
    pub time: Vec<f64>,
    pub temperature: Vec<f64>,
    pub solid_fraction: Vec<f64>,
}

/// An open result file.
pub struct ResultFile {
    file: netcdf::File,
    pub path: String,
    pub dim: usize,
    /// Length of the `particle` dimension.
    pub capacity: usize,
    pub times: Vec<f64>,
    /// The run's domain (its case's); every particle of a frame lies in it.
    pub domain: BoxSpec,
    pub config: Config,
}

fn read_err(path: &str, message: impl Into<String>) -> PostError {
    PostError::Read {
        path: path.to_string(),
        message: message.into(),
    }
}

impl ResultFile {
    pub fn open(path: &Path) -> Result<Self, PostError> {
        let p = path.display().to_string();
        let file = netcdf::open(path).map_err(|e| {
            if locked_by_another(path, false) {
                read_err(&p, "it is being written (a run under way, or another program that has it open to write): wait for that to end, or read it as it grows with HDF5_USE_FILE_LOCKING=FALSE set")
            } else {
                read_err(&p, format!("not a readable NetCDF file: {e}"))
            }
        })?;
        let text = text_attribute(&file, "config_yaml").ok_or_else(|| {
            read_err(
                &p,
                "no text attribute `config_yaml` (the case it was made from): not an mpscast result",
            )
        })?;
        let overrides = text_attribute(&file, "config_overrides").unwrap_or_default();
        let overrides: Vec<_> = overrides
            .lines()
            .filter(|l| !l.is_empty())
            .filter_map(|l| parse_override(l).ok())
            .collect();
        let case = load_str(&text, &format!("{p} (config_yaml)"), &overrides)
            .map_err(|e| read_err(&p, format!("its case does not load: {e}")))?;
        let times: Vec<f64> = file
            .variable("time")
            .ok_or_else(|| read_err(&p, "no `time` variable"))?
            .get_values::<f64, _>(..)
            .map_err(|e| read_err(&p, e.to_string()))?;
        if times.is_empty() {
            return Err(read_err(&p, "holds no frame"));
        }
        if let Some(w) = times.windows(2).find(|w| !(w[1] > w[0])) {
            return Err(read_err(
                &p,
                format!("its frame times do not increase ({} then {})", w[0], w[1]),
            ));
        }
        if let Some(t) = times.iter().find(|t| !t.is_finite()) {
            return Err(read_err(&p, format!("a frame time is {t}")));
        }
        let dim = case.config.dimension;
        let spatial = file.dimension_len("spatial");
        if spatial != Some(dim) {
            return Err(read_err(
                &p,
                format!("its `spatial` dimension has length {spatial:?}, its case is {dim}-D"),
            ));
        }
        let capacity = file
            .dimension_len("particle")
            .ok_or_else(|| read_err(&p, "no `particle` dimension"))?;
        let domain = mpscast_pipeline::chain::domain_of(&case.config);
        Ok(ResultFile {
            file,
            path: p,
            dim,
            capacity,
            times,
            domain,
            config: case.config,
        })
    }

    /// Refuses a voxel side (a fraction of r0) that is not a positive number or whose
    /// grid over the run's domain would exceed [`MAX_VOXELS`].
    pub fn check_voxel(&self, voxel: f64) -> Result<(), PostError> {
        if !(voxel.is_finite() && voxel > 0.0 && voxel <= 4.0) {
            return Err(PostError::Invalid(format!(
                "voxel size {voxel} (a fraction of r0) must lie in (0, 4]"
            )));
        }
        let h = voxel * self.config.r0;
        let count: f64 = (0..self.dim)
            .map(|a| ((self.domain.max[a] - self.domain.min[a]) / h).ceil() + 1.0)
            .product();
        if count > MAX_VOXELS as f64 {
            return Err(PostError::Invalid(format!(
                "voxel size {voxel} r0 gives up to {count:.3e} voxels over the domain, more than {MAX_VOXELS:.3e}; take a larger one"
            )));
        }
        Ok(())
    }

    /// The case's name, for a figure's title ("mpscast" if it has none).
    pub fn title(&self) -> &str {
        if self.config.name.is_empty() {
            "mpscast"
        } else {
            &self.config.name
        }
    }

    /// Index of the frame nearest to time `t`.
    pub fn nearest_frame(&self, t: f64) -> usize {
        let mut best = 0;
        for (i, &x) in self.times.iter().enumerate() {
            if (x - t).abs() < (self.times[best] - t).abs() {
                best = i;
            }
        }
        best
    }

    fn f64_frame(&self, name: &str, frame: usize, per: usize) -> Result<Vec<f64>, PostError> {
        let v = self
            .file
            .variable(name)
            .ok_or_else(|| read_err(&self.path, format!("no `{name}` variable")))?;
        let mut ext: Vec<netcdf::Extent> = vec![(frame..frame + 1).into(), (..).into()];
        if per > 1 {
            ext.push((..).into());
        }
        v.get_values::<f64, _>(ext)
            .map_err(|e| read_err(&self.path, format!("{name}: {e}")))
    }

    /// The probe samples (`probes:` in the case), or None if the run had none.
    pub fn probes(&self) -> Result<Option<Probes>, PostError> {
        let Some(names_v) = self.file.variable("probe") else {
            return Ok(None);
        };
        let e = |what: &str, err: netcdf::Error| read_err(&self.path, format!("{what}: {err}"));
        let names: Vec<String> = (0..names_v.len())
            .map(|i| names_v.get_string([i]))
            .collect::<Result<_, _>>()
            .map_err(|x| e("probe", x))?;
        let get = |name: &str| -> Result<Vec<f64>, PostError> {
            let v = self
                .file
                .variable(name)
                .ok_or_else(|| read_err(&self.path, format!("no `{name}` variable")))?;
            let x: Vec<f64> = v.get_values(..).map_err(|x| e(name, x))?;
            Ok(x.into_iter()
                .map(|v| if v == FILL_F64 { f64::NAN } else { v })
                .collect())
        };
        let time = get("probe_time")?;
        let temperature = get("probe_temperature")?;
        let solid_fraction = get("probe_solid_fraction")?;
        let n = names.len();
        if temperature.len() != time.len() * n || solid_fraction.len() != time.len() * n {
            return Err(read_err(
                &self.path,
                "probe variables do not match the probe and probe_time dimensions",
            ));
        }
        Ok(Some(Probes {
            names,
            time,
            temperature,
            solid_fraction,
        }))
    }

    /// Per-particle values (freezing records), indexed by id; NaN where unset.
    pub fn per_particle(&self, name: &str) -> Result<Vec<f64>, PostError> {
        let v = self
            .file
            .variable(name)
            .ok_or_else(|| read_err(&self.path, format!("no `{name}` variable")))?;
        let x = v
            .get_values::<f64, _>(..)
            .map_err(|e| read_err(&self.path, format!("{name}: {e}")))?;
        Ok(x.into_iter()
            .map(|v| {
                if v == FILL_F64 || !v.is_finite() {
                    f64::NAN
                } else {
                    v
                }
            })
            .collect())
    }

    /// The particles alive in frame `frame`.
    pub fn frame(&self, frame: usize) -> Result<Frame, PostError> {
        let d = self.dim;
        let kind_v = self
            .file
            .variable("kind")
            .ok_or_else(|| read_err(&self.path, "no `kind` variable"))?;
        let kinds = kind_v
            .get_values::<i8, _>([(frame..frame + 1).into(), netcdf::Extent::from(..)])
            .map_err(|e| read_err(&self.path, format!("kind: {e}")))?;
        let mat_v = self
            .file
            .variable("material")
            .ok_or_else(|| read_err(&self.path, "no `material` variable"))?;
        // a record over `particle`; earlier results stored it per frame
        let mats = if mat_v.dimensions().len() == 1 {
            mat_v.get_values::<i8, _>(..)
        } else {
            mat_v.get_values::<i8, _>([(frame..frame + 1).into(), netcdf::Extent::from(..)])
        }
        .map_err(|e| read_err(&self.path, format!("material: {e}")))?;
        let pos = self.f64_frame("position", frame, d)?;
        let r0 = self.f64_frame("r0", frame, 1)?;
        let temp = self.f64_frame("temperature", frame, 1)?;
        let fs = self.f64_frame("solid_fraction", frame, 1)?;
        let n = self.capacity;
        for (name, len, want) in [
            ("kind", kinds.len(), n),
            ("material", mats.len(), n),
            ("position", pos.len(), n * d),
            ("r0", r0.len(), n),
            ("temperature", temp.len(), n),
            ("solid_fraction", fs.len(), n),
        ] {
            if len != want {
                return Err(read_err(
                    &self.path,
                    format!(
                        "`{name}` holds {len} values a frame, the file's dimensions say {want}"
                    ),
                ));
            }
        }
        let materials = self.config.materials.len();
        // a particle's r0 changes with its density by a few per cent; far beyond
        // that the file is not a run's
        let r0_range = 0.1 * self.config.r0..10.0 * self.config.r0;
        let bad = |id: usize, what: String| {
            read_err(
                &self.path,
                format!(
                    "frame {frame} (t = {}): particle {id} {what}",
                    self.times[frame]
                ),
            )
        };
        let mut f = Frame {
            time: self.times[frame],
            dim: d,
            ..Default::default()
        };
        for (id, &k) in kinds.iter().enumerate() {
            if k == FILL_I8 {
                continue;
            }
            let x = &pos[id * d..(id + 1) * d];
            let dm = &self.domain;
            if !(0..d).all(|a| x[a] >= dm.min[a] && x[a] <= dm.max[a]) {
                return Err(bad(
                    id,
                    format!(
                        "is at {x:?} m, outside the run's domain {:?} to {:?} m",
                        dm.min, dm.max
                    ),
                ));
            }
            if !r0_range.contains(&r0[id]) {
                return Err(bad(
                    id,
                    format!(
                        "has r0 = {} m, not within 0.1 to 10 × the case's {} m",
                        r0[id], self.config.r0
                    ),
                ));
            }
            if !(temp[id].is_finite() && temp[id] > 0.0 && (0.0..=1.0).contains(&fs[id])) {
                return Err(bad(
                    id,
                    format!(
                        "has T = {} K, f_s = {}: not a state a run writes",
                        temp[id], fs[id]
                    ),
                ));
            }
            if mats[id] < 0 || mats[id] as usize >= materials {
                return Err(bad(id, format!("has material {} of {materials}", mats[id])));
            }
            let kind = match k {
                0 => Kind::Liquid,
                1 => Kind::Solid,
                2 => Kind::Mold,
                3 => Kind::Air,
                _ => return Err(read_err(&self.path, format!("kind {k} of particle {id}"))),
            };
            f.id.push(id);
            f.kind.push(kind);
            f.material.push(mats[id] as u8);
            f.position.extend_from_slice(&pos[id * d..(id + 1) * d]);
            f.r0.push(r0[id]);
            f.temperature.push(temp[id]);
            f.solid_fraction.push(fs[id]);
        }
        Ok(f)
    }
}
