#![cfg(not(target_arch = "wasm32"))]
//! The fast steady evaluator against the straightforward per-harmonic sum it replaced, and
//! against the time-domain run: random allocations in all three allocation modes, and the
//! corners of Table 4's box. Plus the bound on the work of settling maxima.

use num_complex::Complex64;
use proptest::prelude::*;
use trackride::indexes::Constraints;
use trackride::objective::Mode;
use trackride::response::steady::{response_at, SETTLE_MIN};
use trackride::response::{Conditions, Evaluator, Summary};
use trackride::road::{Road, RoadSetup};
use trackride::setup::Setup;
use trackride::vehicle::{Allocation, Vehicle};

mod common;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn rms_of(s: &Summary) -> [f64; 5] {
    [
        s.acc1_rms_m_per_s2,
        s.relvel1_rms_m_per_s,
        s.pitch_acc_rms_rad_per_s2,
        s.fd1_rms_n,
        s.cg_acc_rms_m_per_s2,
    ]
}

/// Fast and reference agree: RMS to 1e-12, maxima to 1e-9 relative, hits exactly.
fn assert_agree(ev: &Evaluator, a: &Allocation, limit: Option<f64>) {
    let plan = ev.plan();
    let fast = plan.evaluate(a, limit);
    let reference = plan.evaluate_reference(&ev.vehicle, a, limit);
    for (f, r) in rms_of(&fast).iter().zip(rms_of(&reference)) {
        assert!(rel(*f, r) < 1e-12, "RMS {f} vs reference {r}");
    }
    for (i, (f, r)) in fast
        .disp_max_m
        .iter()
        .zip(&reference.disp_max_m)
        .enumerate()
    {
        assert!(
            rel(*f, *r) < 1e-9,
            "wheel {} max {f} vs reference {r}",
            i + 1
        );
    }
    assert_eq!(fast.limit_hits, reference.limit_hits);
    // A batch gives each allocation the bits a single call gives it.
    let batch = ev.evaluate_batch(std::slice::from_ref(a));
    assert_eq!(batch[0].as_ref().unwrap(), &ev.evaluate(a).unwrap());
    assert_objective_agrees(ev, a, limit);
}

/// The objective-only evaluation a search calls gives the full evaluation's indexes, ride
/// metrics and violation bit for bit, with and without the front-wheel rule and the travel
/// limit; each wheel's entry is its exact maximum or a bound at least that maximum, and a
/// bound only where it proves the wheel adds nothing to the violation.
fn assert_objective_agrees(ev: &Evaluator, a: &Allocation, limit: Option<f64>) {
    for front_wheel_rule in [true, false] {
        let c = Constraints {
            front_wheel_rule,
            travel_limit_m: limit,
            ..ev.constraints.clone()
        };
        let ev = Evaluator::new(&ev.vehicle, &ev.conditions, &c).unwrap();
        let full = ev.evaluate(a).unwrap();
        let objective = ev.evaluate_objective(a).unwrap();
        let batch = ev.evaluate_objective_batch(std::slice::from_ref(a));
        assert_eq!(batch[0].as_ref().unwrap(), &objective);
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&objective.pi), bits(&full.pi));
        assert_eq!(objective.violation.to_bits(), full.violation.to_bits());
        assert_eq!(objective.ride, full.ride);
        let v = &ev.vehicle;
        for (i, (&o, &f)) in objective.max_disp.iter().zip(&full.max_disp).enumerate() {
            if o.to_bits() == f.to_bits() {
                assert_eq!(objective.limit_hits[i], full.limit_hits[i]);
                continue;
            }
            assert!(o >= f, "wheel {}: bound {o} below its maximum {f}", i + 1);
            assert!(i != 0, "wheel 1's maximum is an index");
            assert_eq!(objective.limit_hits[i], 0);
            if front_wheel_rule {
                let front = v.front_wheel(v.wheels[i].side());
                assert_ne!(i, front);
                assert!(o <= full.max_disp[front], "wheel {}", i + 1);
            }
            if let Some(t) = limit {
                assert!(o <= t, "wheel {}", i + 1);
            }
        }
    }
}

/// Table 4's box in a mode: every corner of a two-group subspace (ks and cs at their
/// bounds), with the other groups at the opposite bounds.
fn corners(setup: &Setup) -> Vec<Allocation> {
    let b = setup.design.bounds(&setup.vehicle);
    let g = b.lo.len() / 2;
    let mut out = Vec::new();
    for mask in 0..4u32 {
        let x: Vec<f64> = (0..2 * g)
            .map(|d| {
                let bit = if d < g { mask & 1 } else { (mask >> 1) & 1 };
                let flip = (d % g) % 2 == 1;
                if (bit == 1) != flip {
                    b.hi[d]
                } else {
                    b.lo[d]
                }
            })
            .collect();
        out.push(setup.design.allocation(&setup.vehicle, &x));
    }
    out
}

