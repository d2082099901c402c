//! The trade-off front: hypervolume and non-dominance against hand and brute-force results,
//! an analytic bi-objective problem with a known front, order independence, and the model's
//! front against long single-index searches. Runs in both suites (threads natively only).

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use trackride::front::{
    dominates, hypervolume, non_dominated, run_serial, FrontDriver, FrontReport, FrontSettings,
    ModelRater, Rater, Rating,
};
use trackride::objective::Mode;
use trackride::pso::{Bounds, PsoSettings, Swarm};
use trackride::response::Evaluator;
use trackride::setup::Setup;
use trackride::vehicle::Allocation;

#[macro_use]
mod common;

case! {
    fn hypervolume_of_a_staircase_matches_the_hand_computation() {
        // Reference (4, 4); points (1,3), (2,2), (3,1): strips of width 1 and heights 1, 2, 3.
        let pts = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]];
        assert_eq!(hypervolume(&pts, [4.0, 4.0]), 6.0);
        // A dominated point, a point beyond the reference and a duplicate change nothing.
        let more = [[1.0, 3.0], [2.5, 2.5], [5.0, 0.5], [2.0, 2.0], [3.0, 1.0], [2.0, 2.0]];
        assert_eq!(hypervolume(&more, [4.0, 4.0]), 6.0);
        // One point: a rectangle. Nothing inside: zero.
        assert_eq!(hypervolume(&[[0.5, 1.5]], [3.0, 2.0]), 2.5 * 0.5);
        assert_eq!(hypervolume(&[[3.0, 1.0]], [3.0, 2.0]), 0.0);
        assert_eq!(hypervolume(&[], [3.0, 2.0]), 0.0);
    }
}

/// Deterministic pseudo-random numbers in [0, 1) for test data (64-bit LCG, top 53 bits).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

case! {
    fn the_non_dominated_filter_agrees_with_a_brute_force_check() {
        let mut st = 7u64;
        for n in [1usize, 2, 10, 200] {
            // Coarse values so that ties and duplicates occur.
            let pts: Vec<[f64; 2]> = (0..n)
                .map(|_| [(lcg(&mut st) * 20.0).floor(), (lcg(&mut st) * 20.0).floor()])
                .collect();
            let got = non_dominated(&pts, |p| *p);
            let mut want: Vec<[f64; 2]> = pts
                .iter()
                .copied()
                .filter(|p| !pts.iter().any(|q| dominates(*q, *p)))
                .collect();
            want.sort_by(|a, b| a[0].total_cmp(&b[0]));
            want.dedup();
            assert_eq!(got, want, "n = {n}");
            for w in got.windows(2) {
                assert!(w[0][0] < w[1][0] && w[0][1] > w[1][1]);
            }
        }
    }
}

/// `f1 = 1 + u² + w²`, `f2 = 1 + (u − 1)² + w²` on [0, 1]², with `u ≥ 0.3` as a constraint
/// (violation `0.3 − u`). The front is `w = 0`, `u ∈ [0.3, 1]`: `f2 = 1 + (1 − √(f1 − 1))²`.
fn analytic(x: &[f64]) -> Rating {
    let (u, w) = (x[0], x[1]);
    let f1 = 1.0 + u * u + w * w;
    let f2 = 1.0 + (u - 1.0) * (u - 1.0) + w * w;
    Rating {
        pi: [f1, 0.0, 0.0, 0.0, f2],
        violation: (0.3 - u).max(0.0),
    }
}

fn analytic_driver(settings: &FrontSettings) -> FrontDriver {
    let pso = PsoSettings {
        particles: 16,
        max_iterations: 80,
        ..PsoSettings::default()
    };
    let bounds = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let base = [1.0, 1.0];
    FrontDriver::new(
        settings,
        &pso,
        &bounds,
        11,
        &base,
        analytic(&base),
        [&[], &[]],
    )
    .unwrap()
}

fn no_alloc(x: &[f64]) -> Allocation {
    Allocation {
        ks_n_per_m: x.to_vec(),
        cs_ns_per_m: x.to_vec(),
    }
}

