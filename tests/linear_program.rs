//! The travel polish's simplex against an independent one (`microlp`, a sparse-LU simplex)
//! on random programs of the polish's shape, degenerate ones included, and against its own
//! pivot cap.
#![cfg(not(target_arch = "wasm32"))]

use microlp::{ComparisonOp, OptimizationDirection, Problem};
use proptest::prelude::*;
use trackride::linear_program::{LinearProgram, LpFailure};

/// A program shaped as the polish builds it: a step `d` in a box around 0, a bound `z`
/// above every "peak" `h + g·d`, and slacks `s ≥ 0`, each above its rows' excess.
#[derive(Debug, Clone)]
struct Shape {
    /// The box of each step variable (lo ≤ 0 ≤ hi).
    steps: Vec<(f64, f64)>,
    /// `z ≥ 0` (PI2) or free (fused).
    plain: bool,
    /// Wheel 1's rows: height, gradient.
    peaks: Vec<Row>,
    /// Each slack's cost and rows (bound minus height, gradient).
    slacks: Vec<(f64, Vec<Row>)>,
    /// The cost of `d` (a fused objective's held gradient).
    held: Vec<f64>,
}

/// A row's constant and its gradient in `d`.
type Row = (f64, Vec<f64>);

fn gradient(n: usize) -> impl Strategy<Value = Vec<f64>> {
    // A share of zeros and repeated values makes ties and degenerate vertices common.
    prop::collection::vec(prop_oneof![Just(0.0), Just(0.01), -0.05..0.05f64], n..=n)
}

fn shape() -> impl Strategy<Value = Shape> {
    (1usize..=8, any::<bool>()).prop_flat_map(|(n, plain)| {
        (
            prop::collection::vec((-0.3..=0.0f64, 0.0..=0.3f64), n..=n),
            prop::collection::vec((prop_oneof![Just(0.03), 0.0..0.05f64], gradient(n)), 1..=8),
            prop::collection::vec(
                (
                    prop_oneof![Just(2.0), 0.5..50.0f64],
                    prop::collection::vec(
                        (prop_oneof![Just(0.0), -0.01..0.01f64], gradient(n)),
                        1..=6,
                    ),
                ),
                0..=4,
            ),
            if plain {
                Just(vec![0.0; n]).boxed()
            } else {
                gradient(n).boxed()
            },
        )
            .prop_map(move |(steps, peaks, slacks, held)| Shape {
                steps,
                plain,
                peaks,
                slacks,
                held,
            })
    })
}

/// The program as this crate's simplex takes it, with the polish's start (d = 0).
fn own(shape: &Shape) -> (LinearProgram, Vec<f64>) {
    let mut lp = LinearProgram::new();
    let mut start = Vec::new();
    let d: Vec<usize> = shape
        .steps
        .iter()
        .zip(&shape.held)
        .map(|(&(lo, hi), &c)| {
            start.push(0.0);
            lp.add_variable(c, lo, hi)
        })
        .collect();
    let z = lp.add_variable(
        1.0,
        if shape.plain { 0.0 } else { f64::NEG_INFINITY },
        f64::INFINITY,
    );
    let terms = |g: &[f64], extra: (usize, f64)| {
        let mut t: Vec<(usize, f64)> = d.iter().zip(g).map(|(&v, &a)| (v, a)).collect();
        t.push(extra);
        t
    };
    let mut z0 = if shape.plain { 0.0 } else { f64::NEG_INFINITY };
    for (h, g) in &shape.peaks {
        lp.add_row(terms(g, (z, -1.0)), -h);
        z0 = z0.max(*h);
    }
    start.push(z0);
    for (cost, rows) in &shape.slacks {
        let s = lp.add_variable(*cost, 0.0, f64::INFINITY);
        let mut excess = 0.0f64;
        for (room, g) in rows {
            lp.add_row(terms(g, (s, -1.0)), *room);
            excess = excess.max(-room);
        }
        start.push(excess);
    }
    (lp, start)
}