#[test]
fn the_fast_evaluator_matches_the_reference_at_the_corners_of_every_mode() {
    for mode in [Mode::Symmetric, Mode::Free, Mode::Uniform] {
        let mut setup = Setup::default();
        setup.design.mode = mode;
        let ev = Evaluator::new(&setup.vehicle, &setup.conditions, &setup.constraints).unwrap();
        for a in corners(&setup) {
            assert_agree(&ev, &a, None);
            assert_agree(&ev, &a, Some(0.03));
        }
    }
}

/// Wheels whose tyres or masses differ share no terms of the solve even where their
/// suspensions are equal (left and right of an axle in symmetric mode, every wheel in
/// uniform mode): with one right wheel's tyre stiffer and another right wheel heavier, the
/// fast evaluator still agrees with the reference sum.
#[test]
fn equal_suspensions_on_unlike_wheels_still_match_the_reference() {
    for mode in [Mode::Symmetric, Mode::Uniform] {
        let mut setup = Setup::default();
        setup.design.mode = mode;
        let right: Vec<usize> = (0..setup.vehicle.wheels.len())
            .filter(|&i| setup.vehicle.wheels[i].side() == trackride::vehicle::Side::Right)
            .collect();
        setup.vehicle.wheels[right[0]].tyre_stiffness_n_per_m *= 1.3;
        setup.vehicle.wheels[right[2]].mass_kg *= 1.2;
        let ev = Evaluator::new(&setup.vehicle, &setup.conditions, &setup.constraints).unwrap();
        for a in corners(&setup) {
            assert_agree(&ev, &a, None);
        }
    }
}

/// The steady state of a lone tone is `|Y| sin(ωt + φ)`: over a window of thousands of
/// periods every grid peak ties, and the maximum is `|Y|`. Settling used to refine every one
/// of them (about 70 000 per wheel, seconds a call); the proven ceiling stops it at once.
#[test]
fn a_lone_tone_settles_its_maximum_in_a_bounded_number_of_refinements() {
    let v = Vehicle::default();
    let a = Allocation::baseline(&v);
    let c = Conditions {
        road: RoadSetup {
            harmonics: 1,
            ..RoadSetup::default()
        },
        speed_kmh: 150.0,
        min_window_s: 600.0,
        ..Conditions::default()
    };
    let ev = Evaluator::new(&v, &c, &Constraints::default()).unwrap();
    let (summary, work) = ev.plan().evaluate_in(&mut Default::default(), &a, None);
    let road = Road::new(&c.road, v.rut_distance_m, c.seed);
    let delays = v.delay_distances_m();
    let omega = 2.0 * std::f64::consts::PI * c.speed_m_per_s() * road.n_cycles_per_m[0];
    let q: Vec<Complex64> = (0..v.wheel_count())
        .map(|i| road.wheel_amplitude(v.wheels[i].ly_m > 0.0, delays[i], 0))
        .collect();
    let (u, xt) = response_at(&v, &a, omega, &q);
    for (i, wh) in v.wheels.iter().enumerate() {
        let amplitude = (xt[i] - (u[0] + u[1] * wh.lz_m + u[2] * wh.ly_m)).norm();
        assert!(
            rel(summary.disp_max_m[i], amplitude) < 1e-11,
            "wheel {}: max {} vs amplitude {amplitude}",
            i + 1,
            summary.disp_max_m[i]
        );
        assert!(work[i] <= 2, "wheel {}: {} refinements", i + 1, work[i]);
    }
}

/// Whatever ties, no wheel's settling exceeds its budget.
#[test]
fn settling_never_exceeds_its_budget() {
    let v = Vehicle::default();
    for harmonics in [2, 3, 8] {
        let c = Conditions {
            road: RoadSetup {
                harmonics,
                ..RoadSetup::default()
            },
            speed_kmh: 150.0,
            min_window_s: 600.0,
            ..Conditions::default()
        };
        let ev = Evaluator::new(&v, &c, &Constraints::default()).unwrap();
        let (_, work) =
            ev.plan()
                .evaluate_in(&mut Default::default(), &Allocation::baseline(&v), None);
        let budget = (trackride::response::steady::SETTLE_WORK / harmonics).max(SETTLE_MIN);
        assert!(work.iter().all(|&w| w <= budget), "{harmonics}: {work:?}");
    }
}

