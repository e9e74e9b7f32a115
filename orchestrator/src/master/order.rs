//! The order in which units step one after another.

use super::Connection;

/// Topological order of the unit graph (edge a → b when b reads an output of a), by Kahn's
/// algorithm; a cycle is broken at the remaining unit with the fewest inputs from the other
/// remaining units (ties: the earlier one), and each broken edge (a, b) is returned: b steps
/// before a and sees a's previous outputs.
pub fn topological_order(n: usize, conns: &[Connection]) -> (Vec<usize>, Vec<(usize, usize)>) {
    let mut edges = vec![vec![false; n]; n];
    for c in conns {
        if c.from.0 != c.to.0 {
            edges[c.from.0][c.to.0] = true;
        }
    }
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut broken = Vec::new();
    while order.len() < n {
        let indeg = |b: usize, done: &[bool]| (0..n).filter(|&a| !done[a] && edges[a][b]).count();
        let next = (0..n).find(|&b| !done[b] && indeg(b, &done) == 0);
        let b = match next {
            Some(b) => b,
            None => {
                let b = (0..n)
                    .filter(|&b| !done[b])
                    .min_by_key(|&b| (indeg(b, &done), b))
                    .unwrap_or(0);
                for a in 0..n {
                    if !done[a] && edges[a][b] {
                        broken.push((a, b));
                    }
                }
                b
            }
        };
        done[b] = true;
        order.push(b);
    }
    (order, broken)
}
