//! Core physics cases. This one file runs natively (`cargo test`) and in headless Chromium
//! (`cargo test --target wasm32-unknown-unknown`), so the two suites cannot drift.
//!
//! Each case checks a truth derived apart from the code under test: a closed form, an
//! equilibrium, a second method.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use std::f64::consts::PI;
use trackride::indexes::Constraints;
use trackride::model::Model;
use trackride::response::steady::{response_at, SteadyPlan};
use trackride::response::{time, Conditions, Evaluator};
use trackride::road::{GjbRoad, IsoClass, Road, RoadSetup, Spectrum};
use trackride::vehicle::{Allocation, Vehicle, Wheel};

#[macro_use]
mod common;
use common::rel;

/// The error of a setup that must be refused (the evaluator itself is too big to print).
fn refused(v: &Vehicle, c: &Conditions) -> trackride::InputError {
    match Evaluator::new(v, c, &Constraints::default()) {
        Err(e) => e,
        Ok(_) => panic!("accepted an invalid setup: {c:?}"),
    }
}

/// Paper Table 5 vehicle with each wheel's allocation a little different, so nothing passes
/// by symmetry alone.
fn varied_allocation(v: &Vehicle) -> Allocation {
    let n = v.wheel_count();
    Allocation {
        ks_n_per_m: (0..n).map(|i| 1.2e5 + 1.7e4 * i as f64).collect(),
        cs_ns_per_m: (0..n)
            .map(|i| 8.0e3 + 3.1e3 * ((i * 7) % n) as f64)
            .collect(),
    }
}

/// Two wheels a side at ±a, equal masses: symmetric about the centre of mass.
fn symmetric_vehicle() -> Vehicle {
    let wheel = |lz_m: f64, ly_m: f64| Wheel {
        lz_m,
        ly_m,
        mass_kg: 300.0,
        tyre_stiffness_n_per_m: 5.0e6,
        tyre_damping_ns_per_m: 0.0,
    };
    Vehicle {
        body_mass_kg: 12_000.0,
        pitch_inertia_kg_m2: 40_000.0,
        roll_inertia_kg_m2: 20_000.0,
        rut_distance_m: 2.4,
        wheels: vec![
            wheel(1.5, 1.2),
            wheel(-1.5, 1.2),
            wheel(1.5, -1.2),
            wheel(-1.5, -1.2),
        ],
    }
}

case! {
    fn static_loads_sum_to_the_weight() {
        let v = Vehicle::default();
        let m = Model::new(&v, &varied_allocation(&v)).unwrap();
        let loads = m.static_loads_n();
        let weight = v.total_mass_kg() * 9.81;
        assert!(rel(loads.iter().sum(), weight) < 1e-12);
        // The paper's geometry with the baseline: SPEC quotes about 18.3 kN front, 27.7 kN rear.
        let base = Model::new(&v, &Allocation::baseline(&v)).unwrap().static_loads_n();
        assert!((base[0] - 18_300.0).abs() < 100.0, "W1 = {}", base[0]);
        assert!((base[5] - 27_700.0).abs() < 100.0, "W6 = {}", base[5]);
    }
}

case! {
    fn a_symmetric_layout_carries_equal_loads() {
        let v = symmetric_vehicle();
        let loads = Model::new(&v, &Allocation::uniform(4, 2.0e5, 1.0e4)).unwrap().static_loads_n();
        let each = v.total_mass_kg() * 9.81 / 4.0;
        for l in loads {
            assert!(rel(l, each) < 1e-12, "{l} vs {each}");
        }
    }
}