/// The optimum by `microlp`.
fn reference(shape: &Shape) -> Option<f64> {
    let mut lp = Problem::new(OptimizationDirection::Minimize);
    let d: Vec<_> = shape
        .steps
        .iter()
        .zip(&shape.held)
        .map(|(&b, &c)| lp.add_var(c, b))
        .collect();
    let z = lp.add_var(
        1.0,
        (
            if shape.plain { 0.0 } else { f64::NEG_INFINITY },
            f64::INFINITY,
        ),
    );
    let terms = |g: &[f64], extra| {
        let mut t: Vec<_> = d.iter().zip(g).map(|(&v, &a)| (v, a)).collect();
        t.push(extra);
        t
    };
    for (h, g) in &shape.peaks {
        lp.add_constraint(terms(g, (z, -1.0)), ComparisonOp::Le, -h);
    }
    for (cost, rows) in &shape.slacks {
        let s = lp.add_var(*cost, (0.0, f64::INFINITY));
        for (room, g) in rows {
            lp.add_constraint(terms(g, (s, -1.0)), ComparisonOp::Le, *room);
        }
    }
    lp.solve().ok().map(|s| s.objective())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Both simplexes reach the same optimum; the point is inside its box and on the right
    /// side of every row; the objective is no higher than at the start.
    #[test]
    fn agrees_with_an_independent_simplex(shape in shape()) {
        let (lp, start) = own(&shape);
        let at_start: f64 = {
            let mut c: Vec<f64> = shape.held.clone();
            c.push(1.0);
            c.extend(shape.slacks.iter().map(|s| s.0));
            c.iter().zip(&start).map(|(c, x)| c * x).sum()
        };
        let mine = lp.minimise_from(&start);
        let theirs = reference(&shape);
        match (&mine, theirs) {
            (Ok(s), Some(r)) => {
                prop_assert!(
                    (s.objective - r).abs() <= 1e-9 * (1.0 + r.abs()),
                    "own {} microlp {r}", s.objective
                );
                prop_assert!(s.objective <= at_start + 1e-12 * (1.0 + at_start.abs()));
                prop_assert!(s.pivots <= lp.pivot_cap());
                let n = shape.steps.len();
                for (j, &(lo, hi)) in shape.steps.iter().enumerate() {
                    prop_assert!(lo <= s.x[j] && s.x[j] <= hi);
                }
                for (h, g) in &shape.peaks {
                    let lhs: f64 = g.iter().zip(&s.x).map(|(a, x)| a * x).sum::<f64>() - s.x[n];
                    prop_assert!(lhs <= -h + 1e-9, "peak row broken by {}", lhs + h);
                }
            }
            // Free `z` with held costs can run off without bound along the box's edges only
            // if no row holds it; every shape has a peak row, so both must solve.
            _ => prop_assert!(false, "own {mine:?}, microlp {theirs:?}"),
        }
    }
}

/// A start outside a bound, or on the wrong side of a row, is refused, not solved from.
#[test]
fn a_start_that_breaks_the_program_is_refused() {
    let mut lp = LinearProgram::new();
    let x = lp.add_variable(-1.0, 0.0, 1.0);
    let y = lp.add_variable(-1.0, 0.0, 1.0);
    lp.add_row(vec![(x, 1.0), (y, 1.0)], 1.0);
    assert_eq!(lp.minimise_from(&[2.0, 0.0]), Err(LpFailure::BadStart));
    assert_eq!(lp.minimise_from(&[0.8, 0.8]), Err(LpFailure::BadStart));
    assert_eq!(lp.minimise_from(&[f64::NAN, 0.0]), Err(LpFailure::BadStart));
    assert_eq!(lp.minimise_from(&[0.0]), Err(LpFailure::BadStart));
    let s = lp.minimise_from(&[0.0, 0.0]).unwrap();
    assert!((s.objective + 1.0).abs() < 1e-15);
}

/// An objective that falls without bound is reported so, not looped on.
#[test]
fn an_unbounded_program_is_reported() {
    let mut lp = LinearProgram::new();
    let x = lp.add_variable(-1.0, 0.0, f64::INFINITY);
    let y = lp.add_variable(0.0, 0.0, 1.0);
    lp.add_row(vec![(x, -1.0), (y, 1.0)], 1.0);
    assert_eq!(lp.minimise_from(&[0.0, 0.0]), Err(LpFailure::Unbounded));
}

/// A solve that needs more pivots than it is allowed stops with `PivotCap`; with the cap
/// it needs, it finds the vertex the closed form gives: max x + y with x + 2y ≤ 4 and
/// 3x + y ≤ 6 is 2.8 at (1.6, 1.2).
#[test]
fn the_pivot_cap_stops_a_solve() {
    let mut lp = LinearProgram::new();
    let x = lp.add_variable(-1.0, 0.0, 10.0);
    let y = lp.add_variable(-1.0, 0.0, 10.0);
    lp.add_row(vec![(x, 1.0), (y, 2.0)], 4.0);
    lp.add_row(vec![(x, 3.0), (y, 1.0)], 6.0);
    let s = lp.minimise_from(&[0.0, 0.0]).unwrap();
    assert!((s.objective + 2.8).abs() < 1e-12, "{s:?}");
    assert!((s.x[0] - 1.6).abs() < 1e-12 && (s.x[1] - 1.2).abs() < 1e-12);
    assert!(s.pivots >= 2);
    assert_eq!(
        lp.minimise_within(&[0.0, 0.0], s.pivots - 1),
        Err(LpFailure::PivotCap)
    );
    assert_eq!(lp.minimise_within(&[0.0, 0.0], s.pivots), Ok(s));
}
