//! A small dense linear program: minimise `c·x` subject to rows `a·x ≤ b` and bounds
//! `l ≤ x ≤ u`, started from a feasible point, by a bounded-variable primal simplex with a
//! hard cap on its pivots (trackride; docs/MODEL.md §7).
//!
//! Why hand-written: the travel polish solves one of these at every step, on a worker, and
//! every call of the core must end within a known time. The maintained pure-Rust simplex
//! used before (`microlp`) loops until it is optimal, with no cap on its iterations and no
//! rule against cycling, so a degenerate program could spin without end. The programs here
//! are small (at most 24 steps, one bound `z`, 24 slacks and a few dozen rows), so a dense
//! tableau is simpler and fast enough, and these are the bits that decide the polish's steps.
//!
//! Why it ends:
//! - Dantzig's rule (the steepest reduced cost) picks the entering variable. A pivot that
//!   moves the point lowers the objective strictly, so no basis comes back after one.
//! - After [`DEGENERATE_RUN`] pivots in a row that do not move the point, Bland's rule takes
//!   over for the rest of the solve (the lowest index enters; among tied rows the lowest
//!   index leaves), and Bland's rule cannot cycle.
//! - Whatever rounding does to those arguments, the solve stops after
//!   [`LinearProgram::pivot_cap`] pivots and reports [`LpFailure::PivotCap`].
//!
//! A nonbasic variable may start strictly inside its bounds (the polish starts every step at
//! zero, inside the trust region); it then enters in either direction, and leaves the basis
//! only at a bound, so such starts are used up after finitely many pivots.
//!
//! Plain `f64` arithmetic in a fixed order, so a program gives the same bits natively and in
//! wasm.

/// Pivots in a row that do not move the point before Bland's rule takes over.
const DEGENERATE_RUN: usize = 50;

/// A pivot element must be at least this large (rows are scaled to a largest coefficient
/// of 1 first).
const PIVOT_TOLERANCE: f64 = 1e-9;

/// A reduced cost this small (times the largest cost) counts as zero.
const COST_TOLERANCE: f64 = 1e-12;

/// A start may break a row by this much (times the row's scale) and still count as on it.
const START_TOLERANCE: f64 = 1e-9;

/// Why a program has no solution from this solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LpFailure {
    /// The start is outside a bound or breaks a row, or a coefficient is not finite.
    BadStart,
    /// The objective falls without bound along an edge.
    Unbounded,
    /// The solve reached its pivot cap before it was optimal.
    PivotCap,
}

/// An optimal point and its objective `c·x`.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    pub x: Vec<f64>,
    pub objective: f64,
    /// Pivots and bound flips the solve took.
    pub pivots: usize,
}

/// The program, built variable by variable and row by row.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinearProgram {
    cost: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Each row `a·x ≤ b` as its sparse terms and `b`.
    rows: Vec<(Vec<(usize, f64)>, f64)>,
}

impl LinearProgram {
    pub fn new() -> LinearProgram {
        LinearProgram::default()
    }

    /// Adds a variable with cost `cost` and bounds `lower ≤ x ≤ upper` (either may be
    /// infinite); returns its index.
    pub fn add_variable(&mut self, cost: f64, lower: f64, upper: f64) -> usize {
        self.cost.push(cost);
        self.lower.push(lower);
        self.upper.push(upper);
        self.cost.len() - 1
    }

    /// Sets variable `j`'s cost.
    pub fn set_cost(&mut self, j: usize, cost: f64) {
        self.cost[j] = cost;
    }

    /// Adds the row `Σ a_j x_j ≤ rhs` from its terms `(j, a_j)`.
    pub fn add_row(&mut self, terms: Vec<(usize, f64)>, rhs: f64) {
        self.rows.push((terms, rhs));
    }

    /// The most pivots a solve takes: 20 for each row and column of its tableau (at most a
    /// few thousand here, each `O(rows × columns)`).
    pub fn pivot_cap(&self) -> usize {
        20 * (2 * self.rows.len() + self.cost.len())
    }

    /// The optimum, from `start`, which must be inside every bound and on the right side of
    /// every row, within [`LinearProgram::pivot_cap`] pivots.
    pub fn minimise_from(&self, start: &[f64]) -> Result<Solution, LpFailure> {
        self.minimise_within(start, self.pivot_cap())
    }

