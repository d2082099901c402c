#![cfg(not(target_arch = "wasm32"))]
//! Property tests over random setups (issue 6, items 1, 2 and 4).
//!
//! Valid setups: vehicles with 2 to 8 wheels a side at random, well separated positions,
//! random masses, inertias and tyres in physical ranges, every kind of spectrum, speeds from
//! 1 to 120 km/h and allocations anywhere in Table 4. Each must evaluate to finite numbers,
//! carry its weight on its tyres, respond linearly to the road amplitude, and give the same
//! indexes from the steady and the time-domain evaluator within the SPEC §4 tolerance.
//!
//! Invalid setups: a valid one with exactly one field broken. Each must be refused with the
//! typed error naming that field, by every entry point, and never panic or yield NaN.
//!
//! Resource limits: a setup over the time-step or signal-size bound is refused up front.
//!
//! Regression seeds proptest finds are kept in `proptest-regressions/properties.txt`.

mod common;
use common::rel;
use num_complex::Complex64;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use std::f64::consts::PI;
use trackride::indexes::{Constraints, Indexes};
use trackride::model::{Model, G_M_PER_S2};
use trackride::objective::{Design, Mode, Weights};
use trackride::pso::PsoSettings;
use trackride::response::steady::response_at;
use trackride::response::{Conditions, Evaluator, Method, MAX_SIGNAL_SAMPLES, MAX_TIME_STEPS};
use trackride::road::{GjbRoad, IsoClass, Road, RoadSetup, Spectrum, MAX_HARMONICS};
use trackride::setup::{Setup, StudyOptions};
use trackride::study::StudyDriver;
use trackride::vehicle::{Allocation, Side, Vehicle, Wheel, MAX_WHEELS_PER_SIDE};

const REGRESSIONS: &str = "proptest-regressions/properties.txt";

/// `cases` per property, unless `PROPTEST_CASES` asks for a longer (or shorter) run.
fn config(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(REGRESSIONS))),
        // Cases are expensive; a failure is still shrunk, just not for minutes.
        max_shrink_iters: 64,
        rng_seed: common::proptest_seed(),
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Generators of valid inputs
// ---------------------------------------------------------------------------------------------

/// Longitudinal positions of one side, front first: `n` wheels spread evenly from `front` to
/// `rear` (each end moved by up to 0.1 m), each jittered by up to a tenth of the spacing. With
/// both sides spanning about the same wheelbase around the centre of mass, the vehicle
/// stands on all its wheels; gaps are at least 0.25 m.
fn side_positions(n: usize, front: f64, rear: f64) -> impl Strategy<Value = Vec<f64>> {
    (
        -0.1..0.1f64,
        -0.1..0.1f64,
        prop::collection::vec(-0.1..0.1f64, n),
    )
        .prop_map(move |(df, dr, jitter)| {
            let (f, r) = (front + df, rear + dr);
            let spacing = (f - r) / (n - 1) as f64;
            (0..n)
                .map(|j| f - j as f64 * spacing + jitter[j] * spacing)
                .collect()
        })
}

/// A vehicle with `nl` wheels on the left and `nr` on the right, each side on its own track
/// (±5 cm per wheel). Wheel 1 is the left front; the others come in a random order, so
/// nothing relies on the Table 5 ordering.
fn vehicle_with(nl: usize, nr: usize) -> impl Strategy<Value = Vehicle> {
    let n = nl + nr;
    (1.2..3.5f64, -3.5..-1.2f64)
        .prop_flat_map(move |(front, rear)| {
            (
                (5.0e3..6.0e4f64, 0.8..2.5f64, 0.6..1.5f64, 1.5..3.5f64),
                side_positions(nl, front, rear),
                side_positions(nr, front, rear),
                (
                    1.0..1.8f64,
                    1.0..1.8f64,
                    prop::collection::vec(-0.05..0.05f64, n),
                ),
                prop::collection::vec((100.0..600.0f64, 1.0e6..1.0e7f64), n),
                prop::collection::vec(prop_oneof![Just(0.0), 0.0..5.0e3f64], n),
                Just((1..n).collect::<Vec<usize>>()).prop_shuffle(),
            )
        })
        .prop_map(
            move |((ms, r_pitch, r_roll, rut), left, right, (yl, yr, dy), mass_kt, ct, order)| {
                let lz: Vec<(f64, f64)> = left
                    .iter()
                    .map(|&x| (x, yl))
                    .chain(right.iter().map(|&x| (x, -yr)))
                    .collect();
                let wheel = |k: usize| Wheel {
                    lz_m: lz[k].0,
                    ly_m: lz[k].1 + dy[k],
                    mass_kg: mass_kt[k].0,
                    tyre_stiffness_n_per_m: mass_kt[k].1,
                    tyre_damping_ns_per_m: ct[k],
                };
                let mut wheels = vec![wheel(0)];
                wheels.extend(order.iter().map(|&k| wheel(k)));
                Vehicle {
                    body_mass_kg: ms,
                    pitch_inertia_kg_m2: ms * r_pitch * r_pitch,
                    roll_inertia_kg_m2: ms * r_roll * r_roll,
                    rut_distance_m: rut,
                    wheels,
                }
            },
        )
}

fn vehicle() -> impl Strategy<Value = Vehicle> {
    (2..=8usize, 2..=8usize).prop_flat_map(|(nl, nr)| vehicle_with(nl, nr))
}

/// Every spectrum variant, over the whole range validation accepts for the custom ones.
fn spectrum() -> impl Strategy<Value = Spectrum> {
    prop_oneof![
        prop::sample::select(GjbRoad::ALL.to_vec()).prop_map(|road| Spectrum::Gjb { road }),
        prop::sample::select(IsoClass::ALL.to_vec()).prop_map(|class| Spectrum::Iso { class }),
        (1e-8..1.0f64, 0.01..10.0f64, 0.5..=4.0f64).prop_map(
            |(g0_m3, n0_cycles_per_m, waviness)| {
                Spectrum::PowerLaw {
                    g0_m3,
                    n0_cycles_per_m,
                    waviness,
                }
            }
        ),
        (1e-4..1.0f64, 0.01..100.0f64).prop_map(|(sigma_m, alpha_per_m)| Spectrum::Rational {
            sigma_m,
            alpha_per_m
        }),
    ]
}

/// Scales a custom spectrum's level down, if need be, so that its profile RMS over the band
/// stays within what validation accepts for a real road (`MAX_PROFILE_RMS_M`); the shape,
/// which is what these properties explore, is kept.
fn real_level(mut road: RoadSetup) -> RoadSetup {
    let dn = road.dn_cycles_per_m();
    let variance: f64 = (0..road.harmonics)
        .map(|k| {
            road.spectrum
                .psd_m3(road.n_lo_cycles_per_m + (k as f64 + 0.5) * dn)
                * dn
        })
        .sum();
    let cap = 0.9 * trackride::road::MAX_PROFILE_RMS_M;
    let factor = if variance > cap * cap {
        cap * cap / variance
    } else {
        1.0
    };
    match &mut road.spectrum {
        Spectrum::PowerLaw { g0_m3, .. } => *g0_m3 *= factor,
        Spectrum::Rational { sigma_m, .. } => *sigma_m *= factor.sqrt(),
        _ => {}
    }
    road
}

fn road() -> impl Strategy<Value = RoadSetup> {
    (spectrum(), 20..=300usize, 0.005..0.05f64, 1.0..4.0f64)
        .prop_map(
            |(spectrum, harmonics, n_lo_cycles_per_m, n_hi_cycles_per_m)| {
                real_level(RoadSetup {
                    spectrum,
                    harmonics,
                    n_lo_cycles_per_m,
                    n_hi_cycles_per_m,
                })
            },
        )
        // A preset level (ISO H, say) over a band reaching longer wavelengths than the default
        // can exceed any real road's roughness, which validation refuses on its own field; the
        // custom levels were scaled into range above.
        .prop_filter("a real road's roughness", |r| r.validate().is_ok())
}

fn conditions() -> impl Strategy<Value = Conditions> {
    (road(), 1.0..=120.0f64, 0..=u64::from(u32::MAX)).prop_map(|(road, speed_kmh, seed)| {
        Conditions {
            road,
            speed_kmh,
            seed,
            ..Conditions::default()
        }
    })
}

/// Table 4 bounds (SPEC §6).
const KS: (f64, f64) = (8.16e4, 3.39e5);
const CS: (f64, f64) = (4.08e3, 1.65e5);

