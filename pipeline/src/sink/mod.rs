//! Result sinks: the only place besides the checkpoint writer where a run writes files.

pub mod netcdf;

pub use self::netcdf::{NetcdfSink, SinkError};
