//! What the stages of one step share: data derived from the particles' positions (the
//! neighbour grid, design §2) that the first stage needing it builds and the later
//! ones reuse, instead of each stage deriving it again.
//!
//! The chain owns one [`Shared`] in its [`crate::Workspace`] and empties it after any
//! stage that declares a write of [`crate::Field::Position`] or changes the number
//! of rows, so an entry never outlives the positions it was built from; the audit
//! (debug builds) holds the stages to their declarations. Like the rest of the
//! workspace it is never checkpointed: a run resumed with an empty one rebuilds the
//! same entries in the same order and gives the same bits.

use std::any::{Any, TypeId};
use std::fmt;
use std::sync::{Arc, Mutex};

/// Entries by type; at most one of each type.
#[derive(Default)]
pub struct Shared {
    slots: Mutex<Vec<(TypeId, Arc<dyn Any + Send + Sync>)>>,
    /// Entries built since the start (clearing does not reset it).
    builds: std::sync::atomic::AtomicU64,
}

impl fmt::Debug for Shared {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.slots.lock().map(|s| s.len()).unwrap_or(0);
        write!(f, "Shared({n} entries)")
    }
}

impl Shared {
    /// The entry of type `T` if there is one that `fits`, else one made by `build`,
    /// which replaces any entry of that type.
    pub fn get_or_build<T: Any + Send + Sync>(
        &self,
        fits: impl FnOnce(&T) -> bool,
        build: impl FnOnce() -> T,
    ) -> Arc<T> {
        let mut slots = self.slots.lock().unwrap_or_else(|e| e.into_inner());
        let key = TypeId::of::<T>();
        if let Some((_, v)) = slots.iter().find(|(k, _)| *k == key) {
            let v = Arc::clone(v).downcast::<T>().expect("entry of its type");
            if fits(&v) {
                return v;
            }
        }
        let v = Arc::new(build());
        self.builds
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        slots.retain(|(k, _)| *k != key);
        slots.push((key, v.clone() as Arc<dyn Any + Send + Sync>));
        v
    }

    /// Drops every entry (the positions they came from have changed).
    pub fn clear(&mut self) {
        self.slots
            .get_mut()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }

    /// How many entries it holds.
    pub fn len(&self) -> usize {
        self.slots.lock().map(|s| s.len()).unwrap_or(0)
    }

    /// How many entries were built since it was made.
    pub fn builds(&self) -> u64 {
        self.builds.load(std::sync::atomic::Ordering::Relaxed)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_once_until_it_no_longer_fits_or_is_cleared() {
        let mut s = Shared::default();
        let mut built = 0;
        let a = s.get_or_build(
            |_: &f64| true,
            || {
                built += 1;
                2.0f64
            },
        );
        let b = s.get_or_build(|_: &f64| true, || unreachable!());
        assert_eq!((*a, *b, built, s.builds()), (2.0, 2.0, 1, 1));
        // an entry too small for the request is replaced
        let c = s.get_or_build(|v: &f64| *v >= 3.0, || 3.0f64);
        assert_eq!(*c, 3.0);
        assert_eq!(s.len(), 1);
        // other types live beside it
        s.get_or_build(|_: &u32| true, || 7u32);
        assert_eq!(s.len(), 2);
        s.clear();
        assert!(s.is_empty());
        let d = s.get_or_build(|_: &f64| true, || 5.0f64);
        assert_eq!(*d, 5.0);
        assert_eq!(s.builds(), 4);
    }
}
