//! Duty cycles: agreement with the single-condition evaluator, the aggregation rules, the
//! shares, validation and the JSON reader. Runs in both suites.

// Loops over the two design variables index the position and its range alike.
#![allow(clippy::needless_range_loop)]

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use trackride::duty::{
    parse_duty_json, Aggregate, Condition, DutyCycle, DutyEvaluator, DutyRoad, DEFAULT_AGGREGATE,
};
use trackride::indexes::{Constraints, Indexes};
use trackride::response::{Conditions, Evaluator};
use trackride::road::{GjbRoad, Spectrum};
use trackride::vehicle::{Allocation, Vehicle};

#[macro_use]
mod common;

/// A cheap base: 48 harmonics, a 5 s window.
fn base() -> Conditions {
    let mut c = Conditions::default();
    c.road.harmonics = 48;
    c.min_window_s = 5.0;
    c
}

fn gjb(road: GjbRoad, speed_kmh: f64, share: f64) -> Condition {
    Condition {
        road: DutyRoad(Spectrum::Gjb { road }),
        speed_kmh,
        share,
    }
}

fn bits(ix: &Indexes) -> Vec<u64> {
    let mut v: Vec<u64> = ix.pi.iter().map(|x| x.to_bits()).collect();
    v.extend(ix.max_disp.iter().map(|x| x.to_bits()));
    v.push(ix.violation.to_bits());
    v.push(ix.cg_acc_rms.to_bits());
    v
}

/// A few allocations across the design box: baseline, soft and damped, stiff front.
fn allocations(v: &Vehicle) -> Vec<Allocation> {
    let n = v.wheel_count();
    let mut stiff_front = Allocation::uniform(n, 1.5e5, 3.0e4);
    stiff_front.ks_n_per_m[0] = 3.3e5;
    stiff_front.ks_n_per_m[6] = 3.3e5;
    stiff_front.cs_ns_per_m[5] = 9.0e3;
    vec![
        Allocation::baseline(v),
        Allocation::uniform(n, 9.0e4, 6.0e4),
        stiff_front,
    ]
}

case! {
    fn one_condition_gives_the_single_condition_evaluate_bit_for_bit() {
        let v = Vehicle::default();
        for (road, speed, limit) in [
            (GjbRoad::Gobi, 50.0, None),
            (GjbRoad::Gravel, 20.0, Some(0.02)),
            (GjbRoad::Paved, 70.0, None),
        ] {
            let mut c = base();
            c.road.spectrum = Spectrum::Gjb { road };
            c.speed_kmh = speed;
            let cons = Constraints { travel_limit_m: limit, ..Constraints::default() };
            let single = Evaluator::new(&v, &c, &cons).unwrap();
            let duty = DutyCycle::single(&c);
            let de = DutyEvaluator::new(&v, &c, &duty, &cons).unwrap();
            for a in allocations(&v) {
                let want = single.evaluate(&a).unwrap();
                let got = de.evaluate(&a).unwrap();
                assert_eq!(bits(&got.overall), bits(&want), "{road:?} {speed}");
                assert_eq!(got.overall.limit_hits, want.limit_hits);
                assert_eq!(got.per_condition, vec![want]);
            }
        }
    }
}

