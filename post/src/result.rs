//! Reading a result file (the NetCDF layout of design §7): frame times, one frame's
//! particles (rows of the particles alive in that frame), the freezing records and
//! the case the run was made from.

use std::path::Path;

use mpscast_pipeline::config::{load_str, parse_override, Config};
use mpscast_pipeline::sink::netcdf::{FILL_F64, FILL_I8};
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

/// An open result file.
pub struct ResultFile {
    file: netcdf::File,
    pub path: String,
    pub dim: usize,
    pub times: Vec<f64>,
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
        let file = netcdf::open(path)
            .map_err(|e| read_err(&p, format!("not a readable NetCDF file: {e}")))?;
        let text = match file.attribute("config_yaml").map(|a| a.value()) {
            Some(Ok(netcdf::AttributeValue::Str(s))) => s,
            _ => {
                return Err(read_err(
                    &p,
                    "no `config_yaml` attribute: not an mpscast result",
                ))
            }
        };
        let overrides = match file.attribute("config_overrides").map(|a| a.value()) {
            Some(Ok(netcdf::AttributeValue::Str(s))) => s,
            _ => String::new(),
        };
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
        Ok(ResultFile {
            file,
            path: p,
            dim: case.config.dimension,
            times,
            config: case.config,
        })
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
        let mats = self
            .file
            .variable("material")
            .ok_or_else(|| read_err(&self.path, "no `material` variable"))?
            .get_values::<i8, _>([(frame..frame + 1).into(), netcdf::Extent::from(..)])
            .map_err(|e| read_err(&self.path, format!("material: {e}")))?;
        let pos = self.f64_frame("position", frame, d)?;
        let r0 = self.f64_frame("r0", frame, 1)?;
        let temp = self.f64_frame("temperature", frame, 1)?;
        let fs = self.f64_frame("solid_fraction", frame, 1)?;
        let mut f = Frame {
            time: self.times[frame],
            dim: d,
            ..Default::default()
        };
        for (id, &k) in kinds.iter().enumerate() {
            if k == FILL_I8 {
                continue;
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
