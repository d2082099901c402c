#![cfg(not(target_arch = "wasm32"))]
//! The watchdog: random set-ups across every validated range (masses, inertias, wheel counts
//! and positions, tyres, spectra, bands, speeds, steps, windows), in all three allocation
//! modes, at the corners of the design box, with uniform allocations and identical wheels.
//! Every `evaluate`, `simulate`, `report` and small study must come back with finite numbers,
//! or validation must refuse the set-up naming a field.
//!
//! Each call runs on its own thread; the test waits for it with a deadline, so a hang fails
//! the case instead of freezing the suite. The numeric code holds no clock. The deadlines
//! are generous (this is a hang detector on a shared, busy machine, not a benchmark: the
//! rates are measured by `trackride bench`), and `TRACKRIDE_WATCHDOG_S` scales them.

use proptest::prelude::*;
use std::time::Duration;
use trackride::duty::{Aggregate, Condition, DutyCycle, DutyEvaluator, DutyRoad, MAX_CONDITIONS};
use trackride::front::{FrontDriver, FrontReport, FrontSettings, ModelRater, Rater, MIN_POINTS};
use trackride::indexes::{ExtraIndex, Indexes, RideLimit as RideLimitConstraint};
use trackride::model::Mode as ModalMode;
use trackride::objective::Mode;
use trackride::pso::{SearchMethod, SearchSettings};
use trackride::response::{Conditions, Evaluator, Method};
use trackride::ride::ride_limit::{self, ride_limited_speed, RideLimit};
use trackride::ride::shock::{self, obstacle_response, shock_limited_speed, ShockSetup};
use trackride::ride::RideMetrics;
use trackride::road::{GjbRoad, IsoClass, RoadSetup, Spectrum, MAX_HARMONICS};
use trackride::setup::Setup;
use trackride::study::StudyReport;
use trackride::vehicle::{
    Allocation, Vehicle, Wheel, BODY_MASS_KG, GYRATION_RADIUS_M, RUT_DISTANCE_M,
    TYRE_STIFFNESS_N_PER_M, WHEEL_MASS_KG,
};

mod common;

/// [`common::within`]; with `WATCHDOG_DEBUG` set, prints how long each call took.
fn within<T: Send + 'static>(
    limit: Duration,
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let t0 = std::time::Instant::now();
    let out = common::within(limit, what, f);
    if std::env::var("WATCHDOG_DEBUG").is_ok() {
        eprintln!("took {:>9.3} s: {what}", t0.elapsed().as_secs_f64());
    }
    out
}

/// Deadline of one steady evaluation (s), times the slack of a loaded machine.
fn deadline_s(base: f64) -> Duration {
    let scale = std::env::var("TRACKRIDE_WATCHDOG_S")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(20.0);
    Duration::from_secs_f64(base * scale)
}

/// Log-uniform in `[lo, hi]`, with the ends themselves drawn often.
fn spread(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        1 => Just(lo),
        1 => Just(hi),
        4 => (lo.ln()..=hi.ln()).prop_map(f64::exp),
    ]
}

fn side(n: usize, ly: f64) -> impl Strategy<Value = Vec<(f64, f64)>> {
    (0.5..20.0f64, -3.0..3.0f64).prop_map(move |(wheelbase, centre)| {
        (0..n)
            .map(|j| {
                let lz = centre + wheelbase / 2.0 - j as f64 * wheelbase / (n - 1) as f64;
                (lz, ly)
            })
            .collect()
    })
}

