//! What a case will cost before any of it is built: the particle count from the
//! regions' volumes (without filling the lattice), the memory of a run, and the bytes
//! its result file and checkpoints will take; and the limits they are held to.
//!
//! The estimates are for refusing what cannot run, not for accounting: the particle
//! count is each region's volume over r0^d (overlaps counted twice), the memory a
//! per-particle figure fitted to measured peaks (`docs/notes.md`).

use std::path::Path;

use crate::config::{Config, Format, Shape};
use crate::driver::KEEP_CHECKPOINTS;
use crate::table::ParticleTable;

/// Limits a case is held to before it runs; the command line can raise them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub max_particles: u64,
    /// Bytes of memory a run may take.
    pub max_memory: u64,
    /// Bytes its output folder may take (result files and checkpoints).
    pub max_output: u64,
}

impl Limits {
    /// No limit (a library user who has checked the case otherwise).
    pub const NONE: Limits = Limits {
        max_particles: u64::MAX,
        max_memory: u64::MAX,
        max_output: u64::MAX,
    };

    /// This machine's: the available memory (`MemAvailable` of /proc/meminfo; no
    /// limit where that is unknown) and 10^8 particles; no output limit.
    pub fn machine() -> Limits {
        Limits {
            max_particles: DEFAULT_MAX_PARTICLES,
            max_memory: available_memory().unwrap_or(u64::MAX),
            max_output: u64::MAX,
        }
    }

    /// [`Limits::machine`] with the output held to the free space of the disk that
    /// holds `dir`.
    pub fn machine_for(dir: &Path) -> Limits {
        Limits {
            max_output: free_disk(dir).unwrap_or(u64::MAX),
            ..Limits::machine()
        }
    }
}

/// The default particle limit: 10^8 rows, about 200 GB of run memory in 3-D.
pub const DEFAULT_MAX_PARTICLES: u64 = 100_000_000;

/// Memory the process takes before the particles (binary, threads, NetCDF library).
const BASE_MEMORY: u64 = 24 << 20;

/// `MemAvailable` in bytes.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Free bytes on the file system that holds `path` (or its nearest existing parent).
pub fn free_disk(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let mut p = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().ok()?.join(path)
    };
    while !p.exists() {
        p = p.parent()?.to_path_buf();
    }
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a NUL-terminated path and `st` a writable statvfs.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// The cost of a case.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Particles of the scene (each region's volume over r0^d).
    pub particles: f64,
    /// Rows the run may reach (the scene and what stages add).
    pub capacity: f64,
    /// Lattice points the scene builder visits (the regions' bounding box).
    pub lattice_points: f64,
    pub memory: f64,
    /// Frames of the result file.
    pub frames: f64,
    /// Bytes of the result files over all frames.
    pub result_bytes: f64,
    /// Bytes of the checkpoints a run keeps.
    pub checkpoint_bytes: f64,
}

/// Bytes a result frame takes per particle in the NetCDF file: position and
/// velocity, the float columns, kind and material.
fn frame_bytes(d: usize) -> f64 {
    (2 * d * 8 + crate::sink::netcdf::FRAME_FLOAT_VARIABLES * 8 + 2) as f64
}

/// Volume (area in 2-D) of a shape.
fn volume(shape: &Shape, d: usize) -> f64 {
    let v = d - 1;
    let prod = |lo: &[f64], hi: &[f64]| lo.iter().zip(hi).map(|(a, b)| (b - a).max(0.0)).product();
    let section = |r: f64| {
        if d == 2 {
            2.0 * r
        } else {
            std::f64::consts::PI * r * r
        }
    };
    match shape {
        Shape::Box { min, max } => prod(min, max),
        Shape::BoxShell { min, max, .. } => {
            let (lo, hi) = crate::scene::bounds(shape, d);
            prod(&lo, &hi) - prod(min, max)
        }
        Shape::Cylinder { radius, height, .. } => section(*radius) * height,
        Shape::CylindricalShell {
            radius,
            height,
            thickness,
            ..
        } => {
            let (lo, hi) = crate::scene::bounds(shape, d);
            section(radius + thickness) * (hi[v] - lo[v]) - section(*radius) * height
        }
    }
}