fn mode_strategy() -> impl Strategy<Value = Mode> {
    prop_oneof![Just(Mode::Symmetric), Just(Mode::Free), Just(Mode::Uniform)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: common::proptest_seed(), ..ProptestConfig::default() })]

    /// Random allocations in every mode, speeds and seeds: fast = reference.
    #[test]
    fn the_fast_evaluator_matches_the_reference_on_random_allocations(
        mode in mode_strategy(),
        unit in proptest::collection::vec(0.0f64..=1.0, 24),
        speed_kmh in 10.0f64..120.0,
        seed in 0u64..1000,
        limit in proptest::option::of(0.01f64..0.08),
    ) {
        let mut setup = Setup::default();
        setup.design.mode = mode;
        setup.conditions.speed_kmh = speed_kmh;
        setup.conditions.seed = seed;
        let b = setup.design.bounds(&setup.vehicle);
        let x: Vec<f64> = (0..b.lo.len()).map(|d| b.lo[d] + unit[d] * (b.hi[d] - b.lo[d])).collect();
        let a = setup.design.allocation(&setup.vehicle, &x);
        let ev = Evaluator::new(&setup.vehicle, &setup.conditions, &setup.constraints).unwrap();
        assert_agree(&ev, &a, limit);
    }
}

/// The fast evaluator against the time-domain run at the corners of the box in every mode,
/// with the settling sized to the slowest mode (the SPEC §4 tolerance: 1 % RMS, 2 % maxima).
#[test]
fn the_fast_evaluator_agrees_with_the_time_domain_run_at_the_corners() {
    for mode in [Mode::Symmetric, Mode::Free, Mode::Uniform] {
        let mut setup = Setup::default();
        setup.design.mode = mode;
        setup.conditions.settle_s = 40.0;
        let ev = Evaluator::new(&setup.vehicle, &setup.conditions, &setup.constraints).unwrap();
        for a in corners(&setup).into_iter().take(2) {
            let steady = ev.evaluate(&a).unwrap();
            let (timed, _) = ev.simulate(&a, 0).unwrap();
            for j in [0, 2, 3, 4] {
                assert!(
                    rel(timed.pi[j], steady.pi[j]) < 0.01,
                    "{mode:?} PI{}: time {} steady {}",
                    j + 1,
                    timed.pi[j],
                    steady.pi[j]
                );
            }
            for i in 0..setup.vehicle.wheel_count() {
                assert!(
                    rel(timed.max_disp[i], steady.max_disp[i]) < 0.02,
                    "{mode:?} wheel {}",
                    i + 1
                );
            }
        }
    }
}

/// A generation rated at once (one scratch space for the batch) gives every allocation the
/// bits a call of its own gives it: 40 allocations spread over each mode's box
/// (corners included, so some wheels need their exact maximum and others are settled by
/// their bound), with and without the front-wheel rule and with a travel limit the spread
/// reaches, and an allocation the vehicle refuses in the middle, which keeps its place.
/// Each also gets the full evaluation's indexes and violation.
#[test]
fn a_generation_rated_at_once_gives_each_allocation_its_own_bits() {
    for mode in [Mode::Symmetric, Mode::Free, Mode::Uniform] {
        let mut setup = Setup::default();
        setup.design.mode = mode;
        let mut generation = trackride::response::steady::bench_generation(&setup);
        generation.extend(corners(&setup));
        let mut refused = generation[7].clone();
        refused.ks_n_per_m[3] = -1.0;
        generation.insert(7, refused);
        for (front_wheel_rule, travel_limit_m) in [(true, None), (false, None), (true, Some(0.03))]
        {
            let c = Constraints {
                front_wheel_rule,
                travel_limit_m,
                ..setup.constraints.clone()
            };
            let ev = Evaluator::new(&setup.vehicle, &setup.conditions, &c).unwrap();
            let batch = ev.evaluate_objective_batch(&generation);
            assert_eq!(batch.len(), generation.len());
            for (k, (rated, a)) in batch.iter().zip(&generation).enumerate() {
                match (rated, ev.evaluate_objective(a)) {
                    (Ok(b), Ok(single)) => {
                        assert_eq!(b, &single, "{mode:?}, allocation {k}");
                        // And the full evaluation's indexes and violation, which scans
                        // every wheel of its own.
                        let full = ev.evaluate(a).unwrap();
                        assert_eq!((b.pi, b.violation), (full.pi, full.violation));
                    }
                    (Err(b), Err(single)) => assert_eq!(b.to_string(), single.to_string()),
                    (b, single) => panic!("allocation {k}: batch {b:?}, alone {single:?}"),
                }
            }
            assert!(batch[7].is_err(), "the refused allocation keeps its place");
        }
    }
}
