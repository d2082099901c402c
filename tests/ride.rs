//! Ride metrics: ISO 2631-1 weighting, absorbed power, VDV, ride-limited speed and obstacle
//! shock. Each case checks a truth derived apart from the code under test: a published
//! table, a second implementation, a closed form or a second method.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use std::f64::consts::PI;
use trackride::indexes::Constraints;
use trackride::linalg;
use trackride::model::{Model, G_M_PER_S2};
use trackride::response::{Conditions, Evaluator};
use trackride::ride::filter::Cascade;
use trackride::ride::iso2631::{self, ComfortBand};
use trackride::ride::ride_limit::{self, Outcome, RideLimit};
use trackride::ride::shock::{self, ShockSetup};
use trackride::ride::vdv::WindowSignal;
use trackride::ride::{absorbed_power, DriverHarmonics, RideMetrics};
use trackride::road::{GjbRoad, Road, Spectrum};
use trackride::vehicle::{Allocation, Vehicle};

#[macro_use]
mod common;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// ISO 8041-1:2017 Annex B, Table B.8: the Wk weighting factor at the one-third-octave band
/// centres `10^(n/10)` Hz, n = −10 (0.1 Hz) to 26 (398 Hz), to four significant figures (the
/// same band-limited Wk as ISO 2631-1:1997 Table 3, printed at the exact band centres).
/// Transcribed from the reference data of the phonometry project
/// (github.com/jmrplens/phonometry, tests/reference_data/vibration.py).
const WK_ANNEX_B: [(i32, f64); 37] = [
    (-10, 0.03121),
    (-9, 0.04931),
    (-8, 0.07756),
    (-7, 0.1207),
    (-6, 0.1832),
    (-5, 0.2644),
    (-4, 0.3504),
    (-3, 0.4188),
    (-2, 0.4588),
    (-1, 0.4767),
    (0, 0.4825),
    (1, 0.4846),
    (2, 0.4935),
    (3, 0.5308),
    (4, 0.6335),
    (5, 0.8071),
    (6, 0.9648),
    (7, 1.039),
    (8, 1.054),
    (9, 1.037),
    (10, 0.9884),
    (11, 0.8989),
    (12, 0.7743),
    (13, 0.6373),
    (14, 0.5103),
    (15, 0.4031),
    (16, 0.316),
    (17, 0.2451),
    (18, 0.1857),
    (19, 0.1339),
    (20, 0.08873),
    (21, 0.05311),
    (22, 0.02922),
    (23, 0.01528),
    (24, 0.007795),
    (25, 0.003935),
    (26, 0.001978),
];

case! {
    fn wk_matches_the_tabulated_weighting_factors_to_a_tenth_of_a_per_cent() {
        for (n, factor) in WK_ANNEX_B {
            let f = libm::pow(10.0, n as f64 / 10.0);
            let g = iso2631::wk_gain(f);
            // Four significant figures carry at most 0.05 % rounding.
            assert!(rel(g, factor) < 1e-3, "band {n} ({f:.4} Hz): |Wk| = {g}, table {factor}");
        }
    }
}

case! {
    fn comfort_bands_follow_annex_c_and_overlap_where_it_does() {
        use ComfortBand::*;
        assert_eq!(iso2631::comfort_bands(0.2), vec![NotUncomfortable]);
        assert_eq!(iso2631::comfort_bands(0.4), vec![ALittleUncomfortable]);
        assert_eq!(iso2631::comfort_bands(0.55), vec![ALittleUncomfortable, FairlyUncomfortable]);
        assert_eq!(iso2631::comfort_bands(0.9), vec![FairlyUncomfortable, Uncomfortable]);
        assert_eq!(iso2631::comfort_bands(1.4), vec![Uncomfortable, VeryUncomfortable]);
        assert_eq!(iso2631::comfort_bands(2.2), vec![VeryUncomfortable, ExtremelyUncomfortable]);
        assert_eq!(iso2631::comfort_bands(4.0), vec![ExtremelyUncomfortable]);
        // Every value falls in at least one band.
        for i in 0..400 {
            assert!(!iso2631::comfort_bands(i as f64 * 0.01).is_empty());
        }
    }
}