    /// [`LinearProgram::minimise_from`] with a cap of `cap` pivots.
    pub fn minimise_within(&self, start: &[f64], cap: usize) -> Result<Solution, LpFailure> {
        Tableau::new(self, start)?.solve(cap)
    }
}

/// The working state: `T = B⁻¹ [A I]` over the structural variables and one slack per row,
/// the reduced costs, the basis and every variable's value.
struct Tableau {
    rows: usize,
    /// Structural variables, then one slack per row (`a·x + r = b`, `r ≥ 0`).
    columns: usize,
    structural: usize,
    entries: Vec<f64>,
    reduced: Vec<f64>,
    basis: Vec<usize>,
    value: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    cost: Vec<f64>,
}

impl Tableau {
    fn new(lp: &LinearProgram, start: &[f64]) -> Result<Tableau, LpFailure> {
        let structural = lp.cost.len();
        let rows = lp.rows.len();
        let columns = structural + rows;
        let inside = start.len() == structural
            && (0..structural).all(|j| {
                start[j].is_finite()
                    && lp.cost[j].is_finite()
                    && !lp.lower[j].is_nan()
                    && !lp.upper[j].is_nan()
                    && lp.lower[j] <= start[j]
                    && start[j] <= lp.upper[j]
            });
        if !inside {
            return Err(LpFailure::BadStart);
        }
        let mut entries = vec![0.0; rows * columns];
        let mut value = start.to_vec();
        value.resize(columns, 0.0);
        for (i, (terms, rhs)) in lp.rows.iter().enumerate() {
            if !rhs.is_finite()
                || terms
                    .iter()
                    .any(|&(j, a)| j >= structural || !a.is_finite())
            {
                return Err(LpFailure::BadStart);
            }
            // Scaling a row by its largest coefficient changes no solution, and lets one
            // pivot tolerance serve rows in metres and rows in merit alike.
            let scale = terms
                .iter()
                .fold(0.0f64, |m, &(_, a)| m.max(a.abs()))
                .max(f64::MIN_POSITIVE);
            let row = &mut entries[i * columns..(i + 1) * columns];
            let mut at_start = 0.0;
            for &(j, a) in terms {
                row[j] += a / scale;
                at_start += a / scale * start[j];
            }
            row[structural + i] = 1.0;
            let residual = rhs / scale - at_start;
            if residual < -START_TOLERANCE * (1.0 + (rhs / scale).abs()) {
                return Err(LpFailure::BadStart);
            }
            value[structural + i] = residual.max(0.0);
        }
        let mut reduced = lp.cost.clone();
        reduced.resize(columns, 0.0);
        let mut lower = lp.lower.clone();
        lower.resize(columns, 0.0);
        let mut upper = lp.upper.clone();
        upper.resize(columns, f64::INFINITY);
        Ok(Tableau {
            rows,
            columns,
            structural,
            entries,
            reduced: reduced.clone(),
            basis: (structural..columns).collect(),
            value,
            lower,
            upper,
            cost: reduced,
        })
    }