case! {
    fn modal_frequencies_match_closed_form_estimates() {
        let v = Vehicle::default();
        let (ks, kt) = (2.0e5, v.wheels[0].tyre_stiffness_n_per_m);
        let modes = Model::new(&v, &Allocation::uniform(12, ks, 0.0)).unwrap().modes();
        // Springs in series with the tyres, wheels held: body modes of a rigid body on k_eq.
        let keq = ks * kt / (ks + kt);
        let hz = |w2: f64| w2.sqrt() / (2.0 * PI);
        let sum = |f: &dyn Fn(&Wheel) -> f64| v.wheels.iter().map(f).sum::<f64>();
        let bounce = hz(sum(&|_| keq) / v.body_mass_kg);
        let pitch = hz(sum(&|w| keq * w.lz_m * w.lz_m) / v.pitch_inertia_kg_m2);
        let roll = hz(sum(&|w| keq * w.ly_m * w.ly_m) / v.roll_inertia_kg_m2);
        let hop = hz((ks + kt) / v.wheels[0].mass_kg);
        let find = |label: &str| {
            modes
                .iter()
                .find(|m| m.label.starts_with(label))
                .unwrap_or_else(|| panic!("no {label} mode in {modes:?}"))
        };
        for (label, want) in [("bounce", bounce), ("pitch", pitch), ("roll", roll), ("wheel hop", hop)] {
            let got = find(label);
            assert!(rel(got.freq_hz, want) < 0.03, "{label}: {} Hz vs closed form {want} Hz", got.freq_hz);
            assert!(got.damping_ratio.abs() < 1e-6, "{label} is undamped but ζ = {}", got.damping_ratio);
        }
        assert_eq!(modes.len(), 15);
        assert_eq!(modes.iter().filter(|m| m.label.starts_with("wheel hop")).count(), 12);
    }
}

case! {
    fn the_schur_complement_solve_equals_the_full_complex_solve() {
        let v = Vehicle::default();
        let a = varied_allocation(&v);
        let m = Model::new(&v, &a).unwrap();
        let (mm, cc, kk) = (m.mass_matrix(), m.damping_matrix(), m.stiffness_matrix());
        for &w in &[0.7, 6.0, 13.0, 80.0, 150.0] {
            let q: Vec<Complex64> = (0..12).map(|i| Complex64::from_polar(0.01, 0.4 * i as f64)).collect();
            let (body, xt) = response_at(&v, &a, w, &q);
            let d = m.dof();
            let z = DMatrix::from_fn(d, d, |r, c| Complex64::new(kk[(r, c)] - w * w * mm[(r, c)], w * cc[(r, c)]));
            let f = DVector::from_fn(d, |r, _| {
                if r < 3 { Complex64::default() } else { q[r - 3] * Complex64::new(v.wheels[r - 3].tyre_stiffness_n_per_m, 0.0) }
            });
            let u = z.lu().solve(&f).unwrap();
            for r in 0..3 {
                assert!((u[r] - body[r]).norm() <= 1e-9 * u[r].norm().max(1e-12), "ω {w} body {r}");
            }
            for i in 0..12 {
                assert!((u[3 + i] - xt[i]).norm() <= 1e-9 * u[3 + i].norm(), "ω {w} wheel {i}");
            }
        }
    }
}

case! {
    fn a_symmetric_vehicle_on_equal_inputs_is_a_quarter_car() {
        let v = symmetric_vehicle();
        let (ks, cs) = (1.8e5, 9.0e3);
        let a = Allocation::uniform(4, ks, cs);
        let (mb, mt, kt) = (v.body_mass_kg / 4.0, 300.0, 5.0e6);
        for &w in &[1.0, 9.0, 40.0, 130.0] {
            let q = Complex64::new(0.02, 0.0);
            let (body, xt) = response_at(&v, &a, w, &[q; 4]);
            // 2-DOF quarter car: [−ω²mb + s, −s; −s, −ω²mt + s + kt] [x; xt] = [0; kt q].
            let s = Complex64::new(ks, w * cs);
            let a11 = Complex64::new(-w * w * mb, 0.0) + s;
            let a22 = Complex64::new(kt - w * w * mt, 0.0) + s;
            let det = a11 * a22 - s * s;
            let x = s * kt * q / det;
            let xw = a11 * kt * q / det;
            assert!((body[0] - x).norm() < 1e-10 * x.norm(), "ω {w}: bounce {} vs {}", body[0], x);
            assert!(body[1].norm() < 1e-12 && body[2].norm() < 1e-12, "no pitch or roll");
            for xi in xt {
                assert!((xi - xw).norm() < 1e-10 * xw.norm());
            }
        }
    }
}