/// Project Chrono's discrete vertical absorbed-power filter, coded here from its published
/// coefficient formulas (`ChAbsorbed_Power_Vertical::Config`), as a second implementation.
fn chrono_absorbed_power_filter(ts: f64, u: &[f64]) -> Vec<f64> {
    let b = [
        29.0 * ts * (22.0 * ts + 1.0),
        29.0 * ts * (22.0 * ts - 1.0),
        -29.0 * ts * (22.0 * ts + 1.0),
        -29.0 * ts * (22.0 * ts - 1.0),
    ];
    let p = (63.0 * ts + 2.0, 63.0 * ts - 2.0);
    let q = (
        375.0 * ts * ts + 24.0 * ts + 2.0,
        750.0 * ts * ts - 4.0,
        375.0 * ts * ts - 24.0 * ts + 2.0,
    );
    let a = [
        p.0 * q.0,
        p.1 * q.0 + p.0 * q.1,
        p.0 * q.2 + p.1 * q.1,
        p.1 * q.2,
    ];
    let mut y = vec![0.0; u.len()];
    for k in 0..u.len() {
        let mut acc = 0.0;
        for j in 0..4 {
            if k >= j {
                acc += b[j] * u[k - j];
            }
            if j > 0 && k >= j {
                acc -= a[j] * y[k - j];
            }
        }
        y[k] = acc / a[0];
    }
    y
}

case! {
    fn a_pure_tone_gives_each_metric_its_closed_form() {
        for f in [1.0, 2.5, 5.0, 8.0, 20.0] {
            let amp = 1.3;
            let h = DriverHarmonics { freq_hz: vec![f], acc_m_per_s2: vec![Complex64::new(0.4, amp)] };
            let a = Complex64::new(0.4, amp).norm();
            // a_w of a tone: amplitude × |Wk| / √2.
            assert!(rel(h.aw_m_per_s2(), a * iso2631::wk_gain(f) / 2f64.sqrt()) < 1e-12);
            // Absorbed power of a tone, against Chrono's discrete filter on the sampled tone
            // (ft/s² in, mean square out), averaged over whole cycles after it has settled.
            let ts = 1e-4;
            let cycles = (f * 20.0).ceil();
            let n = (cycles / f / ts).round() as usize;
            let u: Vec<f64> = (0..2 * n)
                .map(|k| a * absorbed_power::FT_PER_M * libm::sin(2.0 * PI * f * k as f64 * ts))
                .collect();
            let y = chrono_absorbed_power_filter(ts, &u);
            let p_chrono = y[n..].iter().map(|v| v * v).sum::<f64>() / n as f64;
            let p = h.absorbed_power_w();
            assert!(rel(p, p_chrono) < 1e-3, "{f} Hz: {p} W, Chrono's filter {p_chrono} W");
        }
        // At 6.31 Hz, the Wk peak, a 1 m/s² amplitude tone has a_w = 1.054/√2 (table).
        let f = libm::pow(10.0, 0.8);
        let h = DriverHarmonics { freq_hz: vec![f], acc_m_per_s2: vec![Complex64::new(0.0, 1.0)] };
        assert!(rel(h.aw_m_per_s2(), 1.054 / 2f64.sqrt()) < 1e-3);
        // VDV of a tone over whole cycles: A (3T/8)^¼; crest factor √2.
        let dw = 2.0 * PI / 5.0;
        let amp = 2.0;
        let coef = [Complex64::new(0.0, amp)];
        let d = WindowSignal { coef: &coef, omega0_rad_per_s: 7.0 * dw, domega_rad_per_s: dw, t0_s: 3.0, periods: 4 }.dose();
        let t = 20.0;
        assert!(rel(d.window_s, t) < 1e-12);
        assert!(rel(d.vdv_m_per_s175, amp * libm::pow(3.0 * t / 8.0, 0.25)) < 1e-9, "{d:?}");
        assert!(rel(d.rms_m_per_s2, amp / 2f64.sqrt()) < 1e-9);
        assert!(rel(d.crest_factor, 2f64.sqrt()) < 0.02, "{d:?}");
    }
}

