//! Ride metrics in the study: the steady evaluator's a_w and absorbed power against the
//! per-harmonic ride metrics and the time-domain filters, extra indexes as single-index
//! searches, U terms and Table 3 rows, ride limits as constraints, and the setup schema's
//! version 2 against version 1 links and project files.

use trackride::indexes::{Constraints, ExtraIndex, RideLimit};
use trackride::pso::SearchMethod;
use trackride::response::steady::SteadyPlan;
use trackride::response::Evaluator;
use trackride::ride::RideMetrics;
use trackride::setup::{ExtraIndexes, Setup, SETUP_VERSION, SETUP_VERSION_FIVE};
use trackride::share::{decode_fragment, decode_project, encode_project, encode_setup};
use trackride::study::{run_serial, StudyReport};
use trackride::vehicle::Allocation;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn varied(setup: &Setup) -> Allocation {
    let n = setup.vehicle.wheel_count();
    let mut a = Allocation::uniform(n, 2.0e5, 3.0e4);
    for i in 0..n {
        a.ks_n_per_m[i] = 1.2e5 + 1.7e4 * i as f64;
        a.cs_ns_per_m[i] = 1.0e4 + 6.0e3 * ((i * 7) % 12) as f64;
    }
    a
}

#[test]
fn the_fast_evaluators_ride_metrics_are_the_exact_per_harmonic_ones() {
    let setup = Setup::default();
    let c = setup.run_conditions().unwrap();
    let a = varied(&setup);
    let plan = SteadyPlan::new(&c, &setup.vehicle).unwrap();
    let fast = plan.evaluate(&a, None);
    let reference = plan.evaluate_reference(&setup.vehicle, &a, None);
    // Independent path: the ride module's own per-harmonic solve (response_at) and weights.
    let m = RideMetrics::evaluate(&setup.vehicle, &a, &c).unwrap();
    assert!(
        rel(fast.aw1_m_per_s2, m.aw_m_per_s2) < 1e-10,
        "{} {}",
        fast.aw1_m_per_s2,
        m.aw_m_per_s2
    );
    assert!(rel(fast.absorbed_power1_w, m.absorbed_power_w) < 1e-10);
    assert!(rel(reference.aw1_m_per_s2, fast.aw1_m_per_s2) < 1e-12);
    assert!(rel(reference.absorbed_power1_w, fast.absorbed_power1_w) < 1e-12);
    // The Wk weighting lies below 1 almost everywhere, and absorbed power is positive.
    assert!(fast.aw1_m_per_s2 < fast.acc1_rms_m_per_s2 && fast.absorbed_power1_w > 0.0);
}

#[test]
fn the_time_domain_filters_agree_with_the_exact_steady_metrics() {
    let setup = Setup::default();
    let c = setup.run_conditions().unwrap();
    let a = setup.design.baseline(&setup.vehicle);
    let ev = Evaluator::new(&setup.vehicle, &c, &Constraints::default())
        .unwrap()
        .with_ride_indexes(true);
    let steady = ev.evaluate(&a).unwrap().ride.unwrap();
    let (timed, _) = ev.simulate(&a, 0).unwrap();
    let timed = timed.ride.unwrap();
    assert!(
        rel(timed.aw_m_per_s2, steady.aw_m_per_s2) < 0.01,
        "{timed:?} {steady:?}"
    );
    assert!(
        rel(timed.absorbed_power_w, steady.absorbed_power_w) < 0.01,
        "{timed:?} {steady:?}"
    );
}