fn conditions(road: Spectrum, speed_kmh: f64) -> Conditions {
    Conditions {
        road: RoadSetup {
            spectrum: road,
            ..RoadSetup::default()
        },
        speed_kmh,
        ..Conditions::default()
    }
}

case! {
    fn a_flat_road_gives_no_response_and_the_response_is_linear() {
        let v = Vehicle::default();
        let a = varied_allocation(&v);
        let rational = |sigma_m| Spectrum::Rational { sigma_m, alpha_per_m: 0.25 };
        let c0 = Constraints::default();
        let flat = Evaluator::new(&v, &conditions(rational(0.0), 40.0), &c0).unwrap();
        let i0 = flat.evaluate(&a).unwrap();
        assert_eq!(&i0.pi[..4], &[0.0; 4]);
        assert_eq!(i0.pi[4], 1.0, "no dynamic load: the coefficient is 1");
        assert!(i0.max_disp.iter().all(|&d| d == 0.0));
        let (t0, _) = flat.simulate(&a, 0).unwrap();
        assert_eq!(&t0.pi[..4], &[0.0; 4]);

        let one = Evaluator::new(&v, &conditions(rational(0.01), 40.0), &c0).unwrap();
        let two = Evaluator::new(&v, &conditions(rational(0.02), 40.0), &c0).unwrap();
        let (i1, i2) = (one.evaluate(&a).unwrap(), two.evaluate(&a).unwrap());
        for j in [0, 1, 2, 3] {
            assert!(rel(i2.pi[j], 2.0 * i1.pi[j]) < 1e-12, "PI{} doubles", j + 1);
        }
        assert!(rel(i2.pi[4] - 1.0, 2.0 * (i1.pi[4] - 1.0)) < 1e-12, "the dynamic part of PI5 doubles");
        for (d1, d2) in i1.max_disp.iter().zip(&i2.max_disp) {
            assert!(rel(*d2, 2.0 * d1) < 1e-12);
        }
    }
}

case! {
    fn each_wheel_sees_wheel_one_delayed_and_ruts_cohere_at_long_wavelengths() {
        let mut v = Vehicle::default();
        let c = conditions(Spectrum::Gjb { road: GjbRoad::Gobi }, 36.0);
        let speed = c.speed_m_per_s();
        let ev = Evaluator::new(&v, &c, &Constraints::default()).unwrap();
        let (_, r) = ev.simulate(&Allocation::baseline(&v), 97).unwrap();
        let road = Road::new(&c.road, v.rut_distance_m, c.seed);
        let h = &r.histories;
        for (j, &t) in h.t_s.iter().enumerate() {
            for (i, w) in v.wheels.iter().enumerate() {
                let tau = (v.wheels[0].lz_m - w.lz_m) / speed;
                // Direct sum of the harmonics at the delayed distance: a second method.
                let want = road.height_m(w.ly_m > 0.0, speed * (t - tau));
                assert!((h.road_m[i][j] - want).abs() < 1e-12, "wheel {} at t = {t}", i + 1);
            }
        }
        // ρ → 1 as the ruts come together: the right phases collapse onto the left ones.
        v.rut_distance_m = 1e-9;
        let close = Road::new(&c.road, v.rut_distance_m, 7);
        for (l, r) in close.phase_left_rad.iter().zip(&close.phase_right_rad) {
            assert!((l - r).abs() < 2e-3, "{l} vs {r}");
        }
    }
}