fn allocation(wheels: usize) -> impl Strategy<Value = Allocation> {
    prop::collection::vec((KS.0..=KS.1, CS.0..=CS.1), wheels).prop_map(|v| Allocation {
        ks_n_per_m: v.iter().map(|p| p.0).collect(),
        cs_ns_per_m: v.iter().map(|p| p.1).collect(),
    })
}

fn constraints() -> impl Strategy<Value = Constraints> {
    (any::<bool>(), prop::option::of(0.01..0.5f64)).prop_map(
        |(front_wheel_rule, travel_limit_m)| Constraints {
            front_wheel_rule,
            travel_limit_m,
            ride_limits: Vec::new(),
        },
    )
}

/// Whether every wheel presses on the road at rest (an independent solve of the statics).
fn stands(v: &Vehicle, a: &Allocation) -> bool {
    Model::new(v, a)
        .map(|m| m.static_loads_n().iter().all(|&w| w > 0.0))
        .unwrap_or(false)
}

/// A vehicle with an allocation for it; some allocations lift a wheel off the road.
fn any_vehicle_and_allocation() -> impl Strategy<Value = (Vehicle, Allocation)> {
    vehicle().prop_flat_map(|v| {
        let n = v.wheel_count();
        (Just(v), allocation(n))
    })
}

/// A vehicle with an allocation under which it stands on every wheel: a valid setup.
fn vehicle_and_allocation() -> impl Strategy<Value = (Vehicle, Allocation)> {
    any_vehicle_and_allocation().prop_filter("stands on every wheel", |(v, a)| stands(v, a))
}

fn evaluator(v: &Vehicle, c: &Conditions, k: &Constraints) -> Evaluator {
    match Evaluator::new(v, c, k) {
        Ok(ev) => ev,
        Err(e) => panic!("a valid setup was refused: {e}\n{v:?}\n{c:?}"),
    }
}

fn assert_finite(ix: &Indexes) {
    assert!(ix.pi.iter().all(|x| x.is_finite()), "PI: {:?}", ix.pi);
    assert!(
        ix.pi[..4].iter().all(|&x| x >= 0.0),
        "PI1..4 ≥ 0: {:?}",
        ix.pi
    );
    assert!(ix.pi[4] >= 1.0, "PI5 = (σ + W1)/W1 ≥ 1: {}", ix.pi[4]);
    assert!(
        ix.max_disp.iter().all(|x| x.is_finite() && *x >= 0.0),
        "{:?}",
        ix.max_disp
    );
    assert!(
        ix.violation.is_finite() && ix.violation >= 0.0,
        "{}",
        ix.violation
    );
    assert!(ix.cg_acc_rms.is_finite() && ix.cg_acc_rms >= 0.0);
}

// ---------------------------------------------------------------------------------------------
// 1. Valid setups
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(config(160))]

    /// (a) The steady evaluator gives finite numbers only, and so does the rest of the report.
    /// (b) The static loads are positive and sum to the weight.
    #[test]
    fn valid_setups_evaluate_to_finite_numbers_and_carry_their_weight(
        (v, a) in vehicle_and_allocation(),
        c in conditions(),
        k in constraints(),
    ) {
        let ev = evaluator(&v, &c, &k);
        let report = ev.report(&a, Method::Steady).unwrap();
        assert_finite(&report.indexes);
        assert_eq!(report.indexes.max_disp.len(), v.wheel_count());
        prop_assert!(report.modes.iter().all(|m| m.freq_hz.is_finite() && m.damping_ratio.is_finite()));

        let loads = &report.static_load;
        let weight = v.total_mass_kg() * G_M_PER_S2;
        let sum: f64 = loads.iter().sum();
        prop_assert!(rel(sum, weight) < 1e-9, "loads sum to {} N, weight {} N", sum, weight);
        prop_assert!(loads.iter().all(|&w| w > 0.0), "a wheel lifts: {:?}", loads);
        prop_assert_eq!(loads, &Model::new(&v, &a).unwrap().static_loads_n());
    }

    /// (c) A linear model: doubling the road amplitude (Rational σ → 2σ) doubles every RMS
    /// index, the dynamic part of PI5 and every maximum.
    #[test]
    fn rms_indexes_and_maxima_scale_linearly_with_road_amplitude(
        (v, a) in vehicle_and_allocation(),
        c in conditions(),
        sigma in 1e-4..0.24f64,
        alpha in 0.01..100.0f64,
    ) {
        let with = |sigma_m: f64| {
            let mut c = c.clone();
            c.road.spectrum = Spectrum::Rational { sigma_m, alpha_per_m: alpha };
            evaluator(&v, &c, &Constraints::default()).evaluate(&a).unwrap()
        };
        let (one, two) = (with(sigma), with(2.0 * sigma));
        assert_finite(&one);
        for j in [0, 2, 3] {
            prop_assert!(rel(two.pi[j], 2.0 * one.pi[j]) < 1e-9, "PI{}: {} vs 2 × {}", j + 1, two.pi[j], one.pi[j]);
        }
        prop_assert!(rel(two.pi[4] - 1.0, 2.0 * (one.pi[4] - 1.0)) < 1e-9, "PI5 − 1: {} vs {}", two.pi[4], one.pi[4]);
        prop_assert!(rel(two.cg_acc_rms, 2.0 * one.cg_acc_rms) < 1e-9);
        for (i, (d1, d2)) in one.max_disp.iter().zip(&two.max_disp).enumerate() {
            prop_assert!(rel(*d2, 2.0 * d1) < 1e-9, "max disp of wheel {}: {} vs 2 × {}", i + 1, d2, d1);
        }
    }
}

/// Complex amplitudes, harmonic by harmonic, of the outputs behind the RMS indexes (z̈_1,
/// ẋt_1 − ż_1, θ̈, the dynamic tyre load of wheel 1, and the body-centre acceleration), with
/// the angular frequencies: the steady-state response, from the per-harmonic kernel.
fn harmonic_outputs(
    v: &Vehicle,
    a: &Allocation,
    c: &Conditions,
) -> (Vec<f64>, [Vec<Complex64>; 5]) {
    let road = Road::new(&c.road, v.rut_distance_m, c.seed);
    let delays = v.delay_distances_m();
    let w1 = &v.wheels[0];
    let mut omega = Vec::new();
    let mut out: [Vec<Complex64>; 5] = Default::default();
    for k in 0..road.len() {
        let w = 2.0 * PI * c.speed_m_per_s() * road.n_cycles_per_m[k];
        let q: Vec<Complex64> = (0..v.wheel_count())
            .map(|i| road.wheel_amplitude(v.wheels[i].ly_m > 0.0, delays[i], k))
            .collect();
        let (u, xt) = response_at(v, a, w, &q);
        let z1 = u[0] + u[1] * w1.lz_m + u[2] * w1.ly_m;
        let iw = Complex64::new(0.0, w);
        out[0].push(z1 * -(w * w));
        out[1].push((xt[0] - z1) * iw);
        out[2].push(u[1] * -(w * w));
        out[3].push(
            (xt[0] - q[0])
                * Complex64::new(w1.tyre_stiffness_n_per_m, w * w1.tyre_damping_ns_per_m),
        );
        out[4].push(u[0] * -(w * w));
        omega.push(w);
    }
    (omega, out)
}

/// RMS of `y(t) = Im Σ Y_k e^{iω_k t}` in the steady state: `sqrt(Σ |Y_k|²/2)`.
fn exact_rms(y: &[Complex64]) -> f64 {
    (y.iter().map(|c| c.norm_sqr()).sum::<f64>() / 2.0).sqrt()
}