/// Any vehicle validation accepts (within 2..=8 wheels a side to keep the cases cheap;
/// 16 a side is the only larger count, and it changes nothing but the sizes), sometimes
/// with identical wheels.
fn vehicle() -> impl Strategy<Value = Vehicle> {
    (
        2..=8usize,
        prop_oneof![3 => Just(None), 1 => (2..=8usize).prop_map(Some)],
        spread(BODY_MASS_KG.0, BODY_MASS_KG.1),
        spread(GYRATION_RADIUS_M.0, GYRATION_RADIUS_M.1),
        spread(GYRATION_RADIUS_M.0, GYRATION_RADIUS_M.1),
        spread(RUT_DISTANCE_M.0, RUT_DISTANCE_M.1),
        spread(0.1, 5.0),
        any::<bool>(),
    )
        .prop_flat_map(|(nl, nr, ms, rp, rr, rut, ly, identical)| {
            // Equal counts half the time, so the symmetric mode is not mostly refused.
            let nr = nr.unwrap_or(nl);
            let n = nl + nr;
            (
                side(nl, ly),
                side(nr, -ly),
                prop::collection::vec(
                    (
                        spread(WHEEL_MASS_KG.0, WHEEL_MASS_KG.1),
                        spread(TYRE_STIFFNESS_N_PER_M.0, TYRE_STIFFNESS_N_PER_M.1),
                        prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64],
                    ),
                    n,
                ),
                Just((ms, rp, rr, rut, identical)),
            )
        })
        .prop_map(|(left, right, tyres, (ms, rp, rr, rut, identical))| {
            let wheels = left
                .iter()
                .chain(&right)
                .enumerate()
                .map(|(i, &(lz_m, ly_m))| {
                    let (mass_kg, kt, ct_share) = tyres[if identical { 0 } else { i }];
                    Wheel {
                        lz_m,
                        ly_m,
                        mass_kg,
                        tyre_stiffness_n_per_m: kt,
                        // A share of critical damping 2√(kt·mt), the validated maximum.
                        tyre_damping_ns_per_m: ct_share * 2.0 * (kt * mass_kg).sqrt() * 0.999,
                    }
                })
                .collect();
            Vehicle {
                body_mass_kg: ms,
                pitch_inertia_kg_m2: ms * rp * rp,
                roll_inertia_kg_m2: ms * rr * rr,
                rut_distance_m: rut,
                wheels,
            }
        })
}

fn spectrum() -> impl Strategy<Value = Spectrum> {
    prop_oneof![
        prop::sample::select(GjbRoad::ALL.to_vec()).prop_map(|road| Spectrum::Gjb { road }),
        prop::sample::select(IsoClass::ALL.to_vec()).prop_map(|class| Spectrum::Iso { class }),
        (spread(1e-9, 1e-3), spread(0.01, 10.0), 0.5..=4.0f64).prop_map(|(g0_m3, n0, w)| {
            Spectrum::PowerLaw {
                g0_m3,
                n0_cycles_per_m: n0,
                waviness: w,
            }
        }),
        (spread(1e-4, 0.3), spread(0.01, 100.0)).prop_map(|(sigma_m, alpha_per_m)| {
            Spectrum::Rational {
                sigma_m,
                alpha_per_m,
            }
        }),
    ]
}

fn conditions() -> impl Strategy<Value = Conditions> {
    (
        spectrum(),
        prop_oneof![Just(1usize), Just(2), 1..=400usize, Just(MAX_HARMONICS)],
        spread(1e-3, 10.0),
        spread(1e-3, 20.0),
        spread(1.0, 150.0),
        (
            // The finest steps only at the end of the range: most of them make runs longer
            // than validation accepts, so the case would only test that refusal.
            prop_oneof![1 => Just(1e-5), 5 => spread(2e-4, 0.01)],
            // The longest window with a fine step is more steps than validation accepts.
            prop_oneof![1 => Just(600.0), 4 => spread(1.0, 120.0)],
            0.0..=100.0f64,
            0.0..=60.0f64,
        ),
    )
        .prop_map(
            |(spectrum, harmonics, a, b, speed_kmh, (dt, win, fade, settle))| {
                let (lo, hi) = if a < b { (a, b) } else { (b, a * 1.5) };
                // A single harmonic over a long window at high speed makes every grid peak of
                // the maxima tie: the refinement work must stay bounded there too.
                let min_window_s = win;
                Conditions {
                    road: RoadSetup {
                        spectrum,
                        harmonics,
                        n_lo_cycles_per_m: lo,
                        n_hi_cycles_per_m: hi,
                    },
                    speed_kmh,
                    seed: 3,
                    time_step_s: dt,
                    min_window_s,
                    fade_m: fade,
                    settle_s: settle,
                }
            },
        )
}

