#![cfg(not(target_arch = "wasm32"))]
//! Every hang and silently wrong number found on inputs the validators accepted, each as the
//! case that showed it. Calls that used to hang run on a thread with a deadline, so a
//! regression fails the test instead of freezing the suite.

use std::f64::consts::PI;
use std::time::Duration;
use trackride::indexes::Constraints;
use trackride::model::{hessenberg_qr_eigenvalues, Model};
use trackride::response::{Conditions, Evaluator, SETTLE_TIME_CONSTANTS};
use trackride::road::{RoadSetup, Spectrum};
use trackride::setup::Setup;
use trackride::vehicle::{Allocation, Vehicle};

mod common;
use common::{rel, trackride};

/// [`common::within`] with a deadline in seconds.
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    common::within(Duration::from_secs(secs), what, f)
}

fn with_wheels(f: impl Fn(&mut trackride::vehicle::Wheel)) -> Vehicle {
    let mut v = Vehicle::default();
    v.wheels.iter_mut().for_each(f);
    v
}

// ---------------------------------------------------------------------------------------------
// Modes
// ---------------------------------------------------------------------------------------------

/// Identical wheels that hop overdamped gave repeated real roots, on which nalgebra's
/// uncapped Schur iteration never returned. Nine of the twelve wheel motions leave the body
/// at rest (Σ B_i x_i = 0), so each is the exact one-DOF oscillator
/// `mt ẍ + (cs + ct) ẋ + (ks + kt) x = 0`: the modes must report those nine with that
/// ω_n and ζ > 1.
#[test]
fn modes_of_identical_overdamped_wheels_return_and_match_the_one_wheel_oscillator() {
    let cases = [
        (Vehicle::default(), 3.25e5, 1.0e5),
        (Vehicle::default(), 3.39e5, 1.65e5),
        (
            with_wheels(|w| w.tyre_damping_ns_per_m = 8.0e4),
            3.25e5,
            2.0e4,
        ),
        (with_wheels(|w| w.mass_kg = 12.0), 3.25e5, 2.0e4),
    ];
    for (v, ks, cs) in cases {
        let a = Allocation::uniform(v.wheel_count(), ks, cs);
        let model = Model::new(&v, &a).unwrap();
        let modes = within(10, "Model::modes", move || model.modes());
        let w = &v.wheels[0];
        let (k, c, m) = (
            ks + w.tyre_stiffness_n_per_m,
            cs + w.tyre_damping_ns_per_m,
            w.mass_kg,
        );
        let (wn, zeta) = ((k / m).sqrt(), c / (2.0 * (k * m).sqrt()));
        assert!(zeta > 1.0, "the case must be overdamped: ζ = {zeta}");
        let matching = modes
            .iter()
            .filter(|md| {
                md.label.starts_with("wheel hop")
                    && md.label.ends_with("(overdamped)")
                    && rel(md.freq_hz, wn / (2.0 * PI)) < 1e-6
                    && rel(md.damping_ratio, zeta) < 1e-6
            })
            .count();
        assert_eq!(matching, 9, "ks {ks} cs {cs}: {modes:#?}");
        assert!(modes
            .iter()
            .all(|md| md.freq_hz.is_finite() && md.damping_ratio.is_finite()));
    }
}

/// Where nalgebra's Schur iteration does converge (the SPEC baseline), the new solver gives
/// the same eigenvalues, and the modes keep their labels: pitch, roll, bounce, then twelve
/// wheel hops.
#[test]
fn modes_on_the_default_vehicle_match_the_reference_eigenvalues_and_labels() {
    let v = Vehicle::default();
    let a = Allocation::baseline(&v);
    let m = Model::new(&v, &a).unwrap();
    let st = m.state_matrix();
    let mut ours: Vec<_> = hessenberg_qr_eigenvalues(&st).unwrap();
    let mut reference: Vec<_> = st.clone().complex_eigenvalues().iter().copied().collect();
    let key = |z: &num_complex::Complex64| (z.norm(), z.im);
    ours.sort_by(|x, y| key(x).partial_cmp(&key(y)).unwrap());
    reference.sort_by(|x, y| key(x).partial_cmp(&key(y)).unwrap());
    for (x, y) in ours.iter().zip(&reference) {
        assert!((x - y).norm() < 1e-9 * y.norm(), "{x} vs {y}");
    }
    let modes = m.modes();
    let labels: Vec<&str> = modes.iter().map(|m| m.label.as_str()).collect();
    assert_eq!(&labels[..3], ["pitch", "roll", "bounce"]);
    assert_eq!(modes.len(), 15);
    assert!(labels[3..].iter().all(|l| l.starts_with("wheel hop")));
    // SPEC §6: the baseline's bounce is near the bench test's 1.97 Hz.
    assert!(
        (modes[2].freq_hz - 1.99).abs() < 0.01,
        "{}",
        modes[2].freq_hz
    );
}