/// RMS of the same signal over the samples `t0 + m dt`, m = 0..count, which is what the
/// time-domain run measures once its transient has gone. With `sin a sin b = ½[cos(a − b) −
/// cos(a + b)]`, every pair of harmonics contributes a difference and a sum term; each term's
/// mean over the samples is a geometric series. Whole road periods cancel the difference
/// terms; nothing cancels the sum terms, which is the window's only error.
fn windowed_rms(omega: &[f64], y: &[Complex64], t0: f64, dt: f64, count: usize) -> f64 {
    let e = |t: f64| -> Vec<Complex64> {
        omega
            .iter()
            .map(|&w| Complex64::from_polar(1.0, w * t))
            .collect()
    };
    let (start, step, span) = (e(t0), e(dt), e(dt * count as f64));
    let n = count as f64;
    // Mean of e^{iΩ t} over the samples, Ω = ±ω_k ± ω_l given by its factors.
    let mean = |s: Complex64, st: Complex64, sp: Complex64, zero: bool| -> Complex64 {
        if zero {
            Complex64::new(1.0, 0.0)
        } else {
            s * (Complex64::new(1.0, 0.0) - sp) / ((Complex64::new(1.0, 0.0) - st) * n)
        }
    };
    let mut ms = 0.0;
    for k in 0..y.len() {
        for l in 0..y.len() {
            let diff = mean(
                start[k] * start[l].conj(),
                step[k] * step[l].conj(),
                span[k] * span[l].conj(),
                k == l,
            );
            let sum = mean(
                start[k] * start[l],
                step[k] * step[l],
                span[k] * span[l],
                false,
            );
            ms += 0.5 * (y[k] * y[l].conj() * diff - y[k] * y[l] * sum).re;
        }
    }
    ms.max(0.0).sqrt()
}

/// Settling time after the fade-in that lets the slowest mode's transient decay by e^−7
/// (about 1e−3), and at least the SPEC's 3 s. SPEC §3.3 fixes 3 s, which is too short for
/// the lightly damped corners of Table 4 (see `..._once_the_transient_has_decayed`).
fn settling_time_s(v: &Vehicle, a: &Allocation) -> f64 {
    let slowest = Model::new(v, a)
        .unwrap()
        .modes()
        .iter()
        .map(|m| m.damping_ratio * 2.0 * PI * m.freq_hz)
        .fold(f64::INFINITY, f64::min);
    (7.0 / slowest).max(3.0)
}

proptest! {
    // The time-domain run costs 10 ms to 1 s a case (longest at 1 km/h, where one road
    // period is about 4 minutes of driving), so fewer cases.
    #![proptest_config(config(64))]

    /// (d) SPEC §4: the steady and time-domain evaluators agree on the same road and window,
    /// RMS within 1 % and maxima within 2 %. The band is the default one; shapes and
    /// amplitudes are random (the comparison is scale-free).
    ///
    /// The time-domain run starts from rest, so it can only agree once the start-up transient
    /// has decayed: the settling time is set from the slowest mode of each case.
    ///
    /// The RMS comparison is made against the steady-state signal's RMS over the very samples
    /// the time-domain run averages. SPEC §3.3's whole road periods cancel the cross terms
    /// `cos((ω_k − ω_l)t)` but not the sum terms `cos((ω_k + ω_l)t)`, so at low speed (a
    /// window of one period, in which the lowest harmonic turns only about 1.3 times) an
    /// output dominated by the lowest harmonics, such as the dynamic tyre load on a steep
    /// spectrum, measures a few per cent away from its exact steady-state RMS in any window
    /// of that length. That is the window's error, computed exactly here; see
    /// `a_one_period_window_does_not_cancel_the_sum_frequency_terms`. The steady evaluator
    /// itself must be exact.
    #[test]
    fn steady_and_time_evaluators_agree_within_the_spec_tolerance(
        (v, a) in vehicle_and_allocation(),
        spectrum in spectrum(),
        harmonics in 50..=200usize,
        speed_kmh in 1.0..=120.0f64,
        seed in 0..=u64::from(u32::MAX),
    ) {
        let settle_s = settling_time_s(&v, &a);
        prop_assume!(settle_s <= 60.0, "a transient slower than settle_s can cover");
        let road = real_level(RoadSetup { spectrum, harmonics, ..RoadSetup::default() });
        // The reference holds the road linear between steps. That costs a harmonic at ωh
        // about (ωh)²/12 of its amplitude: 2.8 % at the band top at 120 km/h and 1 ms. On a
        // flat (white) spectrum, where the top harmonics dominate the accelerations, 20
        // steps per shortest cycle keep the reference itself within 1 %.
        let time_step_s = (1.0 / (20.0 * speed_kmh / 3.6 * road.n_hi_cycles_per_m)).min(1e-3);
        let c = Conditions { road, speed_kmh, seed, settle_s, time_step_s, ..Conditions::default() };
        let ev = evaluator(&v, &c, &Constraints::default());
        let steady = ev.evaluate(&a).unwrap();
        let (timed, run) = ev.simulate(&a, 0).unwrap();
        assert_finite(&timed);
        prop_assert!(rel(run.window_s, ev.window().duration_s()) < 1e-12);

        let w1 = Model::new(&v, &a).unwrap().static_loads_n()[0];
        let rms = |ix: &Indexes| [ix.pi[0], ix.pi[2], ix.pi[3], (ix.pi[4] - 1.0) * w1, ix.cg_acc_rms];
        let (st, ti) = (rms(&steady), rms(&timed));
        let (omega, y) = harmonic_outputs(&v, &a, &c);
        let count = ev.window().periods * ev.window().time_samples_per_period;
        let names = ["PI1", "PI3", "PI4", "PI5 − 1 (× W1)", "body-centre acceleration"];
        let mut windowed = [0.0; 5];
        for j in 0..5 {
            let exact = exact_rms(&y[j]);
            prop_assert!(rel(st[j], exact) < 1e-9, "{}: steady {} vs exact {}", names[j], st[j], exact);
            windowed[j] = windowed_rms(&omega, &y[j], run.window_start_s, run.time_step_s, count);
            let e = rel(ti[j], windowed[j]);
            prop_assert!(
                e < 0.01,
                "{}: time {} vs the steady state over the same samples {} ({:.3} %; exact {})",
                names[j], ti[j], windowed[j], 100.0 * e, exact
            );
        }
        // The indexes as SPEC §4 states them (PI5 with its static part): within 1 %, apart
        // from the window's own, computed error.
        let pi = |r: &[f64; 5]| [r[0], r[1], r[2], (r[3] + w1) / w1];
        let (p_st, p_ti, p_win) = (pi(&st), pi(&ti), pi(&windowed));
        for (j, index) in ["PI1", "PI3", "PI4", "PI5"].iter().enumerate() {
            let (e, window_error) = (rel(p_ti[j], p_st[j]), rel(p_win[j], p_st[j]));
            prop_assert!(
                e < 0.01 + window_error,
                "{}: time {} steady {} ({:.3} %, of which the window {:.3} %)",
                index, p_ti[j], p_st[j], 100.0 * e, 100.0 * window_error
            );
        }
        for i in 0..v.wheel_count() {
            let e = rel(timed.max_disp[i], steady.max_disp[i]);
            prop_assert!(e < 0.02, "max disp of wheel {}: time {} steady {} ({:.3} %)", i + 1, timed.max_disp[i], steady.max_disp[i], 100.0 * e);
        }
    }
}

proptest! {
    #![proptest_config(config(64))]

    /// An allocation that would lift a wheel off the road is rated as infeasible (its
    /// violation at least the missing load over the tyre stiffness), never refused or given
    /// a negative or infinite PI5; one that stands gives finite indexes.
    #[test]
    fn an_allocation_that_lifts_a_wheel_is_infeasible_not_refused(
        (v, a) in any_vehicle_and_allocation(),
    ) {
        let ev = evaluator(&v, &Conditions::default(), &Constraints::default());
        let ix = ev.evaluate(&a).unwrap();
        assert_finite(&ix);
        let loads = Model::new(&v, &a).unwrap().static_loads_n();
        let missing: f64 = loads
            .iter()
            .zip(&v.wheels)
            .map(|(w, wh)| (-w).max(0.0) / wh.tyre_stiffness_n_per_m)
            .sum();
        prop_assert!(ix.violation >= missing * (1.0 - 1e-12));
    }
}

// ---------------------------------------------------------------------------------------------
// The time-step limit binds the time-domain run only
// ---------------------------------------------------------------------------------------------

