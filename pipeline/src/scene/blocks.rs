//! The fine lattice of the case's r0 and the blocks coarse regions are filled with:
//! which aligned blocks one region owns whole, and the 2:1 balance that keeps a
//! particle's neighbours within one size step of its own.

use crate::config::Config;

/// No region owns the lattice point.
pub const NONE: u16 = u16::MAX;

/// The fine lattice of the case's r0 over the regions' bounds, its first index a
/// multiple of the largest region spacing so that every region's coarse blocks are
/// unions of whole fine cells.
pub struct Lattice {
    pub lo: Vec<i64>,
    pub n: Vec<usize>,
}

impl Lattice {
    pub fn new(c: &Config, align: i64) -> Self {
        let r0 = c.r0;
        let bb = super::regions_bounds(c);
        let lo: Vec<i64> = bb
            .min
            .iter()
            .map(|x| ((x / r0 - 0.5).floor() as i64 - 1).div_euclid(align) * align)
            .collect();
        let n: Vec<usize> = bb
            .max
            .iter()
            .zip(&lo)
            .map(|(x, l)| {
                let hi = (x / r0 - 0.5).ceil() as i64 + 1;
                let span = hi - l + 1;
                ((span + align - 1) / align * align) as usize
            })
            .collect();
        Lattice { lo, n }
    }

    pub fn len(&self) -> usize {
        self.n.iter().product()
    }

    /// The step in the linear index of one cell along each axis.
    pub fn strides(&self) -> Vec<usize> {
        let mut s = vec![1usize; self.n.len()];
        for a in 1..s.len() {
            s[a] = s[a - 1] * self.n[a - 1];
        }
        s
    }

    /// The centre of cell `lin` at spacing `r0` into `p` (its indices into `ijk`).
    pub fn centre(&self, lin: usize, r0: f64, ijk: &mut [i64], p: &mut [f64]) {
        self.ijk(lin, ijk);
        for (x, &k) in p.iter_mut().zip(ijk.iter()) {
            *x = (k as f64 + 0.5) * r0;
        }
    }

    /// The lattice indices of cell `lin` (first axis fastest).
    pub fn ijk(&self, mut lin: usize, out: &mut [i64]) {
        for (a, &na) in self.n.iter().enumerate() {
            out[a] = self.lo[a] + (lin % na) as i64;
            lin /= na;
        }
    }
}

/// `full[l]` holds, for each aligned block of 2^l fine cells a side, its owner when
/// one region owns every cell of it, else [`NONE`] (`full[0]` is the owners).
pub fn full_blocks(lat: &Lattice, owner: Vec<u16>, levels: usize) -> Vec<Vec<u16>> {
    let d = lat.n.len();
    let mut full = vec![owner];
    for l in 1..=levels {
        let s = 1usize << l;
        let prev = &full[l - 1];
        let np: Vec<usize> = lat.n.iter().map(|x| x >> (l - 1)).collect();
        let nb: Vec<usize> = lat.n.iter().map(|x| x / s).collect();
        let count: usize = nb.iter().product();
        let mut next = vec![NONE; count];
        let mut b = vec![0usize; d];
        for (lin, out) in next.iter_mut().enumerate() {
            let mut r = lin;
            for a in 0..d {
                b[a] = r % nb[a];
                r /= nb[a];
            }
            let mut first = None;
            let mut all = true;
            for corner in 0..(1usize << d) {
                let mut idx = 0;
                let mut stride = 1;
                for a in 0..d {
                    idx += (2 * b[a] + ((corner >> a) & 1)) * stride;
                    stride *= np[a];
                }
                let o = prev[idx];
                match first {
                    None => first = Some(o),
                    Some(f) if f != o => all = false,
                    _ => {}
                }
            }
            if all && first != Some(NONE) {
                *out = first.unwrap_or(NONE);
            }
        }
        full.push(next);
    }
    full
}

/// The linear-index offsets of the cells of a block of side `s` from its first
/// corner.
fn block_offsets(lat: &Lattice, s: usize) -> Vec<usize> {
    let strides = lat.strides();
    (0..s.pow(strides.len() as u32))
        .map(|c| {
            let (mut r, mut off) = (c, 0);
            for st in &strides {
                off += (r % s) * st;
                r /= s;
            }
            off
        })
        .collect()
}