#[test]
fn a_ride_limit_counts_its_relative_excess_as_violation() {
    let setup = Setup::default();
    let c = setup.run_conditions().unwrap();
    let a = setup.design.baseline(&setup.vehicle);
    let free = Evaluator::new(&setup.vehicle, &c, &setup.constraints).unwrap();
    let base = free.evaluate(&a).unwrap();
    assert!(
        base.ride.is_none(),
        "the paper's study carries no ride metrics"
    );
    let p = Evaluator::new(&setup.vehicle, &c, &setup.constraints)
        .unwrap()
        .with_ride_indexes(true)
        .evaluate(&a)
        .unwrap()
        .ride
        .unwrap()
        .absorbed_power_w;
    let limited = Constraints {
        ride_limits: vec![RideLimit {
            metric: ExtraIndex::Power,
            max: p / 2.0,
        }],
        ..setup.constraints.clone()
    };
    let ix = Evaluator::new(&setup.vehicle, &c, &limited)
        .unwrap()
        .evaluate(&a)
        .unwrap();
    // (p − p/2)/(p/2) = 1 on top of the baseline's own violation.
    assert!(
        (ix.violation - base.violation - 1.0).abs() < 1e-12,
        "{}",
        ix.violation
    );
    assert_eq!(ix.pi, base.pi);
}

fn small(extra: &[ExtraIndex], limit: Option<f64>) -> StudyReport {
    let mut s = Setup::default();
    s.pso.particles = 10;
    s.pso.max_iterations = 12;
    s.search.method = SearchMethod::Paper;
    s.extra = ExtraIndexes {
        indexes: extra.to_vec(),
        expert_weights: vec![0.2; extra.len()],
    };
    if let Some(max) = limit {
        s.constraints.ride_limits = vec![RideLimit {
            metric: ExtraIndex::Power,
            max,
        }];
    }
    s.settle_version();
    run_serial(&s).unwrap()
}

#[test]
fn extra_indexes_get_their_own_search_a_weight_and_a_table3_row() {
    let r = small(&[ExtraIndex::Aw, ExtraIndex::Power], None);
    assert!(r.complete);
    assert_eq!(r.setup.version, SETUP_VERSION);
    let e0 = r.e0_extra.clone().unwrap();
    assert_eq!(e0.len(), 2);
    assert_eq!(r.extra_singles.len(), 2);
    // Equal weights: 1/7 each over all seven indexes, summing to 1.
    let w = &r.weights_equal;
    let sum: f64 = w.w.iter().chain(&w.extra).sum();
    assert!((sum - 1.0).abs() < 1e-12 && (w.extra[0] - 1.0 / 7.0).abs() < 1e-15);
    let t = r.table3.as_ref().unwrap();
    assert_eq!(t.extra.len(), 2);
    let equal = r.equal.as_ref().unwrap();
    let ride = equal.ride.unwrap();
    assert_eq!(t.extra[0].equal, ride.aw_m_per_s2);
    assert_eq!(
        t.extra[1].initial,
        r.baseline.ride.unwrap().absorbed_power_w
    );
    for (k, o) in r.extra_singles.iter().enumerate() {
        let o = o.as_ref().unwrap();
        // Each single search's value is its own metric at its optimum, and nothing the
        // fused searches found beats it (the self-check repairs that).
        let v = r.extra_indexes[k].value(&o.ride.unwrap());
        assert_eq!(o.value, v);
        assert!(e0[k] <= r.extra_indexes[k].value(&ride) * (1.0 + 1e-12));
    }
    // U of the equal optimum, recomputed from the report, includes the extra terms.
    let d = |x: f64, e: f64| (x - e) / e;
    let e05 = r.e0.unwrap();
    let mut u2: f64 = (0..5)
        .map(|j| w.w[j] * d(equal.pi[j], e05[j]).powi(2))
        .sum();
    u2 += w.extra[0] * d(ride.aw_m_per_s2, e0[0]).powi(2);
    u2 += w.extra[1] * d(ride.absorbed_power_w, e0[1]).powi(2);
    assert!(rel(u2.sqrt(), equal.u.unwrap()) < 1e-12);
}