case! {
    fn the_harmonics_carry_the_spectrum_variance_over_the_band() {
        let (sigma, alpha) = (0.02, 0.25);
        let (lo, hi) = (0.011, 2.83);
        for (spectrum, integral) in [
            (
                Spectrum::Rational { sigma_m: sigma, alpha_per_m: alpha },
                2.0 * sigma * sigma / PI * ((2.0 * PI * hi / alpha).atan() - (2.0 * PI * lo / alpha).atan()),
            ),
            (
                Spectrum::Iso { class: IsoClass::C },
                256e-6 * 0.1 * 0.1 * (1.0 / lo - 1.0 / hi),
            ),
        ] {
            let setup = RoadSetup { spectrum, harmonics: 4000, n_lo_cycles_per_m: lo, n_hi_cycles_per_m: hi };
            let road = Road::new(&setup, 2.6, 3);
            assert!(rel(road.variance_m2(), integral) < 2e-3, "{} vs {integral}", road.variance_m2());
        }
    }
}

case! {
    fn time_and_steady_evaluators_agree_on_the_same_window() {
        let v = Vehicle::default();
        let a = varied_allocation(&v);
        for road in [Spectrum::Gjb { road: GjbRoad::Gobi }, Spectrum::Iso { class: IsoClass::D }] {
            for speed in [10.0, 50.0, 70.0] {
                let ev = Evaluator::new(&v, &conditions(road.clone(), speed), &Constraints::default()).unwrap();
                let steady = ev.evaluate(&a).unwrap();
                let (timed, _) = ev.simulate(&a, 0).unwrap();
                for j in [0, 2, 3, 4] {
                    let e = rel(timed.pi[j], steady.pi[j]);
                    assert!(e < 0.01, "{road:?} {speed} km/h PI{}: time {} steady {}", j + 1, timed.pi[j], steady.pi[j]);
                }
                for i in 0..12 {
                    let e = rel(timed.max_disp[i], steady.max_disp[i]);
                    assert!(e < 0.02, "{road:?} {speed} km/h max disp {}: {e}", i + 1);
                }
                assert!(rel(timed.cg_acc_rms, steady.cg_acc_rms) < 0.01);
            }
        }
    }
}

case! {
    fn the_baseline_on_gobi_at_50_kmh_reproduces_the_calibration() {
        let v = Vehicle::default();
        let ev = Evaluator::new(&v, &Conditions::default(), &Constraints::default()).unwrap();
        let pi1 = ev.evaluate(&Allocation::baseline(&v)).unwrap().pi[0];
        assert!(rel(pi1, 2.371) < 0.05, "PI1 = {pi1}, SPEC calibrates 2.371 m/s²");
    }
}