/// A suspension stiffness bound (N/m): the ends of the accepted range, anywhere in it, and
/// most often within a decade of a real vehicle's (Table 4: 8.16e4 to 3.39e5).
fn stiffness() -> impl Strategy<Value = f64> {
    prop_oneof![2 => spread(1e3, 1e8), 1 => spread(1e4, 1e7)]
}

/// A suspension damping bound (N s/m), drawn as [`stiffness`] is (Table 4: 4.08e3 to
/// 1.65e5). Far outside the real range the slowest motion takes longer to settle than any run
/// (a lightly damped body below, an overdamped creep above): validation refuses those by
/// name, and the tests check that; the rest of the draws test what is accepted.
fn damping() -> impl Strategy<Value = f64> {
    prop_oneof![2 => spread(1e3, 1e7), 3 => spread(4e3, 1e6)]
}

fn setup() -> impl Strategy<Value = Setup> {
    (
        vehicle(),
        conditions(),
        prop::sample::select(vec![Mode::Symmetric, Mode::Free, Mode::Uniform]),
        (stiffness(), stiffness()),
        (damping(), damping()),
        any::<bool>(),
        search(),
        extras(),
    )
        .prop_map(
            |(
                vehicle,
                conditions,
                mode,
                (k1, k2),
                (c1, c2),
                limit,
                search,
                (extra, ride_limits),
            )| {
                let mut s = Setup {
                    vehicle,
                    conditions,
                    ..Setup::default()
                };
                s.design.mode = mode;
                let distinct = |a: f64, b: f64, top: f64| {
                    let (lo, hi) = (a.min(b), a.max(b));
                    if hi > lo {
                        [lo, hi]
                    } else if hi < top {
                        [lo, top.min(hi * 1.5)]
                    } else {
                        [lo / 1.5, hi]
                    }
                };
                s.design.ks_bounds_n_per_m = distinct(k1, k2, 1e8);
                s.design.cs_bounds_ns_per_m = distinct(c1, c2, 1e7);
                s.design.baseline_ks_n_per_m = k1;
                s.design.baseline_cs_ns_per_m = c1;
                s.constraints.travel_limit_m = limit.then_some(0.05);
                s.constraints.ride_limits = ride_limits;
                s.extra.indexes = extra;
                s.settle_version();
                let (search, particles, iterations, with_starts) = search;
                s.search = search;
                s.pso.particles = particles;
                s.pso.max_iterations = iterations;
                if with_starts {
                    // A continued study's starts: the box's corners and a point inside it,
                    // as many as the swarm holds.
                    let mut starts = allocations(&s);
                    starts.truncate(particles);
                    s.search.starts = starts;
                }
                s.study.history_points = 10;
                s
            },
        )
}

/// How the study searches, and its swarm size: either method, any restart count a small
/// swarm can afford, any search length, and evaluation budgets from the least accepted upwards
/// (a length that takes the budget past the largest one is refused by name). One draw in
/// four is a swarm of 200 on a budget of 1 000 to 4 000: below about 1 500 the budget cannot
/// hold one generation of every search and the study must refuse it by name; above, the
/// budget binds, and the study must still keep to it. One draw in three continues a study
/// (`search.starts`, see the setup).
fn search() -> impl Strategy<Value = (SearchSettings, usize, usize, bool)> {
    let small = (
        prop::sample::select(vec![SearchMethod::Robust, SearchMethod::Paper]),
        prop_oneof![Just(1usize), Just(3), 1..=6usize],
        prop_oneof![
            2 => Just(1_000usize),
            3 => spread(1e3, 1e8).prop_map(|b| b as usize),
        ],
        (3..=6usize, 2..=4usize),
    );
    let tight = (
        Just(SearchMethod::Robust),
        1..=2usize,
        1_000..=4_000usize,
        Just((200usize, 4usize)),
    );
    (
        prop_oneof![3 => small, 1 => tight],
        prop_oneof![Just(0usize), 1..=100usize],
        prop_oneof![3 => Just(1usize), 1 => 1..=8usize],
        prop_oneof![2 => Just(false), 1 => Just(true)],
    )
        .prop_map(
            |((method, restarts, budget, (particles, iterations)), polish, length, starts)| {
                let search = SearchSettings {
                    method,
                    restarts,
                    budget_evaluations: budget,
                    polish_evaluations_per_variable: polish,
                    length,
                    ..SearchSettings::default()
                };
                (search, particles, iterations, starts)
            },
        )
}