case! {
    fn the_mission_index_is_the_share_weighted_mean_or_the_worst_of_the_single_evaluations() {
        let v = Vehicle::default();
        let b = base();
        let cons = Constraints { travel_limit_m: Some(0.03), ..Constraints::default() };
        let duty = DutyCycle {
            conditions: vec![
                gjb(GjbRoad::Gobi, 50.0, 4.0),
                gjb(GjbRoad::Paved, 60.0, 3.0),
                gjb(GjbRoad::Gravel, 20.0, 3.0),
            ],
            aggregate: [
                Aggregate::Mean,
                Aggregate::Worst,
                Aggregate::Worst,
                Aggregate::Mean,
                Aggregate::Mean,
            ],
        };
        let shares = duty.shares().unwrap();
        assert!(shares.normalised, "4 + 3 + 3 is not 1");
        assert_eq!(shares.share, vec![0.4, 0.3, 0.3]);
        let de = DutyEvaluator::new(&v, &b, &duty, &cons).unwrap();
        for a in allocations(&v) {
            let got = de.evaluate(&a).unwrap();
            let single: Vec<Indexes> = (0..3)
                .map(|i| {
                    Evaluator::new(&v, &duty.conditions_of(&b, i), &cons)
                        .unwrap()
                        .evaluate(&a)
                        .unwrap()
                })
                .collect();
            assert_eq!(got.per_condition, single);
            for j in 0..5 {
                let want = match duty.aggregate[j] {
                    Aggregate::Mean => (0..3).map(|i| shares.share[i] * single[i].pi[j]).sum::<f64>(),
                    Aggregate::Worst => single.iter().map(|ix| ix.pi[j]).fold(0.0, f64::max),
                };
                assert!((got.overall.pi[j] - want).abs() <= 1e-12 * want, "PI{}", j + 1);
            }
            // Constraints hold in every condition: the violation is the sum.
            let sum: f64 = single.iter().map(|ix| ix.violation).sum();
            assert!((got.overall.violation - sum).abs() <= 1e-15);
            for w in 0..v.wheel_count() {
                let worst = single.iter().map(|ix| ix.max_disp[w]).fold(0.0, f64::max);
                assert_eq!(got.overall.max_disp[w], worst);
            }
        }
        // The gravel road at this limit makes some allocation infeasible in one condition
        // only: the mission is then infeasible too.
        let soft = Allocation::uniform(v.wheel_count(), 8.2e4, 4.1e3);
        let r = de.evaluate(&soft).unwrap();
        assert!(r.per_condition.iter().any(|ix| ix.violation > 0.0));
        assert!(r.overall.violation > 0.0);
    }
}

case! {
    fn an_allocation_better_in_both_conditions_wins_the_mission_for_any_shares() {
        // The baseline (3.25e5 N/m, 2e4 N s/m, a 2 Hz bounce) against a soft allocation
        // (1e5 N/m, 1e4 N s/m): on both roads the soft one gives far less driver acceleration
        // (a body mode near 1 Hz isolates the body from the road above it), so for every split
        // of time, and in the worst case, the mission's PI1 must prefer it.
        let v = Vehicle::default();
        let b = base();
        let cons = Constraints::default();
        let base_alloc = Allocation::baseline(&v);
        let soft = Allocation::uniform(v.wheel_count(), 1.0e5, 1.0e4);
        let conds = [gjb(GjbRoad::Gobi, 50.0, 1.0), gjb(GjbRoad::Rough, 30.0, 1.0)];
        for c in &conds {
            let d = DutyCycle { conditions: vec![c.clone()], aggregate: DEFAULT_AGGREGATE };
            let ev = Evaluator::new(&v, &d.conditions_of(&b, 0), &cons).unwrap();
            let (pb, ps) = (ev.evaluate(&base_alloc).unwrap(), ev.evaluate(&soft).unwrap());
            assert!(ps.pi[0] < 0.8 * pb.pi[0], "soft is clearly better on {:?}", c.road);
        }
        for (s1, s2) in [(0.1, 0.9), (0.5, 0.5), (0.9, 0.1)] {
            for rule in [Aggregate::Mean, Aggregate::Worst] {
                let mut duty = DutyCycle {
                    conditions: vec![conds[0].clone(), conds[1].clone()],
                    aggregate: [rule; 5],
                };
                duty.conditions[0].share = s1;
                duty.conditions[1].share = s2;
                let de = DutyEvaluator::new(&v, &b, &duty, &cons).unwrap();
                let pb = de.evaluate(&base_alloc).unwrap().overall.pi[0];
                let ps = de.evaluate(&soft).unwrap().overall.pi[0];
                assert!(ps < 0.8 * pb, "{s1}/{s2} {rule:?}: {ps} vs {pb}");
            }
        }
    }
}