case! {
    fn a_time_domain_wk_chain_on_the_simulated_signal_agrees_with_the_exact_a_w() {
        let v = Vehicle::default();
        let a = Allocation::baseline(&v);
        let setup = trackride::setup::Setup {
            conditions: Conditions { min_window_s: 40.0, ..Conditions::default() },
            ..Default::default()
        };
        // A study's window: the settling time sized to the design box.
        let c = setup.run_conditions().unwrap();
        let exact = RideMetrics::evaluate(&v, &a, &c).unwrap();
        assert_eq!(RideMetrics::for_setup(&setup, &a).unwrap(), exact);
        let ev = Evaluator::new(&v, &c, &Constraints::default()).unwrap();
        let (_, run) = ev.simulate(&a, 1).unwrap();
        let w = ev.window();
        let m = w.time_samples_per_period;
        assert!(w.periods >= 6);
        let weighted = iso2631::wk().discretise(run.time_step_s).run(&run.histories.acc1_m_per_s2);
        // Two road periods let the filter's start-up die away; the RMS then covers whole periods.
        let tail = &weighted[2 * m..w.periods * m];
        let aw_time = libm::sqrt(tail.iter().map(|x| x * x).sum::<f64>() / tail.len() as f64);
        let e = rel(aw_time, exact.aw_m_per_s2);
        assert!(e < 0.01, "time-domain a_w {aw_time}, exact {}", exact.aw_m_per_s2);
        // The weighting matters here: a_w is well below PI1 for this vehicle.
        assert!(exact.aw_m_per_s2 < 0.9 * ev.evaluate(&a).unwrap().pi[0]);
        assert!(exact.vdv_m_per_s175 > 0.0 && exact.crest_factor > 2f64.sqrt());
        // The steady evaluator's PSD of z̈_1 gives the same exact values.
        let (f, psd) = ev.plan().acc1_psd(&v, &a);
        assert!(rel(trackride::ride::weighted_rms_from_psd(&f, &psd), exact.aw_m_per_s2) < 1e-9);
        assert!(rel(trackride::ride::absorbed_power_from_psd(&f, &psd), exact.absorbed_power_w) < 1e-9);
    }
}

case! {
    fn the_ride_limited_speed_is_consistent_with_direct_evaluation() {
        let v = Vehicle::default();
        let a = Allocation::baseline(&v);
        let on = |road: GjbRoad| {
            let mut c = Conditions::default();
            c.road.spectrum = Spectrum::Gjb { road };
            c
        };
        // 6 W on the gravel preset, a_w = 1 m/s² on Gobi: both are reached between 5 and 100 km/h.
        for (c, limit) in [
            (on(GjbRoad::Gravel), RideLimit::AbsorbedPowerW(6.0)),
            (on(GjbRoad::Gobi), RideLimit::WeightedAccelMPerS2(1.0)),
        ] {
            let road = Road::new(&c.road, v.rut_distance_m, c.seed);
            let r = ride_limit::ride_limited_speed(&v, &a, &c, limit).unwrap();
            assert_eq!(r.outcome, Outcome::Reached, "{limit:?}: {r:?}");
            let (hi, lo) = (r.speed_kmh.unwrap(), r.below_kmh.unwrap());
            assert!(hi - lo <= ride_limit::TOLERANCE_KMH + 1e-12 && hi > lo);
            let at = |kmh: f64| limit.metric(&DriverHarmonics::solve(&v, &a, &road, kmh / 3.6));
            let target = match limit {
                RideLimit::AbsorbedPowerW(x) | RideLimit::WeightedAccelMPerS2(x) => x,
            };
            assert!(at(hi) >= target && at(lo) < target, "{limit:?}: {} at {hi}, {} at {lo}", at(hi), at(lo));
            assert!(rel(r.metric_at_speed, at(hi)) < 1e-12);
            // The same value from the full steady metrics at that speed.
            let full = RideMetrics::evaluate(&v, &a, &Conditions { speed_kmh: hi, ..c.clone() }).unwrap();
            let direct = match limit {
                RideLimit::AbsorbedPowerW(_) => full.absorbed_power_w,
                RideLimit::WeightedAccelMPerS2(_) => full.aw_m_per_s2,
            };
            assert!(rel(direct, r.metric_at_speed) < 1e-12);
            // The scan found the first crossing: every scan speed below the bracket is under the limit.
            let mut s = ride_limit::MIN_SPEED_KMH;
            while s < lo {
                assert!(at(s) < target, "{limit:?} reached at {s} km/h, below the reported bracket");
                s += 2.5;
            }
        }
        // On the paved preset the baseline stays under 6 W all the way to 100 km/h.
        let r = ride_limit::ride_limited_speed(&v, &a, &on(GjbRoad::Paved), RideLimit::AbsorbedPowerW(6.0)).unwrap();
        assert_eq!(r.outcome, Outcome::NotReached);
        assert_eq!(r.describe(), "not reached below 100 km/h");
        let e = ride_limit::ride_limited_speed(&v, &a, &on(GjbRoad::Gobi), RideLimit::AbsorbedPowerW(-1.0)).unwrap_err();
        assert_eq!(e.field, "limit");
    }
}

