//! The travel polish against minimax problems whose optimum is known in closed form: peaks
//! given as smooth functions of a 2-variable position, rated as the study's jobs rate them.

use trackride::pso::{Bounds, Candidate};
use trackride::response::steady::Peak;
use trackride::travel_polish::{TravelPolish, TravelRule};

/// A peak of `wheel` whose height at `x` is `height(x)`.
struct Piece {
    wheel: usize,
    height: fn(&[f64]) -> f64,
}

/// Runs the polish to its end from `start`: each ask is answered with every piece's height
/// as the peak's travel (the time is the piece's number, which the polish only hands back),
/// and the rating (wheel 0's tallest, the sum of the rule's excesses) ranked by the
/// feasibility rules, as a symmetric-mode PI2 search ranks it.
fn polish(
    rule: TravelRule,
    pieces: &[Piece],
    start: Vec<f64>,
    cap: usize,
) -> (Vec<f64>, f64, f64, usize) {
    let bounds = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let rate = |x: &[f64]| {
        let tallest = |w: usize| {
            pieces
                .iter()
                .filter(|p| p.wheel == w)
                .map(|p| (p.height)(x))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let mut violation = 0.0;
        for (w, front) in rule.bounded_by.iter().enumerate() {
            if let Some(f) = front {
                violation += (tallest(w) - tallest(*f)).max(0.0);
            }
        }
        (tallest(0), violation)
    };
    let first = rate(&start);
    let mut p = TravelPolish::new(
        bounds,
        rule.clone(),
        2.0,
        Candidate {
            position: start.clone(),
            value: first.0,
            violation: first.1,
        },
        0.05,
        1e-9,
        cap,
    )
    .unwrap();
    let mut best = (start, first.0, first.1);
    while !p.is_done() {
        let asked = p.ask().to_vec();
        let peaks: Vec<Peak> = pieces
            .iter()
            .enumerate()
            .map(|(k, piece)| Peak {
                wheel: piece.wheel,
                t_s: k as f64,
                travel_m: (piece.height)(&asked[0]),
            })
            .collect();
        let travel: Vec<Vec<f64>> = asked[1..]
            .iter()
            .map(|x| pieces.iter().map(|piece| (piece.height)(x)).collect())
            .collect();
        let rating = rate(&asked[0]);
        if trackride::pso::better(rating, (best.1, best.2)) {
            best = (asked[0].clone(), rating.0, rating.1);
        }
        p.tell(rating, rating, &peaks, &travel, None).unwrap();
    }
    (best.0, best.1, best.2, p.evaluations())
}

/// Three peaks of wheel 1, `1 + |x − a_k|²` for the corners `a_k` (0.2, 0.2), (0.8, 0.3),
/// (0.4, 0.9) of an acute triangle.
const TRIANGLE: [Piece; 3] = [
    Piece {
        wheel: 0,
        height: |x| 1.0 + (x[0] - 0.2).powi(2) + (x[1] - 0.2).powi(2),
    },
    Piece {
        wheel: 0,
        height: |x| 1.0 + (x[0] - 0.8).powi(2) + (x[1] - 0.3).powi(2),
    },
    Piece {
        wheel: 0,
        height: |x| 1.0 + (x[0] - 0.4).powi(2) + (x[1] - 0.9).powi(2),
    },
];

/// [`TRIANGLE`]'s minimax is at the triangle's circumcentre, where all three are equal, a
/// kink in every direction (no axis move from there lowers the largest).
#[test]
fn the_minimax_of_three_peaks_is_the_circumcentre() {
    let pieces = &TRIANGLE;
    // |c − a|² = |c − b|² and |c − a|² = |c − d|² are linear in c: solve the 2×2 system.
    let (a, b, d) = ([0.2, 0.2], [0.8, 0.3], [0.4, 0.9]);
    let row = |p: [f64; 2]| {
        (
            2.0 * (p[0] - a[0]),
            2.0 * (p[1] - a[1]),
            p[0] * p[0] + p[1] * p[1] - a[0] * a[0] - a[1] * a[1],
        )
    };
    let (r1, r2) = (row(b), row(d));
    let det = r1.0 * r2.1 - r1.1 * r2.0;
    let c = [
        (r1.2 * r2.1 - r1.1 * r2.2) / det,
        (r1.0 * r2.2 - r1.2 * r2.0) / det,
    ];
    let optimum = 1.0 + (c[0] - a[0]).powi(2) + (c[1] - a[1]).powi(2);
    let rule = TravelRule {
        bounded_by: vec![None],
        travel_limit_m: None,
    };
    let (x, value, _, evaluations) = polish(rule, pieces, vec![0.9, 0.9], 3_000);
    assert!(
        (value - optimum).abs() < 1e-9,
        "{value} vs the circumcentre's {optimum}"
    );
    assert!(
        (x[0] - c[0]).abs() < 1e-6 && (x[1] - c[1]).abs() < 1e-6,
        "{x:?} vs {c:?}"
    );
    assert!(evaluations <= 3_000);
}

/// Wheel 1's peak `1 + (x − 0.8)² + (y − 0.5)²` under the front-wheel rule against wheel 2's
/// `1 + (x − 0.2)²`: the free minimum (0.8, 0.5) breaks the rule, and the optimum is where
/// the two are equal, x = 0.5, with y = 0.5: 1.09.
#[test]
fn the_front_wheel_rule_holds_the_polish_on_its_boundary() {
    let pieces = [
        Piece {
            wheel: 0,
            height: |x| 1.0 + (x[0] - 0.8).powi(2) + (x[1] - 0.5).powi(2),
        },
        Piece {
            wheel: 1,
            height: |x| 1.0 + (x[0] - 0.2).powi(2),
        },
    ];
    let rule = TravelRule {
        bounded_by: vec![None, Some(0)],
        travel_limit_m: None,
    };
    for start in [vec![0.1, 0.1], vec![0.95, 0.9], vec![0.5, 0.99]] {
        let (x, value, violation, _) = polish(rule.clone(), &pieces, start.clone(), 3_000);
        assert_eq!(violation, 0.0, "from {start:?}: {x:?}");
        // The rule is kept with the polish's margin of 1e-4 of the front wheel's travel,
        // which holds x about 1e-4 / 0.6 short of 0.5 and so U about 6e-5 above 1.09.
        assert!(
            (1.09 - 1e-12..1.09 + 2e-4).contains(&value),
            "from {start:?}: {value} at {x:?}"
        );
    }
}

/// The cap is a hard limit: a step is only asked for when its 1 + variables ratings fit.
#[test]
fn the_polish_never_rates_more_than_its_cap() {
    let pieces = &TRIANGLE[..2];
    let rule = TravelRule {
        bounded_by: vec![None],
        travel_limit_m: None,
    };
    for cap in [0, 2, 3, 4, 10, 31] {
        let (_, _, _, evaluations) = polish(rule.clone(), pieces, vec![0.9, 0.9], cap);
        assert!(
            evaluations <= cap && evaluations % 3 == 0,
            "cap {cap}: {evaluations}"
        );
    }
}

/// A travel polish job of many steps against one job a step: the same polish afterwards and
/// the same rated points, bit for bit (the driver's jobs are cut either way), for PI2 in free
/// mode (ranked by the exact penalty) and for the equal-weight fused objective, with the
/// polish's state through JSON text (how the page hands a job to a worker) unchanged; and a polish
/// built for another design space is refused by name instead of indexing past its vectors.
#[test]
fn a_polish_run_in_one_job_matches_one_job_a_step() {
    use trackride::objective::{Goal, Mode, EQUAL_WEIGHTS};
    use trackride::pso::{travel_penalty, TRAVEL_PENALTY};
    use trackride::study::{Job, JobOutput, JobRunner, PolishSteps, Task};

    let mut setup = trackride::setup::Setup::default();
    setup.conditions.road.harmonics = 40;
    setup.conditions.min_window_s = 5.0;
    setup.design.mode = Mode::Free;
    let bounds = setup.design.bounds(&setup.vehicle);
    let n = bounds.dimension();
    let rule = TravelRule::new(&setup.vehicle, &setup.constraints);
    let start: Vec<f64> = (0..n)
        .map(|j| bounds.lo[j] + (0.3 + 0.4 * (j % 3) as f64 / 2.0) * (bounds.hi[j] - bounds.lo[j]))
        .collect();
    let e0 = [1.0, 0.03, 0.2, 0.13, 1.5];
    let goals = [
        (Goal::Single { index: 1 }, TRAVEL_PENALTY),
        (
            Goal::Fused {
                weights: EQUAL_WEIGHTS,
                e0,
                extra: Vec::new(),
            },
            TRAVEL_PENALTY / e0[1],
        ),
    ];
    for (goal, weight) in goals {
        let penalty = match goal {
            Goal::Single { index } => travel_penalty(index, n),
            _ => None,
        };
        let fresh = TravelPolish::new(
            bounds.clone(),
            rule.clone(),
            weight,
            Candidate {
                position: start.clone(),
                value: f64::NAN,
                violation: 0.0,
            },
            0.05,
            1e-3,
            8 * (n + 1),
        )
        .unwrap();
        let job = |polish: TravelPolish, max_evaluations: usize| Job {
            id: 0,
            label: "PI2".into(),
            conditions: setup.conditions.clone(),
            task: Task::TravelPolish {
                polish: Box::new(polish),
                goal: goal.clone(),
                penalty,
                max_evaluations,
            },
        };
        let mut runner = JobRunner::new();
        let mut run = |polish: TravelPolish, max_evaluations: usize| -> PolishSteps {
            match runner.run(&setup, &job(polish, max_evaluations)).unwrap() {
                JobOutput::TravelPolish { steps } => *steps,
                other => panic!("a polish job answered {other:?}"),
            }
        };
        let whole = run(fresh.clone(), usize::MAX / 2);
        assert!(whole.polish.is_done() && whole.rated.len() > 1);
        let mut polish = fresh.clone();
        let mut rated = Vec::new();
        while !polish.is_done() {
            // Less than a step's cost still runs one step.
            // As the page carries it: the job as JSON text, the answer as an object.
            let text = serde_json::to_string(&job(polish.clone(), 1)).unwrap();
            let carried: Job = serde_json::from_str(&text).unwrap();
            assert_eq!(carried, job(polish.clone(), 1));
            let step = run(polish, 1);
            assert_eq!(step.rated.len(), 1);
            rated.extend(step.rated);
            polish = step.polish;
        }
        assert_eq!(polish, whole.polish);
        assert_eq!(rated, whole.rated);
        assert_eq!(polish.evaluations(), rated.len() * (n + 1));
    }

    // The same state in a box of other dimension (symmetric mode) or other bounds.
    let polish = TravelPolish::new(
        Bounds::new(vec![0.0; n], vec![1.0; n]).unwrap(),
        rule,
        TRAVEL_PENALTY,
        Candidate {
            position: vec![0.5; n],
            value: 0.0,
            violation: 0.0,
        },
        0.05,
        1e-3,
        100,
    )
    .unwrap();
    let refused = JobRunner::new()
        .run(
            &setup,
            &Job {
                id: 1,
                label: "PI2".into(),
                conditions: setup.conditions.clone(),
                task: Task::TravelPolish {
                    polish: Box::new(polish),
                    goal: Goal::Single { index: 1 },
                    penalty: None,
                    max_evaluations: 100,
                },
            },
        )
        .unwrap_err();
    assert_eq!(refused.field, "job");
}

/// Runs a fused polish to its end from `start` on the box [0, 1]², for an objective that is
/// the norm of `terms(x)` (wheel 1's one peak held below e0_2, so PI2's term is 0): each ask
/// is answered with the terms at the point and at each difference point, as a study's job
/// answers it. Returns the best point, its norm and the evaluations spent.
fn fused_polish(
    terms: fn(&[f64]) -> Vec<f64>,
    start: Vec<f64>,
    cap: usize,
) -> (Vec<f64>, f64, usize) {
    use trackride::travel_polish::FusedTerms;
    let bounds = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let rule = TravelRule {
        bounded_by: vec![None],
        travel_limit_m: None,
    };
    let norm = |x: &[f64]| terms(x).iter().map(|t| t * t).sum::<f64>().sqrt();
    let first = norm(&start);
    let mut p = TravelPolish::new(
        bounds,
        rule,
        2.0,
        Candidate {
            position: start.clone(),
            value: first,
            violation: 0.0,
        },
        0.05,
        1e-9,
        cap,
    )
    .unwrap();
    let mut best = (start, first);
    while !p.is_done() {
        let asked = p.ask().to_vec();
        let value = norm(&asked[0]);
        if value < best.1 {
            best = (asked[0].clone(), value);
        }
        let peaks = [Peak {
            wheel: 0,
            t_s: 0.0,
            travel_m: 0.5,
        }];
        let travel = vec![vec![0.5]; asked.len() - 1];
        let held = FusedTerms {
            terms: terms(&asked[0]),
            perturbed_terms: asked[1..].iter().map(|x| terms(x)).collect(),
            travel_per_metre: 1.0,
            travel_e0_m: 1.0,
        };
        p.tell((value, 0.0), (value, 0.0), &peaks, &travel, Some(&held))
            .unwrap();
    }
    (best.0, best.1, p.evaluations())
}

/// A large residual: the norm of (0.3·(1 − x), 1 + 4·(y − 0.5)²), whose minimum is 1 at
/// (1, 0.5). The Gauss–Newton model takes the second term for linear, so it sees it falling
/// to 0 a long way past y = 0.5 and every step overshoots in y: the model predicts more gain
/// than a step makes and the trust region stays small, while x has a long way to go along a
/// term the model gets right. x keeps stepping the same way, so its region widens on its
/// own, and the polish reaches the minimum within 50 steps (one region for both variables:
/// x at 0.74 after 50 steps, and 300 steps to be within 10⁻⁴ of it).
#[test]
fn the_fused_polish_walks_a_long_way_beside_a_large_residual() {
    let terms = |x: &[f64]| vec![0.3 * (1.0 - x[0]), 1.0 + 4.0 * (x[1] - 0.5).powi(2)];
    let (x, value, evaluations) = fused_polish(terms, vec![0.0, 0.6], 150);
    assert!(evaluations <= 150);
    assert!(
        (value - 1.0).abs() < 1e-6 && (x[0] - 1.0).abs() < 1e-3 && (x[1] - 0.5).abs() < 1e-3,
        "{value} at {x:?} after {evaluations}"
    );
}
