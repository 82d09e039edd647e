//! Recursive coordinate bisection by count (Berger & Bokhari, IEEE Trans. Comput.
//! C-36 (1987) 570): a box holding the rows of `ranks` ranks is cut across the longest
//! side of its rows' bounding box, so that the two sides hold the rows of ⌊ranks/2⌋
//! and ⌈ranks/2⌉ ranks in proportion (of their count, or of their weight); each side
//! is split again.

use super::{Out, Points, Region};

/// Splits `rows`, in `region`, over ranks `first .. first + ranks`.
pub(super) fn split(
    points: &Points,
    mut rows: Vec<u32>,
    region: Region,
    first: usize,
    ranks: usize,
    out: &mut Out,
) {
    if ranks == 1 {
        for &r in &rows {
            out.0[r as usize] = first as u32;
        }
        out.1[first] = region;
        return;
    }
    let left = ranks / 2;
    let a = points.longest_axis(&rows);
    points.order_along(&mut rows, a);
    let (k, cut) = points.cut(&rows, left as f64 / ranks as f64, a);
    let right_rows = rows.split_off(k);
    let (mut lo, mut hi) = (region.clone(), region);
    lo.hi[a] = cut;
    hi.lo[a] = cut;
    split(points, rows, lo, first, left, out);
    split(points, right_rows, hi, first + left, ranks - left, out);
}