case! {
    fn the_front_of_an_analytic_problem_lies_on_the_known_curve_and_covers_it() {
        let settings = FrontSettings { points: 20, ..FrontSettings::default() };
        let mut d = analytic_driver(&settings);
        run_serial(&mut d, &analytic).unwrap();
        let r = d.report(no_alloc);
        assert!(r.complete);
        assert!(r.points.len() >= 18, "{} points", r.points.len());
        for p in &r.points {
            let (f1, f2) = (p.pi[0], p.pi[4]);
            assert!(p.violation <= 0.0 && f1 >= 1.09 - 1e-12, "feasible: u ≥ 0.3");
            let on_curve = 1.0 + (1.0 - (f1 - 1.0).sqrt()).powi(2);
            assert!((f2 - on_curve).abs() < 2e-3, "({f1}, {f2}) vs {on_curve}");
        }
        // Extremes within 0.5 % of the constrained single-objective optima (1.09 and 1).
        assert!((r.e0_x.unwrap() - 1.09) / 1.09 < 0.005);
        assert!((r.e0_y.unwrap() - 1.0) < 0.005);
        // Hypervolume against (f1, f2) = (3, 2): the exact area under the curve, by a fine
        // midpoint sum over u; a 20-point staircase is below it, but not by much.
        let exact: f64 = {
            let m = 200_000;
            let mut area = 0.0;
            // Area = ∫ (2 − f2) d f1 over the front, f1 from 1.09 to 2 (where f2 = 1), plus the
            // rectangle from f1 = 2 to 3 at height 1.
            for i in 0..m {
                let u = 0.3 + 0.7 * (i as f64 + 0.5) / m as f64;
                let (df1, f2) = (2.0 * u * 0.7 / m as f64, 1.0 + (u - 1.0) * (u - 1.0));
                area += (2.0 - f2) * df1;
            }
            area + 1.0
        };
        assert!(r.hypervolume <= exact + 1e-9, "{} > {exact}", r.hypervolume);
        assert!(r.hypervolume > 0.97 * exact, "{} vs {exact}", r.hypervolume);
        assert_eq!(r.reference, [3.0, 2.0]);
    }
}

case! {
    fn the_front_does_not_depend_on_the_order_batches_come_back_in() {
        let settings = FrontSettings { points: 20, ..FrontSettings::default() };
        let mut a = analytic_driver(&settings);
        run_serial(&mut a, &analytic).unwrap();
        let mut b = analytic_driver(&settings);
        while !b.is_finished() {
            // Small batches, completed last first.
            let mut batches = b.next_batches(3);
            assert!(!batches.is_empty());
            batches.reverse();
            for batch in batches {
                let r: Vec<Rating> = batch.positions.iter().map(|x| analytic(x)).collect();
                b.complete(batch.id, &r).unwrap();
            }
        }
        assert_eq!(a.report(no_alloc), b.report(no_alloc));
    }
}

case! {
    fn front_settings_are_validated_by_field() {
        let bad = |f: FrontSettings| f.validate().unwrap_err().field;
        let d = FrontSettings::default();
        assert_eq!(bad(FrontSettings { x_pi: 0, ..d.clone() }), "front.x_pi");
        assert_eq!(bad(FrontSettings { y_pi: 6, ..d.clone() }), "front.y_pi");
        assert_eq!(bad(FrontSettings { y_pi: 1, ..d.clone() }), "front.y_pi");
        assert_eq!(bad(FrontSettings { points: 19, ..d.clone() }), "front.points");
        assert_eq!(bad(FrontSettings { points: 51, ..d.clone() }), "front.points");
        assert_eq!(bad(FrontSettings { sweep_iterations: 0, ..d.clone() }), "front.sweep_iterations");
        assert!(d.validate().is_ok());
    }
}

/// A cheap model setup: uniform allocation (two variables), 24 harmonics, a 5 s window.
fn cheap_setup() -> Setup {
    let mut s = Setup::default();
    s.design.mode = Mode::Uniform;
    s.conditions.road.harmonics = 24;
    s.conditions.min_window_s = 5.0;
    s.pso.particles = 16;
    s.pso.max_iterations = 60;
    s
}

