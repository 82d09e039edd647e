use super::*;

/// A square lattice of nx × ny sites of spacing h.
fn lattice(nx: usize, ny: usize, h: f64) -> Vec<f64> {
    let mut p = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            p.extend_from_slice(&[(i as f64 + 0.5) * h, (j as f64 + 0.5) * h]);
        }
    }
    p
}

/// A 20 × 10 lattice of spacing 1 in two slabs cut at x = 10, and its halo within
/// 2.1 spacings.
fn two_slabs() -> (Vec<f64>, Partition, Halo) {
    let p = lattice(20, 10, 1.0);
    let part = Partition::new(&p, 2, 2, Method::Slabs, None);
    let h = HaloSearch::new(&p, 2, &[1.0; 200], 1.0, 2.1).halo(&part);
    (p, part, h)
}

#[test]
fn bisection_splits_a_lattice_into_equal_boxes_that_own_their_rows() {
    let p = lattice(40, 20, 1.0);
    for ranks in [2, 3, 4, 5, 8] {
        let part = Partition::new(&p, 2, ranks, Method::Bisection, None);
        // every row lies in its own rank's box and in no other
        for i in 0..800 {
            let x = &p[2 * i..2 * i + 2];
            let inside: Vec<usize> = (0..ranks)
                .filter(|&r| part.regions[r].contains(x))
                .collect();
            assert_eq!(
                inside,
                vec![part.rank[i] as usize],
                "row {i}, {ranks} ranks"
            );
        }
        // cuts fall between lattice planes: at most half a plane (20 rows) off the
        // even share, at every level of the bisection
        let share = 800.0 / ranks as f64;
        for c in part.counts() {
            assert!(
                (c as f64 - share).abs() <= 20.0 * 3.0,
                "{ranks} ranks: {c} against {share}"
            );
        }
        assert!(
            part.imbalance() < 0.15,
            "{ranks} ranks: {}",
            part.imbalance()
        );
    }
    // 2 ranks: the long side (x) is cut at its middle
    let two = Partition::new(&p, 2, 2, Method::Bisection, None);
    assert_eq!(two.counts(), vec![400, 400]);
    assert_eq!(two.regions[0].hi[0], 20.0);
}

#[test]
fn the_split_does_not_depend_on_the_row_order() {
    let p = lattice(30, 17, 0.5);
    let n = p.len() / 2;
    let a = Partition::new(&p, 2, 6, Method::Bisection, None);
    // the same particles, rows reversed
    let mut q = Vec::with_capacity(p.len());
    for i in (0..n).rev() {
        q.extend_from_slice(&p[2 * i..2 * i + 2]);
    }
    let b = Partition::new(&q, 2, 6, Method::Bisection, None);
    assert_eq!(a.regions, b.regions);
    for i in 0..n {
        assert_eq!(a.rank[i], b.rank[n - 1 - i]);
    }
}

#[test]
fn slabs_cut_the_long_side_only() {
    let p = lattice(40, 10, 1.0);
    let part = Partition::new(&p, 2, 4, Method::Slabs, None);
    assert_eq!(part.counts(), vec![100; 4]);
    for (r, b) in part.regions.iter().enumerate() {
        assert!(b.lo[1].is_infinite() && b.hi[1].is_infinite());
        assert_eq!(
            b.hi[0],
            if r == 3 {
                f64::INFINITY
            } else {
                10.0 * (r + 1) as f64
            }
        );
    }
}

#[test]
fn a_halo_holds_the_rows_of_the_other_rank_within_the_reach() {
    // two slabs of a 20 × 10 lattice cut at x = 10: with a reach of 2.1 spacings a
    // rank receives the other's two columns next to the cut (x = 10.5, 11.5 for the
    // left one), 20 rows, in one message
    let (p, part, h) = two_slabs();
    assert_eq!(h.sizes(), vec![20, 20]);
    assert_eq!(h.messages(), 2);
    assert_eq!(h.from[0], vec![(1, 20)]);
    // a reach of 3.1: three columns
    let r0 = vec![1.0; 200];
    assert_eq!(
        HaloSearch::new(&p, 2, &r0, 1.0, 3.1).halo(&part).sizes(),
        vec![30, 30]
    );
}