case! {
    fn shares_are_validated_and_named_by_field() {
        let v = Vehicle::default();
        let b = base();
        let mut d = DutyCycle::default();
        assert!(!d.shares().unwrap().normalised, "0.4 + 0.3 + 0.3 sums to 1");
        d.conditions[1].share = -0.1;
        assert_eq!(d.shares().unwrap_err().field, "duty.conditions[2].share");
        d.conditions[1].share = f64::NAN;
        assert_eq!(d.shares().unwrap_err().field, "duty.conditions[2].share");
        for c in &mut d.conditions {
            c.share = 0.0;
        }
        assert_eq!(d.shares().unwrap_err().field, "duty.conditions");
        for c in &mut d.conditions {
            c.share = 1e308;
        }
        let s = d.shares().unwrap();
        assert!(s.normalised && s.share.iter().all(|x| (x - 1.0 / 3.0).abs() < 1e-15));
        d.conditions.clear();
        assert_eq!(d.shares().unwrap_err().field, "duty.conditions");
        d.conditions = vec![gjb(GjbRoad::Gobi, 50.0, 1.0); 17];
        assert!(d.shares().unwrap_err().message.contains("1 to 16"));

        let mut d = DutyCycle::default();
        d.conditions[2].speed_kmh = 0.5;
        let e = d.validate(&v, &b).unwrap_err();
        assert_eq!(e.field, "duty.conditions[3].speed_kmh");
        assert!(e.message.contains("1 to 150"), "{}", e.message);
        let mut d = DutyCycle::default();
        d.conditions[0].road = DutyRoad(Spectrum::Rational { sigma_m: -1.0, alpha_per_m: 0.25 });
        assert_eq!(d.validate(&v, &b).unwrap_err().field, "duty.conditions[1].road.sigma_m");
        assert!(DutyEvaluator::new(&v, &b, &d, &Constraints::default()).is_err());
        // A bad base is named as the base.
        let mut bad = b.clone();
        bad.seed = u64::MAX;
        assert_eq!(DutyCycle::default().validate(&v, &bad).unwrap_err().field, "conditions.seed");
    }
}