/// Extra study indexes (none, one or both ride metrics, in either order) and ride limits
/// anywhere in their accepted ranges, the tightest included.
fn extras() -> impl Strategy<Value = (Vec<ExtraIndex>, Vec<RideLimitConstraint>)> {
    let limit =
        (prop::sample::select(ExtraIndex::ALL.to_vec()), 0.0..=1.0f64).prop_map(|(metric, t)| {
            let hi = match metric {
                ExtraIndex::Aw => 100.0,
                ExtraIndex::Power => 1e4,
            };
            // Log-uniform over (1e-6·hi, hi]: from a limit no design meets to none it misses.
            RideLimitConstraint {
                metric,
                max: hi * 1e-6f64.powf(1.0 - t),
            }
        });
    (
        prop_oneof![
            3 => Just(Vec::new()),
            1 => prop::sample::subsequence(ExtraIndex::ALL.to_vec(), 1..=2).prop_shuffle(),
        ],
        prop_oneof![2 => Just(Vec::new()), 1 => prop::collection::vec(limit, 1..=2)],
    )
}

fn check_indexes(ix: &Indexes, what: &str) {
    assert!(ix.pi.iter().all(|p| p.is_finite()), "{what}: {:?}", ix.pi);
    assert!(ix.max_disp.iter().all(|d| d.is_finite()), "{what}");
    assert!(ix.violation.is_finite() && ix.violation >= 0.0, "{what}");
    assert!(ix.cg_acc_rms.is_finite(), "{what}");
}

fn check_modes(modes: &[ModalMode]) {
    assert!(!modes.is_empty());
    assert!(modes
        .iter()
        .all(|m| m.freq_hz.is_finite() && m.damping_ratio.is_finite()));
}

/// The design box's four corners and one allocation from inside it.
fn allocations(s: &Setup) -> Vec<Allocation> {
    let [k0, k1] = s.design.ks_bounds_n_per_m;
    let [c0, c1] = s.design.cs_bounds_ns_per_m;
    let n = s.vehicle.wheel_count();
    let mut out: Vec<Allocation> = [(k0, c0), (k0, c1), (k1, c0), (k1, c1)]
        .iter()
        .map(|&(k, c)| Allocation::uniform(n, k, c))
        .collect();
    let groups = s.design.groups(&s.vehicle);
    let g = groups.len();
    let x: Vec<f64> = (0..2 * g)
        .map(|j| {
            let t = ((j * 7919) % 13) as f64 / 12.0;
            if j < g {
                k0 + t * (k1 - k0)
            } else {
                c0 + t * (c1 - c0)
            }
        })
        .collect();
    out.push(s.design.allocation(&s.vehicle, &x));
    out
}

/// Evaluations a study spent on its optima: every search, polish and repair.
fn spent(r: &StudyReport) -> usize {
    r.singles
        .iter()
        .chain(r.extra_singles.iter())
        .flatten()
        .chain(r.equal.iter())
        .chain(r.expert.iter())
        .map(|o| o.evaluations)
        .sum()
}