/// No particle fills the cell.
pub const NO_LEVEL: u8 = u8::MAX;

/// The largest level of any filled cell.
fn top_level(level: &[u8]) -> u8 {
    level
        .iter()
        .copied()
        .filter(|&l| l != NO_LEVEL)
        .max()
        .unwrap_or(0)
}

/// Every fine cell's level: log2 of the side, in fine cells, of the largest aligned
/// block that its owner owns whole, up to the owner's spacing (`ratios`, a power of
/// two a region); [`NO_LEVEL`] where no region is. Returns the owners too.
pub fn cell_levels(lat: &Lattice, owner: Vec<u16>, ratios: &[u32]) -> (Vec<u16>, Vec<u8>) {
    let d = lat.n.len();
    let top = ratios.iter().copied().max().unwrap_or(1).trailing_zeros() as usize;
    let mut full = full_blocks(lat, owner, top);
    let mut ijk = vec![0i64; d];
    let level: Vec<u8> = (0..lat.len())
        .map(|lin| {
            let o = full[0][lin];
            if o == NONE {
                return NO_LEVEL;
            }
            lat.ijk(lin, &mut ijk);
            let own = ratios[o as usize].trailing_zeros() as usize;
            (1..=own)
                .rev()
                .find(|&l| full[l][block_index(lat, &ijk, l)] == o)
                .unwrap_or(0) as u8
        })
        .collect();
    (full.swap_remove(0), level)
}

/// The index of the level-`l` block holding the cell at `ijk`.
fn block_index(lat: &Lattice, ijk: &[i64], l: usize) -> usize {
    let mut idx = 0;
    let mut stride = 1;
    for a in 0..ijk.len() {
        idx += (((ijk[a] - lat.lo[a]) as usize) >> l) * stride;
        stride *= lat.n[a] >> l;
    }
    idx
}

/// Counts of the cells whose level is at most `t`, summed over boxes: a summed-area
/// table with one more entry on each axis.
struct BoxCounts {
    n: Vec<usize>,
    sum: Vec<u32>,
}

impl BoxCounts {
    fn new(lat: &Lattice, level: &[u8], t: u8) -> Self {
        let d = lat.n.len();
        let n: Vec<usize> = lat.n.iter().map(|x| x + 1).collect();
        let mut sum = vec![0u32; n.iter().product()];
        let mut strides = vec![1usize; d];
        for a in 1..d {
            strides[a] = strides[a - 1] * n[a - 1];
        }
        let mut k = vec![0usize; d];
        for (lin, &l) in level.iter().enumerate() {
            let mut r = lin;
            let mut idx = 0;
            for a in 0..d {
                k[a] = r % lat.n[a];
                r /= lat.n[a];
                idx += (k[a] + 1) * strides[a];
            }
            sum[idx] = u32::from(l <= t && l != NO_LEVEL);
        }
        // a running sum along each axis in turn
        for a in 0..d {
            for idx in 0..sum.len() {
                if (idx / strides[a]) % n[a] > 0 {
                    sum[idx] += sum[idx - strides[a]];
                }
            }
        }
        BoxCounts { n, sum }
    }

    /// The count over the cells `lo[a] <= k[a] < hi[a]`.
    fn count(&self, lo: &[usize], hi: &[usize]) -> u32 {
        let d = lo.len();
        let mut total: i64 = 0;
        for corner in 0..(1usize << d) {
            let mut idx = 0;
            let mut stride = 1;
            let mut sign = 1i64;
            for a in 0..d {
                let k = if (corner >> a) & 1 == 1 {
                    hi[a]
                } else {
                    sign = -sign;
                    lo[a]
                };
                idx += k * stride;
                stride *= self.n[a];
            }
            total += sign * i64::from(self.sum[idx]);
        }
        total as u32
    }
}

