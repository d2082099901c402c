//! The ride-metric commands, run as a user runs them.
#![cfg(not(target_arch = "wasm32"))]

mod common;
use common::trackride;
use trackride::ride::RideMetrics;
use trackride::setup::Setup;
use trackride::vehicle::{Allocation, Vehicle};

#[test]
fn simulate_reports_the_ride_metrics_of_the_library() {
    let (code, out, err) = trackride(&["simulate", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let ride = &v["ride"];
    let vehicle = Vehicle::default();
    // simulate measures over the window a study of the default setup uses.
    let m = RideMetrics::for_setup(&Setup::default(), &Allocation::baseline(&vehicle)).unwrap();
    assert_eq!(ride["aw_m_per_s2"].as_f64().unwrap(), m.aw_m_per_s2);
    assert_eq!(
        ride["absorbed_power_w"].as_f64().unwrap(),
        m.absorbed_power_w
    );
    assert_eq!(ride["vdv_m_per_s175"].as_f64().unwrap(), m.vdv_m_per_s175);
    assert_eq!(ride["comfort"].as_str().unwrap(), m.comfort_label());
    assert!(!ride["comfort_bands"].as_array().unwrap().is_empty());
    let (code, text, _) = trackride(&["simulate"]);
    assert_eq!(code, 0);
    for needle in [
        "a_w (ISO 2631-1 Wk)",
        "absorbed power",
        "VDV",
        "crest factor",
        &m.comfort_label(),
    ] {
        assert!(text.contains(needle), "missing {needle}:\n{text}");
    }
}

#[test]
fn ride_limit_answers_per_road_and_refuses_a_bad_limit() {
    let (code, out, err) = trackride(&["ride-limit", "--road", "all", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let roads = v["roads"].as_array().unwrap();
    assert_eq!(roads.len(), 4);
    assert_eq!(roads[0]["text"], "not reached below 100 km/h");
    let gravel = roads[3]["result"]["speed_kmh"].as_f64().unwrap();
    assert!((5.0..100.0).contains(&gravel));
    let (code, out, _) = trackride(&["ride-limit", "--road", "gobi", "--limit", "aw=1.0"]);
    assert_eq!(code, 0);
    assert!(out.contains("km/h") && out.contains("gobi"), "{out}");
    for bad in ["6", "aw=", "-3W", "aw=0"] {
        let (code, _, err) = trackride(&["ride-limit", "--limit", bad]);
        assert_eq!(code, 2, "--limit {bad} accepted");
        assert!(err.contains("limit"), "{err}");
    }
}

#[test]
fn shock_runs_one_speed_or_finds_the_limit_and_names_bad_input() {
    let (code, out, err) = trackride(&["shock", "--height-in", "6", "--speed", "15", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["shock"]["peak_g"].as_f64().unwrap() > 0.0);
    assert_eq!(v["shock"]["min_load_n"].as_array().unwrap().len(), 12);
    let (code, out, err) = trackride(&["shock", "--find-limit", "2.5g", "--one-track"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("left track only") && out.contains("2.5 g"),
        "{out}"
    );
    let (code, _, err) = trackride(&["shock", "--speed", "20", "--find-limit", "2.5g"]);
    assert_eq!(code, 2);
    assert!(err.contains("not both"), "{err}");
    let (code, _, err) = trackride(&["shock", "--height-in", "50"]);
    assert_eq!(code, 2);
    assert!(err.contains("height_in"), "{err}");
}