/// A small study of `s` (`conditions` steady evaluations per rating) returns within its
/// bound with finite numbers and, searching robustly, within its evaluation budget; or it is
/// refused by name: a road that gives the baseline no motion (a flat road), or a budget too
/// small for one generation of every restart.
fn check_study(s: &Setup, conditions: usize) {
    let s2 = s.clone();
    let report = within(
        deadline_s(60.0 * conditions as f64),
        "a small study",
        move || trackride::study::run_serial(&s2),
    );
    match report {
        Ok(r) => {
            assert!(r.complete);
            assert!(
                r.baseline.pi.iter().all(|p| p.is_finite())
                    && r.baseline.max_disp.iter().all(|d| d.is_finite())
                    && r.baseline.violation.is_finite(),
                "study baseline {:?}",
                r.baseline.pi
            );
            let optima = r.singles.iter().chain(r.extra_singles.iter()).flatten();
            for o in optima.chain(r.equal.iter()).chain(r.expert.iter()) {
                assert!(
                    o.pi.iter().all(|p| p.is_finite()) && o.value.is_finite(),
                    "{:?}",
                    o.pi
                );
                assert!(o.ks.iter().chain(&o.cs).all(|x| x.is_finite() && *x > 0.0));
            }
            if let Some(t) = &r.table3 {
                let json = serde_json::to_string(t).unwrap();
                assert!(
                    !json.contains("null"),
                    "Table 3 has a non-finite entry: {json}"
                );
            }
            if std::env::var("WATCHDOG_DEBUG").is_ok() {
                eprintln!(
                    "study: {:?} spent {} of {}",
                    s.search.method,
                    spent(&r),
                    s.search.budget()
                );
            }
            if s.search.method == SearchMethod::Robust {
                // The search length multiplies the budget (`SearchSettings::budget`).
                assert!(
                    spent(&r) <= s.search.budget(),
                    "the study spent {} evaluations of its budget of {}",
                    spent(&r),
                    s.search.budget()
                );
            }
        }
        Err(e) => assert!(
            std::env::var("WATCHDOG_DEBUG").map_or(true, |_| {
                eprintln!("study refused: {e}");
                true
            }) && ["conditions.road.spectrum", "search.budget_evaluations"]
                .contains(&e.field.as_str())
                || e.field.starts_with("duty"),
            "{e}"
        ),
    }
}

/// Most time steps a watchdog case simulates: the time-domain cost is linear in them and
/// validation bounds them; past this the case checks the steady side only, to keep the
/// suite short.
const SIMULATE_STEPS: usize = 400_000;

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48),
        max_shrink_iters: 16,
        failure_persistence: None,
        rng_seed: common::proptest_seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn every_accepted_setup_returns_finite_numbers_in_bounded_time(s in setup()) {
        let valid = {
            let s = s.clone();
            within(deadline_s(1.0), "Setup::validate", move || s.validate())
        };
        let Ok(()) = valid else {
            let e = valid.unwrap_err();
            if std::env::var("WATCHDOG_DEBUG").is_ok() { eprintln!("refused: {} | ms {:.0} n {} cs {:?} ks {:?} I {:.0} {:.0}", e, s.vehicle.body_mass_kg, s.vehicle.wheel_count(), s.design.cs_bounds_ns_per_m, s.design.ks_bounds_n_per_m, s.vehicle.pitch_inertia_kg_m2, s.vehicle.roll_inertia_kg_m2); }
            prop_assert!(!e.field.is_empty() && !e.message.is_empty());
            return Ok(());
        };
        let run = s.run_conditions().unwrap();
        let ev = Evaluator::new(&s.vehicle, &run, &s.constraints).unwrap();
        let steps = ev.window().time_steps();
        for (k, a) in allocations(&s).into_iter().enumerate() {
            let ev2 = ev.clone();
            let a2 = a.clone();
            let ix = within(deadline_s(1.0), "evaluate", move || ev2.evaluate(&a2)).unwrap();
            check_indexes(&ix, "evaluate");
            let ev2 = ev.clone();
            let a2 = a.clone();
            let report = within(deadline_s(2.0), "report", move || ev2.report(&a2, Method::Steady)).unwrap();
            check_modes(&report.modes);
            prop_assert!(report.static_load.iter().all(|w| w.is_finite()));
            if k == 0 && steps <= SIMULATE_STEPS {
                let ev2 = ev.clone();
                let (timed, r) = within(deadline_s(10.0), "simulate", move || ev2.simulate(&a, 0)).unwrap();
                check_indexes(&timed, "simulate");
                prop_assert!(r.time_step_s <= run.time_step_s * (1.0 + 1e-12));
            }
        }
        if steps <= SIMULATE_STEPS {
            check_study(&s, 1);
        }
    }
}