fn model_front(s: &Setup, points: usize, threads: usize) -> (FrontReport, ModelRater) {
    let rater = ModelRater::for_setup(s).unwrap();
    let settings = FrontSettings {
        points,
        ..FrontSettings::default()
    };
    let mut d = FrontDriver::for_setup(s, &settings, &rater, [&[], &[]]).unwrap();
    #[cfg(not(target_arch = "wasm32"))]
    trackride::front::run_native(&mut d, &rater, threads).unwrap();
    #[cfg(target_arch = "wasm32")]
    {
        let _ = threads;
        run_serial(&mut d, &rater).unwrap();
    }
    (d.report(|x| rater.allocation(x)), rater)
}

/// The single-index optimum by a long search: 40 particles, 300 generations, no stall stop.
fn long_search(rater: &ModelRater, s: &Setup, index: usize) -> f64 {
    let pso = PsoSettings {
        particles: 40,
        max_iterations: 300,
        stall_iterations: 300,
        ..PsoSettings::default()
    };
    let mut swarm = Swarm::new(pso, s.design.bounds(&s.vehicle), 99).unwrap();
    common::run_chunk(&mut swarm, 300, |x| {
        let r = rater.rate(x);
        (r.pi[index], r.violation)
    });
    let best = swarm.best().unwrap();
    assert!(best.is_feasible());
    best.value
}

/// No point of the front dominates another, every point is feasible, and its reported
/// indexes are its allocation's, re-evaluated under the study's conditions.
fn assert_a_feasible_non_dominated_front(r: &FrontReport, s: &Setup) {
    let (x, y) = (r.x_pi - 1, r.y_pi - 1);
    let ev = Evaluator::new(&s.vehicle, &s.run_conditions().unwrap(), &s.constraints).unwrap();
    for (i, p) in r.points.iter().enumerate() {
        assert!(p.violation <= 0.0);
        for (k, q) in r.points.iter().enumerate() {
            assert!(
                i == k || !dominates([q.pi[x], q.pi[y]], [p.pi[x], p.pi[y]]),
                "point {k} dominates point {i}"
            );
        }
        let a = Allocation {
            ks_n_per_m: p.ks.clone(),
            cs_ns_per_m: p.cs.clone(),
        };
        assert_eq!(ev.evaluate(&a).unwrap().pi, p.pi);
    }
}

case! {
    fn the_model_front_is_non_dominated_and_its_extremes_match_long_single_index_searches() {
        let s = cheap_setup();
        let (r, rater) = model_front(&s, 20, 1);
        assert!(r.complete && r.points.len() >= 10, "{} points", r.points.len());
        assert_eq!((r.x_pi, r.y_pi), (1, 5));
        assert_a_feasible_non_dominated_front(&r, &s);
        let e0_1 = long_search(&rater, &s, 0);
        let e0_5 = long_search(&rater, &s, 4);
        let (first, last) = (&r.points[0], &r.points[r.points.len() - 1]);
        assert!((first.pi[0] - e0_1) / e0_1 < 0.005, "{} vs e0_1 = {e0_1}", first.pi[0]);
        assert!((last.pi[4] - e0_5) / e0_5 < 0.005, "{} vs e0_5 = {e0_5}", last.pi[4]);
        // The baseline is the reference and the front improves on it.
        assert!(r.hypervolume > 0.0);
        assert_eq!(r.reference, [r.baseline_pi[0], r.baseline_pi[4]]);
    }
}

/// A cheap set-up in the paper's symmetric mode (12 variables) with the default search, so the
/// study's e0 are its real optima: few harmonics and a short window make each evaluation
/// cheap, no sweep.
fn cheap_symmetric_setup() -> Setup {
    let mut s = Setup::default();
    s.conditions.road.harmonics = 16;
    s.conditions.min_window_s = 4.0;
    s.study.sweep = false;
    s.study.history_points = 20;
    s
}

