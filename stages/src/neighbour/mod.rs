//! Neighbour search: a cell-linked list rebuilt by a counting sort of cell indices,
//! and neighbour lists (CSR) built from it in parallel; and the connected components
//! of a neighbour graph; the grid of the step's positions that the stages between
//! two moves share (`step_grid`); and one grid per spacing class for particles of
//! several sizes (`classes`); candidate lists with a skin kept between steps
//! (`verlet`). The lists are in a fixed
//! order (cell by cell, particles by row within a cell), so every result computed
//! from them is the same for any number of threads.

mod cell_list;
mod classes;
mod components;
mod step_grid;
mod verlet;

pub use cell_list::{row_blocks, CellList, Grid, NeighbourList};
pub use classes::{ClassGrids, PairSearch};
pub use components::components;
pub use step_grid::{step_grid, StepGrid};
pub use verlet::{
    assert_same_pairs, Kept, KeptCandidates, KeptPairs, ListPairs, Reach, RowPairs, Verlet,
};
