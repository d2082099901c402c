//! The study on a duty cycle: one condition reproduces the single-condition study bit for bit;
//! two proportional conditions share one optimum, which the study finds; links carry it.
// Native only: each test runs whole studies, too slow for the browser suite.
#![cfg(not(target_arch = "wasm32"))]

use trackride::duty::{Condition, DutyCycle, DutyRoad};
use trackride::road::{GjbRoad, Spectrum};
use trackride::setup::Setup;
use trackride::study::{run_serial, StudyReport};

#[macro_use]
mod common;

/// The report as JSON without the setup, the duty part and the sweep's duty column: what
/// must not change when the same single condition is given as a duty cycle.
fn without_duty(r: &StudyReport) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("setup");
    o.remove("duty");
    if let Some(points) = o.get_mut("sweep").and_then(|s| s.as_array_mut()) {
        for p in points {
            p.as_object_mut().unwrap().remove("single");
        }
    }
    v
}

#[test]
fn a_duty_cycle_of_one_condition_is_the_single_condition_study_bit_for_bit() {
    let single = common::tiny_setup();
    let mut duty = single.clone();
    duty.duty = Some(DutyCycle::single(&single.conditions));
    let a = run_serial(&single).unwrap();
    let b = run_serial(&duty).unwrap();
    assert!(a.complete && b.complete);
    assert!(a.duty.is_none());
    assert_eq!(
        serde_json::to_string(&without_duty(&a)).unwrap(),
        serde_json::to_string(&without_duty(&b)).unwrap()
    );
    // The one condition is the mission: its Table 3 is the overall one, bit for bit.
    let d = b.duty.as_ref().unwrap();
    assert_eq!(d.conditions.len(), 1);
    assert_eq!(d.conditions[0].share, 1.0);
    assert_eq!(Some(&d.conditions[0].table3), b.table3.as_ref());
    // The single-condition optimum is chosen from the rated allocations: it cannot be worse
    // than the robust one on its own condition.
    assert!(d.conditions[0].single.u <= d.conditions[0].robust_u);
}

/// Gobi at 50 km/h as a rational spectrum with `sigma_m` scaled by `scale`.
fn gobi_scaled(scale: f64, share: f64) -> Condition {
    let Spectrum::Gjb { road } = (Spectrum::Gjb {
        road: GjbRoad::Gobi,
    }) else {
        unreachable!()
    };
    Condition {
        road: DutyRoad(Spectrum::Rational {
            sigma_m: road.sigma_m() * scale,
            alpha_per_m: 0.25,
        }),
        speed_kmh: 50.0,
        share,
    }
}

fn cheap_uniform_setup() -> Setup {
    let mut s = Setup::default();
    s.conditions.road.harmonics = 24;
    s.conditions.min_window_s = 5.0;
    s.design.mode = trackride::objective::Mode::Uniform;
    s.pso.particles = 12;
    s.pso.max_iterations = 60;
    s.study.history_points = 20;
    s
}

#[test]
fn two_proportional_conditions_share_the_single_condition_optimum_and_the_study_finds_it() {
    // The model is linear in the road: halving σ halves every index (PI2's maximum too), so
    // the mission's indexes are 0.75× (mean) or 1× (PI2, worst case) those of full Gobi, and
    // the allocation best on full Gobi is best on the half road and on the mission.
    let mut single = cheap_uniform_setup();
    single.conditions.road.spectrum = gobi_scaled(1.0, 1.0).road.0;
    let mut duty = single.clone();
    duty.duty = Some(DutyCycle {
        conditions: vec![gobi_scaled(1.0, 1.0), gobi_scaled(0.5, 1.0)],
        aggregate: trackride::duty::DEFAULT_AGGREGATE,
    });
    let a = run_serial(&single).unwrap();
    let b = run_serial(&duty).unwrap();
    let (e0a, e0b) = (a.e0.unwrap(), b.e0.unwrap());
    // PI5 is 1 + the dynamic load ratio: its excess over 1 scales with the road.
    let excess = |j: usize, x: f64| if j == 4 { x - 1.0 } else { x };
    let ratio = [0.75, 1.0, 0.75, 0.75, 0.75];
    for j in 0..5 {
        let r = excess(j, e0b[j]) / excess(j, e0a[j]);
        assert!(
            (r - ratio[j]).abs() <= 2e-3 * ratio[j],
            "e0_{}: mission {} vs single {} (ratio {r}, want {})",
            j + 1,
            e0b[j],
            e0a[j],
            ratio[j]
        );
    }
    // Each condition's own single-index optima, over the allocations the duty study rated,
    // are the single-condition study's (scaled for the half road).
    let d = b.duty.as_ref().unwrap();
    assert_eq!(d.shares.share, vec![0.5, 0.5]);
    assert!(d.shares.normalised);
    assert_eq!(d.conditions.len(), 2);
    for (c, scale) in [(0, 1.0), (1, 0.5)] {
        for j in 0..5 {
            let want = if j == 4 {
                1.0 + scale * (e0a[4] - 1.0)
            } else {
                scale * e0a[j]
            };
            let got = d.conditions[c].single.e0[j];
            assert!(
                (got - want).abs() <= 2e-3 * want,
                "condition {c} e0_{}: {got} vs {want}",
                j + 1
            );
        }
        assert!(d.conditions[c].single.u <= d.conditions[c].robust_u);
        assert_eq!(d.conditions[c].violation[1], 0.0);
    }
}

#[test]
fn a_link_carries_the_duty_cycle() {
    let s = Setup {
        duty: Some(DutyCycle::default()),
        ..Setup::default()
    };
    let link = trackride::share::encode_setup(&s);
    let back = trackride::share::decode_fragment(&link)
        .unwrap()
        .setup
        .unwrap();
    assert_eq!(back, s);
    let (project, _) =
        trackride::share::decode_project(&trackride::share::encode_project(&s, None)).unwrap();
    assert_eq!(project, s);
    // A setup without a duty cycle does not mention it.
    let plain = serde_json::to_string(&Setup::default()).unwrap();
    assert!(!plain.contains("duty"));
}

/// The page's workers send a duty job's output (each condition's indexes, then the
/// mission's) as one flat array; a duty study whose every such output went through it is
/// the serial study, bit for bit.
#[test]
fn a_duty_study_through_the_wire_form_is_the_same_study() {
    let mut setup = common::tiny_setup();
    setup.duty = Some(DutyCycle {
        conditions: vec![gobi_scaled(1.0, 2.0), gobi_scaled(0.5, 1.0)],
        aggregate: trackride::duty::DEFAULT_AGGREGATE,
    });
    let (report, wired) = common::study_through_the_wire(&setup);
    assert!(wired > 10, "only {wired} jobs went through the wire form");
    assert!(report.duty.is_some());
    assert_eq!(
        serde_json::to_string(&report).unwrap(),
        serde_json::to_string(&run_serial(&setup).unwrap()).unwrap()
    );
}