/// A NaN in the state matrix made the Schur iteration spin forever; the solver refuses it.
#[test]
fn the_eigenvalue_solver_refuses_a_matrix_with_a_nan() {
    let mut st = Model::new(
        &Vehicle::default(),
        &Allocation::baseline(&Vehicle::default()),
    )
    .unwrap()
    .state_matrix();
    st[(20, 3)] = f64::NAN;
    assert!(within(10, "the QR", move || hessenberg_qr_eigenvalues(&st)).is_none());
}

// ---------------------------------------------------------------------------------------------
// Time domain
// ---------------------------------------------------------------------------------------------

fn sized(c: Conditions, v: &Vehicle) -> Conditions {
    Setup {
        vehicle: v.clone(),
        conditions: c,
        ..Setup::default()
    }
    .run_conditions()
    .unwrap()
}

/// 150 km/h, dt = 0.01 s and 2 harmonics on [10, 20] cycles/m: the road period held fewer
/// samples than the band needs, the synthesis silently dropped harmonics and PI2 came out
/// 8× the steady value. The step is now refined (and the window says so), and the two
/// evaluators agree.
#[test]
fn a_coarse_step_is_refined_so_no_harmonic_is_dropped() {
    let v = Vehicle::default();
    let a = Allocation::baseline(&v);
    let c = sized(
        Conditions {
            speed_kmh: 150.0,
            time_step_s: 0.01,
            road: RoadSetup {
                harmonics: 2,
                n_lo_cycles_per_m: 10.0,
                n_hi_cycles_per_m: 20.0,
                ..RoadSetup::default()
            },
            ..Conditions::default()
        },
        &v,
    );
    let ev = Evaluator::new(&v, &c, &Constraints::default()).unwrap();
    assert!(ev.window().time_step_refined(&c));
    let steady = ev.evaluate(&a).unwrap();
    let (timed, run) = ev.simulate(&a, 0).unwrap();
    assert!(run.time_step_s < 0.01);
    for j in [0, 2, 3, 4] {
        assert!(
            rel(timed.pi[j], steady.pi[j]) < 0.01,
            "PI{}: {} vs {}",
            j + 1,
            timed.pi[j],
            steady.pi[j]
        );
    }
    assert!(rel(timed.pi[1], steady.pi[1]) < 0.02);
}

