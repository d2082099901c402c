//! The `front` command, run as a user runs it.
#![cfg(not(target_arch = "wasm32"))]

mod common;
use common::trackride;

fn tmp(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("trackride-cli-front-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name).to_string_lossy().into_owned()
}

const SMALL: [&str; 8] = [
    "--mode",
    "uniform",
    "--particles",
    "6",
    "--iterations",
    "6",
    "--threads",
    "2",
];

#[test]
fn front_writes_json_and_csv_with_the_documented_keys() {
    let (json, csv) = (tmp("front.json"), tmp("front.csv"));
    let mut args = vec!["front", "--points", "20", "--x", "PI1", "--y=pi3"];
    args.extend(SMALL);
    args.extend(["--json", &json, "--csv", &csv]);
    let (code, out, err) = trackride(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("PI1 driver acceleration vs PI3 damper velocity"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let points = v["points"].as_array().unwrap();
    assert!(!points.is_empty() && points.len() <= 20);
    for p in points {
        assert_eq!(p["pi"].as_array().unwrap().len(), 5);
        assert_eq!(p["ks"].as_array().unwrap().len(), 12);
        assert_eq!(p["cs"].as_array().unwrap().len(), 12);
    }
    assert!(v["hypervolume"].as_f64().unwrap() >= 0.0);
    assert_eq!(v["reference"].as_array().unwrap().len(), 2);
    assert_eq!((v["x_pi"].as_u64(), v["y_pi"].as_u64()), (Some(1), Some(3)));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), points.len() + 1);
    assert!(
        lines[0].starts_with("point,PI1 (m/s^2),PI2 (m)"),
        "{}",
        lines[0]
    );
    assert!(text.ends_with("\r\n") && text.is_ascii());
    assert_eq!(lines[1].split(',').count(), 1 + 5 + 1 + 24);
    // The CSV carries the JSON's numbers exactly (shortest round-trip form).
    let first: Vec<f64> = lines[1]
        .split(',')
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(first[0], points[0]["pi"][0].as_f64().unwrap());
    assert_eq!(first[6], points[0]["ks"][0].as_f64().unwrap());
}

#[test]
fn front_runs_on_a_duty_cycle_file() {
    let duty = tmp("duty.json");
    std::fs::write(
        &duty,
        r#"[{"road": "gobi", "speed_kmh": 50, "share": 0.6},
            {"road": {"kind": "iso", "class": "C"}, "speed_kmh": 30, "share": 0.4}]"#,
    )
    .unwrap();
    let mut args = vec!["front", "--points", "20", "--duty", &duty];
    args.extend(SMALL);
    let (code, out, err) = trackride(&args);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("duty cycle"), "{out}");
}

#[test]
fn front_refuses_bad_flags_and_files_by_name() {
    let cases: [(&[&str], &str); 5] = [
        (&["front", "--x", "PI7"], "--x"),
        (&["front", "--x", "PI5"], "--y"),
        (&["front", "--points", "60"], "--points"),
        (&["front", "--weights", "equal"], "--weights"),
        (&["front", "--duty", "/nonexistent/duty.json"], "--duty"),
    ];
    for (args, flag) in cases {
        let (code, _, err) = trackride(args);
        assert_eq!(code, 2, "{args:?}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
    let bad = tmp("bad-duty.json");
    std::fs::write(&bad, r#"[{"road": "gobi", "speed_kmh": 500, "share": 1}]"#).unwrap();
    let (code, _, err) = trackride(&["front", "--duty", &bad]);
    assert_eq!(code, 2);
    assert!(err.contains("duty.conditions[1].speed_kmh"), "{err}");
}
