//! The YAML case: schema, loading with positioned errors, `--set` overrides and
//! validation of physical values. Nothing here touches the file system except
//! reading the case itself.

mod load;
mod locate;
pub mod presets;
mod schema;
mod validate;

pub use load::{
    deserialize_with_path, first_line, load_str, load_tree, overridden_tree, parse_override, Case,
    ConfigError, ConfigErrors, Origin, Override,
};
pub use locate::{LocationIndex, Position};
pub use schema::*;
pub use validate::validate;
