//! The neighbour grid of the step's current positions over every row, shared by the
//! stages between two moves of the particles (thermal step, shrinkage) through the
//! chain's [`Shared`](mpscast_pipeline::shared::Shared): the first stage that asks
//! bins the particles, the later ones reuse the bins.
//!
//! A stage reading the shared grid filters the candidates itself (by kind or
//! material); a grid binned over a subset would give the same neighbours in another
//! order, so a stage whose sums must not depend on which stage binned first puts
//! its neighbours in row order.

use std::sync::Arc;

use mpscast_pipeline::{ParticleTable, StepContext};

use super::CellList;

/// The cell list of all rows (dereferences to it) and what it was binned from.
pub struct StepGrid {
    cells: CellList,
    rows: usize,
    /// A digest of the positions (debug builds): a stage that moves particles without
    /// declaring it would leave a stale grid, which this catches.
    #[cfg(debug_assertions)]
    positions: u64,
}

#[cfg(debug_assertions)]
fn positions_digest(p: &[f64]) -> u64 {
    p.iter()
        .fold(mpscast_pipeline::fnv::Fnv1a::default(), |h, x| {
            h.word(x.to_bits())
        })
        .finish()
}

/// A cell list of every row of `t` with cells of at least `radius`: the step's shared
/// one when the chain runs the stage and it is wide enough, else one binned now
/// (and shared from then on).
pub fn step_grid(t: &ParticleTable, ctx: &StepContext, radius: f64) -> Arc<StepGrid> {
    let build = || StepGrid {
        cells: CellList::build(&t.position, t.dim, radius, None),
        rows: t.len(),
        #[cfg(debug_assertions)]
        positions: positions_digest(&t.position),
    };
    match ctx.shared {
        Some(shared) => shared.get_or_build(
            |g: &StepGrid| {
                #[cfg(debug_assertions)]
                assert!(
                    g.rows != t.len() || g.positions == positions_digest(&t.position),
                    "the shared neighbour grid is stale: a stage moved particles \
                     without declaring a write of `position`"
                );
                g.rows == t.len() && g.cells.grid().h >= radius
            },
            build,
        ),
        None => Arc::new(build()),
    }
}

impl std::ops::Deref for StepGrid {
    type Target = CellList;
    fn deref(&self) -> &CellList {
        &self.cells
    }
}