#[test]
fn a_coarse_particle_reaches_across_the_cut_by_its_own_radius() {
    // a row of ten particles of r0 = 1 at x = 0.5 .. 9.5 and one of r0 = 2 at 13.5;
    // a pair reaches c max(r0_i, r0_j) = 4.2 for c = 2.1
    let mut p = lattice(10, 1, 1.0);
    p.extend_from_slice(&[13.5, 0.5]);
    let mut r0 = vec![1.0; 10];
    r0.push(2.0);
    // the coarse particle alone on the right of a cut at 11: the fine row at 9.5 is
    // 4.0 from it, within its reach though 1.5 beyond the fine one's (2.1); the one
    // at 8.5 (5.0) is not
    let cut_at_11 = Partition {
        method: Method::Slabs,
        rank: (0..11).map(|i| u32::from(i == 10)).collect(),
        regions: vec![
            Region {
                lo: vec![f64::NEG_INFINITY; 2],
                hi: vec![11.0, f64::INFINITY],
            },
            Region {
                lo: vec![11.0, f64::NEG_INFINITY],
                hi: vec![f64::INFINITY; 2],
            },
        ],
    };
    let h = HaloSearch::new(&p, 2, &r0, 1.0, 2.1).halo(&cut_at_11);
    assert_eq!(h.sizes(), vec![1, 1]);
    // the same particles in two equal slabs (cut at 5): the fine rows within 2.1 of
    // the cut on either side; the coarse one, 9.0 from the left rank's nearest row,
    // is in no halo
    let part = Partition::new(&p, 2, 2, Method::Slabs, None);
    assert_eq!(part.counts(), vec![5, 6]);
    assert_eq!(
        HaloSearch::new(&p, 2, &r0, 1.0, 2.1).halo(&part).sizes(),
        vec![2, 2]
    );
}

#[test]
fn the_traffic_counts_bytes_and_messages_of_each_exchange() {
    use mpscast_pipeline::stage::{HaloExchange, Times};
    let (_, part, h) = two_slabs();
    let x = HaloExchange::of_values("search direction", 1, 2, Times::Total(30.0));
    use traffic::Rate;
    let rates = [
        Rate::new("flow_step", &x, 0, 3.0),
        Rate::new("flow_step", &x, 16, 1.0),
    ];
    // the liquid: the left slab's first 30 rows and 10 of the right's
    let liquid: Vec<bool> = (0..200).map(|i| i % 20 < 3 || i % 20 == 15).collect();
    let t = traffic::traffic(&part, &h, &rates, &liquid, &[1.0; 200], 1.5, 100);
    assert_eq!(t.liquid_imbalance, 0.5);
    assert_eq!(t.exchanges, 4.0);
    // 40 halo rows × (3 × 8 + 1 × 24) bytes
    assert_eq!(t.bytes, 40.0 * 48.0);
    assert_eq!(t.bytes_max, 20.0 * 48.0);
    assert_eq!(t.messages, 8.0);
    assert_eq!(t.messages_max, 4.0);
    assert_eq!(t.reductions, 8.0);
    assert_eq!(t.halo_fraction, 0.2);
    assert_eq!(t.migrant_bytes, 150.0);
}

#[test]
fn leavers_are_the_rows_moved_out_of_their_box() {
    let (mut p, part, _) = two_slabs();
    assert!(part.leavers(&p, 2).is_empty());
    // row 9 (x = 9.5) moves across the cut at 10; row 0 moves within its box
    p[2 * 9] = 10.2;
    p[0] = 0.1;
    assert_eq!(part.leavers(&p, 2), vec![9]);
    // the drift: row 9 now on the right, 99 rows against 101
    let (count, work) = part.drift(&p, 2, &[1.0; 200]);
    assert!(
        (count - 0.01).abs() < 1e-12 && (work - 0.01).abs() < 1e-12,
        "{count} {work}"
    );
}

#[test]
fn a_weighted_split_balances_the_weight() {
    // rows left of x = 10 weigh 3: the two halves of the weight meet at x = 10, not
    // at the middle of the count (x = 20)
    let p = lattice(40, 20, 1.0);
    let w: Vec<f64> = (0..800)
        .map(|i| if i % 40 < 10 { 3.0 } else { 1.0 })
        .collect();
    for m in [Method::Bisection, Method::Slabs] {
        let part = Partition::new(&p, 2, 2, m, Some(&w));
        assert_eq!(part.regions[0].hi[0], 10.0, "{m:?}");
        assert_eq!(part.counts(), vec![200, 600]);
        assert_eq!(imbalance(&part.sums_of(|i| w[i])), 0.0);
    }
}