#[test]
fn a_study_limited_in_absorbed_power_at_50_kmh_on_gobi_meets_the_limit() {
    // Unconstrained first: the equal-weight optimum's absorbed power, and the least any
    // allocation reaches (e0 of the power index).
    let free = small(&[ExtraIndex::Power], None);
    let p_free = free.equal.as_ref().unwrap().ride.unwrap().absorbed_power_w;
    let p_min = free.e0_extra.as_ref().unwrap()[0];
    assert!(p_min < p_free, "{p_min} {p_free}");
    // A limit between the two binds on the equal optimum and is reachable.
    let limit = p_min + 0.5 * (p_free - p_min);
    let r = small(&[], Some(limit));
    assert_eq!(r.setup.conditions.speed_kmh, 50.0);
    for o in [r.equal.as_ref().unwrap(), r.expert.as_ref().unwrap()] {
        let p = o.ride.unwrap().absorbed_power_w;
        assert!(p <= limit, "{}: {p} W > {limit} W", o.name);
        assert!(o.violation == 0.0, "{} infeasible: {}", o.name, o.violation);
    }
    // The paper's study is unchanged without extras or limits: no ride entries at all.
    let plain = trackride::study::run_serial(&{
        let mut s = Setup::default();
        s.pso.particles = 4;
        s.pso.max_iterations = 2;
        s.search.method = SearchMethod::Paper;
        s
    })
    .unwrap();
    let json = serde_json::to_string(&plain).unwrap();
    assert!(!json.contains("ride") && !json.contains("extra"), "{json}");
}

/// The default setup's link as builds before setup version 2 wrote it. Recorded with
/// `TRACKRIDE_BLESS=1` on the commit that added version 2, whose golden core digest (it
/// covers the serialised default setup in the study report) is the one before it, so the
/// setup's JSON, and with it this link, is byte for byte the version 1 one.
const OLD_DEFAULT_LINK: &str = include_str!("golden/default-link-v1.txt");

#[test]
fn old_links_and_project_files_decode_and_new_ones_round_trip() {
    // A version 1 setup written the way builds before version 2 wrote it.
    let old = Setup::default();
    assert_eq!(old.version, SETUP_VERSION_FIVE);
    let json = serde_json::to_string(&old).unwrap();
    assert!(json.starts_with("{\"version\":1,") && !json.contains("extra"));
    let link = encode_setup(&old);
    assert!(link.starts_with("s=1."));
    if std::env::var_os("TRACKRIDE_BLESS").is_some() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/golden/default-link-v1.txt"
        );
        std::fs::write(path, &link).unwrap();
    }
    // The same bytes builds before version 2 wrote for the default setup.
    assert_eq!(link, OLD_DEFAULT_LINK.trim());
    assert_eq!(
        decode_fragment(&format!("#{OLD_DEFAULT_LINK}"))
            .unwrap()
            .setup
            .unwrap(),
        old
    );
    let file = encode_project(&old, None);
    assert_eq!(decode_project(&file).unwrap().0, old);
    // Version 2: extra indexes and a ride limit, through a link and a project file.
    let mut new = Setup {
        extra: ExtraIndexes {
            indexes: vec![ExtraIndex::Power, ExtraIndex::Aw],
            expert_weights: vec![0.1, 0.05],
        },
        ..Setup::default()
    };
    new.constraints.ride_limits = vec![RideLimit {
        metric: ExtraIndex::Power,
        max: 6.0,
    }];
    // Version 1 cannot hold them: refused, naming the version.
    assert_eq!(new.validate().unwrap_err().field, "version");
    new.settle_version();
    assert_eq!(new.version, SETUP_VERSION);
    new.validate().unwrap();
    let link = encode_setup(&new);
    assert_eq!(decode_fragment(&link).unwrap().setup.unwrap(), new);
    assert_eq!(decode_project(&encode_project(&new, None)).unwrap().0, new);
    // Bad extras are refused by name.
    let mut twice = new.clone();
    twice.extra.indexes = vec![ExtraIndex::Aw, ExtraIndex::Aw];
    assert_eq!(twice.validate().unwrap_err().field, "extra.indexes[2]");
    let mut bad = new.clone();
    bad.constraints.ride_limits[0].max = -1.0;
    assert_eq!(
        bad.validate().unwrap_err().field,
        "constraints.ride_limits[1].max"
    );
}
