//! Tests of `trackride::pso` against known optima and exact properties.
//!
//! The benchmark runs use fixed seeds, but the settings were chosen so that every one of 30
//! to 50 seeds tried passes with a clear margin (stated per test); a fixed seed is there only
//! to keep CI deterministic, not to hide a lucky run.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

#[macro_use]
mod common;

use common::run_chunk;
use trackride::pso::{better, Bounds, Candidate, PollDirections, PsoSettings, StopReason, Swarm};

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
            .sum::<f64>()
}

fn cube(d: usize, lo: f64, hi: f64) -> Bounds {
    Bounds::new(vec![lo; d], vec![hi; d]).unwrap()
}

/// A run with the stall stop switched off (window = cap), so precision tests measure the
/// optimiser, not the early stop, which under the SPEC default of 40 iterations can fire
/// while the inertia is still high and the swarm is exploring.
fn no_stall(particles: usize, max_iterations: usize) -> PsoSettings {
    PsoSettings {
        particles,
        max_iterations,
        stall_iterations: max_iterations,
        ..PsoSettings::default()
    }
}

fn minimise(settings: PsoSettings, bounds: Bounds, seed: u64, f: fn(&[f64]) -> f64) -> Swarm {
    let mut swarm = Swarm::new(settings, bounds, seed).unwrap();
    run_chunk(&mut swarm, usize::MAX, |x| (f(x), 0.0));
    assert!(swarm.is_done());
    swarm
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

// ---------------------------------------------------------------------------------------------
// Settings, bounds and input errors
// ---------------------------------------------------------------------------------------------

case! {
    fn defaults_are_the_spec_values_and_fill_missing_json_fields() {
        let d = PsoSettings::default();
        assert_eq!(d.particles, 40);
        assert_eq!(d.max_iterations, 200);
        assert_eq!(d.inertia_start, 0.9);
        assert_eq!(d.inertia_end, 0.4);
        assert_eq!(d.c1, 2.0);
        assert_eq!(d.c2, 2.0);
        assert_eq!(d.velocity_clamp, 0.2);
        assert_eq!(d.stall_iterations, 40);
        assert_eq!(d.stall_tolerance, 1e-6);
        assert!(d.validate().is_ok());

        let empty: PsoSettings = serde_json::from_str("{}").unwrap();
        assert_eq!(empty, d);
        let partial: PsoSettings = serde_json::from_str(r#"{"particles": 12}"#).unwrap();
        assert_eq!(partial.particles, 12);
        assert_eq!(partial.max_iterations, 200);
    }
}

case! {
    fn inertia_falls_linearly_from_start_to_end() {
        let s = PsoSettings {
            max_iterations: 5,
            ..PsoSettings::default()
        };
        assert_eq!(s.inertia(0), 0.9);
        assert!((s.inertia(2) - 0.65).abs() < 1e-15);
        assert_eq!(s.inertia(4), 0.4);
        assert_eq!(s.inertia(99), 0.4);
    }
}

case! {
    fn invalid_settings_name_the_field() {
        type Edit = fn(&mut PsoSettings);
        let cases: &[(&str, Edit)] = &[
            ("pso.particles", |s| s.particles = 1),
            ("pso.particles", |s| s.particles = 1001),
            ("pso.max_iterations", |s| s.max_iterations = 0),
            ("pso.max_iterations", |s| s.max_iterations = 100_001),
            ("pso.inertia_start", |s| s.inertia_start = -0.1),
            ("pso.inertia_start", |s| s.inertia_start = f64::NAN),
            ("pso.inertia_end", |s| s.inertia_end = 1.6),
            ("pso.c1", |s| s.c1 = 4.5),
            ("pso.c2", |s| s.c2 = -1.0),
            ("pso.c2", |s| s.c2 = f64::INFINITY),
            ("pso.velocity_clamp", |s| s.velocity_clamp = 0.0),
            ("pso.velocity_clamp", |s| s.velocity_clamp = 1.5),
            ("pso.velocity_clamp", |s| s.velocity_clamp = f64::NAN),
            ("pso.stall_iterations", |s| s.stall_iterations = 0),
            ("pso.stall_tolerance", |s| s.stall_tolerance = 1.0),
            ("pso.stall_tolerance", |s| s.stall_tolerance = -1e-9),
        ];
        for (field, edit) in cases {
            let mut s = PsoSettings::default();
            edit(&mut s);
            let e = s.validate().unwrap_err();
            assert_eq!(e.field, *field, "{e}");
            assert!(!e.message.is_empty());
            // The swarm refuses them too, with the same error.
            let e2 = Swarm::new(s, cube(2, 0.0, 1.0), 0).unwrap_err();
            assert_eq!(e2, e);
        }
        // The edges of the allowed ranges are allowed.
        let edge = PsoSettings {
            particles: 2,
            max_iterations: 1,
            inertia_start: 1.5,
            inertia_end: 0.0,
            c1: 0.0,
            c2: 4.0,
            velocity_clamp: 1.0,
            stall_iterations: 100_000,
            stall_tolerance: 0.0,
        };
        assert!(edge.validate().is_ok());
    }
}

case! {
    fn invalid_bounds_name_the_field() {
        let cases: Vec<(Vec<f64>, Vec<f64>, &str)> = vec![
            (vec![], vec![], "bounds.lo"),
            (vec![0.0, 0.0], vec![1.0], "bounds.hi"),
            (vec![0.0, f64::NAN], vec![1.0, 1.0], "bounds.lo[1]"),
            (vec![0.0, 0.0], vec![1.0, f64::INFINITY], "bounds.hi[1]"),
            (vec![0.0, 2.0], vec![1.0, 2.0], "bounds.hi[1]"),
            (vec![3.0], vec![1.0], "bounds.hi[0]"),
            (vec![-f64::MAX], vec![f64::MAX], "bounds.hi[0]"),
        ];
        for (lo, hi, field) in cases {
            let e = Bounds::new(lo.clone(), hi.clone()).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            // A literal that skipped `Bounds::new` is still rejected by the swarm.
            let e2 = Swarm::new(PsoSettings::default(), Bounds { lo, hi }, 0).unwrap_err();
            assert_eq!(e2.field, field);
        }
    }
}

case! {
    fn wrong_tell_length_is_an_error_and_changes_nothing() {
        let mut swarm = Swarm::new(PsoSettings::default(), cube(3, -1.0, 1.0), 3).unwrap();
        let before = swarm.clone();
        for n in [0, 39, 41] {
            let e = swarm.tell(&vec![(1.0, 0.0); n]).unwrap_err();
            assert_eq!(e.field, "results");
            assert!(e.message.contains("40"), "{e}");
        }
        assert_eq!(swarm, before);
        assert_eq!(swarm.iteration(), 0);
    }
}

case! {
    fn tell_after_the_swarm_stopped_is_an_error() {
        let settings = PsoSettings {
            max_iterations: 2,
            ..PsoSettings::default()
        };
        let mut swarm = Swarm::new(settings, cube(2, -1.0, 1.0), 0).unwrap();
        assert_eq!(run_chunk(&mut swarm, 10, |x| (sphere(x), 0.0)), 2);
        assert_eq!(swarm.stop_reason(), Some(StopReason::MaxIterations));
        let e = swarm.tell(&vec![(0.0, 0.0); 40]).unwrap_err();
        assert_eq!(e.field, "results");
        assert_eq!(swarm.iteration(), 2);
        assert_eq!(run_chunk(&mut swarm, 10, |x| (sphere(x), 0.0)), 0);
    }
}

case! {
    fn bad_seed_points_name_the_field() {
        let s = PsoSettings {
            particles: 3,
            ..PsoSettings::default()
        };
        let b = cube(2, -1.0, 1.0);
        let e = Swarm::with_seeds(s.clone(), b.clone(), 0, &vec![vec![0.0, 0.0]; 4]).unwrap_err();
        assert_eq!(e.field, "initial");
        let e = Swarm::with_seeds(s.clone(), b.clone(), 0, &[vec![0.0, 0.0], vec![0.0]]).unwrap_err();
        assert_eq!(e.field, "initial[1]");
        let e = Swarm::with_seeds(s, b, 0, &[vec![0.0, f64::NAN]]).unwrap_err();
        assert_eq!(e.field, "initial[0][1]");
    }
}

// ---------------------------------------------------------------------------------------------
// Feasibility rules (SPEC §5)
// ---------------------------------------------------------------------------------------------

case! {
    fn feasible_beats_infeasible_whatever_the_values() {
        assert!(better((1e9, 0.0), (-1e9, 1e-12)));
        assert!(!better((-1e9, 1e-12), (1e9, 0.0)));
        // A negative violation (slack) counts as feasible, and slack is not a bonus.
        assert!(better((1.0, -5.0), (0.0, 1e-3)));
        assert!(better((0.0, 0.0), (1.0, -5.0)));
        assert!(!better((1.0, -5.0), (0.0, 0.0)));
    }
}

case! {
    fn two_infeasible_rank_by_violation_only() {
        assert!(better((100.0, 0.5), (-100.0, 0.6)));
        assert!(!better((-100.0, 0.6), (100.0, 0.5)));
        // Equal violation: neither is better, whatever the values.
        assert!(!better((-1.0, 0.5), (1.0, 0.5)));
        assert!(!better((1.0, 0.5), (-1.0, 0.5)));
    }
}

case! {
    fn two_feasible_rank_by_value_and_ties_keep_the_incumbent() {
        assert!(better((1.0, 0.0), (2.0, 0.0)));
        assert!(!better((2.0, 0.0), (1.0, 0.0)));
        assert!(!better((1.0, 0.0), (1.0, 0.0)));
        assert!(better((f64::NEG_INFINITY, 0.0), (-1e308, 0.0)));
    }
}

case! {
    fn nan_is_never_better_and_loses_to_anything() {
        for nan in [(f64::NAN, 0.0), (0.0, f64::NAN), (f64::NAN, f64::NAN)] {
            for other in [(0.0, 0.0), (1e300, 1e300), (f64::INFINITY, f64::INFINITY)] {
                assert!(!better(nan, other));
                assert!(better(other, nan));
            }
            assert!(!better(nan, (f64::NAN, f64::NAN)));
        }
        let a = Candidate {
            position: vec![0.0],
            value: f64::NAN,
            violation: 0.0,
        };
        let b = Candidate {
            position: vec![1.0],
            value: 5.0,
            violation: 3.0,
        };
        assert!(b.is_better_than(&a));
        assert!(!a.is_better_than(&b));
        assert!(!b.is_feasible());
    }
}

case! {
    fn nan_results_never_become_the_best() {
        // Half the box returns NaN (a failed evaluation); the best must come from the other half.
        let mut swarm = Swarm::new(no_stall(20, 60), cube(2, -1.0, 1.0), 5).unwrap();
        run_chunk(&mut swarm, usize::MAX, |x| {
            if x[0] < 0.0 {
                (f64::NAN, 0.0)
            } else {
                (sphere(x), 0.0)
            }
        });
        let best = swarm.best().unwrap();
        assert!(best.position[0] >= 0.0);
        assert!(!best.value.is_nan());
        assert!(swarm.history().iter().all(|v| !v.is_nan()));

        // All NaN: there is no best, and the curve says "nothing yet" as +inf.
        let mut swarm = Swarm::new(no_stall(4, 3), cube(2, -1.0, 1.0), 5).unwrap();
        run_chunk(&mut swarm, usize::MAX, |_| (f64::NAN, f64::NAN));
        assert!(swarm.best().is_none());
        assert_eq!(swarm.history(), &[f64::INFINITY; 3]);
    }
}

// ---------------------------------------------------------------------------------------------
// Known optima
// ---------------------------------------------------------------------------------------------

case! {
    /// The SPEC defaults themselves (40 particles, 200 iterations, stall rule on) reach the sphere's
    /// minimum. Over seeds 0..50 the worst final value was 4e-11, so 1e-10 has a margin.
    fn sphere_5d_with_spec_defaults_reaches_zero() {
        for seed in 0..5 {
            let swarm = minimise(PsoSettings::default(), cube(5, -5.12, 5.12), seed, sphere);
            let best = swarm.best().unwrap();
            assert!(best.value < 1e-10, "seed {seed}: {}", best.value);
            assert!(best.position.iter().all(|x| x.abs() < 1e-5));
        }
        // With 400 iterations (worst of 50 seeds: 2e-20) it gets to |x| < 1e-6 comfortably.
        let swarm = minimise(no_stall(40, 400), cube(5, -5.12, 5.12), 7, sphere);
        let r = swarm.best().unwrap().value.sqrt();
        assert!(r < 1e-6, "{r}");
    }
}

case! {
    /// Worst of 50 seeds with 40 particles and 1000 iterations: value 1.6e-18. The valley is
    /// narrow, so the distance to (1, 1) is checked directly, not through the value.
    fn rosenbrock_2d_reaches_one_one() {
        for seed in 0..3 {
            let swarm = minimise(no_stall(40, 1000), cube(2, -5.0, 10.0), seed, rosenbrock);
            let x = &swarm.best().unwrap().position;
            assert!(
                (x[0] - 1.0).abs() < 1e-3 && (x[1] - 1.0).abs() < 1e-3,
                "seed {seed}: {x:?}"
            );
        }
    }
}

case! {
    /// A single global-best run crawls down the 10-D Rosenbrock valley and collapses before the
    /// end: with 400 particles and 3000 iterations the final values over 50 seeds had a median of
    /// 1.2 and a worst of 2.2 (two thirds ended above 1), so below 1 is not reliable for one run.
    /// What is reliable is that it beats 3, i.e. it got past the plateau of the local minimum
    /// near (-1, 1, ..., 1), whose value is about 3.99. The next test shows how to get lower.
    fn rosenbrock_10d_single_run_passes_the_local_minimum() {
        let swarm = minimise(no_stall(400, 3000), cube(10, -5.0, 10.0), 1, rosenbrock);
        let v = swarm.best().unwrap().value;
        assert!(v < 3.0, "{v}");
    }
}

case! {
    /// Restarting from the best point (what `with_seeds` is for) gives each round a fresh,
    /// exploring inertia schedule around the incumbent, and that goes down the valley: ten rounds
    /// of 40 particles x 2000 iterations ended with a median of 1.1e-5 and a worst of 2.3e-5 over
    /// 30 seeds, so 1e-3 has a margin of 40. The best is carried into every round, so the value can only go down.
    fn rosenbrock_10d_restarts_from_the_best_reach_below_1e_3() {
        let bounds = cube(10, -5.0, 10.0);
        let mut start: Vec<Vec<f64>> = Vec::new();
        let mut previous = f64::INFINITY;
        for round in 0..10 {
            let mut swarm =
                Swarm::with_seeds(no_stall(40, 2000), bounds.clone(), 1000 + round, &start).unwrap();
            run_chunk(&mut swarm, usize::MAX, |x| (rosenbrock(x), 0.0));
            let best = swarm.best().unwrap();
            assert!(best.value <= previous);
            previous = best.value;
            start = vec![best.position.clone()];
        }
        assert!(previous < 1e-3, "{previous}");
    }
}

case! {
    /// Rastrigin has a local minimum at every integer point; the global one is 0 at the origin.
    /// With the stall stop off, 40 particles and 300 iterations found it for all 50 seeds tried
    /// in 2-D and 3-D (with the SPEC stall stop on, some runs stop early at a local minimum of
    /// value about 1, which is the failure these assertions would catch).
    fn rastrigin_2d_and_3d_reach_the_global_minimum() {
        for d in [2, 3] {
            for seed in 0..3 {
                let swarm = minimise(no_stall(40, 300), cube(d, -5.12, 5.12), seed, rastrigin);
                let best = swarm.best().unwrap();
                assert!(best.value < 1e-6, "d {d} seed {seed}: {}", best.value);
                assert!(best.position.iter().all(|x| x.abs() < 1e-6), "{best:?}");
            }
        }
    }
}

case! {
    /// min (x-2)^2 + (y-2)^2 subject to x + 2y <= 1.5 and 2x + y <= 1.5 on [-3, 3]^2. The
    /// unconstrained minimum is infeasible; at (0.5, 0.5) both constraints are active and the KKT
    /// multipliers are both 1 (-grad f = (3, 3) = 1 (1, 2) + 1 (2, 1)), so that vertex is the
    /// optimum, value 4.5. The violation is the sum of the excesses, max(0, .) each, which is
    /// exactly 0 wherever both constraints hold, so the best must have violation exactly 0, no
    /// tolerance needed. With 40 particles and 200 iterations the worst distance over 100 seeds
    /// was 9e-7; the SPEC 40-iteration stall stop, by contrast, ended one of them 6e-2 away while
    /// the inertia was still high, hence the stall stop is off here.
    fn constrained_optimum_at_a_vertex_of_two_constraints() {
        let f = |x: &[f64]| {
            let value = (x[0] - 2.0).powi(2) + (x[1] - 2.0).powi(2);
            let violation = (x[0] + 2.0 * x[1] - 1.5).max(0.0) + (2.0 * x[0] + x[1] - 1.5).max(0.0);
            (value, violation)
        };
        for seed in 0..5 {
            let mut swarm = Swarm::new(no_stall(40, 200), cube(2, -3.0, 3.0), seed).unwrap();
            run_chunk(&mut swarm, usize::MAX, f);
            let best = swarm.best().unwrap();
            assert_eq!(best.violation, 0.0);
            assert!(
                (best.position[0] - 0.5).abs() < 1e-5,
                "seed {seed}: {best:?}"
            );
            assert!(
                (best.position[1] - 0.5).abs() < 1e-5,
                "seed {seed}: {best:?}"
            );
            assert_eq!(swarm.history_violation().last(), Some(&0.0));
        }
    }
}

case! {
    /// min (x-2)^2 + (y-2)^2 subject to x + y <= 1: optimum (0.5, 0.5), value 4.5, on a single
    /// active constraint. Near a best point (0.5 + t, 0.5 - t) on the line, the points that are
    /// both feasible and better form a lens of area of order t^3, so a collapsing swarm stops
    /// sliding along the line about 1e-2 from the optimum (measured: 40 particles, 300 iterations,
    /// 100 seeds, distance up to 2e-2). The value is second order in that distance (4.5 + 2t^2),
    /// so it is the value that is checked: worst excess over those seeds 7.9e-4, bound 2e-3.
    fn constrained_optimum_on_a_single_active_constraint() {
        let f = |x: &[f64]| {
            let value = (x[0] - 2.0).powi(2) + (x[1] - 2.0).powi(2);
            (value, (x[0] + x[1] - 1.0).max(0.0))
        };
        for seed in 0..5 {
            let mut swarm = Swarm::new(no_stall(40, 300), cube(2, -3.0, 3.0), seed).unwrap();
            run_chunk(&mut swarm, usize::MAX, f);
            let best = swarm.best().unwrap();
            assert_eq!(best.violation, 0.0);
            assert!(best.position[0] + best.position[1] <= 1.0);
            assert!(best.value - 4.5 < 2e-3, "seed {seed}: {best:?}");
            // The value can not beat the true optimum (up to rounding of the objective).
            assert!(best.value > 4.5 - 1e-12);
        }
    }
}

case! {
    /// Only a disc of radius 0.05 in a 4 x 4 box is feasible: the best must end feasible, at the
    /// disc's leftmost point, and the violation curve must never rise (it is the violation of a
    /// best-so-far). Worst distance over 100 seeds: 7e-13.
    fn swarm_finds_a_small_feasible_region() {
        // Feasible only within 0.05 of (0.7, -0.3); minimise x there. Optimum (0.65, -0.3).
        let f = |x: &[f64]| {
            let r = ((x[0] - 0.7).powi(2) + (x[1] + 0.3).powi(2)).sqrt();
            (x[0], (r - 0.05).max(0.0))
        };
        let mut swarm = Swarm::new(no_stall(40, 300), cube(2, -2.0, 2.0), 11).unwrap();
        run_chunk(&mut swarm, usize::MAX, f);
        let best = swarm.best().unwrap();
        assert!(best.is_feasible());
        assert!((best.position[0] - 0.65).abs() < 1e-6, "{best:?}");
        assert!((best.position[1] + 0.3).abs() < 1e-3, "{best:?}");
        let hv = swarm.history_violation();
        assert!(hv.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(*hv.last().unwrap(), 0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// Stopping
// ---------------------------------------------------------------------------------------------

case! {
    fn a_flat_feasible_objective_stalls_after_the_window() {
        let settings = PsoSettings {
            stall_iterations: 10,
            ..PsoSettings::default()
        };
        let mut swarm = Swarm::new(settings, cube(2, -1.0, 1.0), 0).unwrap();
        let ran = run_chunk(&mut swarm, 1000, |_| (1.0, 0.0));
        // The window compares iteration 11 with iteration 1.
        assert_eq!(ran, 11);
        assert_eq!(swarm.stop_reason(), Some(StopReason::Stalled));
    }
}

case! {
    fn an_infeasible_best_never_stalls() {
        let settings = PsoSettings {
            stall_iterations: 10,
            max_iterations: 50,
            ..PsoSettings::default()
        };
        let mut swarm = Swarm::new(settings, cube(2, -1.0, 1.0), 0).unwrap();
        assert_eq!(run_chunk(&mut swarm, 1000, |_| (1.0, 1.0)), 50);
        assert_eq!(swarm.stop_reason(), Some(StopReason::MaxIterations));
    }
}

case! {
    fn run_chunk_counts_and_the_history_is_a_best_so_far_curve() {
        let mut swarm = Swarm::new(no_stall(10, 25), cube(3, -2.0, 2.0), 9).unwrap();
        assert_eq!(run_chunk(&mut swarm, 10, |x| (rastrigin(x), 0.0)), 10);
        assert!(!swarm.is_done());
        assert_eq!(run_chunk(&mut swarm, 10, |x| (rastrigin(x), 0.0)), 10);
        assert_eq!(run_chunk(&mut swarm, 10, |x| (rastrigin(x), 0.0)), 5);
        assert!(swarm.is_done());
        assert_eq!(swarm.iteration(), 25);
        let h = swarm.history();
        assert_eq!(h.len(), 25);
        assert_eq!(swarm.history_violation().len(), 25);
        assert!(h.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(*h.last().unwrap(), swarm.best().unwrap().value);
        // The global best is the best of the personal bests.
        let min = swarm
            .personal_bests()
            .iter()
            .map(|p| p.value)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(min, swarm.best().unwrap().value);
    }
}

case! {
    fn particles_never_leave_the_bounds() {
        let bounds = Bounds::new(vec![-1.0, 0.0, 10.0], vec![1.0, 1e-3, 20.0]).unwrap();
        // Pulls everything towards a corner outside the box, so the walls are hit often.
        let mut swarm = Swarm::new(no_stall(20, 100), bounds.clone(), 4).unwrap();
        while !swarm.is_done() {
            for x in swarm.ask() {
                for j in 0..3 {
                    assert!(x[j] >= bounds.lo[j] && x[j] <= bounds.hi[j], "{x:?}");
                }
            }
            let r: Vec<(f64, f64)> = swarm
                .ask()
                .iter()
                .map(|x| (-(x[0] + x[1] + x[2]), 0.0))
                .collect();
            swarm.tell(&r).unwrap();
        }
        assert_eq!(swarm.best().unwrap().position, bounds.hi);
    }
}

// ---------------------------------------------------------------------------------------------
// Determinism, ask/tell, serialisation, seeding
// ---------------------------------------------------------------------------------------------

case! {
    fn same_seed_gives_bit_identical_runs() {
        let a = minimise(no_stall(30, 150), cube(4, -5.12, 5.12), 42, rastrigin);
        let b = minimise(no_stall(30, 150), cube(4, -5.12, 5.12), 42, rastrigin);
        assert_eq!(
            bits(&a.best().unwrap().position),
            bits(&b.best().unwrap().position)
        );
        assert_eq!(
            a.best().unwrap().value.to_bits(),
            b.best().unwrap().value.to_bits()
        );
        assert_eq!(bits(a.history()), bits(b.history()));
        assert_eq!(a, b);

        let c = minimise(no_stall(30, 150), cube(4, -5.12, 5.12), 43, rastrigin);
        assert_ne!(bits(a.history()), bits(c.history()));
    }
}

case! {
    /// Pins the random stream and the arithmetic: the first particle's start for seed 42 on
    /// [0, 1], and the best value after a short run. If a dependency changed how ChaCha8 is
    /// seeded, or the draw order or update formula here changed, saved seeds would silently give
    /// different runs; this catches it, natively and in wasm.
    fn the_random_stream_is_pinned() {
        let swarm = Swarm::new(PsoSettings::default(), cube(1, 0.0, 1.0), 42).unwrap();
        assert_eq!(swarm.ask()[0][0].to_bits(), PINNED_FIRST_POSITION);
        let swarm = minimise(no_stall(8, 20), cube(3, -5.12, 5.12), 42, rastrigin);
        assert_eq!(swarm.best().unwrap().value.to_bits(), PINNED_BEST_AFTER_RUN);
    }
}

const PINNED_FIRST_POSITION: u64 = 4604317194420431787;
const PINNED_BEST_AFTER_RUN: u64 = 4618558526467676808;

case! {
    fn pausing_between_generations_resumes_bit_identically() {
        // A driver tells a swarm whenever its jobs come back, so a run paused after any
        // generation, and a copy of it carried on, must end where an unpaused run does. NaN
        // results and infinite values are in the state on purpose.
        let f = |x: &[f64]| {
            if x[1] > 4.0 {
                (f64::NAN, 0.0)
            } else if x[2] < -4.5 {
                (f64::INFINITY, 1.0)
            } else {
                (rastrigin(x), 0.0)
            }
        };
        let settings = no_stall(25, 120);
        let bounds = cube(4, -5.12, 5.12);

        let mut straight = Swarm::new(settings.clone(), bounds.clone(), 2024).unwrap();
        run_chunk(&mut straight, usize::MAX, f);

        let mut resumed = Swarm::new(settings, bounds, 2024).unwrap();
        for chunk in [1, 36, 50] {
            run_chunk(&mut resumed, chunk, f);
            resumed = resumed.clone();
        }
        run_chunk(&mut resumed, usize::MAX, f);

        assert_eq!(resumed.iteration(), 120);
        assert_eq!(
            bits(&straight.best().unwrap().position),
            bits(&resumed.best().unwrap().position)
        );
        assert_eq!(bits(straight.history()), bits(resumed.history()));
        assert_eq!(resumed, straight);
    }
}

case! {
    fn seeding_with_no_points_is_new_and_a_seeded_optimum_is_kept() {
        let s = PsoSettings::default();
        let b = cube(3, -5.0, 5.0);
        let plain = Swarm::new(s.clone(), b.clone(), 77).unwrap();
        let seeded = Swarm::with_seeds(s.clone(), b.clone(), 77, &[]).unwrap();
        assert_eq!(plain, seeded);

        // A point outside the box is clamped; only the seeded particles' positions change.
        let seeded = Swarm::with_seeds(s.clone(), b.clone(), 77, &[vec![0.0, 9.0, -9.0]]).unwrap();
        assert_eq!(seeded.ask()[0], vec![0.0, 5.0, -5.0]);
        assert_eq!(seeded.ask()[1..], plain.ask()[1..]);

        // Starting one particle at the exact minimum: it is the best from the first generation
        // and, being exact, it is never displaced.
        let mut swarm = Swarm::with_seeds(s, b, 77, &[vec![0.0; 3]]).unwrap();
        run_chunk(&mut swarm, 1, |x| (sphere(x), 0.0));
        assert_eq!(swarm.best().unwrap().value, 0.0);
        run_chunk(&mut swarm, usize::MAX, |x| (sphere(x), 0.0));
        assert_eq!(swarm.best().unwrap().position, vec![0.0; 3]);
        assert!(swarm.history().iter().all(|&v| v == 0.0));
        assert_eq!(swarm.stop_reason(), Some(StopReason::Stalled));
    }
}

// ---------------------------------------------------------------------------------------------
// Restart starts, the pattern-search polish and the stall guard
// ---------------------------------------------------------------------------------------------

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn a_latin_hypercube_puts_exactly_one_point_in_every_stratum() {
    let b = Bounds::new(vec![-2.0, 10.0, 0.0], vec![3.0, 11.0, 1e-3]).unwrap();
    for (n, seed) in [(1, 0), (7, 1), (40, 2)] {
        let pts = trackride::pso::latin_hypercube(&b, n, seed);
        assert_eq!(pts.len(), n);
        for j in 0..3 {
            let mut seen = vec![0; n];
            for p in &pts {
                assert!(p[j] >= b.lo[j] && p[j] <= b.hi[j]);
                let t = (p[j] - b.lo[j]) / (b.hi[j] - b.lo[j]);
                seen[((t * n as f64) as usize).min(n - 1)] += 1;
            }
            assert!(seen.iter().all(|&c| c == 1), "n {n} variable {j}: {seen:?}");
        }
        assert_eq!(pts, trackride::pso::latin_hypercube(&b, n, seed), "seeded");
    }
}

fn polish(
    bounds: &Bounds,
    start: Vec<f64>,
    f: impl Fn(&[f64]) -> (f64, f64),
    cap: usize,
) -> trackride::pso::PatternSearch {
    polish_with(bounds, start, f, cap, PollDirections::Rotating)
}

fn polish_with(
    bounds: &Bounds,
    start: Vec<f64>,
    f: impl Fn(&[f64]) -> (f64, f64),
    cap: usize,
    directions: PollDirections,
) -> trackride::pso::PatternSearch {
    let (value, violation) = f(&start);
    let start = Candidate {
        position: start,
        value,
        violation,
    };
    let mut p = trackride::pso::PatternSearch::with_directions(
        bounds.clone(),
        start,
        0.05,
        1e-6,
        cap,
        directions,
    )
    .unwrap();
    let mut last = (value, violation);
    while !p.is_done() {
        let pts = p.ask().to_vec();
        for x in &pts {
            assert_eq!(&bounds.clamp(x), x, "a poll point left the box");
        }
        let res: Vec<(f64, f64)> = pts.iter().map(|x| f(x)).collect();
        p.tell(&res).unwrap();
        let now = (p.best().value, p.best().violation);
        assert!(!better(last, now), "the polish accepted a worse point");
        last = now;
    }
    assert!(p.evaluations() <= cap);
    p
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_polish_reaches_an_interior_and_a_bound_minimum_of_a_quadratic() {
    // Minimum of Σ (x_j − c_j)² projected onto the box: c where inside, the bound where not.
    let b = cube(4, 0.0, 1.0);
    let c = [0.3, 0.71, -0.5, 1.4];
    let f = move |x: &[f64]| (x.iter().zip(&c).map(|(v, w)| (v - w) * (v - w)).sum(), 0.0);
    let p = polish(&b, vec![0.9, 0.1, 0.5, 0.5], f, 100_000);
    let want = [0.3, 0.71, 0.0, 1.0];
    for (x, w) in p.best().position.iter().zip(want) {
        assert!((x - w).abs() < 1e-5, "{:?}", p.best().position);
    }
    assert!(p.moves() > 0 && p.best().value < p.start_value());
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_polish_never_leaves_the_feasible_region_and_stops_at_its_budget() {
    // Minimise x + y subject to x + y ≥ 1 (violation 1 − x − y): the optimum is the segment.
    let b = cube(2, 0.0, 1.0);
    let f = |x: &[f64]| (x[0] + x[1], (1.0 - x[0] - x[1]).max(0.0));
    let p = polish(&b, vec![0.9, 0.8], f, 100_000);
    assert!(p.best().violation <= 0.0);
    assert!((p.best().value - 1.0).abs() < 1e-5, "{}", p.best().value);
    let p = polish(&b, vec![0.9, 0.8], f, 9);
    assert_eq!(p.evaluations(), 9);
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_compass_polish_still_reaches_both_quadratic_minima() {
    let b = cube(4, 0.0, 1.0);
    let c = [0.3, 0.71, -0.5, 1.4];
    let f = move |x: &[f64]| (x.iter().zip(&c).map(|(v, w)| (v - w) * (v - w)).sum(), 0.0);
    let p = polish_with(
        &b,
        vec![0.9, 0.1, 0.5, 0.5],
        f,
        100_000,
        PollDirections::Compass,
    );
    for (x, w) in p.best().position.iter().zip([0.3, 0.71, 0.0, 1.0]) {
        assert!((x - w).abs() < 1e-5, "{:?}", p.best().position);
    }
    assert_eq!((p.rotations(), p.model_moves()), (0, 0));
}

/// An optimum on a constraint boundary that runs along no axis: minimise y − 0.9 x subject to
/// y ≥ x (violation x − y) in the unit square. On the boundary U = 0.1 x, so the minimum is
/// (0, 0) with value 0. From the boundary point (0.8, 0.8) every axis move is worse (−x, +y)
/// or infeasible (+x, −y), at every step size: the compass cannot move at all. The
/// rotating polish's model step goes along the boundary.
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_polish_follows_a_diagonal_constraint_boundary_that_stops_the_compass() {
    let b = cube(2, 0.0, 1.0);
    let f = |x: &[f64]| (x[1] - 0.9 * x[0], (x[0] - x[1]).max(0.0));
    let compass = polish_with(&b, vec![0.8, 0.8], f, 2_000, PollDirections::Compass);
    assert_eq!(
        compass.moves(),
        0,
        "the compass found a move: the test lost its point"
    );
    let p = polish(&b, vec![0.8, 0.8], f, 2_000);
    assert!(p.best().violation <= 0.0);
    assert!(
        p.best().value < 1e-4,
        "stopped at {:?}, U = {}",
        p.best().position,
        p.best().value
    );
    assert!(p.model_moves() > 0);
}

/// A narrow valley along the diagonal: f = (x − y)²·10⁴ + (x + y − 1)², minimum at
/// (0.5, 0.5). Along an axis the valley is 10⁻² wide, so the compass creeps down it at a tiny
/// step; the rotating polish turns its directions along the valley and gets far closer on
/// the same budget.
#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_polish_turns_into_a_diagonal_valley() {
    let b = cube(2, 0.0, 1.0);
    let f = |x: &[f64]| {
        let (u, v) = (x[0] - x[1], x[0] + x[1] - 1.0);
        (1e4 * u * u + v * v, 0.0)
    };
    let start = vec![0.9, 0.88];
    let compass = polish_with(&b, start.clone(), f, 200, PollDirections::Compass);
    let p = polish(&b, start, f, 200);
    assert!(
        p.best().value < 1e-6,
        "U = {} at {:?}",
        p.best().value,
        p.best().position
    );
    assert!(
        p.best().value < 1e-3 * compass.best().value,
        "{} vs the compass's {}",
        p.best().value,
        compass.best().value
    );
    // The basis stays orthonormal through its turns.
    let q = p.basis();
    for i in 0..2 {
        for j in 0..2 {
            let d: f64 = q[i].iter().zip(&q[j]).map(|(a, c)| a * c).sum();
            assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
}

#[cfg_attr(not(target_arch = "wasm32"), test)]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
fn the_stall_guard_keeps_an_exploring_swarm_running() {
    let settings = PsoSettings {
        max_iterations: 101,
        stall_iterations: 10,
        ..PsoSettings::default()
    };
    let mut plain = Swarm::new(settings.clone(), cube(2, -1.0, 1.0), 0).unwrap();
    assert_eq!(run_chunk(&mut plain, 1000, |_| (1.0, 0.0)), 11);
    let mut guarded = Swarm::new(settings, cube(2, -1.0, 1.0), 0)
        .unwrap()
        .with_stall_guard();
    // Half way down the schedule is the move after generation 51 (inertia 0.65): the window
    // may only close there.
    assert_eq!(run_chunk(&mut guarded, 1000, |_| (1.0, 0.0)), 51);
    assert_eq!(guarded.stop_reason(), Some(StopReason::Stalled));
    let s = guarded.settings();
    assert!(s.inertia(50) <= 0.5 * (s.inertia_start + s.inertia_end) + 1e-12);
    assert!(s.inertia(49) > 0.5 * (s.inertia_start + s.inertia_end));
    assert!(guarded.has_stall_guard() && !plain.has_stall_guard());
}

/// The front-wheel rule in miniature: minimise `d1` subject to `d2 ≤ d1`, with
/// `d1 = 1 + (x − 0.8)² + y²` and `d2 = 1 + (x − 0.2)² + (y − 0.1)²`. `d1`'s own minimum
/// (0.8, 0) breaks the rule, so the optimum lies on the line `d1 = d2`, `y = 6x − 2.95`:
/// minimising `(x − 0.8)² + y²` along it gives (0.5, 0.05), `d1 = 1.0925`, with the
/// multiplier λ = 0.5 (`∇d1 + λ(∇d2 − ∇d1) = 0`: −0.6 + 1.2λ = 0). Returns the polish's
/// final centre under `penalty` and the best feasible point it rated.
fn travel_rule_polish(penalty: f64) -> (Vec<f64>, (f64, f64, Vec<f64>)) {
    use trackride::pso::{penalised, PatternSearch};
    let rate = |p: &[f64]| {
        let d1 = 1.0 + (p[0] - 0.8).powi(2) + p[1].powi(2);
        let d2 = 1.0 + (p[0] - 0.2).powi(2) + (p[1] - 0.1).powi(2);
        (d1, (d2 - d1).max(0.0))
    };
    let bounds = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let x0 = vec![0.3, 0.5];
    let r0 = rate(&x0);
    assert_eq!(r0.1, 0.0, "the start is feasible");
    let (value, violation) = penalised(r0, Some(penalty));
    let start = Candidate {
        position: x0.clone(),
        value,
        violation,
    };
    let mut p = PatternSearch::new(bounds, start, 0.05, 1e-9, 20_000).unwrap();
    let mut best = (r0.0, r0.1, x0);
    while !p.is_done() {
        let points = p.ask().to_vec();
        let rated: Vec<(f64, f64)> = points.iter().map(|x| rate(x)).collect();
        for (x, r) in points.iter().zip(&rated) {
            if better(*r, (best.0, best.1)) {
                best = (r.0, r.1, x.clone());
            }
        }
        let ranked: Vec<(f64, f64)> = rated.iter().map(|&r| penalised(r, Some(penalty))).collect();
        p.tell(&ranked).unwrap();
    }
    (p.best().position.clone(), best)
}

case! {
    /// The exact penalty a free-mode PI2 search ranks by: with a weight above the multiplier
    /// (2 > 0.5) the penalised minimum is the constrained one, and the best feasible design
    /// is there; with a weight below it (0.25) the penalised minimum lies where the rule is
    /// broken, at the minimum of 0.75·d1 + 0.25·d2, (0.65, 0.025).
    fn an_exact_penalty_finds_the_constrained_minimum_and_a_weak_one_does_not() {
        let (centre, (d1, violation, x)) = travel_rule_polish(2.0);
        assert_eq!(violation, 0.0);
        assert!((d1 - 1.0925).abs() < 1e-6, "d1 {d1} at {x:?}");
        assert!((x[0] - 0.5).abs() < 1e-3 && (x[1] - 0.05).abs() < 1e-3, "{x:?}");
        assert!((centre[0] - 0.5).abs() < 1e-3 && (centre[1] - 0.05).abs() < 1e-3, "{centre:?}");
        let (weak, _) = travel_rule_polish(0.25);
        assert!(
            (weak[0] - 0.65).abs() < 1e-3 && (weak[1] - 0.025).abs() < 1e-3,
            "a penalty below the multiplier ends at {weak:?}"
        );
    }
}