/// Regression: `Evaluator::new` applied the time-domain step limit, so a steady evaluation
/// (which takes no time steps) at 1 km/h with a 0.1 ms step was refused. One road period is
/// about 255 s at 1 km/h, so that run would need over 3 million steps; only `simulate`
/// should refuse it, and a study, which simulates its main conditions, must refuse it up
/// front. Its sweep points are steady only.
#[test]
fn the_steady_evaluator_is_not_bound_by_the_time_step_limit() {
    let v = Vehicle::default();
    let a = Allocation::baseline(&v);
    let slow = Conditions {
        speed_kmh: 1.0,
        time_step_s: 1e-4,
        ..Conditions::default()
    };
    let ev = evaluator(&v, &slow, &Constraints::default());
    assert!(ev.window().time_steps() > MAX_TIME_STEPS);
    assert_finite(&ev.evaluate(&a).unwrap());
    let err = ev.simulate(&a, 0).map(|_| ()).unwrap_err();
    assert_eq!(err.field, "time_step_s");
    assert!(
        err.message
            .contains(&format!("the limit is {MAX_TIME_STEPS}")),
        "{err}"
    );

    let mut setup = Setup {
        conditions: slow,
        ..Setup::default()
    };
    assert_eq!(
        setup.validate().unwrap_err().field,
        "conditions.time_step_s"
    );
    setup.conditions.speed_kmh = 50.0;
    setup.study.sweep = true;
    setup.study.sweep_speeds_kmh = vec![1.0, 50.0];
    setup.validate().unwrap();
    // At the default step, 1 km/h is an ordinary setup for both evaluators.
    let ev = evaluator(
        &v,
        &Conditions {
            speed_kmh: 1.0,
            ..Conditions::default()
        },
        &Constraints::default(),
    );
    assert!(ev.window().time_steps() < MAX_TIME_STEPS);
    assert_finite(&ev.simulate(&a, 0).unwrap().0);
}

// ---------------------------------------------------------------------------------------------
// 4. Resource limits
// ---------------------------------------------------------------------------------------------

/// A ten-minute window at 0.1 ms (about 6 million steps at 50 km/h) is refused before any
/// buffer is allocated, by the time-domain run and by a study, with the limit in the message.
#[test]
fn a_ten_minute_window_at_a_tenth_of_a_millisecond_is_refused_up_front() {
    let v = Vehicle::default();
    let huge = Conditions {
        min_window_s: 600.0,
        time_step_s: 1e-4,
        ..Conditions::default()
    };
    let start = std::time::Instant::now();
    let err = trackride::response::time::simulate(&v, &Allocation::baseline(&v), &huge, None, 1)
        .map(|_| ())
        .unwrap_err();
    assert_eq!(err.field, "time_step_s");
    assert!(
        err.message
            .contains(&format!("the limit is {MAX_TIME_STEPS}")),
        "{err}"
    );
    let needed = trackride::response::Window::new(&huge, &v).time_steps();
    assert!(
        needed > 5_000_000 && err.message.contains(&needed.to_string()),
        "{needed}: {err}"
    );
    let setup = Setup {
        conditions: huge.clone(),
        ..Setup::default()
    };
    let err = setup.validate().unwrap_err();
    assert_eq!(err.field, "conditions.time_step_s");
    assert!(
        err.message
            .contains(&format!("the limit is {MAX_TIME_STEPS}")),
        "{err}"
    );
    assert_eq!(StudyDriver::new(&setup).err(), Some(err));
    // The steady evaluator does not step in time: the same window is an ordinary size for it.
    let ev = evaluator(&v, &huge, &Constraints::default());
    assert_finite(&ev.evaluate(&Allocation::baseline(&v)).unwrap());
    eprintln!("refused in {:?}", start.elapsed());
}

/// Regression: with a narrow band the road period is long, and the steady maxima grid grows
/// with it (one period per wheel plus the window). Here a 10 000 s period asks for 16.8
/// million samples a period, 3.5 GB for 12 wheels: a valid setup before (a 0.01 s step kept
/// it under the time-step limit, the only bound there was). It is refused up front.
#[test]
fn a_narrow_band_that_would_exhaust_memory_is_refused_up_front() {
    let v = Vehicle::default();
    let narrow = Conditions {
        road: RoadSetup {
            harmonics: MAX_HARMONICS,
            n_lo_cycles_per_m: 9.99,
            n_hi_cycles_per_m: 10.0,
            ..RoadSetup::default()
        },
        speed_kmh: 150.0,
        time_step_s: 0.01,
        ..Conditions::default()
    };
    let err = Evaluator::new(&v, &narrow, &Constraints::default())
        .err()
        .unwrap();
    assert_eq!(err.field, "road.harmonics");
    assert!(
        err.message
            .contains(&format!("the limit is {MAX_SIGNAL_SAMPLES}")),
        "{err}"
    );
    let setup = Setup {
        conditions: narrow,
        ..Setup::default()
    };
    assert_eq!(
        setup.validate().unwrap_err().field,
        "conditions.road.harmonics"
    );

    // The time-domain run's road synthesis holds one road period per wheel: 1 km/h with 1500
    // harmonics is a 1915 s period, under the step limit but 25 million samples.
    let long = Conditions {
        road: RoadSetup {
            harmonics: 1500,
            ..RoadSetup::default()
        },
        speed_kmh: 1.0,
        ..Conditions::default()
    };
    let w = trackride::response::Window::new(&long, &v);
    assert!(w.time_steps() <= MAX_TIME_STEPS);
    let err = trackride::response::time::simulate(&v, &Allocation::baseline(&v), &long, None, 0)
        .map(|_| ())
        .unwrap_err();
    assert_eq!(err.field, "time_step_s");
    assert!(
        err.message
            .contains(&format!("the limit is {MAX_SIGNAL_SAMPLES}")),
        "{err}"
    );
    assert_finite(
        &evaluator(&v, &long, &Constraints::default())
            .evaluate(&Allocation::baseline(&v))
            .unwrap(),
    );
}

fn extreme_conditions() -> impl Strategy<Value = Conditions> {
    (
        spectrum(),
        1..=MAX_HARMONICS,
        (1e-4..10.0f64, 1e-6..20.0f64),
        1.0..=150.0f64,
        (
            1e-5..=0.01f64,
            1.0..=600.0f64,
            0.0..=100.0f64,
            0.0..=60.0f64,
        ),
    )
        .prop_filter_map(
            "a band",
            |(spectrum, harmonics, (lo, width), speed_kmh, (dt, win, fade, settle))| {
                let n_hi = lo + width;
                (n_hi <= 20.0 && lo >= trackride::road::MIN_BAND_CYCLES_PER_M).then_some(
                    Conditions {
                        road: real_level(RoadSetup {
                            spectrum,
                            harmonics,
                            n_lo_cycles_per_m: lo,
                            n_hi_cycles_per_m: n_hi,
                        }),
                        speed_kmh,
                        seed: 7,
                        time_step_s: dt,
                        min_window_s: win,
                        fade_m: fade,
                        settle_s: settle,
                    },
                )
            },
        )
        // A preset spectrum (ISO H, say) over a band reaching far longer wavelengths than the
        // default is a road metres high, which validation refuses on its own field.
        .prop_filter("a real road's roughness", |c| c.road.validate().is_ok())
}

