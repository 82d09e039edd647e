//! Post-processing of a result file (design §7): the shrinkage report
//! ([`report`]), mid-plane section pictures and montages ([`render`]) and the
//! casting's surface mesh ([`render::mesh`]), all from a smoothed particle indicator
//! (the metaball field of [`field`]).
//!
//! - [`result`]: reading frames and per-particle records from the NetCDF result.
//! - [`field`]: voxel grids and the metaball field of a set of particles.

pub mod field;
pub mod render;
pub mod report;
pub mod result;

/// Why post-processing failed.
#[derive(Debug, thiserror::Error)]
pub enum PostError {
    #[error("{path}: {message}")]
    Read { path: String, message: String },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}