case! {
    fn the_duty_file_reader_takes_names_and_spectra_exactly_and_refuses_the_rest() {
        let text = r#"[{"road": "gobi", "speed_kmh": 50, "share": 0.4},
            {"road": "ISO-C", "speed_kmh": 60.1, "share": 0.3},
            {"road": {"kind": "rational", "sigma_m": 0.0123456789012345678, "alpha_per_m": 0.3}, "speed_kmh": 20, "share": 0.3}]"#;
        let d = parse_duty_json(text).unwrap();
        assert_eq!(d.aggregate, DEFAULT_AGGREGATE);
        assert_eq!(d.conditions[0].road.0, Spectrum::Gjb { road: GjbRoad::Gobi });
        assert_eq!(d.conditions[1].road.0, Spectrum::parse("iso-c").unwrap());
        assert_eq!(d.conditions[1].speed_kmh, 60.1);
        // Correctly rounded, as Rust's own parser reads it.
        assert_eq!(
            d.conditions[2].road.0,
            Spectrum::Rational { sigma_m: "0.0123456789012345678".parse().unwrap(), alpha_per_m: 0.3 }
        );
        // What serialises reads back the same, as an object with an aggregate list too.
        let json = serde_json::to_string(&d).unwrap();
        assert!(json.contains(r#""road":"gobi""#) && json.contains(r#""road":"iso-c""#), "{json}");
        assert_eq!(parse_duty_json(&json).unwrap(), d);

        let err = |t: &str| parse_duty_json(t).unwrap_err();
        let e = err(r#"[{"road": "gobi", "speed_kmh": 50, "share": 1, "sped": 3}]"#);
        assert!(e.field.starts_with("duty.conditions[1]"), "{e}");
        let e = err(r#"[{"road": "moon", "speed_kmh": 50, "share": 1}]"#);
        assert_eq!(e.field, "duty.conditions[1].road", "{e}");
        let e = err(r#"[{"road": "gobi", "share": 1}]"#);
        assert_eq!(e.field, "duty.conditions[1].speed_kmh", "{e}");
        let e = err(r#"[{"road": "gobi", "speed_kmh": 50, "share": -1}]"#);
        assert_eq!(e.field, "duty.conditions[1].share");
        assert_eq!(err("[]").field, "duty.conditions");
        assert!(err("[{").message.contains("not valid JSON"));
        let e = err(r#"{"conditions": [{"road": "gobi", "speed_kmh": 50, "share": 1}], "aggregate": ["mean"]}"#);
        assert!(e.field.starts_with("duty.aggregate"), "{e}");
    }
}

case! {
    fn links_and_project_files_carry_the_duty_cycle_bit_for_bit() {
        use trackride::setup::Setup;
        use trackride::share::{decode_fragment, decode_project, encode_project, encode_setup};
        // Every kind of road a condition takes (a GJB name, an ISO name, a custom spectrum),
        // awkward floats, shares that need normalising and a non-default rule.
        let s = Setup {
            duty: Some(DutyCycle {
            conditions: vec![
                gjb(GjbRoad::Gravel, 20.0 + 1.0 / 3.0, 0.1 + 0.2),
                Condition {
                    road: DutyRoad(Spectrum::parse("iso-d").unwrap()),
                    speed_kmh: 61.7,
                    share: 2.0 / 7.0,
                },
                Condition {
                    road: DutyRoad(Spectrum::Rational {
                        sigma_m: 0.012_345_678_901_234_567,
                        alpha_per_m: 0.3 + 1e-15,
                    }),
                    speed_kmh: 35.0,
                    share: 1.0,
                },
            ],
            aggregate: [
                Aggregate::Worst,
                Aggregate::Mean,
                Aggregate::Mean,
                Aggregate::Worst,
                Aggregate::Mean,
            ],
            }),
            ..Setup::default()
        };
        s.validate().expect("a valid duty setup");
        let link = encode_setup(&s);
        let back = decode_fragment(&link).unwrap().apply_to(&Setup::default()).unwrap();
        assert_eq!(back, s);
        assert_eq!(
            serde_json::to_string(&back).unwrap(),
            serde_json::to_string(&s).unwrap()
        );
        let (from_file, _) = decode_project(&encode_project(&s, None)).unwrap();
        assert_eq!(from_file, s);
        // Without a duty cycle the link has no `duty` key, so older links read as before.
        let plain = encode_setup(&Setup::default());
        let back = decode_fragment(&plain).unwrap().apply_to(&s).unwrap();
        assert_eq!(back.duty, None);
        assert!(!serde_json::to_string(&back).unwrap().contains("duty"));
    }
}

/// The best uniform allocation for PI1 by a swarm (40 particles, 150 generations), and its value.
fn best_uniform_pi1(rate: impl Fn(&Allocation) -> (f64, f64)) -> (Vec<f64>, f64) {
    use trackride::objective::{Design, Mode};
    use trackride::pso::{PsoSettings, Swarm};
    let v = Vehicle::default();
    let design = Design {
        mode: Mode::Uniform,
        ..Design::default()
    };
    let pso = PsoSettings {
        particles: 40,
        max_iterations: 150,
        ..PsoSettings::default()
    };
    let mut swarm = Swarm::new(pso, design.bounds(&v), 5).unwrap();
    common::run_chunk(&mut swarm, 150, |x| rate(&design.allocation(&v, x)));
    let best = swarm.best().unwrap();
    assert!(best.is_feasible());
    (best.position.clone(), best.value)
}

case! {
    fn a_duty_search_finds_the_allocation_that_is_best_in_both_conditions() {
        // On Gobi and on the rough road at 50 km/h alone, the PI1 search ends at the
        // same uniform allocation (the softest, least damped corner of Table 4); a search on
        // the two-condition mission must find it too, for any split of time.
        let v = Vehicle::default();
        let b = base();
        let cons = Constraints::default();
        let conds = [gjb(GjbRoad::Gobi, 50.0, 1.0), gjb(GjbRoad::Rough, 50.0, 1.0)];
        let mut alone = Vec::new();
        for c in &conds {
            let d = DutyCycle { conditions: vec![c.clone()], aggregate: DEFAULT_AGGREGATE };
            let ev = Evaluator::new(&v, &d.conditions_of(&b, 0), &cons).unwrap();
            alone.push(best_uniform_pi1(|a| {
                let ix = ev.evaluate(a).unwrap();
                (ix.pi[0], ix.violation)
            }));
        }
        let span = [3.39e5 - 8.16e4, 1.65e5 - 4.08e3];
        for k in 0..2 {
            assert!((alone[0].0[k] - alone[1].0[k]).abs() < 1e-3 * span[k], "{alone:?}");
        }
        for (s1, s2) in [(0.2, 0.8), (0.7, 0.3)] {
            let mut duty = DutyCycle { conditions: conds.to_vec(), aggregate: DEFAULT_AGGREGATE };
            duty.conditions[0].share = s1;
            duty.conditions[1].share = s2;
            let de = DutyEvaluator::new(&v, &b, &duty, &cons).unwrap();
            let (x, value) = best_uniform_pi1(|a| {
                let ix = de.evaluate(a).unwrap().overall;
                (ix.pi[0], ix.violation)
            });
            for k in 0..2 {
                assert!((x[k] - alone[0].0[k]).abs() < 1e-3 * span[k], "{x:?} vs {alone:?}");
            }
            // And its mission value is the share-weighted mean of the two single optima.
            let want = s1 * alone[0].1 + s2 * alone[1].1;
            assert!((value - want).abs() < 1e-3 * want, "{value} vs {want}");
        }
    }
}
