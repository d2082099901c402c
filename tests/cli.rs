//! The command line, run as a user runs it.
#![cfg(not(target_arch = "wasm32"))]

use std::process::Command;

fn trackride(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_trackride"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn simulate_json_has_the_documented_keys_and_agrees_with_the_library() {
    let (code, out, err) = trackride(&["simulate", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["pi"].as_array().unwrap().len(), 5);
    assert_eq!(v["max_disp"].as_array().unwrap().len(), 12);
    assert_eq!(v["static_load"].as_array().unwrap().len(), 12);
    assert!(v["violation"].is_number() && v["cg_acc_rms"].is_number());
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 15);
    assert!(modes.iter().all(|m| m["label"].is_string()
        && m["freq_hz"].is_number()
        && m["damping_ratio"].is_number()));
    // Static loads sum to the weight of the paper's vehicle: (24500 + 12 × 332) kg × 9.81.
    let sum: f64 = v["static_load"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .sum();
    assert!((sum - 28_484.0 * 9.81).abs() < 1e-6);
    let pi1 = v["pi"][0].as_f64().unwrap();
    assert!((pi1 - 2.371).abs() / 2.371 < 0.05);
}

#[test]
fn per_wheel_values_and_the_time_method_are_accepted() {
    let ks = ["2e5"; 12].join(",");
    let (code, out, err) = trackride(&[
        "simulate", "--ks", &ks, "--cs", "1.5e4", "--method", "time", "--road", "iso-c", "--speed",
        "30",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("PI1 driver acceleration") && out.contains("method Time"));
}

#[test]
fn bad_flags_and_values_print_one_line_and_exit_2() {
    for (args, needle) in [
        (vec!["simulate", "--speed", "fast"], "--speed"),
        (vec!["simulate", "--speed", "500"], "speed_kmh"),
        (vec!["simulate", "--ks", "1,2,3"], "--ks: expected 1 or 12"),
        (vec!["simulate", "--cs", "-5"], "allocation.cs_ns_per_m[1]"),
        (vec!["simulate", "--road", "moon"], "--road"),
        (vec!["simulate", "--method", "euler"], "--method"),
        (vec!["simulate", "--frobnicate"], "--frobnicate"),
        (vec!["study", "--weights", "1,2"], "--weights"),
        (vec!["study", "--weights", "0,0,0,0,0"], "weights.custom"),
        (vec!["study", "--mode", "diagonal"], "--mode"),
        (vec!["study", "--particles", "1"], "pso.particles"),
        (vec!["nonsense"], "unknown command"),
    ] {
        let (code, out, err) = trackride(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?} printed to stdout");
        assert!(err.contains(needle), "{args:?}: {err}");
        let lines = err
            .lines()
            .filter(|l| {
                !l.starts_with("usage") && !l.starts_with("       ") && !l.starts_with("roads")
            })
            .count();
        assert_eq!(lines, 1, "{args:?}: {err}");
    }
}

#[test]
fn study_json_carries_the_report_keys() {
    let path = std::env::temp_dir().join(format!("trackride-cli-{}.json", std::process::id()));
    let p = path.to_str().unwrap();
    let (code, out, err) = trackride(&[
        "study",
        "--particles",
        "6",
        "--iterations",
        "4",
        "--threads",
        "2",
        "--json",
        p,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Table 3") && out.contains("e0 (single-index optima)"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    std::fs::remove_file(&path).ok();
    for key in ["baseline", "e0", "equal", "expert"] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    for key in ["pi", "ks", "cs", "u", "violation", "history"] {
        assert!(!v["equal"][key].is_null(), "equal lacks {key}");
        assert!(!v["expert"][key].is_null(), "expert lacks {key}");
    }
    assert!(
        v.get("sweep").is_some_and(|s| s.is_null()),
        "no sweep unless asked"
    );
}
