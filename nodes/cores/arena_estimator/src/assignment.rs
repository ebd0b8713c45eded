//! Optimal assignment for global-nearest-neighbour data association (issue 20, item 2's
//! association step): given the cost of pairing each track with each detection, the
//! pairing of least total cost, with pairs at or beyond a gate left unassigned (a track not
//! seen this frame, a detection that starts a track or is a false positive).
//!
//! The Hungarian method in its shortest-augmenting-path form with row and column
//! potentials, O(n^3) for n = max(tracks, detections): the matrix is padded square, and a
//! gated pair costs as much as leaving both unassigned, so the optimum never prefers it.

/// Why a cost matrix is refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AssignmentError {
    #[error("cost matrix row {row} has {len} entries, row 0 has {first}")]
    Ragged { row: usize, len: usize, first: usize },
    #[error("cost [{row}][{col}] is {value}: costs must be finite or +inf (gated)")]
    BadCost { row: usize, col: usize, value: f64 },
    #[error("the gate must be a positive finite number, got {0}")]
    BadGate(f64),
}

/// The least-cost assignment of rows (tracks) to columns (detections): `out[r]` is the
/// column of row `r`, or `None` where the row is left unassigned. A pair whose cost is at or
/// above `gate` (or +inf) is never made; leaving a row and a column unassigned costs
/// `gate / 2` each, so two pairs under the gate are preferred to leaving them.
pub fn assign(cost: &[Vec<f64>], gate: f64) -> Result<Vec<Option<usize>>, AssignmentError> {
    if !(gate.is_finite() && gate > 0.0) {
        return Err(AssignmentError::BadGate(gate));
    }
    let rows = cost.len();
    let cols = cost.first().map_or(0, Vec::len);
    for (r, row) in cost.iter().enumerate() {
        if row.len() != cols {
            return Err(AssignmentError::Ragged { row: r, len: row.len(), first: cols });
        }
        for (c, &v) in row.iter().enumerate() {
            if v.is_nan() || v == f64::NEG_INFINITY {
                return Err(AssignmentError::BadCost { row: r, col: c, value: v });
            }
        }
    }
    if rows == 0 || cols == 0 {
        return Ok(vec![None; rows]);
    }
    // Square of size rows + cols: real rows against real columns at their cost (capped at
    // the gate), each real row against its own "unassigned" column at gate / 2, each real
    // column against its own "unassigned" row at gate / 2, and dummies against dummies at 0.
    let n = rows + cols;
    let big = gate; // a gated pair: no better than both unassigned (gate / 2 + gate / 2)
    let c = |i: usize, j: usize| -> f64 {
        match (i < rows, j < cols) {
            (true, true) => cost[i][j].min(big),
            (true, false) => if j - cols == i { gate / 2.0 } else { f64::INFINITY },
            (false, true) => if i - rows == j { gate / 2.0 } else { f64::INFINITY },
            (false, false) => 0.0,
        }
    };
    // Potentials u (rows), v (columns); p[j]: the row matched to column j (1-based, 0 none).
    let inf = f64::INFINITY;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; n + 1];
    let mut p = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![inf; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0usize;
            for j in 1..=n {
                if !used[j] {
                    let cur = c(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            debug_assert!(delta.is_finite(), "every row has a finite way out (its dummy)");
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; rows];
    for j in 1..=n {
        let i = p[j];
        if i >= 1 && i - 1 < rows && j - 1 < cols && cost[i - 1][j - 1] < gate {
            out[i - 1] = Some(j - 1);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The least total cost by trying every assignment (rows to distinct columns or to
    /// none), with the same pricing: gate / 2 per unassigned row and column.
    fn brute(cost: &[Vec<f64>], gate: f64) -> f64 {
        fn go(r: usize, cost: &[Vec<f64>], gate: f64, used: &mut Vec<bool>, acc: f64, best: &mut f64) {
            if r == cost.len() {
                let free = used.iter().filter(|u| !**u).count() as f64;
                *best = best.min(acc + free * gate / 2.0);
                return;
            }
            go(r + 1, cost, gate, used, acc + gate / 2.0, best);
            for c in 0..used.len() {
                if !used[c] && cost[r][c] < gate {
                    used[c] = true;
                    go(r + 1, cost, gate, used, acc + cost[r][c], best);
                    used[c] = false;
                }
            }
        }
        let cols = cost.first().map_or(0, Vec::len);
        let mut best = f64::INFINITY;
        go(0, cost, gate, &mut vec![false; cols], 0.0, &mut best);
        best
    }

    fn total(cost: &[Vec<f64>], gate: f64, a: &[Option<usize>]) -> f64 {
        let cols = cost.first().map_or(0, Vec::len);
        let assigned: f64 = a.iter().enumerate().filter_map(|(r, c)| c.map(|c| cost[r][c])).sum();
        let rows_free = a.iter().filter(|c| c.is_none()).count();
        let cols_free = cols - a.iter().flatten().count();
        assigned + (rows_free + cols_free) as f64 * gate / 2.0
    }

    #[test]
    fn matches_exhaustive_search_on_random_matrices() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        for _ in 0..400 {
            let (rows, cols) = (rng.gen_range(0..6), rng.gen_range(0..6));
            let gate = rng.gen_range(0.5..3.0);
            let cost: Vec<Vec<f64>> = (0..rows).map(|_| (0..cols).map(|_| if rng.gen::<f64>() < 0.1 { f64::INFINITY } else { rng.gen_range(0.0..4.0) }).collect()).collect();
            let a = assign(&cost, gate).unwrap();
            assert_eq!(a.len(), rows);
            let mut seen = std::collections::HashSet::new();
            for c in a.iter().flatten() {
                assert!(seen.insert(*c), "column {c} used twice: {a:?}");
            }
            for (r, c) in a.iter().enumerate() {
                if let Some(c) = c {
                    assert!(cost[r][*c] < gate, "a gated pair was made");
                }
            }
            let (got, best) = (total(&cost, gate, &a), brute(&cost, gate));
            assert!((got - best).abs() < 1e-9, "{cost:?} gate {gate}: {a:?} costs {got}, the best {best}");
        }
    }

    #[test]
    fn the_nearest_pairs_win_and_far_ones_stay_apart() {
        // Two tracks, three detections: the third is a newcomer (beyond the gate for both).
        let cost = vec![vec![0.2, 1.5, 9.0], vec![1.4, 0.1, 9.0]];
        assert_eq!(assign(&cost, 2.0).unwrap(), vec![Some(0), Some(1)]);
        // Crossing: greedy would give row 0 column 0 (0.5) and leave row 1 with 1.9; the
        // optimum is 0.6 + 0.6.
        let cost = vec![vec![0.5, 0.6], vec![0.6, 1.9]];
        assert_eq!(assign(&cost, 3.0).unwrap(), vec![Some(1), Some(0)]);
        // Nothing within the gate.
        assert_eq!(assign(&[vec![5.0, 6.0]], 1.0).unwrap(), vec![None]);
        assert_eq!(assign(&[], 1.0).unwrap(), Vec::<Option<usize>>::new());
        assert_eq!(assign(&[vec![], vec![]], 1.0).unwrap(), vec![None, None]);
    }

    #[test]
    fn bad_matrices_are_named() {
        assert_eq!(assign(&[vec![1.0, 2.0], vec![1.0]], 1.0).unwrap_err(), AssignmentError::Ragged { row: 1, len: 1, first: 2 });
        assert!(matches!(assign(&[vec![f64::NAN]], 1.0).unwrap_err(), AssignmentError::BadCost { row: 0, col: 0, .. }));
        assert_eq!(assign(&[vec![1.0]], 0.0).unwrap_err(), AssignmentError::BadGate(0.0));
    }
}