impl Estimate {
    /// The cost of `c` with `added` rows from its stages (inlets, air).
    pub fn of(c: &Config, added: usize) -> Estimate {
        let d = c.dimension;
        let cell = crate::table::particle_volume(c.r0, d);
        let particles: f64 = c.regions.iter().map(|r| volume(&r.shape, d) / cell).sum();
        let bb = crate::scene::regions_bounds(c);
        let lattice_points: f64 = (0..d)
            .map(|a| ((bb.max[a] - bb.min[a]) / c.r0).max(0.0) + 3.0)
            .product();
        let capacity = particles + added as f64;
        let re = c.kernel.re_laplacian.max(c.kernel.re_pnd);
        let neighbours = if d == 2 {
            std::f64::consts::PI * re * re
        } else {
            4.0 / 3.0 * std::f64::consts::PI * re.powi(3)
        };
        let row = ParticleTable::bytes_per_row(d) as f64;
        // the state, the step's buffer and one more copy (a checkpoint being
        // encoded, the audit in debug builds); neighbour lists with their weights
        // and pair data; solver vectors and the frame buffer
        let memory = BASE_MEMORY as f64 + capacity * (3.0 * row + 40.0 * neighbours + 256.0);
        let frames = (c.time.end / c.output.every).floor() + 1.0;
        let per_frame = capacity * frame_bytes(d);
        let mut result_bytes = 0.0;
        for f in &c.output.format {
            result_bytes += match f {
                Format::Netcdf => frames * per_frame,
                // base64 of the same arrays, plus the XML around them
                Format::Vtu => frames * per_frame * 4.0 / 3.0,
            };
        }
        let checkpoint_bytes = KEEP_CHECKPOINTS as f64 * capacity * row;
        Estimate {
            particles,
            capacity,
            lattice_points,
            memory,
            frames,
            result_bytes,
            checkpoint_bytes,
        }
    }

    /// What exceeds `limits`, as (key, message); the key is the case's `r0`, whose
    /// value sets every size.
    pub fn refusals(&self, c: &Config, limits: &Limits) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let mib = |b: f64| b / (1024.0 * 1024.0);
        // the builder visits every lattice point of the regions' box; beyond a few
        // per particle allowed it would run for long before it could refuse
        let visit_limit = (limits.max_particles as f64) * 8.0;
        if self.capacity > limits.max_particles as f64 || self.lattice_points > visit_limit {
            out.push((
                "r0".to_string(),
                format!(
                    "r0 = {} m gives about {:.4e} particles ({:.4e} lattice points to visit), more than the limit of {} (raise it with --max-particles)",
                    c.r0, self.capacity, self.lattice_points, limits.max_particles
                ),
            ));
        } else if self.memory > limits.max_memory as f64 {
            out.push((
                "r0".to_string(),
                format!(
                    "r0 = {} m: about {:.4e} particles need about {:.0} MiB, more than the {:.0} MiB available (raise it with --max-memory MiB)",
                    c.r0,
                    self.capacity,
                    mib(self.memory),
                    mib(limits.max_memory as f64)
                ),
            ));
        }
        if self.output_bytes() > limits.max_output as f64 {
            out.push((
                "output.every".to_string(),
                format!(
                    "{:.0} frames of about {:.4e} particles and {KEEP_CHECKPOINTS} checkpoints take about {:.0} MiB, more than the {:.0} MiB the output may take (the disk's free space; write fewer frames, or raise it with --max-output MiB)",
                    self.frames,
                    self.capacity,
                    mib(self.output_bytes()),
                    mib(limits.max_output as f64)
                ),
            ));
        }
        out
    }

    /// Bytes the output folder will take (result files and checkpoints).
    pub fn output_bytes(&self) -> f64 {
        self.result_bytes + self.checkpoint_bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::load_str;

    fn case(r0: f64) -> Config {
        let text = include_str!("../../configs/default.yaml");
        let ov = crate::config::parse_override(&format!("r0={r0}")).unwrap();
        load_str(text, "default.yaml", &[ov]).unwrap().config
    }

    /// Reference: the scene builder's count for the default case (2-D, 900 rows
    /// at r0 = 2 mm; 4 × that at 1 mm). The volume estimate is within 10 %.
    #[test]
    fn the_count_from_volumes_is_close_to_the_built_scene() {
        for r0 in [0.002, 0.001] {
            let c = case(r0);
            let built = crate::scene::build(&c, &crate::material::Materials::from_config(&c))
                .unwrap()
                .len() as f64;
            let e = Estimate::of(&c, 0);
            assert!(
                (e.particles / built - 1.0).abs() < 0.10,
                "r0 = {r0}: estimate {} against {built} built",
                e.particles
            );
        }
    }

    #[test]
    fn a_tiny_r0_is_refused_with_the_numbers() {
        let c = case(1e-9);
        let r = Estimate::of(&c, 0).refusals(&c, &Limits::machine());
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].0, "r0");
        assert!(r[0].1.contains("--max-particles"), "{}", r[0].1);
        let small = Limits {
            max_memory: 1 << 20,
            ..Limits::NONE
        };
        let r = Estimate::of(&case(0.002), 0).refusals(&case(0.002), &small);
        assert!(r[0].1.contains("--max-memory"), "{r:?}");
        let disk = Limits {
            max_output: 1 << 20,
            ..Limits::NONE
        };
        let r = Estimate::of(&case(0.002), 0).refusals(&case(0.002), &disk);
        assert_eq!(r[0].0, "output.every", "{r:?}");
    }
}