/// Any duty cycle the validators could see: 1 to 4 conditions (and the most accepted), each
/// on any spectrum at any speed, with shares from zero to large enough that their sum
/// overflows, and either rule per index.
fn duty_cycle() -> impl Strategy<Value = DutyCycle> {
    let condition = (
        spectrum(),
        spread(1.0, 150.0),
        prop_oneof![
            1 => Just(0.0),
            1 => Just(1.0),
            1 => Just(1e300),
            3 => spread(1e-6, 1e6),
        ],
    )
        .prop_map(|(spectrum, speed_kmh, share)| Condition {
            road: DutyRoad(spectrum),
            speed_kmh,
            share,
        })
        .boxed();
    (
        prop_oneof![8 => 1..=4usize, 1 => Just(MAX_CONDITIONS)],
        prop::array::uniform5(prop::sample::select(vec![
            Aggregate::Mean,
            Aggregate::Worst,
        ])),
    )
        .prop_flat_map(move |(n, aggregate)| {
            (prop::collection::vec(condition.clone(), n), Just(aggregate))
        })
        .prop_map(|(conditions, aggregate)| DutyCycle {
            conditions,
            aggregate,
        })
}

/// The smallest front accepted, on any two distinct indexes, with sweep searches of one to
/// three generations.
fn front_settings() -> impl Strategy<Value = FrontSettings> {
    (1..=5usize, 1..=4usize, 1..=3usize, 1..=3usize).prop_map(|(x, dy, iterations, stall)| {
        FrontSettings {
            x_pi: x,
            y_pi: (x - 1 + dy) % 5 + 1,
            points: MIN_POINTS,
            sweep_iterations: iterations,
            sweep_stall_iterations: stall,
        }
    })
}

/// The trade-off front of `rater`, as `trackride front` computes it, on this thread.
fn front_of(s: &Setup, settings: &FrontSettings, rater: &ModelRater) -> FrontReport {
    let base_alloc = s.design.baseline(&s.vehicle);
    let base_pos = s.design.position(&s.vehicle, &base_alloc);
    let mut driver = FrontDriver::new(
        settings,
        &s.pso,
        &s.design.bounds(&s.vehicle),
        s.conditions.seed,
        &base_pos,
        rater.rate(&base_pos),
        [&[], &[]],
    )
    .expect("an accepted setup and front settings start a front");
    trackride::front::run_serial(&mut driver, rater).expect("the front runs to its end");
    driver.report(|x| rater.allocation(x))
}

fn check_front(r: &FrontReport) {
    assert!(r.complete);
    assert!(
        r.hypervolume.is_finite() && r.hypervolume >= 0.0,
        "{}",
        r.hypervolume
    );
    assert!(r.epsilons.iter().all(|e| e.is_finite()), "{:?}", r.epsilons);
    for p in &r.points {
        assert!(
            p.pi.iter().all(|v| v.is_finite()) && p.violation.is_finite(),
            "{:?}",
            p.pi
        );
        assert!(p.ks.iter().chain(&p.cs).all(|x| x.is_finite() && *x > 0.0));
    }
    // The sweep's anchors, then at most the generation caps of its searches.
    assert!(r.points.len() <= MIN_POINTS);
}

/// Ride limits anywhere in their accepted ranges (0, max], on a log scale.
fn ride_limit_strategy() -> impl Strategy<Value = RideLimit> {
    (any::<bool>(), 0.0..=1.0f64).prop_map(|(power, t)| {
        let scale = 1e-6f64.powf(1.0 - t);
        if power {
            RideLimit::AbsorbedPowerW(ride_limit::MAX_ABSORBED_POWER_W * scale)
        } else {
            RideLimit::WeightedAccelMPerS2(ride_limit::MAX_AW_M_PER_S2 * scale)
        }
    })
}