/// The 2:1 balance of adaptive meshes: a block of level l (2^l fine cells a side) is
/// split into blocks of level l − 1 while a cell of level l − 2 or less lies within
/// `margin` blocks of level l − 1 of it. A jump from r0 to 4 r0 then goes through a
/// layer of 2 r0: across a direct 1:4 jump the symmetric pair weight of eq. (14) has
/// a first moment that does not vanish, and the first coarse column takes heat that
/// is not in the field (docs/notes.md, 2026-12-21, evening). Blocks are judged on the levels
/// of the previous sweep, so the result does not depend on the order of the cells.
pub fn balance(lat: &Lattice, level: &mut [u8], margin: usize) {
    let d = lat.n.len();
    let top = top_level(level);
    let mut ijk = vec![0i64; d];
    let (mut lo, mut hi) = (vec![0usize; d], vec![0usize; d]);
    loop {
        let old = level.to_vec();
        let mut changed = false;
        for l in 2..=top {
            let counts = BoxCounts::new(lat, &old, l - 2);
            let s = 1usize << l;
            let cells = block_offsets(lat, s);
            let m = margin << (l - 1);
            for lin in 0..old.len() {
                if old[lin] != l {
                    continue;
                }
                lat.ijk(lin, &mut ijk);
                if ijk.iter().any(|&x| x.rem_euclid(s as i64) != 0) {
                    continue;
                }
                for a in 0..d {
                    let k = (ijk[a] - lat.lo[a]) as usize;
                    lo[a] = k.saturating_sub(m);
                    hi[a] = (k + s + m).min(lat.n[a]);
                }
                if counts.count(&lo, &hi) == 0 {
                    continue;
                }
                changed = true;
                // every cell of the block goes one level down
                for &c in &cells {
                    level[lin + c] = l - 1;
                }
            }
        }
        if !changed {
            break;
        }
    }
}

/// Caps at level 0 (the case's r0) every cell within `reach(cell)` fine cells of a
/// `contact` cell: the mold's wall layer next to what moves (metal, air, and the
/// cavity a pour fills) keeps the spacing of the metal, so that no particle that
/// moves has a coarse neighbour. Blocks the cap cuts are split.
pub fn cap_near(lat: &Lattice, level: &mut [u8], contact: &[bool], reach: impl Fn(usize) -> usize) {
    let d = lat.n.len();
    let marks: Vec<u8> = contact
        .iter()
        .map(|&c| if c { 0 } else { NO_LEVEL })
        .collect();
    let counts = BoxCounts::new(lat, &marks, 0);
    let mut ijk = vec![0i64; d];
    let (mut lo, mut hi) = (vec![0usize; d], vec![0usize; d]);
    for lin in 0..level.len() {
        if level[lin] == 0 || level[lin] == NO_LEVEL {
            continue;
        }
        lat.ijk(lin, &mut ijk);
        let reach = reach(lin);
        for a in 0..d {
            let k = (ijk[a] - lat.lo[a]) as usize;
            lo[a] = k.saturating_sub(reach);
            hi[a] = (k + 1 + reach).min(lat.n[a]);
        }
        if counts.count(&lo, &hi) > 0 {
            level[lin] = 0;
        }
    }
    split_cut_blocks(lat, level);
}

/// Splits every block some of whose cells were lowered: from the largest blocks
/// down, a block of level l whose cells are not all of level l leaves its cells of
/// level l at l − 1.
fn split_cut_blocks(lat: &Lattice, level: &mut [u8]) {
    let d = lat.n.len();
    let top = top_level(level);
    let strides = lat.strides();
    for l in (1..=top).rev() {
        let s = 1usize << l;
        let nb: Vec<usize> = lat.n.iter().map(|x| x / s).collect();
        let blocks: usize = nb.iter().product();
        let cells = block_offsets(lat, s);
        for b in 0..blocks {
            let (mut r, mut origin) = (b, 0);
            for a in 0..d {
                origin += (r % nb[a]) * s * strides[a];
                r /= nb[a];
            }
            let at_l = cells.iter().filter(|&&c| level[origin + c] == l).count();
            if at_l > 0 && at_l < cells.len() {
                for &c in &cells {
                    if level[origin + c] == l {
                        level[origin + c] = l - 1;
                    }
                }
            }
        }
    }
}
