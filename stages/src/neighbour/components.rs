//! Connected components of a graph given by a neighbour function: a flood from each
//! member not yet labelled, in index order, so that a component's label is the rank
//! of its smallest member among the components' and the labels depend neither on the
//! order in which the edges are walked nor on the thread count. One routine for the
//! sealed pockets of the pressure equation, the voids of the shrinkage report and the
//! liquid groups of its feeding analysis.

/// Labels 0.. of the components of the members of a graph of `n` nodes (`member(i)`),
/// whose edges `edges(i, f)` gives by calling `f(j)` for each neighbour j of i (edges
/// to non-members are ignored); `u32::MAX` for a node that is not a member. Returns
/// the labels and, for each component, its smallest member.
pub fn components(
    n: usize,
    member: impl Fn(usize) -> bool,
    mut edges: impl FnMut(usize, &mut dyn FnMut(usize)),
) -> (Vec<u32>, Vec<usize>) {
    let mut label = vec![u32::MAX; n];
    let mut first = Vec::new();
    let mut stack = Vec::new();
    for start in 0..n {
        if label[start] != u32::MAX || !member(start) {
            continue;
        }
        let c = first.len() as u32;
        first.push(start);
        label[start] = c;
        stack.push(start);
        while let Some(i) = stack.pop() {
            edges(i, &mut |j| {
                if label[j] == u32::MAX && member(j) {
                    label[j] = c;
                    stack.push(j);
                }
            });
        }
    }
    (label, first)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path 0–3–5, a pair 1–4, a triangle 2–6–7 and a non-member 8 linked to 2.
    #[test]
    fn components_are_labelled_by_their_smallest_member() {
        let edges: [&[usize]; 9] = [
            &[3],
            &[4],
            &[6, 8],
            &[0, 5],
            &[1],
            &[3],
            &[7, 2],
            &[6],
            &[2],
        ];
        let (label, first) = components(9, |i| i != 8, |i, f| edges[i].iter().for_each(|&j| f(j)));
        assert_eq!(label, vec![0, 1, 2, 0, 1, 0, 2, 2, u32::MAX]);
        assert_eq!(first, vec![0, 1, 2]);
    }
}
