//! The command line, run as a user runs it.
#![cfg(not(target_arch = "wasm32"))]

mod common;
use common::trackride;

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
        (
            vec!["simulate", "--ks", "1,2,3"],
            "--ks: expected 1, 6 (one per axle, front to rear) or 12",
        ),
        (vec!["simulate", "--cs", "-5"], "allocation.cs_ns_per_m[1]"),
        (vec!["simulate", "--road", "moon"], "--road"),
        (vec!["simulate", "--method", "euler"], "--method"),
        (vec!["simulate", "--frobnicate"], "--frobnicate"),
        (vec!["study", "--weights", "1,2"], "--weights"),
        (vec!["study", "--weights", "0,0,0,0,0"], "weights.custom"),
        (vec!["study", "--mode", "diagonal"], "--mode"),
        (vec!["study", "--particles", "1"], "pso.particles"),
        (
            vec!["study", "--threads", "0"],
            "--threads: expected a whole number from 1 to",
        ),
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

/// A study small enough for a CLI test: 6 particles, 4 generations.
const TINY_STUDY: &[&str] = &[
    "study",
    "--particles",
    "6",
    "--iterations",
    "4",
    "--threads",
    "2",
];

#[test]
fn study_json_carries_the_report_keys() {
    let path = std::env::temp_dir().join(format!("trackride-cli-{}.json", std::process::id()));
    let p = path.to_str().unwrap();
    let (code, out, err) = trackride(&[TINY_STUDY, &["--json", p]].concat());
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

/// An extra index's search has a certificate like the paper's seven, and the CLI's
/// certificate table prints it between the five and the fused two.
#[test]
fn the_certificate_table_lists_the_extra_indexes_searches() {
    let (code, out, err) = trackride(&[TINY_STUDY, &["--extra", "aw"]].concat());
    assert_eq!(code, 0, "{err}");
    let table = &out[out.find("\ncertificate:").expect("a certificate table")..];
    let runs: Vec<&str> = table
        .lines()
        .skip_while(|l| !l.starts_with("run "))
        .skip(1)
        .take_while(|l| !l.starts_with("evaluations in all searches"))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(
        runs,
        ["PI1", "PI2", "PI3", "PI4", "PI5", "a_w", "equal", "expert"]
    );
}

/// The command names as `trackride help` lists them.
const COMMANDS: [&str; 6] = ["simulate", "study", "front", "ride-limit", "shock", "bench"];

/// The flags a parser in `src/cli/` accepts, read from its source: every `Long("name")` arm
/// and every `"--name" =>` arm (the front's own pre-parser).
fn flags_in_source(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("Long(\"") {
        rest = &rest[i + 6..];
        let end = rest.find('"').unwrap();
        out.push(format!("--{}", &rest[..end]));
    }
    for line in text.lines() {
        let t = line.trim_start();
        if let Some(arm) = t.strip_prefix("\"--") {
            let end = arm.find('"').unwrap();
            if arm[end..].starts_with("\" =>") {
                out.push(format!("--{}", &arm[..end]));
            }
        }
    }
    // The shared `--ks`/`--cs` arm (src/cli/mod.rs `allocation_value`).
    if text.contains("Long(flag @ (\"ks\" | \"cs\"))") {
        out.extend(["--ks".to_string(), "--cs".to_string()]);
    }
    out.sort();
    out.dedup();
    out
}

fn cli_source(file: &str) -> String {
    std::fs::read_to_string(format!("{}/src/cli/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// What each command's parser accepts, derived from the source, not from the help.
fn accepted_flags(command: &str) -> Vec<String> {
    let ride = cli_source("ride.rs");
    let (ride_limit, shock) = ride.split_at(ride.find("pub fn shock(").unwrap());
    let mut v = match command {
        "simulate" => flags_in_source(&cli_source("simulate.rs")),
        "study" => flags_in_source(&cli_source("study.rs")),
        "front" => {
            // The front's own flags, then the study set-up flags it passes on, less the
            // ones it refuses (a front has no weights, no sweep and no ride metrics).
            let mut v = flags_in_source(&cli_source("front.rs"));
            v.extend(
                flags_in_source(&cli_source("study.rs"))
                    .into_iter()
                    .filter(|f| {
                        !["--weights", "--sweep", "--extra", "--limit"].contains(&f.as_str())
                    }),
            );
            v
        }
        "ride-limit" => flags_in_source(ride_limit),
        "shock" => flags_in_source(shock),
        "bench" => flags_in_source(&cli_source("bench.rs")),
        other => panic!("no command {other}"),
    };
    v.sort();
    v.dedup();
    v
}

/// The flags a help text lists: the first word of each indented `--flag` line.
fn flags_in_help(help: &str) -> Vec<String> {
    let mut v: Vec<String> = help
        .lines()
        .filter_map(|l| l.strip_prefix("  --"))
        .map(|l| format!("--{}", l.split_whitespace().next().unwrap()))
        .collect();
    v.sort();
    v.dedup();
    v
}

#[test]
fn every_help_form_prints_and_exits_0() {
    let (code, overview, err) = trackride(&["--help"]);
    assert_eq!(code, 0, "{err}");
    for form in [vec!["help"], vec!["-h"]] {
        let (code, out, _) = trackride(&form);
        assert_eq!((code, &out), (0, &overview), "{form:?}");
    }
    for c in COMMANDS {
        assert!(overview.contains(&format!("trackride {c}:")), "{c}");
        let (code, help, err) = trackride(&["help", c]);
        assert_eq!(code, 0, "{c}: {err}");
        assert!(overview.contains(&help), "the overview holds {c}'s help");
        for form in [
            vec![c, "--help"],
            vec![c, "-h"],
            vec![c, "--speed", "9", "--help"],
        ] {
            let (code, out, err) = trackride(&form);
            assert_eq!((code, &out), (0, &help), "{form:?}: {err}");
        }
    }
    let (code, _, err) = trackride(&["help", "fly"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown command 'fly'"), "{err}");
    let (code, out, _) = trackride(&["--version"]);
    assert_eq!(code, 0);
    assert_eq!(
        out.trim(),
        format!("trackride {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn every_flag_a_parser_accepts_is_in_its_help_and_every_listed_flag_parses() {
    for c in COMMANDS {
        let (_, help, _) = trackride(&["help", c]);
        let listed = flags_in_help(&help);
        let accepted = accepted_flags(c);
        assert!(
            accepted.len() >= 3,
            "{c}: read {accepted:?} from the source"
        );
        for f in &accepted {
            assert!(
                listed.contains(f),
                "{c} accepts {f} but its help does not list it"
            );
        }
        // Each listed flag, fed to the parser ahead of a flag no parser knows (twice, in case
        // the first is taken as the listed flag's value): a known flag gets past the parser's
        // match, erring at most on its value, and the run stops before any work; an unknown
        // flag would be refused by its own name.
        // A flag whose help line says "with --other" is fed after that flag.
        for f in &listed {
            let line = help
                .lines()
                .find(|l| l.trim_start().starts_with(&format!("{f} ")))
                .unwrap();
            let mut args = vec![c];
            // The text column starts after "  " and a 20-wide usage column.
            if let Some(needs) = line[23..].strip_prefix("with ") {
                args.push(needs.split([':', ' ']).next().unwrap());
            }
            args.extend([f.as_str(), "--no-such-flag", "--no-such-flag"]);
            let (code, out, err) = trackride(&args);
            assert_eq!(code, 2, "{c} {f}: {err}");
            assert!(out.is_empty(), "{c} {f} ran");
            assert!(
                !err.contains(&format!("'{f}'")) || err.contains("--no-such-flag"),
                "{c} refuses {f}, which its help lists: {err}"
            );
        }
        let (_, _, err) = trackride(&[c, "--no-such-flag"]);
        assert!(err.contains("--no-such-flag"), "{c}: {err}");
    }
}

#[test]
fn help_ranges_are_the_validators_constants() {
    use trackride::response::{MAX_SEED, SPEED_KMH};
    use trackride::vehicle::SUSPENSION_STIFFNESS_N_PER_M;
    let (_, sim, _) = trackride(&["help", "simulate"]);
    assert!(
        sim.contains(&format!("km/h, {} to {}", SPEED_KMH.0, SPEED_KMH.1)),
        "{sim}"
    );
    assert!(sim.contains(&format!("0 to {MAX_SEED}")), "{sim}");
    assert!(
        sim.contains(&format!(
            "N/m, {:e} to {:e}",
            SUSPENSION_STIFFNESS_N_PER_M.0, SUSPENSION_STIFFNESS_N_PER_M.1
        )),
        "{sim}"
    );
    let (_, study, _) = trackride(&["help", "study"]);
    let (lo, hi) = trackride::pso::PARTICLES;
    assert!(
        study.contains(&format!("swarm size, {lo} to {hi}")),
        "{study}"
    );
    // The edges the help names are accepted or refused exactly as it says.
    for (speed, ok) in [
        (SPEED_KMH.0, true),
        (SPEED_KMH.1, true),
        (SPEED_KMH.1 + 1.0, false),
    ] {
        let (code, _, err) = trackride(&["simulate", "--speed", &speed.to_string()]);
        assert_eq!(code == 0, ok, "speed {speed}: {err}");
    }
}

/// `--ks`/`--cs` with one value per axle (front to rear) against the same allocation spelt
/// out per wheel through `Design::groups`.
fn per_axle_and_per_wheel() -> [(String, String); 2] {
    use trackride::objective::Design;
    use trackride::vehicle::Vehicle;
    let vehicle = Vehicle::default();
    let groups = Design::default().groups(&vehicle);
    assert_eq!(groups.len(), 6);
    let ks_axle: Vec<f64> = (0..6).map(|k| 2.0e5 + 3.0e4 * k as f64).collect();
    let cs_axle: Vec<f64> = (0..6).map(|k| 3.0e4 - 2.5e3 * k as f64).collect();
    let mut ks = vec![0.0; 12];
    let mut cs = vec![0.0; 12];
    for (g, wheels) in groups.iter().enumerate() {
        for &i in wheels {
            ks[i] = ks_axle[g];
            cs[i] = cs_axle[g];
        }
    }
    let join = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    [(join(&ks_axle), join(&cs_axle)), (join(&ks), join(&cs))]
}

#[test]
fn six_values_per_axle_give_the_indexes_of_the_twelve_per_wheel() {
    let [(ks6, cs6), (ks12, cs12)] = per_axle_and_per_wheel();
    for base in [
        vec!["simulate", "--json"],
        vec!["shock", "--json"],
        vec!["ride-limit", "--json"],
    ] {
        let run = |ks: &str, cs: &str| {
            let mut args = base.clone();
            args.extend(["--ks", ks, "--cs", cs]);
            let (code, out, err) = trackride(&args);
            assert_eq!(code, 0, "{args:?}: {err}");
            out
        };
        let (six, twelve) = (run(&ks6, &cs6), run(&ks12, &cs12));
        assert_eq!(six, twelve, "{base:?}");
        let (_, baseline, _) = trackride(&base);
        assert_ne!(six, baseline, "{base:?}: the allocation was ignored");
    }
}

#[test]
fn study_csv_writes_table3_allocation_and_sweep_with_the_reports_bits() {
    let tag = format!("trackride-csv-{}", std::process::id());
    let dir = std::env::temp_dir().join(&tag);
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("report.json");
    let small = [
        "--particles",
        "6",
        "--iterations",
        "4",
        "--restarts",
        "1",
        "--threads",
        "2",
    ];
    // A missing directory is refused before the study runs: exit 1, nothing written.
    let missing = dir.join("absent");
    let mut args = vec![
        "study",
        "--csv",
        missing.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ];
    args.extend(small);
    let (code, out, err) = trackride(&args);
    assert_eq!(code, 1, "{err}");
    assert!(out.is_empty() && err.contains("--csv"), "{err}");
    assert!(!json.exists(), "the study ran");

    let mut args = vec![
        "study",
        "--sweep",
        "--csv",
        dir.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ];
    args.extend(small);
    let (code, _, err) = trackride(&args);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let read = |name: &str| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        assert!(text.ends_with("\r\n"), "{name}: RFC 4180 line ends");
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    };
    let num = |s: &str| s.parse::<f64>().unwrap().to_bits();
    let bits = |v: &serde_json::Value| v.as_f64().unwrap().to_bits();

    let table3 = read("table3.csv");
    assert_eq!(table3.len(), 5);
    for (j, row) in table3.iter().enumerate() {
        assert_eq!(row[0], format!("PI{}", j + 1));
        for (col, key) in [(2, "initial"), (3, "equal"), (6, "expert")] {
            assert_eq!(
                num(&row[col]),
                bits(&report["table3"][key][j]),
                "PI{} {key}",
                j + 1
            );
        }
    }

    let alloc = read("allocation.csv");
    let mut runs = vec![("baseline".to_string(), &report["baseline"])];
    for s in report["singles"].as_array().unwrap() {
        runs.push((s["name"].as_str().unwrap().to_string(), s));
    }
    for k in ["equal", "expert"] {
        runs.push((k.to_string(), &report[k]));
    }
    assert_eq!(alloc.len(), runs.len() * 12);
    for (r, (name, o)) in runs.iter().enumerate() {
        for i in 0..12 {
            let row = &alloc[r * 12 + i];
            assert_eq!(
                (&row[0], row[1].as_str()),
                (name, (i + 1).to_string().as_str())
            );
            assert_eq!(num(&row[2]), bits(&o["ks"][i]), "{name} ks{}", i + 1);
            assert_eq!(num(&row[3]), bits(&o["cs"][i]), "{name} cs{}", i + 1);
        }
    }

    let sweep = read("sweep.csv");
    let points = report["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 3 * points.len());
    for (k, p) in points.iter().enumerate() {
        for (a, key) in ["baseline", "equal", "expert"].iter().enumerate() {
            let row = &sweep[3 * k + a];
            assert_eq!(row[2], *key);
            assert_eq!(num(&row[3]), bits(&p[*key][0]), "sweep point {k} {key} PI1");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_reader_that_closes_the_pipe_early_ends_the_cli_quietly_not_with_a_panic() {
    use std::process::{Command, Stdio};
    // The read end closes as soon as the child is running, before its `main` prints (as
    // `trackride help | head -0` does): its first write then meets a closed pipe.
    let mut child = Command::new(env!("CARGO_BIN_EXE_trackride"))
        .arg("help")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the trackride binary runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
}

/// `study --starts FILE` continues the study in FILE's report: the new report's setup holds
/// that report's optima as its starts, and every single-index optimum is at least as good.
/// A file that is not a report is refused by the flag's name before any work.
#[test]
fn study_starts_continues_a_report_and_refuses_what_is_not_one() {
    let dir = std::env::temp_dir();
    let first = dir.join(format!(
        "trackride-cli-starts-a-{}.json",
        std::process::id()
    ));
    let next = dir.join(format!(
        "trackride-cli-starts-b-{}.json",
        std::process::id()
    ));
    let (a, b) = (first.to_str().unwrap(), next.to_str().unwrap());
    let (code, _, err) = trackride(&[TINY_STUDY, &["--json", a]].concat());
    assert_eq!(code, 0, "{err}");
    let (code, out, err) =
        trackride(&[TINY_STUDY, &["--length", "2", "--starts", a, "--json", b]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("continued study: the last restart of every search started from"),
        "{out}"
    );
    let read = |p: &std::path::Path| -> trackride::study::StudyReport {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (was, now) = (read(&first), read(&next));
    assert_eq!(now.setup.search.starts, was.optimum_allocations());
    for (x, y) in was.e0.unwrap().iter().zip(now.e0.unwrap()) {
        assert!(y <= *x, "e0 {y} after {x}");
    }
    // Not a report: the setup file format, then no file at all.
    std::fs::write(&first, "{\"version\": 1}").unwrap();
    for path in [a, "/no/such/report.json"] {
        let (code, out, err) = trackride(&["study", "--starts", path]);
        assert_eq!(code, 2, "{err}");
        assert!(out.is_empty() && err.contains("--starts"), "{err}");
    }
    std::fs::remove_file(&first).ok();
    std::fs::remove_file(&next).ok();
}