    fn solve(mut self, cap: usize) -> Result<Solution, LpFailure> {
        let cost_scale = self.cost.iter().fold(1.0f64, |m, c| m.max(c.abs()));
        let tolerance = COST_TOLERANCE * cost_scale;
        let mut in_basis = vec![false; self.columns];
        for &b in &self.basis {
            in_basis[b] = true;
        }
        let mut degenerate_run = 0;
        let mut bland = false;
        for pivots in 0..=cap {
            // The entering variable and its direction (+1 up, −1 down).
            let mut entering: Option<(usize, f64)> = None;
            let mut steepest = 0.0;
            for j in 0..self.columns {
                if in_basis[j] {
                    continue;
                }
                let d = self.reduced[j];
                let direction = if d < -tolerance && self.value[j] < self.upper[j] {
                    1.0
                } else if d > tolerance && self.value[j] > self.lower[j] {
                    -1.0
                } else {
                    continue;
                };
                if bland {
                    entering = Some((j, direction));
                    break;
                }
                if d.abs() > steepest {
                    steepest = d.abs();
                    entering = Some((j, direction));
                }
            }
            let Some((j, direction)) = entering else {
                return Ok(self.solution(pivots));
            };
            if pivots == cap {
                break;
            }
            // The ratio test: how far the entering variable may move before it or a basic
            // variable reaches a bound.
            let own = if direction > 0.0 {
                self.upper[j] - self.value[j]
            } else {
                self.value[j] - self.lower[j]
            };
            let mut step = own;
            let mut leaving: Option<usize> = None;
            for i in 0..self.rows {
                let alpha = direction * self.entries[i * self.columns + j];
                let b = self.basis[i];
                let room = if alpha > PIVOT_TOLERANCE {
                    (self.value[b] - self.lower[b]) / alpha
                } else if alpha < -PIVOT_TOLERANCE {
                    (self.upper[b] - self.value[b]) / -alpha
                } else {
                    continue;
                };
                let room = room.max(0.0);
                let replaces = match leaving {
                    _ if room < step => true,
                    Some(l) if room == step => {
                        let held = direction * self.entries[l * self.columns + j];
                        if bland {
                            b < self.basis[l]
                        } else {
                            alpha.abs() > held.abs()
                        }
                    }
                    _ => false,
                };
                if replaces {
                    step = room;
                    leaving = Some(i);
                }
            }
            if !step.is_finite() {
                return Err(LpFailure::Unbounded);
            }
            // Move: the entering variable by `direction · step`, every basic variable along.
            self.value[j] += direction * step;
            for i in 0..self.rows {
                let b = self.basis[i];
                self.value[b] -= direction * step * self.entries[i * self.columns + j];
            }
            if step > 0.0 {
                degenerate_run = 0;
            } else {
                degenerate_run += 1;
                bland |= degenerate_run >= DEGENERATE_RUN;
            }
            let Some(r) = leaving else {
                // A bound flip: the entering variable reached its own bound first.
                self.value[j] = if direction > 0.0 {
                    self.upper[j]
                } else {
                    self.lower[j]
                };
                continue;
            };
            let out = self.basis[r];
            let alpha = direction * self.entries[r * self.columns + j];
            self.value[out] = if alpha > 0.0 {
                self.lower[out]
            } else {
                self.upper[out]
            };
            self.pivot(r, j);
            in_basis[out] = false;
            in_basis[j] = true;
            self.basis[r] = j;
        }
        Err(LpFailure::PivotCap)
    }

    /// Makes column `j` the unit column of row `r`.
    fn pivot(&mut self, r: usize, j: usize) {
        let columns = self.columns;
        let element = self.entries[r * columns + j];
        for k in 0..columns {
            self.entries[r * columns + k] /= element;
        }
        self.entries[r * columns + j] = 1.0;
        let (before, rest) = self.entries.split_at_mut(r * columns);
        let (pivot_row, after) = rest.split_at_mut(columns);
        for row in before
            .chunks_exact_mut(columns)
            .chain(after.chunks_exact_mut(columns))
        {
            let f = row[j];
            if f != 0.0 {
                for k in 0..columns {
                    row[k] -= f * pivot_row[k];
                }
                row[j] = 0.0;
            }
        }
        let f = self.reduced[j];
        if f != 0.0 {
            for k in 0..columns {
                self.reduced[k] -= f * pivot_row[k];
            }
            self.reduced[j] = 0.0;
        }
    }

    fn solution(&self, pivots: usize) -> Solution {
        let x: Vec<f64> = (0..self.structural)
            .map(|j| self.value[j].clamp(self.lower[j], self.upper[j]))
            .collect();
        let objective = x.iter().zip(&self.cost).map(|(x, c)| x * c).sum();
        Solution {
            x,
            objective,
            pivots,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Beale's program, which cycles under Dantzig's rule with the textbook ratio test; its
    /// optimum is −5/4 at x = (1, 0, 1, 0).
    #[test]
    fn beales_cycling_program_ends_at_its_optimum() {
        let mut lp = LinearProgram::new();
        let x: Vec<usize> = [-0.75, 20.0, -0.5, 6.0]
            .iter()
            .map(|&c| lp.add_variable(c, 0.0, f64::INFINITY))
            .collect();
        lp.add_row(
            vec![(x[0], 0.25), (x[1], -8.0), (x[2], -1.0), (x[3], 9.0)],
            0.0,
        );
        lp.add_row(
            vec![(x[0], 0.5), (x[1], -12.0), (x[2], -0.5), (x[3], 3.0)],
            0.0,
        );
        lp.add_row(vec![(x[2], 1.0)], 1.0);
        let s = lp.minimise_from(&[0.0; 4]).unwrap();
        assert!((s.objective + 1.25).abs() < 1e-12, "{s:?}");
        for (got, want) in s.x.iter().zip([1.0, 0.0, 1.0, 0.0]) {
            assert!((got - want).abs() < 1e-12, "{s:?}");
        }
    }
}