/// The default vehicle has no tyre damping, so the state-space model is
/// `ẋ = A x + B q` with B only on the wheel velocity rows.
fn foh_obstacle_run(
    v: &Vehicle,
    a: &Allocation,
    s: &ShockSetup,
    dt: f64,
    t_end: f64,
) -> (Vec<f64>, Vec<f64>) {
    let model = Model::new(v, a).unwrap();
    let d = model.dof();
    let n = v.wheel_count();
    let ns = 2 * d;
    let am = model.state_matrix();
    let mut b = DMatrix::zeros(ns, n);
    for (i, w) in v.wheels.iter().enumerate() {
        assert_eq!(w.tyre_damping_ns_per_m, 0.0);
        b[(d + 3 + i, i)] = w.tyre_stiffness_n_per_m / w.mass_kg;
    }
    // Van Loan: exp([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]) holds Φ, Γ0 and Γ1 of the
    // first-order hold, x_{k+1} = Φ x_k + (Γ0 − Γ1) q_k + Γ1 q_{k+1}.
    let na = ns + 2 * n;
    let mut e = DMatrix::zeros(na, na);
    e.view_mut((0, 0), (ns, ns)).copy_from(&(&am * dt));
    e.view_mut((0, ns), (ns, n)).copy_from(&(&b * dt));
    for i in 0..n {
        e[(ns + i, ns + n + i)] = 1.0;
    }
    let ex = linalg::expm(&e);
    let phi = ex.view((0, 0), (ns, ns)).into_owned();
    let g0 = ex.view((0, ns), (ns, n)).into_owned();
    let g1 = ex.view((0, ns + n), (ns, n)).into_owned();
    let v_mps = s.speed_kmh / 3.6;
    let delays = v.delay_distances_m();
    let road = |t: f64| -> DVector<f64> {
        DVector::from_iterator(
            n,
            (0..n).map(|i| {
                if s.one_track && v.wheels[i].ly_m < 0.0 {
                    0.0
                } else {
                    s.wheel_path_m(v_mps * t - delays[i] - s.lead_m)
                }
            }),
        )
    };
    let lever = model.lever(0);
    let loads = model.static_loads_n();
    let kt1 = v.wheels[0].tyre_stiffness_n_per_m;
    let mut x = DVector::zeros(ns);
    let steps = (t_end / dt) as usize;
    let (mut acc, mut load1) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let mut q = road(0.0);
    for k in 0..steps {
        let xd = &am * &x;
        acc.push((0..3).map(|j| lever[j] * xd[d + j]).sum::<f64>());
        load1.push(loads[0] - kt1 * (x[3] - q[0]));
        let qn = road((k + 1) as f64 * dt);
        x = &phi * &x + (&g0 - &g1) * &q + &g1 * &qn;
        q = qn;
    }
    (acc, load1)
}

/// Sample step of both methods in the obstacle comparison: the default output grid.
const STEP: f64 = 5e-4;

case! {
    fn the_obstacle_response_agrees_with_an_exact_time_stepping_run() {
        let v = Vehicle::default();
        let a = Allocation::baseline(&v);
        for one_track in [false, true] {
            let s = ShockSetup { height_in: 8.0, speed_kmh: 20.0, one_track, sample_step_s: STEP, ..ShockSetup::default() };
            let r = shock::obstacle_response(&v, &a, &s).unwrap();
            let dt = STEP;
            let t_end = r.history.t_s.last().copied().unwrap();
            let (acc, load1) = foh_obstacle_run(&v, &a, &s, dt, t_end);
            let raw_peak = acc.iter().fold(0.0f64, |m, x| m.max(x.abs())) / G_M_PER_S2;
            assert!(rel(r.peak_unfiltered_g, raw_peak) < 1e-3, "one track {one_track}: unfiltered {} g, time stepping {raw_peak} g", r.peak_unfiltered_g);
            let filtered = Cascade::butterworth_low_pass(4, 30.0).discretise(dt).run(&acc);
            let peak = filtered.iter().fold(0.0f64, |m, x| m.max(x.abs())) / G_M_PER_S2;
            assert!(rel(r.peak_g, peak) < 1e-3, "one track {one_track}: filtered {} g, time stepping {peak} g", r.peak_g);
            let min_load = load1.iter().copied().fold(f64::INFINITY, f64::min);
            let swing = r.static_load_n[0] - min_load;
            assert!((r.min_load_n[0] - min_load).abs() < 0.01 * swing, "wheel 1 least load {} N, time stepping {min_load} N", r.min_load_n[0]);
        }
    }
}

