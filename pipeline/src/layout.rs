//! Layout fingerprints of serialised types. bincode is not self-describing: a field
//! added, removed, retyped or reordered in a checkpointed type would decode silently
//! into wrong numbers. A fingerprint is a hash of the type's serde layout (its
//! containers' names, their fields' names in order and the formats of the fields,
//! as `serde-reflection` traces them through `Deserialize`), so that a checkpoint can
//! carry the layout it was written with and the reader can refuse another.

use serde::de::DeserializeOwned;
use serde_reflection::{Tracer, TracerConfig};

/// Passes of the tracer: the most variants an enum in a checkpointed type may have.
const MAX_VARIANTS: usize = 16;

/// The fingerprint of `T`'s layout: FNV-1a (64 bits) of its traced format and the
/// registry of every container it holds, as JSON. The same on every build and
/// machine for the same layout.
pub fn fingerprint<T: DeserializeOwned>() -> u64 {
    let name = std::any::type_name::<T>();
    let samples = serde_reflection::Samples::new();
    // The tracer explores one variant of an enum a pass, and an enum nested in T
    // only once its incomplete mark is cleared by name: a first tracer finds the
    // names (the registry's error lists them), the next clears them between passes.
    let mut enums: Vec<String> = Vec::new();
    for _ in 0..MAX_VARIANTS {
        let mut tracer = Tracer::new(TracerConfig::default());
        let mut format = None;
        for pass in 0..MAX_VARIANTS {
            let (f, _) = tracer
                .trace_type_once::<T>(&samples)
                .unwrap_or_else(|e| panic!("the layout of {name} traces: {e}"));
            format = Some(f);
            if pass + 1 < MAX_VARIANTS {
                for e in &enums {
                    tracer.check_incomplete_enum(e);
                }
            }
        }
        match tracer.registry() {
            Ok(registry) => {
                let text = serde_json::to_string(&(format.expect("traced"), registry))
                    .expect("a layout serialises");
                return crate::fnv::Fnv1a::default().bytes(text.as_bytes()).finish();
            }
            Err(serde_reflection::Error::MissingVariants(more)) => enums.extend(more),
            Err(e) => panic!("the layout of {name} traces: {e}"),
        }
    }
    panic!("the layout of {name} traces: an enum has more than {MAX_VARIANTS} variants")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[allow(dead_code)]
    #[derive(Deserialize)]
    struct A {
        x: f64,
        y: f64,
    }
    #[allow(dead_code)]
    #[derive(Deserialize)]
    #[serde(rename = "A")]
    struct Swapped {
        y: f64,
        x: f64,
    }
    #[allow(dead_code)]
    #[derive(Deserialize)]
    #[serde(rename = "A")]
    struct Retyped {
        x: f64,
        y: f32,
    }

    /// Same layout, same fingerprint; two fields swapped or one retyped, another.
    #[test]
    fn fingerprints_tell_layouts_apart() {
        assert_eq!(fingerprint::<A>(), fingerprint::<A>());
        assert_ne!(fingerprint::<A>(), fingerprint::<Swapped>());
        assert_ne!(fingerprint::<A>(), fingerprint::<Retyped>());
        assert_ne!(
            fingerprint::<A>(),
            fingerprint::<crate::table::ParticleTable>()
        );
    }
}