/// Any obstacle crossing the shock set-up accepts: heights, speeds (down to a crawl), sample
/// steps, lead distances and wheel radii (a point follower included) across their ranges.
fn shock_setup() -> impl Strategy<Value = ShockSetup> {
    (
        spread(shock::HEIGHT_IN.0, shock::HEIGHT_IN.1),
        spread(shock::SPEED_KMH.0, shock::SPEED_KMH.1),
        any::<bool>(),
        spread(1e-4, 2e-3),
        spread(0.1, 20.0),
        prop_oneof![Just(0.0), Just(shock::WHEEL_RADIUS_M.1), 0.0..=1.0f64],
    )
        .prop_map(
            |(height_in, speed_kmh, one_track, sample_step_s, lead_m, wheel_radius_m)| ShockSetup {
                height_in,
                speed_kmh,
                one_track,
                sample_step_s,
                lead_m,
                wheel_radius_m,
            },
        )
}

/// A refusal must say which field and why.
fn named(e: &trackride::InputError) -> bool {
    !e.field.is_empty() && !e.message.is_empty()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(24),
        max_shrink_iters: 16,
        failure_persistence: None,
        rng_seed: common::proptest_seed(),
        ..ProptestConfig::default()
    })]

    /// Duty cycles: the evaluator over the mission, a small study on it and a small
    /// trade-off front over it.
    #[test]
    fn every_accepted_duty_cycle_and_front_return_finite_numbers_in_bounded_time(
        s in setup(),
        duty in duty_cycle(),
        front in front_settings(),
    ) {
        let mut s = s;
        // The duty cycle rates the five indexes only: a setup with ride metrics is refused
        // with it (tested below), so most cases leave them out.
        let refuse_ride = !s.extra.indexes.is_empty() && duty.conditions.len() == 1;
        if !refuse_ride {
            s.extra = Default::default();
            s.constraints.ride_limits.clear();
            s.settle_version();
        }
        s.duty = Some(duty.clone());
        // The tight-budget swarms of 200 are the single-condition test's: here they would
        // multiply a study's work by the conditions.
        s.pso.particles = s.pso.particles.min(6);
        let n = duty.conditions.len() as f64;
        let valid = {
            let s = s.clone();
            within(deadline_s(n), "Setup::validate", move || s.validate())
        };
        let Ok(()) = valid else {
            let e = valid.unwrap_err();
            if std::env::var("WATCHDOG_DEBUG").is_ok() { eprintln!("refused: {}", e); }
            prop_assert!(named(&e), "{e}");
            return Ok(());
        };
        prop_assert!(!refuse_ride, "a duty cycle with extra indexes was accepted");
        let run = s.run_conditions().unwrap();
        let ev = {
            let (v, r, d, c) = (s.vehicle.clone(), run.clone(), duty.clone(), s.constraints.clone());
            within(deadline_s(n), "DutyEvaluator::new", move || DutyEvaluator::new(&v, &r, &d, &c))
                .expect("the validated duty cycle builds its evaluator")
        };
        for a in allocations(&s) {
            let ev2 = ev.clone();
            match within(deadline_s(n), "DutyEvaluator::evaluate", move || ev2.evaluate(&a)) {
                Ok(d) => {
                    check_indexes(&d.overall, "duty overall");
                    prop_assert_eq!(d.per_condition.len(), duty.conditions.len());
                    for ix in &d.per_condition {
                        check_indexes(ix, "duty condition");
                    }
                }
                Err(e) => prop_assert!(named(&e), "{e}"),
            }
        }
        let steps = Evaluator::new(&s.vehicle, &run, &s.constraints).unwrap().window().time_steps();
        if steps <= SIMULATE_STEPS {
            check_study(&s, duty.conditions.len());
        }
        let rater = ModelRater::Duty {
            evaluator: Box::new(ev),
            design: s.design.clone(),
            vehicle: Box::new(s.vehicle.clone()),
        };
        let s2 = s.clone();
        let report = within(deadline_s(400.0 * n), "a small front", move || front_of(&s2, &front, &rater));
        check_front(&report);
    }

    /// The ride metrics, the ride-limited speed, an obstacle crossing and the shock-limited
    /// speed, at the corners of the design box and inside it. Each validates its own input,
    /// so each is called whether or not the study would accept the setup.
    #[test]
    fn ride_metrics_and_ride_and_shock_limits_return_finite_numbers_in_bounded_time(
        s in setup(),
        limit in ride_limit_strategy(),
        crossing in shock_setup(),
        limit_g in spread(1e-3, shock::MAX_LIMIT_G),
    ) {
        let conditions = s.run_conditions().unwrap_or_else(|_| s.conditions.clone());
        for (k, a) in allocations(&s).into_iter().enumerate() {
            let (v, a2, c) = (s.vehicle.clone(), a.clone(), conditions.clone());
            match within(deadline_s(1.0), "RideMetrics::evaluate", move || RideMetrics::evaluate(&v, &a2, &c)) {
                Ok(m) => prop_assert!(
                    [m.aw_m_per_s2, m.absorbed_power_w, m.vdv_m_per_s175, m.crest_factor, m.peak_weighted_m_per_s2, m.window_s]
                        .iter().all(|x| x.is_finite() && *x >= 0.0),
                    "{m:?}"
                ),
                Err(e) => prop_assert!(named(&e), "{e}"),
            }
            let (v, a2, c) = (s.vehicle.clone(), a.clone(), conditions.clone());
            match within(deadline_s(60.0), "ride_limited_speed", move || ride_limited_speed(&v, &a2, &c, limit)) {
                Ok(r) => {
                    prop_assert!(r.metric_at_speed.is_finite() && r.metric_at_speed >= 0.0, "{r:?}");
                    for v in r.speed_kmh.iter().chain(&r.below_kmh) {
                        prop_assert!((ride_limit::MIN_SPEED_KMH..=ride_limit::MAX_SPEED_KMH).contains(v), "{r:?}");
                    }
                }
                Err(e) => prop_assert!(named(&e), "{e}"),
            }
            let (v, a2, sh) = (s.vehicle.clone(), a.clone(), crossing.clone());
            match within(deadline_s(5.0), "obstacle_response", move || obstacle_response(&v, &a2, &sh)) {
                Ok(r) => {
                    prop_assert!(
                        [r.peak_g, r.peak_up_g, r.peak_down_g, r.peak_unfiltered_g, r.peak_time_s, r.record_s, r.sample_step_s]
                            .iter().all(|x| x.is_finite() && *x >= 0.0),
                        "peak {} g, record {} s", r.peak_g, r.record_s
                    );
                    prop_assert!(r.min_load_n.iter().chain(&r.static_load_n).all(|x| x.is_finite()));
                    prop_assert!(r.history.acc_g.iter().chain(&r.history.load1_n).all(|x| x.is_finite()));
                }
                Err(e) => prop_assert!(named(&e), "{e}"),
            }
            // The limited speed runs up to some fifty crossings: one allocation per case.
            if k == 4 {
                let (v, a2, sh) = (s.vehicle.clone(), a.clone(), crossing.clone());
                match within(deadline_s(60.0), "shock_limited_speed", move || shock_limited_speed(&v, &a2, &sh, limit_g)) {
                    Ok(r) => {
                        prop_assert!(r.at_speed.peak_g.is_finite(), "{}", r.at_speed.peak_g);
                        for v in r.speed_kmh.iter().chain(&r.below_kmh).chain(&r.lift_off_kmh) {
                            prop_assert!(v.is_finite() && *v > 0.0 && *v <= ride_limit::MAX_SPEED_KMH, "{v}");
                        }
                    }
                    Err(e) => prop_assert!(named(&e), "{e}"),
                }
            }
        }
    }
}