case! {
    fn a_crawl_over_the_obstacle_loads_the_tyre_as_the_static_solution_does() {
        // At 0.1 km/h the wheel takes 30 s over an 8 in half-round, dozens of pitch and
        // bounce periods: on the crest, wheel 1 carries what the static stiffness solve gives
        // for the road raised r under both front wheels (wheels 1 and 7, both tracks), with no
        // other wheel on the obstacle yet.
        let v = Vehicle::default();
        let a = Allocation::baseline(&v);
        let s = ShockSetup { height_in: 8.0, speed_kmh: 0.1, sample_step_s: 2e-3, ..ShockSetup::default() };
        assert!(s.contact_length_m() < v.wheels[0].lz_m - v.wheels[1].lz_m);
        let r = shock::obstacle_response(&v, &a, &s).unwrap();
        let model = Model::new(&v, &a).unwrap();
        let kt = v.wheels[0].tyre_stiffness_n_per_m;
        let mut f = DVector::zeros(model.dof());
        for (i, w) in v.wheels.iter().enumerate() {
            if w.lz_m == v.wheels[0].lz_m {
                f[3 + i] = w.tyre_stiffness_n_per_m * s.radius_m();
            }
        }
        let u = model.stiffness_matrix().lu().solve(&f).unwrap();
        let static_crest = r.static_load_n[0] + kt * (s.radius_m() - u[3]);
        let t_crest = (s.lead_m + 0.5 * s.contact_length_m()) / (s.speed_kmh / 3.6);
        let j = r.history.t_s.iter().position(|&t| t >= t_crest).unwrap();
        let crest = r.history.load1_n[j];
        assert!((r.history.road1_m[j] - s.radius_m()).abs() < 1e-3 * s.radius_m());
        assert!(rel(crest, static_crest) < 0.01, "crest load {crest} N, static solve {static_crest} N");
        // The dynamic part is small against the static change at a crawl.
        assert!(rel(static_crest, r.static_load_n[0]) > 1.0);
        assert!(r.peak_g < 0.05, "{} g at a crawl", r.peak_g);
    }
}

case! {
    fn the_shock_limited_speed_brackets_the_limit_and_flags_lift_off() {
        let v = Vehicle::default();
        let a = Allocation::baseline(&v);
        let s = ShockSetup::default();
        let r = shock::shock_limited_speed(&v, &a, &s, 2.5).unwrap();
        // The baseline reaches 2.5 g over 8 in well inside the range.
        assert_eq!(r.outcome, Outcome::Reached, "{r:?}");
        let (hi, lo) = (r.speed_kmh.unwrap(), r.below_kmh.unwrap());
        assert!(hi - lo <= 0.1 + 1e-12 && hi > lo);
        let at = |kmh: f64| {
            shock::obstacle_response(&v, &a, &ShockSetup { speed_kmh: kmh, ..s.clone() }).unwrap()
        };
        assert!(at(hi).peak_g >= 2.5 && at(lo).peak_g < 2.5);
        assert_eq!(at(hi).lift_off_wheels, r.at_speed.lift_off_wheels);
        // The lift-off speed brackets the first tyre load below zero.
        let lift = r.lift_off_kmh.expect("the baseline lifts a wheel over 8 in");
        assert!(!at(lift).lift_off_wheels.is_empty());
        if lift > shock::LIFT_OFF_FLOOR_KMH {
            assert!(at(lift - 0.1).lift_off_wheels.is_empty());
        }
        // A 12 in obstacle at speed throws the wheels off the ground in the linear model.
        let hard = shock::obstacle_response(&v, &a, &ShockSetup { height_in: 12.0, speed_kmh: 60.0, ..s.clone() }).unwrap();
        assert!(!hard.lift_off_wheels.is_empty(), "{:?}", hard.min_load_n);
        let e = shock::obstacle_response(&v, &a, &ShockSetup { height_in: 40.0, ..s.clone() }).unwrap_err();
        assert_eq!(e.field, "height_in");
    }
}