proptest! {
    #![proptest_config(config(512))]

    /// Anywhere in the valid ranges, validation either refuses a setup over the bounds
    /// (naming the field to change and the limit) or accepts one whose buffers fit them. The
    /// check does no work proportional to the setup's size, so it is fast even for the worst.
    #[test]
    fn validation_bounds_the_work_of_both_evaluators(c in extreme_conditions(), v in vehicle()) {
        let w = trackride::response::Window::new(&c, &v);
        let steady_samples = trackride::response::steady::samples_per_period(&c.road)
            .saturating_mul(w.periods + v.wheel_count());
        match c.validate_steady(&v) {
            Ok(()) => prop_assert!(steady_samples <= MAX_SIGNAL_SAMPLES),
            Err(e) => {
                prop_assert_eq!(e.field.as_str(), "road.harmonics");
                prop_assert!(steady_samples > MAX_SIGNAL_SAMPLES);
                prop_assert!(e.message.contains(&MAX_SIGNAL_SAMPLES.to_string()), "{}", e);
            }
        }
        let time_samples = w.time_samples_per_period.saturating_mul(v.wheel_count() + 1);
        match c.validate(&v) {
            Ok(()) => prop_assert!(w.time_steps() <= MAX_TIME_STEPS && time_samples <= MAX_SIGNAL_SAMPLES),
            Err(e) => {
                prop_assert_eq!(e.field.as_str(), "time_step_s");
                prop_assert!(w.time_steps() > MAX_TIME_STEPS || time_samples > MAX_SIGNAL_SAMPLES);
                prop_assert!(e.message.contains("the limit is"), "{}", e);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Invalid setups: one field broken at a time
// ---------------------------------------------------------------------------------------------

fn design_for(v: &Vehicle) -> impl Strategy<Value = Design> {
    let left = v.wheels.iter().filter(|w| w.side() == Side::Left).count();
    let symmetric = 2 * left == v.wheel_count();
    let modes = if symmetric {
        vec![Mode::Symmetric, Mode::Free, Mode::Uniform]
    } else {
        vec![Mode::Free, Mode::Uniform]
    };
    (
        prop::sample::select(modes),
        (KS.0..2.0e5f64, 1.0e4..2.0e5f64),
        (CS.0..5.0e4f64, 1.0e3..1.2e5f64),
    )
        .prop_map(|(mode, (ks, dks), (cs, dcs))| Design {
            mode,
            ks_bounds_n_per_m: [ks, ks + dks],
            cs_bounds_ns_per_m: [cs, cs + dcs],
            ..Design::default()
        })
}

fn pso() -> impl Strategy<Value = PsoSettings> {
    (
        (2..=50usize, 1..=300usize),
        (0.0..=1.5f64, 0.0..=1.5f64, 0.0..=4.0f64, 0.0..=4.0f64),
        (1e-3..=1.0f64, 1..=100usize, 0.0..0.5f64),
    )
        .prop_map(
            |(
                (particles, max_iterations),
                (inertia_start, inertia_end, c1, c2),
                (velocity_clamp, stall_iterations, stall_tolerance),
            )| {
                PsoSettings {
                    particles,
                    max_iterations,
                    inertia_start,
                    inertia_end,
                    c1,
                    c2,
                    velocity_clamp,
                    stall_iterations,
                    stall_tolerance,
                }
            },
        )
}

fn weights() -> impl Strategy<Value = Weights> {
    (
        prop::collection::vec(prop::array::uniform5(0.01..1.0f64), 1..6),
        prop::option::of(prop::array::uniform5(0.01..1.0f64)),
    )
        .prop_map(|(expert_table, custom)| Weights {
            expert_table,
            custom,
        })
}

fn study_options() -> impl Strategy<Value = StudyOptions> {
    (
        any::<bool>(),
        prop::collection::vec(1.0..=150.0f64, 1..5),
        10..=20_000usize,
    )
        .prop_map(|(sweep, sweep_speeds_kmh, history_points)| StudyOptions {
            sweep,
            sweep_speeds_kmh,
            history_points,
        })
}

/// A valid setup: random vehicle (standing on every wheel at its baseline), road, speed,
/// constraints, design space, swarm, weights and study options.
fn setup() -> impl Strategy<Value = Setup> {
    vehicle()
        .prop_flat_map(|v| {
            let design = design_for(&v);
            (
                Just(v),
                conditions(),
                constraints(),
                design,
                pso(),
                weights(),
                study_options(),
            )
        })
        .prop_map(
            |(vehicle, conditions, constraints, design, pso, weights, study)| Setup {
                vehicle,
                conditions,
                constraints,
                design,
                pso,
                weights,
                study,
                ..Setup::default()
            },
        )
        .prop_filter("valid and standing", |s| {
            s.validate().is_ok() && stands(&s.vehicle, &s.design.baseline(&s.vehicle))
        })
}

/// Values a field that must be positive and at most `hi` must refuse.
fn not_positive(hi: f64) -> Vec<f64> {
    vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        -1.0,
        0.0,
        -0.0,
        2.0 * hi,
    ]
}

/// Values a field that must lie in `[lo, hi]` must refuse.
fn outside(lo: f64, hi: f64) -> Vec<f64> {
    let below = if lo == 0.0 {
        -1e-9
    } else {
        lo - lo.abs() * 0.5 - 1e-9
    };
    vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        below,
        hi + hi.abs() + 1.0,
    ]
}

/// What a broken setup must be refused with: the field `Setup::validate` names, and the field
/// `Evaluator::new` names for the parts it sees (vehicle, conditions, constraints), if any.
type Expect = (String, Option<String>);

/// The same field from the setup and from the evaluator.
fn same(f: impl Into<String>) -> Expect {
    let f = f.into();
    (f.clone(), Some(f))
}

/// A field of the conditions: the evaluator names it without the `conditions.` prefix.
fn cond(f: &str) -> Expect {
    (format!("conditions.{f}"), Some(f.to_string()))
}

/// A field only the setup checks.
fn only(f: impl Into<String>) -> Expect {
    (f.into(), None)
}

fn pick<T: Copy>(options: &[T], r: usize) -> T {
    options[r % options.len()]
}

fn on_side(v: &Vehicle, side: Side) -> Vec<usize> {
    (0..v.wheel_count())
        .filter(|&i| v.wheels[i].side() == side)
        .collect()
}

/// Longitudinal position of the rearmost wheel on `side`.
fn rearmost(v: &Vehicle, side: Side) -> f64 {
    on_side(v, side)
        .iter()
        .map(|&i| v.wheels[i].lz_m)
        .fold(f64::INFINITY, f64::min)
}

/// Wheel `r % n` gets a bad value picked by `r / n`.
fn wheel(s: &mut Setup, r: usize, name: &str, bad: &[f64], set: fn(&mut Wheel, f64)) -> Expect {
    let n = s.vehicle.wheel_count();
    let w = r % n;
    set(&mut s.vehicle.wheels[w], pick(bad, r / n));
    same(format!("vehicle.wheels[{}].{name}", w + 1))
}

/// One bound of `design.{ks,cs}_bounds_*` (`k` = 0 lower, 1 upper) broken.
fn bound(s: &mut Setup, r: usize, ks: bool, k: usize) -> Expect {
    let (bounds, name, hi) = if ks {
        (
            &mut s.design.ks_bounds_n_per_m,
            "design.ks_bounds_n_per_m",
            1e8,
        )
    } else {
        (
            &mut s.design.cs_bounds_ns_per_m,
            "design.cs_bounds_ns_per_m",
            1e7,
        )
    };
    bounds[k] = pick(&not_positive(hi), r);
    only(format!("{name}[{}]", k + 1))
}

/// The bounds swapped, or both equal.
fn bounds_inverted(s: &mut Setup, r: usize, ks: bool) -> Expect {
    let (bounds, name) = if ks {
        (&mut s.design.ks_bounds_n_per_m, "design.ks_bounds_n_per_m")
    } else {
        (
            &mut s.design.cs_bounds_ns_per_m,
            "design.cs_bounds_ns_per_m",
        )
    };
    *bounds = if r % 2 == 0 {
        [bounds[1], bounds[0]]
    } else {
        [bounds[0], bounds[0]]
    };
    only(name)
}

/// A rational spectrum with its sigma (`which` = 0) or alpha broken.
fn rational(s: &mut Setup, r: usize, which: usize) -> Expect {
    let (mut sigma_m, mut alpha_per_m) = (0.02, 0.25);
    let f = if which == 0 {
        sigma_m = pick(&outside(0.0, 1.0), r);
        "road.spectrum.sigma_m"
    } else {
        alpha_per_m = pick(&not_positive(100.0), r);
        "road.spectrum.alpha_per_m"
    };
    s.conditions.road.spectrum = Spectrum::Rational {
        sigma_m,
        alpha_per_m,
    };
    cond(f)
}

/// A power-law spectrum with its g0 (`which` = 0), n0 (1) or waviness (2) broken.
fn power_law(s: &mut Setup, r: usize, which: usize) -> Expect {
    let (mut g0_m3, mut n0_cycles_per_m, mut waviness) = (1e-4, 0.1, 2.0);
    let f = match which {
        0 => {
            g0_m3 = pick(&outside(0.0, 1.0), r);
            "road.spectrum.g0_m3"
        }
        1 => {
            n0_cycles_per_m = pick(&not_positive(10.0), r);
            "road.spectrum.n0_cycles_per_m"
        }
        _ => {
            waviness = pick(&[f64::NAN, f64::INFINITY, 0.49, 4.01, -2.0, 0.0], r);
            "road.spectrum.waviness"
        }
    };
    s.conditions.road.spectrum = Spectrum::PowerLaw {
        g0_m3,
        n0_cycles_per_m,
        waviness,
    };
    cond(f)
}

/// One way to break one field of a valid setup; `r` picks the bad value, the wheel, the row.
#[derive(Clone, Copy)]
struct Break {
    name: &'static str,
    apply: fn(&mut Setup, usize) -> Expect,
}

impl std::fmt::Debug for Break {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// Every way the one-broken-field property below breaks a setup:
/// one row per field (kept one row per entry, not rustfmt's five).
#[rustfmt::skip]
const BREAKS: &[Break] = &[
    Break { name: "Version", apply: |s, r| {
        s.version = pick(&[0, 3, u32::MAX], r);
        only("version")
    } },
    Break { name: "BodyMass", apply: |s, r| {
        s.vehicle.body_mass_kg = pick(&not_positive(1e6), r);
        same("vehicle.body_mass_kg")
    } },
    Break { name: "PitchInertia", apply: |s, r| {
        s.vehicle.pitch_inertia_kg_m2 = pick(&not_positive(1e8), r);
        same("vehicle.pitch_inertia_kg_m2")
    } },
    Break { name: "RollInertia", apply: |s, r| {
        s.vehicle.roll_inertia_kg_m2 = pick(&not_positive(1e8), r);
        same("vehicle.roll_inertia_kg_m2")
    } },
    Break { name: "RutDistance", apply: |s, r| {
        s.vehicle.rut_distance_m = pick(&not_positive(10.0), r);
        same("vehicle.rut_distance_m")
    } },
    Break { name: "WheelLz", apply: |s, r| {
        wheel(s, r, "lz_m", &outside(-50.0, 50.0), |w, x| w.lz_m = x)
    } },
    Break { name: "WheelLy", apply: |s, r| {
        let n = s.vehicle.wheel_count();
        let sign = s.vehicle.wheels[r % n].ly_m.signum();
        let bad = [f64::NAN, f64::INFINITY, 0.0, -0.0, 5e-4 * sign, 10.5 * sign, -11.0];
        wheel(s, r, "ly_m", &bad, |w, x| w.ly_m = x)
    } },
    Break { name: "WheelMass", apply: |s, r| {
        wheel(s, r, "mass_kg", &not_positive(1e4), |w, x| w.mass_kg = x)
    } },
    Break { name: "TyreStiffness", apply: |s, r| {
        wheel(s, r, "tyre_stiffness_n_per_m", &not_positive(1e9), |w, x| {
            w.tyre_stiffness_n_per_m = x
        })
    } },
    Break { name: "TyreDamping", apply: |s, r| {
        wheel(s, r, "tyre_damping_ns_per_m", &outside(0.0, 1e7), |w, x| {
            w.tyre_damping_ns_per_m = x
        })
    } },
    Break { name: "TooFewWheels", apply: |s, r| {
        // Keep one wheel of a side (the left keeps wheel 1, its front).
        let v = &mut s.vehicle;
        let side = if r % 2 == 0 { Side::Left } else { Side::Right };
        let keep = on_side(v, side)[0];
        let wheels = std::mem::take(&mut v.wheels);
        v.wheels = wheels
            .into_iter()
            .enumerate()
            .filter(|(i, wh)| *i == keep || wh.side() != side)
            .map(|(_, wh)| wh)
            .collect();
        same("vehicle.wheels")
    } },
    Break { name: "TooManyWheels", apply: |s, _| {
        let v = &mut s.vehicle;
        let right = on_side(v, Side::Right);
        let rear = rearmost(v, Side::Right);
        let template = v.wheels[right[0]].clone();
        for k in 0..=(MAX_WHEELS_PER_SIDE - right.len()) {
            v.wheels.push(Wheel {
                lz_m: rear - 0.5 * (k + 1) as f64,
                ..template.clone()
            });
        }
        same("vehicle.wheels")
    } },
    Break { name: "NoWheels", apply: |s, _| {
        s.vehicle.wheels.clear();
        same("vehicle.wheels")
    } },
    Break { name: "DuplicatePosition", apply: |s, r| {
        // Move a wheel other than wheel 1 to within 1 mm of another on its side.
        let v = &mut s.vehicle;
        let n = v.wheel_count();
        let movable: Vec<usize> = (1..n).collect();
        let m = pick(&movable, r);
        let side = on_side(v, v.wheels[m].side());
        let others: Vec<usize> = side.into_iter().filter(|&i| i != m).collect();
        let o = pick(&others, r / n);
        let delta = pick(&[0.0, 9e-4, -9e-4, 1e-12, -3e-4], r / (n * n));
        v.wheels[m].lz_m = v.wheels[o].lz_m + delta;
        same(format!("vehicle.wheels[{}].lz_m", m.max(o) + 1))
    } },
    Break { name: "WheelOneNotLeftFront", apply: |s, _| {
        s.vehicle.wheels[0].lz_m = rearmost(&s.vehicle, Side::Left) - 0.5;
        same("vehicle.wheels[1]")
    } },
    Break { name: "Speed", apply: |s, r| {
        s.conditions.speed_kmh = pick(
            &[f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.99, -50.0, 150.5],
            r,
        );
        cond("speed_kmh")
    } },
    Break { name: "Seed", apply: |s, r| {
        s.conditions.seed = pick(&[u64::from(u32::MAX) + 1, u64::MAX], r);
        cond("seed")
    } },
    Break { name: "TimeStep", apply: |s, r| {
        s.conditions.time_step_s = pick(&[f64::NAN, f64::INFINITY, 0.0, -1e-3, 9e-6, 0.011], r);
        cond("time_step_s")
    } },
    Break { name: "MinWindow", apply: |s, r| {
        s.conditions.min_window_s = pick(&[f64::NAN, f64::INFINITY, 0.0, 0.99, -20.0, 601.0], r);
        cond("min_window_s")
    } },
    Break { name: "Fade", apply: |s, r| {
        s.conditions.fade_m = pick(&outside(0.0, 100.0), r);
        cond("fade_m")
    } },
    Break { name: "Settle", apply: |s, r| {
        s.conditions.settle_s = pick(&outside(0.0, trackride::response::MAX_SETTLE_S), r);
        cond("settle_s")
    } },
    Break { name: "Harmonics", apply: |s, r| {
        s.conditions.road.harmonics = pick(&[0, MAX_HARMONICS + 1, usize::MAX], r);
        cond("road.harmonics")
    } },
    Break { name: "BandLow", apply: |s, r| {
        s.conditions.road.n_lo_cycles_per_m = pick(&not_positive(10.0), r);
        cond("road.n_lo_cycles_per_m")
    } },
    Break { name: "BandHigh", apply: |s, r| {
        s.conditions.road.n_hi_cycles_per_m = pick(&not_positive(20.0), r);
        cond("road.n_hi_cycles_per_m")
    } },
    Break { name: "BandInverted", apply: |s, r| {
        let lo = s.conditions.road.n_lo_cycles_per_m;
        s.conditions.road.n_hi_cycles_per_m = pick(&[lo, 0.5 * lo], r);
        cond("road.n_hi_cycles_per_m")
    } },
    Break { name: "RationalSigma", apply: |s, r| rational(s, r, 0) },
    Break { name: "RationalAlpha", apply: |s, r| rational(s, r, 1) },
    Break { name: "PowerLawG0", apply: |s, r| power_law(s, r, 0) },
    Break { name: "PowerLawN0", apply: |s, r| power_law(s, r, 1) },
    Break { name: "PowerLawWaviness", apply: |s, r| power_law(s, r, 2) },
    Break { name: "TravelLimit", apply: |s, r| {
        s.constraints.travel_limit_m = Some(pick(&not_positive(2.0), r));
        same("constraints.travel_limit_m")
    } },
    Break { name: "KsBoundMin", apply: |s, r| bound(s, r, true, 0) },
    Break { name: "KsBoundMax", apply: |s, r| bound(s, r, true, 1) },
    Break { name: "KsBoundsInverted", apply: |s, r| bounds_inverted(s, r, true) },
    Break { name: "CsBoundMin", apply: |s, r| bound(s, r, false, 0) },
    Break { name: "CsBoundMax", apply: |s, r| bound(s, r, false, 1) },
    Break { name: "CsBoundsInverted", apply: |s, r| bounds_inverted(s, r, false) },
    Break { name: "BaselineKs", apply: |s, r| {
        s.design.baseline_ks_n_per_m = pick(&not_positive(1e8), r);
        only("design.baseline_ks_n_per_m")
    } },
    Break { name: "BaselineCs", apply: |s, r| {
        s.design.baseline_cs_ns_per_m = pick(&not_positive(1e7), r);
        only("design.baseline_cs_ns_per_m")
    } },
    Break { name: "SymmetricWithUnequalSides", apply: |s, _| {
        // One more wheel at the right rear, if the sides are not unequal already.
        let v = &mut s.vehicle;
        let right = on_side(v, Side::Right);
        if 2 * right.len() == v.wheel_count() {
            let rear = rearmost(v, Side::Right);
            v.wheels.push(Wheel {
                lz_m: rear - 0.5,
                ..v.wheels[right[0]].clone()
            });
        }
        s.design.mode = Mode::Symmetric;
        only("design.mode")
    } },
    Break { name: "Particles", apply: |s, r| {
        s.pso.particles = pick(&[0, 1, 1001, usize::MAX], r);
        only("pso.particles")
    } },
    Break { name: "MaxIterations", apply: |s, r| {
        s.pso.max_iterations = pick(&[0, 100_001], r);
        only("pso.max_iterations")
    } },
    Break { name: "InertiaStart", apply: |s, r| {
        s.pso.inertia_start = pick(&outside(0.0, 1.5), r);
        only("pso.inertia_start")
    } },
    Break { name: "InertiaEnd", apply: |s, r| {
        s.pso.inertia_end = pick(&outside(0.0, 1.5), r);
        only("pso.inertia_end")
    } },
    Break { name: "C1", apply: |s, r| {
        s.pso.c1 = pick(&outside(0.0, 4.0), r);
        only("pso.c1")
    } },
    Break { name: "C2", apply: |s, r| {
        s.pso.c2 = pick(&outside(0.0, 4.0), r);
        only("pso.c2")
    } },
    Break { name: "VelocityClamp", apply: |s, r| {
        s.pso.velocity_clamp = pick(&[f64::NAN, f64::INFINITY, 0.0, -0.1, 1.01], r);
        only("pso.velocity_clamp")
    } },
    Break { name: "StallIterations", apply: |s, r| {
        s.pso.stall_iterations = pick(&[0, 100_001], r);
        only("pso.stall_iterations")
    } },
    Break { name: "StallTolerance", apply: |s, r| {
        s.pso.stall_tolerance = pick(&[f64::NAN, f64::INFINITY, -1e-9, 1.0, 2.0], r);
        only("pso.stall_tolerance")
    } },
    Break { name: "NoExperts", apply: |s, _| {
        s.weights.expert_table.clear();
        only("weights.expert_table")
    } },
    Break { name: "TooManyExperts", apply: |s, _| {
        s.weights.expert_table = vec![[0.2; 5]; 101];
        only("weights.expert_table")
    } },
    Break { name: "ExpertWeight", apply: |s, r| {
        let rows = s.weights.expert_table.len();
        let (e, j) = (r % rows, (r / rows) % 5);
        s.weights.expert_table[e][j] =
            pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.1], r / (5 * rows));
        only(format!("weights.expert_table[{}][{}]", e + 1, j + 1))
    } },
    Break { name: "ExpertsAllZero", apply: |s, _| {
        s.weights.custom = None;
        s.weights.expert_table.iter_mut().for_each(|row| *row = [0.0; 5]);
        only("weights.expert_table")
    } },
    Break { name: "CustomWeight", apply: |s, r| {
        let j = r % 5;
        let mut c = s.weights.custom.unwrap_or([0.2; 5]);
        c[j] = pick(&[f64::NAN, f64::INFINITY, -1e-3], r / 5);
        s.weights.custom = Some(c);
        only(format!("weights.custom[{}]", j + 1))
    } },
    Break { name: "CustomAllZero", apply: |s, _| {
        s.weights.custom = Some([0.0; 5]);
        only("weights.custom")
    } },
    Break { name: "NoSweepSpeeds", apply: |s, _| {
        s.study.sweep_speeds_kmh.clear();
        only("study.sweep_speeds_kmh")
    } },
    Break { name: "TooManySweepSpeeds", apply: |s, _| {
        s.study.sweep_speeds_kmh = vec![30.0; 33];
        only("study.sweep_speeds_kmh")
    } },
    Break { name: "SweepSpeed", apply: |s, r| {
        let k = r % s.study.sweep_speeds_kmh.len();
        s.study.sweep_speeds_kmh[k] = pick(&[f64::NAN, f64::INFINITY, 0.5, -10.0, 151.0], r / 7);
        only(format!("study.sweep_speeds_kmh[{}]", k + 1))
    } },
    Break { name: "HistoryPoints", apply: |s, r| {
        s.study.history_points = pick(&[0, 9, 20_001, usize::MAX], r);
        only("study.history_points")
    } },
];

proptest! {
    #![proptest_config(config(600))]

    /// Every entry point refuses a setup with one broken field, with the typed error naming
    /// exactly that field and saying what is allowed: `Setup::validate`, `StudyDriver::new`
    /// (which must fail before any work) and, for what it sees, `Evaluator::new`.
    #[test]
    fn a_setup_with_one_broken_field_is_refused_naming_that_field(
        s in setup(),
        b in prop::sample::select(BREAKS),
        r in any::<usize>(),
    ) {
        let mut s = s;
        let (field, evaluator_field) = (b.apply)(&mut s, r);
        let err = s.validate().err();
        prop_assert!(err.is_some(), "{:?} was accepted: {:?}", b, s);
        let err = err.unwrap();
        prop_assert_eq!(&err.field, &field, "{:?}: {}", b, err);
        prop_assert!(!err.message.is_empty());
        prop_assert_eq!(StudyDriver::new(&s).err(), Some(err.clone()));
        if let Some(f) = evaluator_field {
            match Evaluator::new(&s.vehicle, &s.conditions, &s.constraints) {
                Ok(_) => prop_assert!(false, "{:?}: the evaluator accepted it", b),
                Err(e) => prop_assert_eq!(e.field, f),
            }
        }
    }

    /// An allocation with one broken entry, or the wrong length, is refused by every
    /// evaluation, naming it.
    #[test]
    fn a_broken_allocation_is_refused_naming_the_entry(
        (v, a) in vehicle_and_allocation(),
        kind in 0..4usize,
        r in any::<usize>(),
    ) {
        let n = v.wheel_count();
        let mut a = a;
        let i = r % n;
        let field = match kind {
            0 => {
                if r % 2 == 0 { a.ks_n_per_m.pop(); } else { a.ks_n_per_m.push(1e5); }
                "allocation.ks_n_per_m".to_string()
            }
            1 => {
                if r % 2 == 0 { a.cs_ns_per_m.pop(); } else { a.cs_ns_per_m.push(1e4); }
                "allocation.cs_ns_per_m".to_string()
            }
            2 => {
                a.ks_n_per_m[i] = pick(&not_positive(1e8), r / n);
                format!("allocation.ks_n_per_m[{}]", i + 1)
            }
            _ => {
                a.cs_ns_per_m[i] = pick(&outside(0.0, 1e7), r / n);
                format!("allocation.cs_ns_per_m[{}]", i + 1)
            }
        };
        let ev = evaluator(&v, &Conditions::default(), &Constraints::default());
        prop_assert_eq!(ev.evaluate(&a).unwrap_err().field, field.clone());
        prop_assert_eq!(ev.report(&a, Method::Steady).unwrap_err().field, field.clone());
        prop_assert_eq!(ev.simulate(&a, 0).map(|_| ()).unwrap_err().field, field);
    }
}

/// Regression: a custom spectrum of zero amplitude is a valid road (a flat-road check), but a
/// study on it divided 0 by 0 (every e0_j but PI5's was 0), and reported itself complete with
/// a passed self-check, no optima and NaN for the baseline's U. It is refused up front.
#[test]
fn a_study_on_a_flat_road_is_refused_up_front() {
    for spectrum in [
        Spectrum::Rational {
            sigma_m: 0.0,
            alpha_per_m: 0.25,
        },
        Spectrum::PowerLaw {
            g0_m3: 0.0,
            n0_cycles_per_m: 0.1,
            waviness: 2.0,
        },
        // So small that every response underflows to 0.
        Spectrum::Rational {
            sigma_m: 1e-200,
            alpha_per_m: 0.25,
        },
    ] {
        let mut setup = Setup::default();
        setup.conditions.road.spectrum = spectrum.clone();
        setup.validate().unwrap();
        let err = StudyDriver::new(&setup).err().unwrap();
        assert_eq!(err.field, "conditions.road.spectrum", "{spectrum:?}: {err}");
        // Rating an allocation on it is still fine: zero response, PI5 = 1.
        let ev = evaluator(&setup.vehicle, &setup.conditions, &setup.constraints);
        let ix = ev.evaluate(&Allocation::baseline(&setup.vehicle)).unwrap();
        assert_eq!(ix.pi, [0.0, 0.0, 0.0, 0.0, 1.0]);
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// Regression: finite weights whose sum overflows (five of 1e308) all normalised to 0,
    /// making the fused objective U ≡ 0. Any finite, non-negative weights that are not all zero
    /// normalise to their own proportions, summing to 1.
    #[test]
    fn weights_normalise_to_their_proportions_whatever_their_size(
        w in prop::array::uniform5(prop_oneof![Just(0.0), 0.0..1.0f64, 1e300..f64::MAX]),
    ) {
        prop_assume!(w.iter().any(|&x| x > 0.0));
        let n = trackride::objective::normalise("weights.custom", &w).unwrap();
        let sum: f64 = n.w.iter().sum();
        prop_assert!((sum - 1.0).abs() < 1e-12, "{:?} → {:?}", w, n);
        let max = w.iter().fold(0.0f64, |m, &x| m.max(x));
        let nmax = n.w.iter().fold(0.0f64, |m, &x| m.max(x));
        for j in 0..5 {
            prop_assert!(n.w[j].is_finite() && n.w[j] >= 0.0);
            prop_assert!((n.w[j] / nmax - w[j] / max).abs() < 1e-12, "{:?} → {:?}", w, n);
        }
        let settings = Weights { expert_table: vec![[0.2; 5]], custom: Some(w) };
        prop_assert_eq!(settings.expert().unwrap(), n);
    }
}

/// The steady-state signal of every wheel's displacement, synthesised directly, sampled
/// `dense` times per grid step of the steady evaluator over its window: an independent
/// maximum.
fn dense_window_max(v: &Vehicle, a: &Allocation, c: &Conditions, dense: usize) -> Vec<f64> {
    let road = Road::new(&c.road, v.rut_distance_m, c.seed);
    let delays = v.delay_distances_m();
    let ev = evaluator(v, c, &Constraints::default());
    let w = ev.window();
    let h =
        w.period_s / trackride::response::steady::samples_per_period(&c.road) as f64 / dense as f64;
    let steps = (w.duration_s() / h).ceil() as usize;
    let omega: Vec<f64> = road
        .n_cycles_per_m
        .iter()
        .map(|n| 2.0 * PI * c.speed_m_per_s() * n)
        .collect();
    let mut y = vec![Vec::new(); v.wheel_count()];
    for (k, &om) in omega.iter().enumerate() {
        let q: Vec<Complex64> = (0..v.wheel_count())
            .map(|i| road.wheel_amplitude(v.wheels[i].ly_m > 0.0, delays[i], k))
            .collect();
        let (u, xt) = response_at(v, a, om, &q);
        for (i, wh) in v.wheels.iter().enumerate() {
            y[i].push(xt[i] - (u[0] + u[1] * wh.lz_m + u[2] * wh.ly_m));
        }
    }
    y.iter()
        .map(|yi| {
            (0..=steps)
                .map(|j| {
                    let t = (w.t0_s + j as f64 * h).min(w.t0_s + w.duration_s());
                    yi.iter()
                        .zip(&omega)
                        .map(|(c, om)| (c * Complex64::from_polar(1.0, om * t)).im)
                        .sum::<f64>()
                        .abs()
                })
                .fold(0.0, f64::max)
        })
        .collect()
}

/// Regression: the steady maxima came from a grid of about four samples per shortest road
/// wavelength, refined by a parabola through the largest sample only. Where the response
/// crowds the band top (a flat spectrum, light damping, low speed) the true peak sits between
/// samples, often beside a smaller one, and the maxima came out up to 5 % low (6.5 % for a
/// tone in the worst phase). They now match the exact signal.
#[test]
fn maxima_between_grid_samples_are_found() {
    let v = Vehicle::default();
    let a = Allocation::uniform(v.wheel_count(), 2.0e5, CS.0);
    // Before the fix these were 2.9 %, 2.5 % and 4.8 % low at their worst wheel.
    for (speed_kmh, seed) in [(5.0, 1), (6.0, 2), (10.0, 3)] {
        let c = Conditions {
            road: RoadSetup {
                spectrum: Spectrum::Rational {
                    sigma_m: 0.02,
                    alpha_per_m: 100.0,
                },
                ..RoadSetup::default()
            },
            speed_kmh,
            seed,
            ..Conditions::default()
        };
        let steady = evaluator(&v, &c, &Constraints::default())
            .evaluate(&a)
            .unwrap()
            .max_disp;
        let dense = dense_window_max(&v, &a, &c, 16);
        for i in 0..v.wheel_count() {
            // Sampled 64 times per shortest cycle, the dense maximum is within 0.13 % below
            // the true one; the evaluator's is the true one.
            let e = (steady[i] - dense[i]) / dense[i];
            assert!(
                (-1e-9..2e-3).contains(&e),
                "{speed_kmh} km/h wheel {}: steady {} dense {} ({:.3} %)",
                i + 1,
                steady[i],
                dense[i],
                100.0 * e
            );
        }
    }
}

/// SPEC §3.3 says whole road periods make the cross terms between harmonics cancel. Only the
/// difference terms `cos((ω_k − ω_l)t)` do: the sum terms `cos((ω_k + ω_l)t)` (and each
/// harmonic's own `cos 2ω_k t`) complete `2 n_0/Δn + k + l` cycles a period, not a whole
/// number (2.56 + k + l with the default band). In a one-period window at low speed, where the
/// lowest harmonic turns only 1.28 times, an output carried by the lowest harmonics is off its
/// steady-state RMS by a few per cent in any window of that length. The dynamic tyre load
/// is such an output (the ruts' long waves twist the vehicle quasi-statically); PI5 as an
/// index stays within 1 % because the static load dominates it. The time-domain run measures
/// exactly the windowed value: the difference is the window's, not an evaluator's.
#[test]
fn a_one_period_window_does_not_cancel_the_sum_frequency_terms() {
    let v = Vehicle::default();
    let a = Allocation::baseline(&v);
    let c = Conditions {
        speed_kmh: 5.0,
        ..Conditions::default()
    };
    let ev = evaluator(&v, &c, &Constraints::default());
    assert_eq!(ev.window().periods, 1);
    let (timed, run) = ev.simulate(&a, 0).unwrap();
    let steady = ev.evaluate(&a).unwrap();
    let w1 = Model::new(&v, &a).unwrap().static_loads_n()[0];
    let (omega, y) = harmonic_outputs(&v, &a, &c);
    let count = ev.window().periods * ev.window().time_samples_per_period;
    let windowed = windowed_rms(&omega, &y[3], run.window_start_s, run.time_step_s, count);
    let exact = exact_rms(&y[3]);
    let (st, ti) = ((steady.pi[4] - 1.0) * w1, (timed.pi[4] - 1.0) * w1);
    assert!(rel(st, exact) < 1e-9);
    assert!(
        rel(windowed, exact) > 0.015,
        "window error {:.3} %",
        100.0 * rel(windowed, exact)
    );
    assert!(rel(ti, windowed) < 1e-3, "time {ti} windowed {windowed}");
    assert!(rel(timed.pi[4], steady.pi[4]) < 0.01);
}

/// At the least damped corner of Table 4 (cs = 4080 N s/m on every wheel) the paper's vehicle
/// has a pitch mode that decays at 0.21 /s, a 4.7 s time constant: SPEC §3.3's 3 s of settling
/// leave about half of the start-up transient in the window, and the time-domain run then
/// differs from the steady state by up to 3.7 % (RMS) and 11 % (maxima) between 10 and
/// 120 km/h. With the settling sized to the slowest mode the two agree to SPEC §4.
#[test]
fn the_evaluators_agree_at_the_least_damped_corner_once_the_transient_has_decayed() {
    let v = Vehicle::default();
    let a = Allocation::uniform(v.wheel_count(), 2.0e5, CS.0);
    let settle_s = settling_time_s(&v, &a);
    assert!(settle_s > 20.0 && settle_s < 60.0, "{settle_s}");
    for speed_kmh in [30.0, 50.0] {
        let c = Conditions {
            speed_kmh,
            settle_s,
            ..Conditions::default()
        };
        let ev = evaluator(&v, &c, &Constraints::default());
        let steady = ev.evaluate(&a).unwrap();
        let (timed, _) = ev.simulate(&a, 0).unwrap();
        for j in [0, 2, 3, 4] {
            assert!(
                rel(timed.pi[j], steady.pi[j]) < 0.01,
                "{speed_kmh} km/h PI{}",
                j + 1
            );
        }
        for i in 0..v.wheel_count() {
            assert!(
                rel(timed.max_disp[i], steady.max_disp[i]) < 0.02,
                "{speed_kmh} km/h wheel {}",
                i + 1
            );
        }
    }
}
