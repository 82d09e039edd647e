//! Connected components of a voxel mask (face neighbours: 4 in 2-D, 6 in 3-D), labelled
//! in voxel order by the project's one component routine
//! (`mpscast_stages::neighbour::components`).

use super::Grid;

/// Labels 0.. for the components of `mask`; `u32::MAX` outside the mask.
pub fn components(grid: &Grid, mask: &[bool]) -> (Vec<u32>, usize) {
    let (label, first) = mpscast_stages::neighbour::components(
        grid.len(),
        |c| mask[c],
        |c, f| {
            let k = grid.ijk(c);
            for a in 0..grid.dim {
                for step in [-1i64, 1] {
                    let v = k[a] as i64 + step;
                    if v < 0 || v >= grid.n[a] as i64 {
                        continue;
                    }
                    let mut kk = k;
                    kk[a] = v as usize;
                    f(grid.index(kk));
                }
            }
        },
    );
    (label, first.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_blobs_two_labels() {
        let g = Grid::covering(2, &[0.0, 0.0], &[5.0, 3.0], 1.0);
        let mut m = vec![false; g.len()];
        for c in [
            g.index([0, 0, 0]),
            g.index([1, 0, 0]),
            g.index([3, 2, 0]),
            g.index([4, 2, 0]),
            g.index([4, 1, 0]),
        ] {
            m[c] = true;
        }
        let (l, n) = components(&g, &m);
        assert_eq!(n, 2);
        assert_eq!(l[g.index([1, 0, 0])], 0);
        assert_eq!(l[g.index([4, 1, 0])], 1);
        assert_eq!(l[g.index([2, 0, 0])], u32::MAX);
    }
}