case! {
    fn invalid_inputs_name_their_field() {
        let ok = Vehicle::default();
        let cases: Vec<(Vehicle, &str)> = vec![
            (Vehicle { body_mass_kg: -1.0, ..ok.clone() }, "vehicle.body_mass_kg"),
            (Vehicle { pitch_inertia_kg_m2: f64::NAN, ..ok.clone() }, "vehicle.pitch_inertia_kg_m2"),
            (Vehicle { roll_inertia_kg_m2: 0.0, ..ok.clone() }, "vehicle.roll_inertia_kg_m2"),
            (Vehicle { wheels: ok.wheels[..7].to_vec(), ..ok.clone() }, "vehicle.wheels"),
            ({
                let mut v = ok.clone();
                v.wheels[3].mass_kg = f64::INFINITY;
                v
            }, "vehicle.wheels[4].mass_kg"),
            ({
                let mut v = ok.clone();
                v.wheels[2].tyre_stiffness_n_per_m = 0.0;
                v
            }, "vehicle.wheels[3].tyre_stiffness_n_per_m"),
            ({
                let mut v = ok.clone();
                v.wheels[4].lz_m = v.wheels[3].lz_m;
                v
            }, "vehicle.wheels[5].lz_m"),
            ({
                let mut v = ok.clone();
                v.wheels.swap(0, 1);
                v
            }, "vehicle.wheels[1]"),
        ];
        for (v, field) in cases {
            let err = v.validate().unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert!(!err.message.is_empty());
            assert_eq!(refused(&v, &Conditions::default()).field, field);
        }
        let ev = Evaluator::new(&ok, &Conditions::default(), &Constraints::default()).unwrap();
        let mut a = Allocation::baseline(&ok);
        a.ks_n_per_m[5] = -3.0;
        assert_eq!(ev.evaluate(&a).unwrap_err().field, "allocation.ks_n_per_m[6]");
        a.ks_n_per_m.pop();
        assert_eq!(ev.evaluate(&a).unwrap_err().field, "allocation.ks_n_per_m");
        let bad_speed = Conditions { speed_kmh: 0.0, ..Conditions::default() };
        assert_eq!(refused(&ok, &bad_speed).field, "speed_kmh");
        // The time-step limit binds the time-domain run; the steady evaluator takes no steps.
        let huge = Conditions { min_window_s: 600.0, time_step_s: 1e-5, ..Conditions::default() };
        let err = time::simulate(&ok, &Allocation::baseline(&ok), &huge, None, 0).unwrap_err();
        assert!(err.message.contains("the limit is 2000000"), "{err}");
        let no_band = Conditions {
            road: RoadSetup { n_hi_cycles_per_m: 0.01, ..RoadSetup::default() },
            ..Conditions::default()
        };
        assert_eq!(refused(&ok, &no_band).field, "road.n_hi_cycles_per_m");
        let _ = SteadyPlan::new(&Conditions::default(), &ok).unwrap();
        let _ = time::simulate(&ok, &Allocation::baseline(&ok), &bad_speed, None, 0).unwrap_err();
    }
}

/// FNV-1a 64 over bytes: a digest both suites compute the same way.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Every number a fixed setup and seed produce, as exact decimal text: the road, both
/// evaluators, the modes and a small study.
fn fixed_case_numbers() -> String {
    use trackride::setup::Setup;
    let v = Vehicle::default();
    let a = varied_allocation(&v);
    let c = conditions(
        Spectrum::Gjb {
            road: GjbRoad::Rough,
        },
        45.0,
    );
    let road = Road::new(&c.road, v.rut_distance_m, c.seed);
    let ev = Evaluator::new(
        &v,
        &c,
        &Constraints {
            front_wheel_rule: true,
            travel_limit_m: Some(0.05),
            ride_limits: Vec::new(),
        },
    )
    .unwrap();
    let steady = ev.evaluate(&a).unwrap();
    let (timed, _) = ev.simulate(&a, 0).unwrap();
    let modes = Model::new(&v, &a).unwrap().modes();
    let mut setup = Setup::default();
    setup.pso.particles = 6;
    setup.pso.max_iterations = 5;
    setup.study.sweep = true;
    setup.study.sweep_speeds_kmh = vec![30.0];
    setup.study.history_points = 50;
    let report = trackride::study::run_serial(&setup).unwrap();
    serde_json::to_string(&(
        &road.phase_right_rad,
        &road.amplitude_m,
        steady,
        timed,
        modes,
        report,
    ))
    .unwrap()
}

case! {
    /// Native and wasm must give the same bits. Both suites compare against the digest
    /// committed in tests/golden/core-digest.txt; `TRACKRIDE_BLESS=1 cargo test --test core`
    /// rewrites it natively after a deliberate change to the physics.
    fn a_fixed_setup_and_seed_give_the_committed_digest_on_every_platform() {
        let digest = format!("{:016x}", fnv1a(fixed_case_numbers().as_bytes()));
        let golden = include_str!("golden/core-digest.txt").trim();
        #[cfg(not(target_arch = "wasm32"))]
        if std::env::var("TRACKRIDE_BLESS").is_ok_and(|v| v == "1") {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/core-digest.txt");
            std::fs::write(path, format!("{digest}\n")).unwrap();
            return;
        }
        assert_eq!(digest, golden, "this platform's numbers differ from the committed native digest");
    }
}
