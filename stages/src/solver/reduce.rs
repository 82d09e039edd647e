//! Fixed-order parallel reductions: a sum over fixed-size chunks, each summed in
//! order, then the chunk sums in order. The result is the same bits for any thread
//! count (the chunking does not depend on the thread pool).

use rayon::prelude::*;

const CHUNK: usize = 4096;

/// Σ f(i) for i in 0..n, in a fixed order.
pub fn sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    if n <= CHUNK {
        return (0..n).map(&f).sum();
    }
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| (c * CHUNK..((c + 1) * CHUNK).min(n)).map(&f).sum())
        .collect();
    parts.iter().sum()
}

/// x · y.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    sum(x.len(), |i| x[i] * y[i])
}