/// Tyre damping up to its validated maximum (critical damping of the wheel on its tyre):
/// the time-domain PI5 agrees with the exact steady state. It was 30 % off at 1e6 N s/m,
/// which is now refused as beyond any tyre.
#[test]
fn time_domain_pi5_agrees_with_the_steady_state_for_tyre_damping_in_range() {
    let critical = 2.0 * (6_597_421.0f64 * 332.0).sqrt();
    for (ct, speed_kmh) in [(0.5 * critical, 50.0), (critical, 50.0), (critical, 120.0)] {
        let v = with_wheels(|w| w.tyre_damping_ns_per_m = ct);
        let a = Allocation::baseline(&v);
        let c = sized(
            Conditions {
                speed_kmh,
                ..Conditions::default()
            },
            &v,
        );
        let ev = Evaluator::new(&v, &c, &Constraints::default()).unwrap();
        let steady = ev.evaluate(&a).unwrap();
        let (timed, _) = ev.simulate(&a, 0).unwrap();
        assert!(
            rel(timed.pi[4], steady.pi[4]) < 0.01,
            "ct {ct:.0} at {speed_kmh} km/h: time {} steady {}",
            timed.pi[4],
            steady.pi[4]
        );
    }
    let v = with_wheels(|w| w.tyre_damping_ns_per_m = 1.0e6);
    let e = v.validate().unwrap_err();
    assert_eq!(e.field, "vehicle.wheels[1].tyre_damping_ns_per_m");
    assert!(e.message.contains("critical"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Ranges
// ---------------------------------------------------------------------------------------------

/// Values that passed validation and gave NaN or absurd numbers are refused, naming the field.
#[test]
fn masses_inertias_bands_and_road_levels_outside_physical_ranges_are_refused() {
    let cases = [
        (
            Vehicle {
                body_mass_kg: 1e-11,
                ..Vehicle::default()
            },
            "vehicle.body_mass_kg",
        ),
        (
            Vehicle {
                pitch_inertia_kg_m2: 1e-9,
                ..Vehicle::default()
            },
            "vehicle.pitch_inertia_kg_m2",
        ),
        (
            Vehicle {
                roll_inertia_kg_m2: 1e12,
                ..Vehicle::default()
            },
            "vehicle.roll_inertia_kg_m2",
        ),
        (
            with_wheels(|w| w.mass_kg = 1e-9),
            "vehicle.wheels[1].mass_kg",
        ),
    ];
    for (v, field) in cases {
        assert_eq!(v.validate().unwrap_err().field, field);
    }
    let v = Vehicle::default();
    let power_law = |n_lo: f64| Conditions {
        road: RoadSetup {
            spectrum: Spectrum::PowerLaw {
                g0_m3: 0.1,
                n0_cycles_per_m: 0.1,
                waviness: 3.0,
            },
            n_lo_cycles_per_m: n_lo,
            ..RoadSetup::default()
        },
        ..Conditions::default()
    };
    let e = power_law(1e-9).validate_steady(&v).unwrap_err();
    assert_eq!(e.field, "road.n_lo_cycles_per_m");
    // Inside the band limits, but a profile metres high.
    let e = power_law(1e-3).validate_steady(&v).unwrap_err();
    assert_eq!(e.field, "road.spectrum");
    assert!(e.message.contains("profile RMS"), "{e}");
    // The roughest ISO class over the default band is a real (if brutal) road.
    let iso_h = Conditions {
        road: RoadSetup {
            spectrum: Spectrum::parse("iso-h").unwrap(),
            ..RoadSetup::default()
        },
        ..Conditions::default()
    };
    assert!(iso_h.validate_steady(&v).is_ok());
}

// ---------------------------------------------------------------------------------------------
// Lift-off
// ---------------------------------------------------------------------------------------------

/// A symmetric allocation with stiff springs (1e7 N/m) on some axles and Table 4's softest
/// on the rest, chosen so that the body lifts a wheel off the road.
fn lifting_allocation(v: &Vehicle) -> (Allocation, Vec<f64>) {
    for pattern in 1..64u32 {
        let ks: Vec<f64> = (0..12)
            .map(|i| {
                if pattern >> (i % 6) & 1 == 1 {
                    1e7
                } else {
                    8.16e4
                }
            })
            .collect();
        let a = Allocation {
            ks_n_per_m: ks,
            cs_ns_per_m: vec![2.0e4; 12],
        };
        let loads = Model::new(v, &a).unwrap().static_loads_n();
        if loads.iter().any(|&w| w < 0.0) {
            return (a, loads);
        }
    }
    panic!("no pattern lifts a wheel");
}

/// An allocation that lifts a wheel is rated, not refused: infeasible, with a violation of at
/// least the tyre deflection its missing load stands for, and finite indexes.
#[test]
fn an_allocation_that_lifts_a_wheel_is_infeasible_in_proportion_to_the_missing_load() {
    let v = Vehicle::default();
    let (a, loads) = lifting_allocation(&v);
    let missing: f64 = loads
        .iter()
        .zip(&v.wheels)
        .map(|(w, wh)| (-w).max(0.0) / wh.tyre_stiffness_n_per_m)
        .sum();
    assert!(missing > 0.0);
    let plain = Constraints {
        front_wheel_rule: false,
        travel_limit_m: None,
        ride_limits: Vec::new(),
    };
    let ev = Evaluator::new(&v, &Conditions::default(), &plain).unwrap();
    let ix = ev.evaluate(&a).unwrap();
    assert!(
        rel(ix.violation, missing) < 1e-12,
        "{} vs {missing}",
        ix.violation
    );
    assert!(
        ix.pi.iter().all(|p| p.is_finite()) && ix.pi[4] >= 1.0,
        "{:?}",
        ix.pi
    );
    let (timed, _) = ev.simulate(&a, 0).unwrap();
    assert!(rel(timed.violation, missing) < 1e-12);
    let report = ev.report(&a, trackride::response::Method::Steady).unwrap();
    assert!(report.static_load.iter().any(|&w| w < 0.0));
}

/// Raising the ks upper bound to 1e7 let some particle lift a wheel, and the study aborted
/// with nothing kept. It now completes, and its optima stand on every wheel.
#[test]
fn a_study_whose_bounds_allow_lift_off_goes_on() {
    let mut s = Setup::default();
    s.design.ks_bounds_n_per_m = [8.16e4, 1e7];
    s.pso.particles = 6;
    s.pso.max_iterations = 4;
    s.conditions.road.harmonics = 40;
    s.conditions.min_window_s = 5.0;
    s.study.history_points = 20;
    let report = within(600, "the study", move || trackride::study::run_serial(&s)).unwrap();
    assert!(report.complete);
    for o in report.equal.iter().chain(report.expert.iter()) {
        let a = Allocation {
            ks_n_per_m: o.ks.clone(),
            cs_ns_per_m: o.cs.clone(),
        };
        let loads = Model::new(&report.setup.vehicle, &a)
            .unwrap()
            .static_loads_n();
        assert!(loads.iter().all(|&w| w > 0.0), "{}: {loads:?}", o.name);
    }
}

// ---------------------------------------------------------------------------------------------
// Settling time
// ---------------------------------------------------------------------------------------------

/// SPEC §3.3: the settling covers five time constants of the least-damped mode at the
/// low-damping corner of the design box (cs = 4080 N s/m on every wheel), found here from
/// nalgebra's eigenvalues (which converge at this corner), and near the rigid-wheel estimate
/// `Σ cs lz² / (2 I_pitch)` of the pitch mode's decay (the tyres in series make it slower).
#[test]
fn the_settling_time_is_sized_to_the_least_damped_mode_at_the_low_damping_corner() {
    let setup = Setup::default();
    let v = &setup.vehicle;
    let cs_low = setup.design.cs_bounds_ns_per_m[0];
    let slowest = setup
        .design
        .ks_bounds_n_per_m
        .iter()
        .map(|&ks| {
            let st = Model::new(v, &Allocation::uniform(12, ks, cs_low))
                .unwrap()
                .state_matrix();
            st.complex_eigenvalues()
                .iter()
                .map(|l| -l.re)
                .fold(f64::INFINITY, f64::min)
        })
        .fold(f64::INFINITY, f64::min);
    let estimate = cs_low * v.wheels.iter().map(|w| w.lz_m * w.lz_m).sum::<f64>()
        / (2.0 * v.pitch_inertia_kg_m2);
    assert!(rel(slowest, estimate) < 0.2, "{slowest} vs {estimate}");
    let run = setup.run_conditions().unwrap();
    assert!(
        rel(run.settle_s, SETTLE_TIME_CONSTANTS / slowest) < 1e-9,
        "{}",
        run.settle_s
    );
    // Sizing is idempotent, so a report's setup re-runs to the same window.
    let again = Setup {
        conditions: run.clone(),
        ..setup.clone()
    };
    assert_eq!(again.run_conditions().unwrap(), run);
    // At that corner the evaluators now agree (3 s left 3.7 % RMS and 11 % maxima).
    let a = Allocation::uniform(12, 2.0e5, cs_low);
    for speed_kmh in [30.0, 70.0] {
        let c = Conditions {
            speed_kmh,
            ..run.clone()
        };
        let ev = Evaluator::new(v, &c, &Constraints::default()).unwrap();
        let steady = ev.evaluate(&a).unwrap();
        let (timed, _) = ev.simulate(&a, 0).unwrap();
        for j in [0, 2, 3, 4] {
            assert!(
                rel(timed.pi[j], steady.pi[j]) < 0.01,
                "{speed_kmh} km/h PI{}",
                j + 1
            );
        }
        for i in 0..12 {
            assert!(rel(timed.max_disp[i], steady.max_disp[i]) < 0.02);
        }
    }
    // A damping floor whose transient would outlast any run is refused, naming the bound.
    let mut slow = Setup::default();
    slow.design.cs_bounds_ns_per_m = [10.0, 1.65e5];
    assert_eq!(
        slow.validate().unwrap_err().field,
        "design.cs_bounds_ns_per_m[1]"
    );
}

// ---------------------------------------------------------------------------------------------
// Command line
// ---------------------------------------------------------------------------------------------

#[test]
fn the_cli_refuses_near_miss_names_and_flags_and_checks_the_report_path_first() {
    let (code, _, err) = trackride(&["simulate", "--road", "iso-iso-a"]);
    assert_eq!(code, 2);
    assert!(err.contains("iso-iso-a"), "{err}");
    let (code, _, err) = trackride(&["bench", "--quik"]);
    assert_eq!(code, 2);
    assert!(err.contains("--quik"), "{err}");
    // Refused before any search runs: an unwritable path fails at once with exit code 1.
    let (code, out, err) = trackride(&["study", "--json", "/nonexistent-dir/report.json"]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("/nonexistent-dir/report.json"), "{err}");
    assert!(!out.contains("Table 3"), "{out}");
}

/// `simulate --ks 325000 --cs 1e5` never returned (the modes); it now does, in seconds.
#[test]
fn simulate_with_heavy_uniform_damping_returns() {
    let (code, out, err) = within(120, "trackride simulate", || {
        trackride(&["simulate", "--ks", "325000", "--cs", "1e5"])
    });
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("(overdamped)"), "{out}");
}

// ---------------------------------------------------------------------------------------------
// Time against steady state over the valid range
// ---------------------------------------------------------------------------------------------

/// SPEC §4 on the conditions a set-up actually runs under (sized settling, refined step):
/// from 10 to 150 km/h, on a calibrated and an ISO road, at the four corners of Table 4 and
/// the baseline, without and with the most tyre damping validation accepts, the time-domain
/// run agrees with the exact steady state: RMS indexes within 1 %, maxima within 2 %.
#[test]
fn time_and_steady_agree_across_the_design_box_speeds_and_tyre_damping() {
    let critical = 2.0 * (6_597_421.0f64 * 332.0).sqrt() * 0.999;
    for ct in [0.0, critical] {
        let v = with_wheels(|w| w.tyre_damping_ns_per_m = ct);
        let setup = Setup {
            vehicle: v.clone(),
            ..Setup::default()
        };
        let [k0, k1] = setup.design.ks_bounds_n_per_m;
        let [c0, c1] = setup.design.cs_bounds_ns_per_m;
        let allocations = [(k0, c0), (k0, c1), (k1, c0), (k1, c1), (3.25e5, 2.0e4)]
            .map(|(k, c)| Allocation::uniform(12, k, c));
        for road in ["gobi", "iso-d"] {
            for speed_kmh in [10.0, 50.0, 150.0] {
                let mut s = setup.clone();
                s.conditions.road.spectrum = Spectrum::parse(road).unwrap();
                s.conditions.speed_kmh = speed_kmh;
                let run = s.run_conditions().unwrap();
                let ev = Evaluator::new(&v, &run, &Constraints::default()).unwrap();
                for a in &allocations {
                    let steady = ev.evaluate(a).unwrap();
                    let (timed, _) = ev.simulate(a, 0).unwrap();
                    let case = format!(
                        "ct {ct:.0}, {road} at {speed_kmh} km/h, ks {:.3e} cs {:.3e}",
                        a.ks_n_per_m[0], a.cs_ns_per_m[0]
                    );
                    for j in [0, 2, 3, 4] {
                        let e = rel(timed.pi[j], steady.pi[j]);
                        assert!(e < 0.01, "{case}: PI{} off by {:.2} %", j + 1, 100.0 * e);
                    }
                    for i in 0..12 {
                        let e = rel(timed.max_disp[i], steady.max_disp[i]);
                        assert!(
                            e < 0.02,
                            "{case}: max disp {} off by {:.2} %",
                            i + 1,
                            100.0 * e
                        );
                    }
                }
            }
        }
    }
}
