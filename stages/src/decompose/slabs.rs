//! Slabs across the longest side of the rows' bounding box, each holding an equal
//! share of the rows (by count or by weight): the simplest decomposition, against
//! which bisection is measured (a slab's halo does not shrink as ranks are added).

use super::{Out, Points, Region};

/// Splits `rows`, in `region`, over ranks `0 .. ranks`.
pub(super) fn split(
    points: &Points,
    mut rows: Vec<u32>,
    region: Region,
    ranks: usize,
    out: &mut Out,
) {
    let a = points.longest_axis(&rows);
    points.order_along(&mut rows, a);
    let (mut lo, mut from) = (region.lo[a], 0);
    for s in 0..ranks {
        let (to, hi) = if s + 1 == ranks {
            (rows.len(), region.hi[a])
        } else {
            let (k, cut) = points.cut(&rows, (s + 1) as f64 / ranks as f64, a);
            // an empty slab where the gaps leave none
            if k < from {
                (from, lo)
            } else {
                (k, cut)
            }
        };
        for &r in &rows[from..to] {
            out.0[r as usize] = s as u32;
        }
        let mut b = region.clone();
        b.lo[a] = lo;
        b.hi[a] = hi;
        out.1[s] = b;
        (lo, from) = (hi, to);
    }
}
