//! Result sinks: the only place besides the checkpoint writer where a run writes files.

pub mod netcdf;
pub mod vtu;

pub use self::netcdf::{NetcdfSink, SinkError};
pub use self::vtu::VtuSink;