case! {
    fn the_fronts_ends_are_within_half_a_percent_of_the_studys_single_index_optima() {
        // The study's single-index runs (its robust search: restarts and a polish) give e0 of
        // the same set-up; the front's two ends are the best x and the best y it found, so
        // they must reach those optima, and may not beat them by more than the same margin
        // either (a front end far below e0 would mean the study missed).
        let s = cheap_symmetric_setup();
        #[cfg(not(target_arch = "wasm32"))]
        let study = trackride::study::run_native(&s, 2).unwrap();
        #[cfg(target_arch = "wasm32")]
        let study = trackride::study::run_serial(&s).unwrap();
        let e0 = study.e0.unwrap();
        eprintln!("e0 {e0:?}, {} evaluations", study.singles.iter().flatten().map(|o| o.evaluations).sum::<usize>());
        // A second pair natively; the wasm suite runs single-threaded and keeps to the default.
        #[cfg(not(target_arch = "wasm32"))]
        let pairs = [(1usize, 5usize), (3, 4)];
        #[cfg(target_arch = "wasm32")]
        let pairs = [(1usize, 5usize)];
        for (xp, yp) in pairs {
            let rater = ModelRater::for_setup(&s).unwrap();
            let settings = FrontSettings { x_pi: xp, y_pi: yp, points: 20, ..FrontSettings::default() };
            let mut d = FrontDriver::for_setup(&s, &settings, &rater, [&[], &[]]).unwrap();
            #[cfg(not(target_arch = "wasm32"))]
            trackride::front::run_native(&mut d, &rater, 2).unwrap();
            #[cfg(target_arch = "wasm32")]
            run_serial(&mut d, &rater).unwrap();
            let r = d.report(|x| rater.allocation(x));
            assert!(r.complete && r.points.len() >= 10, "{} points", r.points.len());
            assert_a_feasible_non_dominated_front(&r, &s);
            let (x, y) = (xp - 1, yp - 1);
            let (first, last) = (&r.points[0], &r.points[r.points.len() - 1]);
            let gap_x = (first.pi[x] - e0[x]) / e0[x];
            let gap_y = (last.pi[y] - e0[y]) / e0[y];
            eprintln!("PI{xp} vs PI{yp}: x end {:+.4} %, y end {:+.4} %", 100.0 * gap_x, 100.0 * gap_y);
            assert!(gap_x.abs() <= 0.005, "PI{xp} end {} vs e0 {}", first.pi[x], e0[x]);
            assert!(gap_y.abs() <= 0.005, "PI{yp} end {} vs e0 {}", last.pi[y], e0[y]);
        }
    }
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn the_model_front_is_the_same_bits_on_one_and_on_two_threads() {
    let s = cheap_setup();
    let (one, _) = model_front(&s, 20, 1);
    let (two, _) = model_front(&s, 20, 2);
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&two).unwrap()
    );
}

case! {
    fn the_front_settings_travel_in_links_and_project_files_and_old_ones_still_read() {
        use trackride::share::{decode_fragment, decode_project, decode_setup_json, encode_project, encode_setup};
        let mut s = Setup::default();
        // Without front settings the set-up's JSON has no `front` key: older links, project
        // files and digests are unchanged.
        let plain = serde_json::to_string(&s).unwrap();
        assert!(!plain.contains("\"front\""));
        assert_eq!(decode_setup_json(&plain).unwrap().front, None);
        s.front = Some(FrontSettings { x_pi: 3, y_pi: 4, points: 42, ..FrontSettings::default() });
        let link = encode_setup(&s);
        assert_eq!(decode_fragment(&link).unwrap().setup.unwrap(), s);
        let (back, report) = decode_project(&encode_project(&s, None)).unwrap();
        assert_eq!((back, report), (s.clone(), None));
        // Bad front settings in a link are refused by field.
        s.front = Some(FrontSettings { points: 7, ..FrontSettings::default() });
        let e = decode_fragment(&encode_setup(&s)).unwrap_err();
        assert!(e.field.ends_with("front.points"), "{}", e.field);
    }
}
