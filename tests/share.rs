//! The sharing codecs (`trackride::share`): URL fragments, the project file, CSV exports.
//! This one file runs natively (`cargo test`) and in headless Chromium
//! (`cargo test --target wasm32-unknown-unknown`).
//!
//! Every decoder gets a round trip of every field (bit for bit) and a refusal, with the right
//! field and message, of each kind of bad input: wrong types, out-of-range values, unknown
//! versions, oversize input, truncation, tampering and markup payloads.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine;
use serde_json::{json, Value};
#[macro_use]
mod common;
use common::{tiny_report, tiny_setup};
use trackride::indexes::Constraints;
use trackride::objective::{Mode, Weights, MAX_EXPERTS, PAPER_EXPERTS};
use trackride::pso::PsoSettings;
use trackride::road::{GjbRoad, IsoClass, Spectrum};
use trackride::setup::{Setup, StudyOptions, MAX_SWEEP_SPEEDS};
use trackride::share::{
    decode_fragment, decode_project, encode_expert_table, encode_fragment, encode_project,
    encode_setup, encode_weights, sweep_csv, table3_csv, Fragment, MAX_FRAGMENT_BYTES,
    MAX_JSON_VALUES, MAX_PROJECT_BYTES, MAX_SETUP_JSON_BYTES,
};
use trackride::vehicle::{Vehicle, Wheel, MAX_WHEELS_PER_SIDE};
use trackride::InputError;

const SCRIPT: &str = "<script>alert(1)</script>";
const IMG: &str = "<img src=x onerror=alert(1)>";

// ------------------------------------------------------------------------------------------
// Helpers

/// A deterministic stream of awkward floats (full 53-bit mantissas).
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// A setup with every field changed from the default (checked by `every_leaf_differs`), with
/// awkward floats (`1/3`, `0.1 + 0.2`, 17-digit values) that an inexact JSON reader would
/// get wrong by an ulp.
fn changed_setup() -> Setup {
    let wheel = |i: usize, left: bool| Wheel {
        lz_m: 2.3 - 0.95 * i as f64 + 1.0 / 3.0 * if left { 1.0 } else { 1.01 },
        ly_m: if left {
            1.25 + 0.1 + 0.2
        } else {
            -1.35 - 1.0 / 7.0
        },
        mass_kg: 300.0 + 7.3 * i as f64 + 1.0 / 3.0,
        tyre_stiffness_n_per_m: 6.1e6 + 12_345.678_901_234_567 * i as f64,
        tyre_damping_ns_per_m: 150.5 + i as f64 / 3.0,
    };
    let wheels = (0..5)
        .map(|i| wheel(i, true))
        .chain((0..5).map(|i| wheel(i, false)))
        .collect();
    let mut s = Setup {
        vehicle: Vehicle {
            body_mass_kg: 23_456.789_012_345_68,
            pitch_inertia_kg_m2: 2.0e5 + 1.0 / 3.0,
            roll_inertia_kg_m2: 70_000.1,
            rut_distance_m: 2.5 + 0.1 + 0.2,
            wheels,
        },
        ..Setup::default()
    };
    let c = &mut s.conditions;
    c.road.spectrum = Spectrum::PowerLaw {
        g0_m3: 3.2e-5 / 3.0,
        n0_cycles_per_m: 0.1 + 0.2,
        waviness: 2.0 + 1.0 / 9.0,
    };
    c.road.harmonics = 150;
    c.road.n_lo_cycles_per_m = 0.012 + 1e-17;
    c.road.n_hi_cycles_per_m = 2.5 / 3.0 * 3.1;
    c.speed_kmh = 37.7 + 1.0 / 3.0;
    c.seed = 4_000_000_000;
    c.time_step_s = 2e-3 / 3.0;
    c.min_window_s = 15.5;
    c.fade_m = 12.5 + 0.1;
    c.settle_s = 2.5;
    s.constraints = Constraints {
        front_wheel_rule: false,
        travel_limit_m: Some(0.085 + 1e-12),
        ride_limits: Vec::new(),
    };
    s.design.mode = Mode::Free;
    s.design.ks_bounds_n_per_m = [9.0e4 + 1.0 / 3.0, 3.0e5 + 0.1];
    s.design.cs_bounds_ns_per_m = [5.0e3 + 0.7, 1.5e5 / 7.0];
    s.design.baseline_ks_n_per_m = 3.1e5 / 3.0;
    s.design.baseline_cs_ns_per_m = 1.9e4 + 0.3;
    s.pso = PsoSettings {
        particles: 12,
        max_iterations: 150,
        inertia_start: 0.85 + 1e-16,
        inertia_end: 0.35 / 3.0,
        c1: 1.7,
        c2: 2.1 / 3.0,
        velocity_clamp: 0.25 + 0.1 / 3.0,
        stall_iterations: 30,
        stall_tolerance: 2e-7 / 3.0,
    };
    s.weights = Weights {
        expert_table: vec![
            [0.31, 0.2 / 3.0, 0.13, 0.33, 0.1 + 0.2],
            [1.0 / 3.0, 0.14, 0.16, 0.36, 0.11],
            [0.36, 0.11, 0.21, 0.31, 0.06],
        ],
        custom: Some([1.0 / 3.0, 0.1, 0.2, 0.25, 0.1 + 0.2]),
    };
    s.study = StudyOptions {
        sweep: true,
        sweep_speeds_kmh: vec![15.5, 100.0 / 3.0, 61.0],
        history_points: 800,
    };
    s.validate().expect("the changed setup is valid");
    s
}

/// Asserts that every leaf of `a` differs from the same leaf of `b` (paths present in both),
/// apart from the schema version.
fn every_leaf_differs(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                if let Some(w) = y.get(k) {
                    if path.is_empty() && k == "version" {
                        continue;
                    }
                    every_leaf_differs(v, w, &format!("{path}.{k}"));
                }
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                every_leaf_differs(v, w, &format!("{path}[{i}]"));
            }
        }
        _ => assert_ne!(a, b, "{path} is the same as in the default setup"),
    }
}

/// The setup's JSON, whose floats (shortest round-trip) are unique to their bits.
fn bits(s: &Setup) -> String {
    serde_json::to_string(s).unwrap()
}

fn decode_setup(link: &str) -> Setup {
    let f = decode_fragment(link).unwrap_or_else(|e| panic!("link refused: {e}"));
    f.setup.expect("the link holds a setup")
}

/// `#s=1.<payload>` for arbitrary JSON text.
fn link_from_json(json: &str) -> String {
    format!(
        "#s=1.{}",
        URL_SAFE_NO_PAD.encode(miniz_oxide::deflate::compress_to_vec(json.as_bytes(), 9))
    )
}

fn link_from_value(v: &Value) -> String {
    link_from_json(&serde_json::to_string(v).unwrap())
}

fn default_value() -> Value {
    serde_json::to_value(Setup::default()).unwrap()
}

/// An error that is safe and short to show: no markup characters, no raw input beyond 40
/// characters.
fn assert_safe(e: &InputError) {
    for text in [&e.field, &e.message] {
        assert!(
            !text.contains('<') && !text.contains('>'),
            "markup in an error: {e:?}"
        );
        assert!(
            !text.contains("alert(1)</"),
            "raw payload in an error: {e:?}"
        );
    }
    assert!(e.field.chars().count() <= 200, "field too long: {e:?}");
    assert!(e.message.chars().count() <= 400, "message too long: {e:?}");
}

fn refused(fragment: &str) -> InputError {
    match decode_fragment(fragment) {
        Ok(f) => panic!("accepted a bad fragment {:.80}: {f:?}", fragment),
        Err(e) => {
            assert_safe(&e);
            e
        }
    }
}

#[track_caller]
fn assert_refused(fragment: &str, field: &str, words: &[&str]) {
    let e = refused(fragment);
    assert_eq!(e.field, field, "{e}");
    for w in words {
        assert!(e.message.contains(w), "message lacks {w:?}: {e}");
    }
}

#[track_caller]
fn assert_project_refused(text: &str, field: &str, words: &[&str]) {
    match decode_project(text) {
        Ok(_) => panic!("accepted a bad project file: {:.200}", text),
        Err(e) => {
            assert_safe(&e);
            assert_eq!(e.field, field, "{e}");
            for w in words {
                assert!(e.message.contains(w), "message lacks {w:?}: {e}");
            }
        }
    }
}

fn project_value(report: bool) -> Value {
    let text = encode_project(&tiny_setup(), report.then(tiny_report));
    serde_json::from_str(&text).unwrap()
}

// ------------------------------------------------------------------------------------------
// Whole setup: round trips

case! {
    fn every_field_round_trips_through_a_link() {
        let s = changed_setup();
        every_leaf_differs(&serde_json::to_value(&s).unwrap(), &default_value(), "");
        let link = format!("#{}", encode_setup(&s));
        assert!(link.starts_with("#s=1."), "{link}");
        let back = decode_setup(&link);
        assert_eq!(back, s);
        assert_eq!(bits(&back), bits(&s));
        // Without the leading '#' too.
        assert_eq!(decode_setup(&link[1..]), s);
    }
}

case! {
    fn each_spectrum_variant_round_trips() {
        let variants = [
            Spectrum::Gjb {
                road: GjbRoad::Gravel,
            },
            Spectrum::Gjb {
                road: GjbRoad::Paved,
            },
            Spectrum::Iso { class: IsoClass::A },
            Spectrum::Iso { class: IsoClass::F },
            Spectrum::PowerLaw {
                g0_m3: 1.0 / 3.0 * 1e-4,
                n0_cycles_per_m: 0.1,
                waviness: 2.5 + 1e-15,
            },
            Spectrum::Rational {
                sigma_m: 0.018_665 + 1.0 / 3.0 * 1e-7,
                alpha_per_m: 0.25 + 0.1 + 0.2,
            },
        ];
        for spectrum in variants {
            let mut s = changed_setup();
            s.conditions.road.spectrum = spectrum.clone();
            let back = decode_setup(&encode_setup(&s));
            assert_eq!(back.conditions.road.spectrum, spectrum);
            assert_eq!(bits(&back), bits(&s));
        }
    }
}

case! {
    fn awkward_floats_in_a_setup_round_trip_bit_exactly() {
        // serde_json's default float reader gets about a quarter of such numbers wrong by an ulp;
        // the link must not.
        let mut r = Rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..60 {
            let mut s = changed_setup();
            s.vehicle.body_mass_kg = r.between(1e3, 1e5);
            // A radius of gyration of 1 to 3 m, so the design box's least-damped corner settles.
            s.vehicle.pitch_inertia_kg_m2 = s.vehicle.body_mass_kg * r.between(1.0, 9.0);
            for w in &mut s.vehicle.wheels {
                w.mass_kg = r.between(100.0, 900.0);
                w.tyre_stiffness_n_per_m = r.between(1e6, 1e7);
                w.tyre_damping_ns_per_m = r.between(0.0, 1e-3);
            }
            s.design.ks_bounds_n_per_m = [r.between(5e4, 1e5), r.between(2e5, 4e5)];
            s.pso.inertia_start = r.between(0.5, 1.0);
            s.pso.c1 = r.between(1.0, 3.0);
            s.pso.stall_tolerance = r.between(0.0, 1e-9);
            s.weights.custom = Some([r.unit(), r.unit(), r.unit(), r.unit(), r.unit() + 1e-300]);
            s.weights.expert_table = (0..7)
                .map(|_| [r.unit(), r.unit(), r.unit(), r.unit(), r.unit()])
                .collect();
            s.conditions.speed_kmh = r.between(1.0, 150.0);
            s.constraints.travel_limit_m = Some(r.between(1e-3, 2.0));
            let back = decode_setup(&encode_setup(&s));
            assert_eq!(bits(&back), bits(&s));
            assert_eq!(
                back.vehicle.body_mass_kg.to_bits(),
                s.vehicle.body_mass_kg.to_bits()
            );
        }
    }
}

case! {
    fn links_use_only_url_safe_characters() {
        let f = Fragment {
            weights: Some([0.31, 0.142, 0.154, 0.334, 0.06]),
            expert_table: Some(PAPER_EXPERTS.to_vec()),
            setup: Some(changed_setup()),
        };
        let text = encode_fragment(&f);
        assert!(
            text.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.,;=&".contains(c)),
            "{text}"
        );
        assert_eq!(decode_fragment(&format!("#{text}")).unwrap(), f);
    }
}

case! {
    fn largest_legitimate_setup_fits_in_a_link() {
        // Every list at its limit, every float with 17 significant digits.
        let mut r = Rng(7);
        let mut s = changed_setup();
        let n = MAX_WHEELS_PER_SIDE;
        s.vehicle.wheels = (0..2 * n)
            .map(|i| Wheel {
                lz_m: 20.0 - (i % n) as f64 * 2.5 + r.between(0.0, 0.1),
                ly_m: if i < n {
                    r.between(1.0, 2.0)
                } else {
                    -r.between(1.0, 2.0)
                },
                mass_kg: r.between(100.0, 900.0),
                tyre_stiffness_n_per_m: r.between(1e6, 1e7),
                tyre_damping_ns_per_m: r.between(1.0, 1e3),
            })
            .collect();
        s.vehicle.wheels[1..n]
            .iter_mut()
            .for_each(|w| w.lz_m -= 0.5);
        s.weights.expert_table = (0..MAX_EXPERTS)
            .map(|_| [r.unit(), r.unit(), r.unit(), r.unit(), r.unit()])
            .collect();
        s.study.sweep_speeds_kmh = (0..MAX_SWEEP_SPEEDS)
            .map(|_| r.between(10.0, 100.0))
            .collect();
        s.validate().unwrap();
        let link = format!("#{}", encode_setup(&s));
        assert!(
            link.len() <= MAX_FRAGMENT_BYTES,
            "the largest setup needs {} bytes",
            link.len()
        );
        assert_eq!(bits(&decode_setup(&link)), bits(&s));
    }
}

// ------------------------------------------------------------------------------------------
// Weights and the expert table

case! {
    fn weights_round_trip_bit_exactly() {
        assert_eq!(
            encode_weights(&[0.31, 0.142, 0.154, 0.334, 0.06]),
            "w=0.31,0.142,0.154,0.334,0.06"
        );
        let f = decode_fragment("#w=0.31,0.142,0.154,0.334,0.06").unwrap();
        assert_eq!(f.weights, Some([0.31, 0.142, 0.154, 0.334, 0.06]));
        assert_eq!((f.expert_table, f.setup), (None, None));
        let awkward = [
            [0.1, 1.0 / 3.0, 2.0 / 3.0, 0.1 + 0.2, 0.0],
            [
                1e-6,
                1e6,
                123_456.789_012_345_67,
                0.000_001_234_567_890_123_456_7,
                -0.0,
            ],
            [
                f64::from_bits(1e-6f64.to_bits() + 1),
                f64::from_bits(1e6f64.to_bits() - 1),
                5.0,
                1.0,
                0.2,
            ],
            [0.0, 0.0, 0.0, 0.0, f64::from_bits(0.3f64.to_bits() + 1)],
        ];
        let mut rows = awkward.to_vec();
        let mut r = Rng(99);
        for _ in 0..300 {
            // Uniform in the exponent as well as in the mantissa, across the link range.
            rows.push(std::array::from_fn(|_| {
                10f64.powf(r.between(-6.0, 6.0)).clamp(1e-6, 1e6)
            }));
        }
        for w in rows {
            let text = encode_weights(&w);
            assert!(
                text.split(',')
                    .all(|x| x.trim_start_matches("w=").len() <= 24),
                "{text}"
            );
            let back = decode_fragment(&text).unwrap().weights.unwrap();
            assert_eq!(back.map(f64::to_bits), w.map(f64::to_bits), "{text}");
        }
    }
}

case! {
    fn expert_table_round_trips_bit_exactly() {
        let text = encode_expert_table(&PAPER_EXPERTS);
        assert!(
            text.starts_with("e=0.3,0.21,0.12,0.32,0.05;0.25,0.15,"),
            "{text}"
        );
        assert_eq!(
            decode_fragment(&text).unwrap().expert_table.unwrap(),
            PAPER_EXPERTS.to_vec()
        );
        let mut r = Rng(3);
        for rows in [1, 2, 17, MAX_EXPERTS] {
            let table: Vec<[f64; 5]> = (0..rows)
                .map(|_| std::array::from_fn(|_| r.between(1e-6, 1.0)))
                .collect();
            let back = decode_fragment(&encode_expert_table(&table))
                .unwrap()
                .expert_table
                .unwrap();
            let flat = |t: &[[f64; 5]]| t.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(flat(&back), flat(&table));
        }
    }
}

case! {
    fn weights_outside_the_link_range_are_refused() {
        // Decided: a link weight is 0 or lies in [1e-6, 1e6]. 5e-324 is a finite weight ≥ 0, but
        // `{}` prints it with 324 digits; such weights travel in s= instead.
        let range = ["0.000001", "1000000"];
        for (w, field) in [
            ("w=5e-324,0.2,0.2,0.2,0.2", "w[1]"),
            ("w=0.2,0.0000009,0.2,0.2,0.2", "w[2]"),
            ("w=0.2,0.2,1000000.1,0.2,0.2", "w[3]"),
            ("w=0.2,0.2,0.2,1e7,0.2", "w[4]"),
            ("w=0.2,0.2,0.2,0.2,1e-400", "w[5]"),
            ("w=0.2,0.2,0.2,0.2,1e400", "w[5]"),
        ] {
            assert_refused(w, field, &["out of range", range[0], range[1]]);
        }
        let tiny = encode_weights(&[5e-324, 0.2, 0.2, 0.2, 0.2]);
        assert_refused(&tiny, "w[1]", &["too long", range[0]]);
        // Both ends are in range.
        assert!(decode_fragment("w=0.000001,1000000,1e-6,1e6,0").is_ok());
    }
}

case! {
    fn bad_weights_are_refused_naming_the_field_and_the_range() {
        let range = "0 or a decimal number from 0.000001 to 1000000";
        for (w, field, problem) in [
            (
                "w=NaN,0.2,0.2,0.2,0.2",
                "w[1]",
                "not a plain decimal number",
            ),
            (
                "w=0.2,inf,0.2,0.2,0.2",
                "w[2]",
                "not a plain decimal number",
            ),
            (
                "w=0.2,0.2,infinity,0.2,0.2",
                "w[3]",
                "not a plain decimal number",
            ),
            ("w=0.2,0.2,0.2,-0.2,0.2", "w[4]", "negative"),
            ("w=0.2,0.2,0.2,0.2,-1e-3", "w[5]", "negative"),
            (
                "w=0.2,0.2,0.2,0.2,0.1.2",
                "w[5]",
                "not a plain decimal number",
            ),
            ("w=0.2,,0.2,0.2,0.2", "w[2]", "empty"),
            (
                "w=0.2,0.2, 0.2,0.2,0.2",
                "w[3]",
                "not a plain decimal number",
            ),
            (
                "w=+0.2,0.2,0.2,0.2,0.2",
                "w[1]",
                "not a plain decimal number",
            ),
            ("w=.2,0.2,0.2,0.2,0.2", "w[1]", "not a plain decimal number"),
            (
                "w=0x1,0.2,0.2,0.2,0.2",
                "w[1]",
                "not a plain decimal number",
            ),
            ("w=0.2,0.2,0.2,0.2,2e", "w[5]", "not a plain decimal number"),
            (
                "w=0.123456789012345678,0.2,0.2,0.2,0.2",
                "w[1]",
                "too many digits (18",
            ),
            (
                "w=0.2,0.2,0.2,0.2,0.2000000000000000000000000000000",
                "w[5]",
                "too long",
            ),
        ] {
            assert_refused(w, field, &[problem, range]);
        }
        assert_refused("w=0.2,0.2,0.2,0.2", "w", &["exactly 5 weights", "got 4"]);
        assert_refused(
            "w=0.2,0.2,0.2,0.2,0.2,0.2",
            "w",
            &["exactly 5 weights", "got 6"],
        );
        assert_refused("w=", "w", &["empty", "5 weights"]);
        assert_refused("w=0,0,0,0,0e5", "w", &["all zero", range]);
        assert_refused("w=0,-0,0.0,0,0", "w", &["all zero"]);
        // Long input is echoed cut short.
        let long = format!("w={},0.2,0.2,0.2,0.2", "9".repeat(400));
        let e = refused(&long);
        assert_eq!(e.field, "w[1]");
        assert!(
            e.message.contains(&format!("\"{}…\"", "9".repeat(40))),
            "{e}"
        );
        assert!(!e.message.contains(&"9".repeat(41)), "{e}");
    }
}

case! {
    fn bad_expert_tables_are_refused_naming_the_field() {
        assert_refused(
            "e=0.3,0.2,0.1,0.3,0.1;0.25,0.15,0.15,-0.35,0.1",
            "e[2][4]",
            &["negative"],
        );
        assert_refused(
            "e=0.3,0.2,0.1,0.3,0.1;0.25,0.15,0.15,NaN,0.1",
            "e[2][4]",
            &["not a plain decimal number"],
        );
        assert_refused(
            "e=0.3,0.2,0.1,0.3,0.1;0.25,0.15,0.15,0.1",
            "e[2]",
            &["exactly 5 weights", "got 4"],
        );
        assert_refused(
            "e=0.3,0.2,0.1,0.3,0.1;;0.2,0.2,0.2,0.2,0.2",
            "e[2]",
            &["empty"],
        );
        assert_refused("e=0.3,0.2,0.1,0.3,0.1;", "e[2]", &["empty"]);
        assert_refused("e=", "e", &["empty", "1 to 100 rows"]);
        assert_refused("e=0,0,0,0,0;0,0,0,0,0", "e", &["all zero"]);
        let rows = vec!["0.2,0.2,0.2,0.2,0.2"; MAX_EXPERTS + 1].join(";");
        assert_refused(&format!("e={rows}"), "e", &["1 to 100 rows", "got 101"]);
        // A zero row is allowed, as in a setup: only the column means must not be all zero.
        let t = decode_fragment("e=0,0,0,0,0;0.2,0.2,0.2,0.2,0.2")
            .unwrap()
            .expert_table
            .unwrap();
        assert_eq!(t, vec![[0.0; 5], [0.2; 5]]);
    }
}

// ------------------------------------------------------------------------------------------
// Fragment syntax

case! {
    fn empty_fragment_decodes_to_nothing() {
        for f in ["", "#"] {
            assert_eq!(decode_fragment(f).unwrap(), Fragment::default());
        }
    }
}

case! {
    fn fragment_syntax_is_strict() {
        let w = "w=0.2,0.2,0.2,0.2,0.2";
        assert_refused(
            &format!("#{w}&x=1"),
            "x",
            &[
                "not a key",
                "w (weights)",
                "e (expert table)",
                "s (whole setup)",
            ],
        );
        assert_refused("#W=0.2,0.2,0.2,0.2,0.2", "W", &["not a key"]);
        assert_refused(&format!("#{w}&{w}"), "w", &["appears twice"]);
        assert_refused(&format!("#{w}&&e=1,1,1,1,1"), "fragment", &["empty entry"]);
        assert_refused(&format!("#{w}&"), "fragment", &["empty entry"]);
        assert_refused(&format!("#&{w}"), "fragment", &["empty entry"]);
        assert_refused("#w", "w", &["key=value"]);
        assert_refused("#=0.2", "\"\"", &["not a key"]);
        assert_refused("#w=0.2%2G0.2", "w", &["percent escape"]);
        assert_refused("#w=0.2%", "w", &["percent escape"]);
        assert_refused("#w=%FF", "w", &["not UTF-8"]);
        let e = "e=0.3,0.2,0.1,0.3,0.1";
        let both = decode_fragment(&format!("#{e}&{w}")).unwrap();
        assert_eq!(both.weights, Some([0.2; 5]));
        assert_eq!(both.expert_table, Some(vec![[0.3, 0.2, 0.1, 0.3, 0.1]]));
    }
}

case! {
    fn percent_encoded_links_decode() {
        let f = decode_fragment(
            "#w=0.31%2C0.142%2c0.154,0.334,0.06&%65=0.3,0.2,0.1,0.3,0.1%3B0.2,0.2,0.2,0.2,0.2",
        )
        .unwrap();
        assert_eq!(f.weights, Some([0.31, 0.142, 0.154, 0.334, 0.06]));
        assert_eq!(
            f.expert_table,
            Some(vec![[0.3, 0.2, 0.1, 0.3, 0.1], [0.2; 5]])
        );
    }
}

case! {
    fn fragment_with_everything_applies_in_order() {
        let base = Setup::default();
        let shared = changed_setup();
        let w = [0.1, 0.2, 0.3, 0.2, 0.2];
        let table = vec![[0.5, 0.1, 0.1, 0.2, 0.1]];
        let f = Fragment {
            weights: Some(w),
            expert_table: Some(table.clone()),
            setup: Some(shared.clone()),
        };
        let text = encode_fragment(&f);
        assert!(
            text.starts_with("s=1.") && text.contains("&e=") && text.contains("&w="),
            "{text}"
        );
        let d = decode_fragment(&text).unwrap();
        assert_eq!(d, f);
        let applied = d.apply_to(&base).unwrap();
        assert_eq!(applied.vehicle, shared.vehicle);
        assert_eq!(applied.weights.expert_table, table);
        assert_eq!(applied.weights.custom, Some(w));
        // A table alone replaces the table and clears the custom vector, on the base setup.
        let only_table = decode_fragment(&encode_expert_table(&table))
            .unwrap()
            .apply_to(&shared)
            .unwrap();
        assert_eq!(only_table.weights.expert_table, table);
        assert_eq!(only_table.weights.custom, None);
        assert_eq!(only_table.vehicle, shared.vehicle);
        // Nothing leaves the base as it is.
        assert_eq!(Fragment::default().apply_to(&shared).unwrap(), shared);
    }
}

// ------------------------------------------------------------------------------------------
// Whole setup: refusals

case! {
    fn wrong_types_in_a_setup_link_name_the_field() {
        let cases: Vec<(&str, Value, &str, &[&str])> = vec![
            (
                "/vehicle/wheels/2/mass_kg",
                json!("heavy"),
                "setup.vehicle.wheels[3].mass_kg",
                &["expected a number", "the text \"heavy\""],
            ),
            (
                "/vehicle/body_mass_kg",
                json!(true),
                "setup.vehicle.body_mass_kg",
                &["expected a number", "got true"],
            ),
            (
                "/vehicle/body_mass_kg",
                json!(null),
                "setup.vehicle.body_mass_kg",
                &["expected a number", "got null"],
            ),
            (
                "/vehicle/body_mass_kg",
                json!([1.0]),
                "setup.vehicle.body_mass_kg",
                &["expected a number", "a list"],
            ),
            (
                "/constraints/front_wheel_rule",
                json!(1),
                "setup.constraints.front_wheel_rule",
                &["expected true or false"],
            ),
            (
                "/conditions/road/harmonics",
                json!(200.5),
                "setup.conditions.road.harmonics",
                &["whole number"],
            ),
            (
                "/conditions/road/harmonics",
                json!(200.0),
                "setup.conditions.road.harmonics",
                &["whole number"],
            ),
            (
                "/conditions/seed",
                json!(-1),
                "setup.conditions.seed",
                &["whole number ≥ 0", "-1"],
            ),
            (
                "/conditions/seed",
                json!("1"),
                "setup.conditions.seed",
                &["whole number ≥ 0", "the text"],
            ),
            (
                "/pso/particles",
                json!({"n": 4}),
                "setup.pso.particles",
                &["whole number", "an object"],
            ),
            (
                "/vehicle",
                json!([24500.0, 216531.0, 75564.0, 2.6, []]),
                "setup.vehicle",
                &["expected an object", "a list"],
            ),
            (
                "/vehicle/wheels",
                json!({}),
                "setup.vehicle.wheels",
                &["expected a list", "an object"],
            ),
            (
                "/weights/custom",
                json!([0.2, 0.2, 0.2, 0.2]),
                "setup.weights.custom",
                &["a list of 5", "got a list of 4"],
            ),
            (
                "/weights/custom",
                json!([0.2, 0.2, 0.2, 0.2, 0.2, 0.2]),
                "setup.weights.custom",
                &["more items than this field takes"],
            ),
            (
                "/weights/expert_table/1/2",
                json!("x"),
                "setup.weights.expert_table[2][3]",
                &["expected a number"],
            ),
            (
                "/design/ks_bounds_n_per_m",
                json!(8e4),
                "setup.design.ks_bounds_n_per_m",
                &["a list of 2"],
            ),
            (
                "/design/mode",
                json!(1),
                "setup.design.mode",
                &["one of the names"],
            ),
            (
                "/design/mode",
                json!("Free"),
                "setup.design.mode",
                &["\"Free\" is not one of: symmetric, free, uniform"],
            ),
            (
                "/conditions/road/spectrum/road",
                json!("mud"),
                "setup.conditions.road.spectrum",
                &["\"mud\" is not one of: paved, gobi, rough, gravel"],
            ),
            (
                "/conditions/road/spectrum/kind",
                json!("fractal"),
                "setup.conditions.road.spectrum.kind",
                &["\"fractal\" is not one of: gjb, iso, power_law, rational"],
            ),
            (
                "/conditions/road/spectrum",
                json!("gjb"),
                "setup.conditions.road.spectrum",
                &["expected"],
            ),
            (
                "/study/sweep",
                json!("yes"),
                "setup.study.sweep",
                &["expected true or false"],
            ),
        ];
        for (pointer, bad, field, words) in cases {
            let mut v = default_value();
            *v.pointer_mut(pointer)
                .unwrap_or_else(|| panic!("{pointer}")) = bad;
            let e = refused(&link_from_value(&v));
            assert_eq!(e.field, field, "{pointer}: {e}");
            for w in words {
                assert!(e.message.contains(w), "{pointer}: message lacks {w:?}: {e}");
            }
        }
        // Not an object at all.
        assert_refused(
            &link_from_json("[1, 2]"),
            "setup",
            &["expected an object", "a list"],
        );
        assert_refused(
            &link_from_json("\"setup\""),
            "setup",
            &["expected an object"],
        );
    }
}

case! {
    fn unknown_and_missing_fields_in_a_setup_link_name_the_field() {
        let mut v = default_value();
        v["colour"] = json!("red");
        assert_refused(
            &link_from_value(&v),
            "setup.colour",
            &["not a known field", "vehicle"],
        );
        // PsoSettings takes unknown keys elsewhere; a link may not carry them.
        let mut v = default_value();
        v["pso"]["particle"] = json!(40);
        assert_refused(
            &link_from_value(&v),
            "setup.pso.particle",
            &["not a known field"],
        );
        let mut v = default_value();
        v["vehicle"]["wheels"][4]["tyre"] = json!(1);
        assert_refused(
            &link_from_value(&v),
            "setup.vehicle.wheels[5].tyre",
            &["not a known field", "mass_kg"],
        );
        let mut v = default_value();
        v["conditions"]["road"]["spectrum"]["sigma_m"] = json!(0.1);
        assert_refused(
            &link_from_value(&v),
            "setup.conditions.road.spectrum.sigma_m",
            &["not a known field", "road"],
        );
        let mut v = default_value();
        v["vehicle"]["wheels"][2]
            .as_object_mut()
            .unwrap()
            .remove("lz_m");
        assert_refused(
            &link_from_value(&v),
            "setup.vehicle.wheels[3].lz_m",
            &["missing"],
        );
        let mut v = default_value();
        v["vehicle"].as_object_mut().unwrap().remove("wheels");
        assert_refused(&link_from_value(&v), "setup.vehicle.wheels", &["missing"]);
        // Duplicate keys.
        let text = format!(
            "{{\"version\":1,{}",
            &serde_json::to_string(&default_value()).unwrap()[1..]
        );
        assert_refused(&link_from_json(&text), "setup.version", &["twice"]);
        // Fields with schema defaults may be left out: a link holding {} is the default setup.
        assert_eq!(decode_setup(&link_from_json("{}")), Setup::default());
    }
}

case! {
    fn out_of_range_values_in_a_valid_link_name_the_field() {
        let mut s = Setup::default();
        s.vehicle.wheels[2].mass_kg = -332.0;
        assert_refused(
            &encode_setup(&s),
            "setup.vehicle.wheels[3].mass_kg",
            &["from 10 to 2000 kg", "-332"],
        );
        let mut s = Setup::default();
        s.conditions.speed_kmh = 500.0;
        assert_refused(
            &encode_setup(&s),
            "setup.conditions.speed_kmh",
            &["from 1 to 150 km/h"],
        );
        let mut s = Setup::default();
        s.conditions.seed = u64::from(u32::MAX) + 1;
        assert_refused(
            &encode_setup(&s),
            "setup.conditions.seed",
            &["from 0 to 4294967295"],
        );
        let mut s = Setup::default();
        s.pso.particles = 1;
        assert_refused(
            &encode_setup(&s),
            "setup.pso.particles",
            &["from 2 to 1000"],
        );
        let mut s = Setup::default();
        s.weights.custom = Some([0.0; 5]);
        assert_refused(&encode_setup(&s), "setup.weights.custom", &["all zero"]);
        let mut s = Setup::default();
        s.weights.expert_table[1][3] = -0.1;
        assert_refused(
            &encode_setup(&s),
            "setup.weights.expert_table[2][4]",
            &["finite number ≥ 0"],
        );
        let s = Setup {
            version: trackride::setup::SETUP_VERSION + 1,
            ..Setup::default()
        };
        assert_refused(&encode_setup(&s), "setup.version", &["setup versions 1 to"]);
        // NaN is written as null by serde_json, and null is not a number.
        let mut s = Setup::default();
        s.vehicle.body_mass_kg = f64::NAN;
        assert_refused(
            &encode_setup(&s),
            "setup.vehicle.body_mass_kg",
            &["expected a number", "null"],
        );
        // Numbers too large for f64.
        let text = serde_json::to_string(&default_value())
            .unwrap()
            .replace("24500.0", "1e999");
        assert_refused(
            &link_from_json(&text),
            "s",
            &["not valid JSON", "too large"],
        );
    }
}

case! {
    fn unknown_share_versions_are_refused() {
        let link = encode_setup(&Setup::default());
        let payload = link.strip_prefix("s=1.").unwrap();
        for v in ["2", "10", "0", "01", "999999999"] {
            assert_refused(
                &format!("#s={v}.{payload}"),
                "s",
                &[
                    &format!("newer or other version of trackride (s={v}."),
                    "this build reads s=1",
                ],
            );
        }
        for bad in [
            format!("#s=x.{payload}"),
            format!("#s=.{payload}"),
            format!("#s={payload}"),
            "#s=".to_string(),
            "#s=1234567890.abc".to_string(),
        ] {
            assert_refused(&bad, "s", &["truncated or corrupted", "s=1. then the data"]);
        }
        assert_refused("#s=1", "s", &["no setup data"]);
        assert_refused("#s=1.", "s", &["no setup data"]);
    }
}

case! {
    fn oversize_fragment_is_refused_with_the_limit() {
        let big = format!("#w={}", "0".repeat(MAX_FRAGMENT_BYTES));
        assert_refused(&big, "fragment", &["too long", "16384 bytes (16 KiB)"]);
        let big = format!("#s=1.{}", "A".repeat(MAX_FRAGMENT_BYTES));
        assert_refused(&big, "fragment", &["too long", "16384"]);
        // Exactly at the limit is read (and here refused for what it holds, not for its size).
        let at_limit = format!(
            "#w=0.2,0.2,0.2,0.2,0.{}",
            "2".repeat(MAX_FRAGMENT_BYTES - 21)
        );
        assert_eq!(at_limit.len(), MAX_FRAGMENT_BYTES);
        assert_refused(&at_limit, "w[5]", &["too long"]);
    }
}

case! {
    fn deflate_bomb_is_refused_with_the_limit() {
        let bomb = format!("{{\"version\":1,\"x\":\"{}\"}}", " ".repeat(1 << 20));
        let link = link_from_json(&bomb);
        assert!(
            link.len() < MAX_FRAGMENT_BYTES,
            "the bomb fits in a link ({} bytes)",
            link.len()
        );
        assert_refused(
            &link,
            "s",
            &["inflates to more than 262144 bytes (256 KiB)"],
        );
    }
}

case! {
    fn inflated_size_cap_is_exact() {
        let json = serde_json::to_string(&changed_setup()).unwrap();
        let padded = |n: usize| format!("{json}{}", " ".repeat(n - json.len()));
        assert_eq!(
            bits(&decode_setup(&link_from_json(&padded(
                MAX_SETUP_JSON_BYTES
            )))),
            json
        );
        assert_refused(
            &link_from_json(&padded(MAX_SETUP_JSON_BYTES + 1)),
            "s",
            &["256 KiB"],
        );
    }
}

case! {
    fn truncated_setup_links_are_errors_or_identical() {
        let s = changed_setup();
        let link = encode_setup(&s);
        let head = "s=1.".len();
        let mut errors = 0;
        for cut in head..link.len() {
            match decode_fragment(&link[..cut]) {
                Err(e) => {
                    assert_safe(&e);
                    assert_eq!(e.field, "s", "cut at {cut}: {e}");
                    assert!(
                        e.message.contains("truncated or corrupted"),
                        "cut at {cut}: {e}"
                    );
                    errors += 1;
                }
                Ok(f) => assert_eq!(
                    f.setup.as_ref().map(bits),
                    Some(bits(&s)),
                    "cut at {cut} gave another setup"
                ),
            }
        }
        assert!(
            errors >= link.len() - head - 2,
            "only {errors} cuts were refused"
        );
    }
}

case! {
    fn tampered_setup_links_never_panic_or_give_an_invalid_setup() {
        // Raw DEFLATE has no checksum, so a changed byte may still decode to some setup; that
        // setup must then be a valid one, and nothing may panic.
        let s = changed_setup();
        let link = encode_setup(&s);
        let payload = link.strip_prefix("s=1.").unwrap();
        let check = |text: &str| match decode_fragment(text) {
            Err(e) => {
                assert_safe(&e);
                assert!(e.field == "s" || e.field.starts_with("setup"), "{e}");
                true
            }
            Ok(f) => {
                f.setup
                    .expect("a setup")
                    .validate()
                    .expect("a decoded setup is valid");
                false
            }
        };
        let mut refused = 0;
        let chars: Vec<char> = payload.chars().collect();
        for i in 0..chars.len() {
            for sub in ['A', 'z', '-', '_', '0', '=', '+', '/', '.', '%'] {
                if chars[i] == sub {
                    continue;
                }
                let mut c = chars.clone();
                c[i] = sub;
                let t: String = c.into_iter().collect();
                refused += usize::from(check(&format!("s=1.{t}")));
            }
        }
        let bytes = URL_SAFE_NO_PAD.decode(payload).unwrap();
        for i in 0..bytes.len() {
            for bit in [0x01u8, 0x10, 0x80] {
                let mut b = bytes.clone();
                b[i] ^= bit;
                refused += usize::from(check(&format!("s=1.{}", URL_SAFE_NO_PAD.encode(&b))));
            }
        }
        assert!(refused > 0);
    }
}

case! {
    fn corrupt_payloads_say_what_was_wrong() {
        let link = encode_setup(&Setup::default());
        let payload = link.strip_prefix("s=1.").unwrap();
        let b64 = |b: &[u8]| format!("#s=1.{}", URL_SAFE_NO_PAD.encode(b));
        let deflate = |b: &[u8]| b64(&miniz_oxide::deflate::compress_to_vec(b, 9));
        assert_refused(
            &format!("#s=1.{payload}=="),
            "s",
            &["not base64url", "padding"],
        );
        assert_refused(
            &format!("#s=1.+{payload}"),
            "s",
            &["not base64url", "character 1"],
        );
        assert_refused(
            &format!("#s=1.{}/", &payload[..8]),
            "s",
            &["not base64url", "character 9"],
        );
        assert_refused("#s=1.A", "s", &["not base64url", "length"]);
        assert_refused("#s=1.AB", "s", &["not base64url", "last character"]);
        assert_refused(
            &b64(&[0xff, 0xff, 0xff, 0xff]),
            "s",
            &["the link is truncated or corrupted (compressed data did not decode)"],
        );
        assert_refused(
            &b64(b"{\"version\":1}"),
            "s",
            &["compressed data did not decode"],
        );
        assert_refused(
            &deflate(&[0x7b, 0xff, 0xfe, 0x7d]),
            "s",
            &["not UTF-8 text"],
        );
        assert_refused(
            &deflate(b"version=1"),
            "s",
            &["not valid JSON", "unexpected character at byte 0"],
        );
        assert_refused(
            &deflate(b"{\"version\":1"),
            "s",
            &["not valid JSON", "ends too early"],
        );
        assert_refused(
            &deflate(b"{\"version\":1}}"),
            "s",
            &["not valid JSON", "unexpected text after the end"],
        );
        assert_refused(&deflate(b"{\"version\":01}"), "s", &["not valid JSON"]);
        assert_refused(&deflate(b"{\"version\":1,}"), "s", &["not valid JSON"]);
        assert_refused(&deflate(b"{'version':1}"), "s", &["not valid JSON"]);
        assert_refused(
            &deflate(b"{\"a\":\"\\ud800\"}"),
            "s",
            &["not valid JSON", "surrogate"],
        );
        assert_refused(
            &deflate(b"{\"a\":\"\x01\"}"),
            "s",
            &["not valid JSON", "control character"],
        );
        assert_refused(&deflate(b""), "s", &["not valid JSON", "ends too early"]);
    }
}

case! {
    fn deeply_nested_json_is_refused_without_overflow() {
        let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
        assert_refused(&link_from_json(&deep), "s", &["nesting is too deep"]);
        let deep = format!(
            "{{\"vehicle\":{}1{}}}",
            "{\"a\":".repeat(40_000),
            "}".repeat(40_000)
        );
        assert_refused(&link_from_json(&deep), "s", &["nesting is too deep"]);
        let project = format!(
            "{{\"format\":\"trackride-project\",\"schema\":1,\"setup\":{}{}}}",
            "[".repeat(100_000),
            "]".repeat(100_000)
        );
        assert_project_refused(&project, "project", &["nesting is too deep"]);
        // Many small values: memory stays bounded.
        let many = format!(
            "{{\"format\":\"trackride-project\",\"schema\":1,\"setup\":[{}0]}}",
            "0,".repeat(MAX_JSON_VALUES)
        );
        assert!(many.len() < MAX_PROJECT_BYTES);
        assert_project_refused(
            &many,
            "project",
            &["too many values", &MAX_JSON_VALUES.to_string()],
        );
    }
}

case! {
    fn script_payloads_in_every_string_position_are_refused_and_escaped() {
        /// Every path to a string leaf of `v`.
        fn string_leaves(v: &Value, path: String, out: &mut Vec<String>) {
            match v {
                Value::String(_) => out.push(path),
                Value::Array(a) => a
                    .iter()
                    .enumerate()
                    .for_each(|(i, x)| string_leaves(x, format!("{path}/{i}"), out)),
                Value::Object(o) => o
                    .iter()
                    .for_each(|(k, x)| string_leaves(x, format!("{path}/{k}"), out)),
                _ => {}
            }
        }
        /// Every path to an object of `v`.
        fn objects(v: &Value, path: String, out: &mut Vec<String>) {
            match v {
                Value::Array(a) => a
                    .iter()
                    .enumerate()
                    .for_each(|(i, x)| objects(x, format!("{path}/{i}"), out)),
                Value::Object(o) => {
                    out.push(path.clone());
                    o.iter()
                        .for_each(|(k, x)| objects(x, format!("{path}/{k}"), out));
                }
                _ => {}
            }
        }
        let mut bases = Vec::new();
        for spectrum in [
            Spectrum::Gjb {
                road: GjbRoad::Gobi,
            },
            Spectrum::Iso { class: IsoClass::C },
        ] {
            let mut s = Setup::default();
            s.conditions.road.spectrum = spectrum;
            bases.push(serde_json::to_value(s).unwrap());
        }
        let mut tried = 0;
        for payload in [SCRIPT, IMG] {
            for base in &bases {
                let mut strings = Vec::new();
                string_leaves(base, String::new(), &mut strings);
                let mut objs = Vec::new();
                objects(base, String::new(), &mut objs);
                // Strings (enum tags: kind, road, class, mode), numbers, and new keys everywhere.
                let mut variants = Vec::new();
                for p in &strings {
                    let mut v = base.clone();
                    *v.pointer_mut(p).unwrap() = json!(payload);
                    variants.push(v);
                }
                for p in [
                    "/vehicle/body_mass_kg",
                    "/conditions/seed",
                    "/weights/custom",
                    "/study/sweep",
                ] {
                    let mut v = base.clone();
                    *v.pointer_mut(p).unwrap() = json!(payload);
                    variants.push(v);
                }
                for p in &objs {
                    let mut v = base.clone();
                    v.pointer_mut(p)
                        .unwrap()
                        .as_object_mut()
                        .unwrap()
                        .insert(payload.to_string(), json!(1));
                    variants.push(v);
                }
                for v in variants {
                    let e = refused(&link_from_value(&v));
                    assert!(e.field.starts_with("setup"), "{e}");
                    tried += 1;
                }
            }
            // In the fragment itself, and in a project file.
            for f in [
                format!("#{payload}=1"),
                format!("#w={payload}"),
                format!("#w=0.2,0.2,0.2,0.2,{payload}"),
                format!("#e={payload}"),
                format!("#s={payload}"),
                format!("#s=1.{payload}"),
                format!("#s={payload}.AAAA"),
                format!("#{}", payload.replace('<', "%3C").replace('>', "%3E")),
            ] {
                refused(&f);
                tried += 1;
            }
            let mut p = project_value(true);
            p["format"] = json!(payload);
            assert_project_refused(&p.to_string(), "format", &["not a trackride project file"]);
            let mut p = project_value(true);
            p["report"]["singles"][0]["name"] = json!(payload);
            assert_project_refused(&p.to_string(), "report.singles[1].name", &["never has"]);
            let mut p = project_value(true);
            p["report"]["modes"]["baseline"][0]["label"] = json!(payload);
            assert_project_refused(
                &p.to_string(),
                "report.modes.baseline[1].label",
                &["never has"],
            );
            let mut p = project_value(false);
            p[payload] = json!(1);
            let escaped = format!(
                "\"{}\"",
                payload.replace('<', "\\u{3c}").replace('>', "\\u{3e}")
            );
            assert_project_refused(&p.to_string(), &escaped, &["not part of a project file"]);
        }
        assert!(tried > 60, "{tried}");
    }
}

// ------------------------------------------------------------------------------------------
// Project file

case! {
    fn project_round_trips_without_a_report() {
        let s = changed_setup();
        let text = encode_project(&s, None);
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["format"], "trackride-project");
        assert_eq!(v["schema"], 1);
        assert!(text.contains('\n'), "pretty JSON");
        let (back, report) = decode_project(&text).unwrap();
        assert_eq!(back, s);
        assert_eq!(bits(&back), bits(&s));
        assert!(report.is_none());
        // report may also be left out; a byte-order mark is fine.
        let without = text.replace(",\n  \"report\": null", "");
        assert!(!without.contains("report"));
        let (back, report) = decode_project(&format!("\u{feff}{without}")).unwrap();
        assert_eq!((bits(&back), report), (bits(&s), None));
    }
}

case! {
    fn project_round_trips_with_a_report() {
        let report = tiny_report();
        assert!(report.complete && report.table3.is_some() && report.sweep.is_some());
        let setup = tiny_setup();
        let text = encode_project(&setup, Some(report));
        let (back, back_report) = decode_project(&text).unwrap();
        assert_eq!(back, setup);
        let back_report = back_report.expect("the report");
        assert_eq!(&back_report, report);
        assert_eq!(
            serde_json::to_string(&back_report).unwrap(),
            serde_json::to_string(report).unwrap()
        );
    }
}

case! {
    fn bad_project_files_are_refused_with_clear_messages() {
        let edit = |report: bool, f: &dyn Fn(&mut Value)| {
            let mut v = project_value(report);
            f(&mut v);
            v.to_string()
        };
        assert_project_refused(
            &edit(false, &|v| v["format"] = json!("trackride-link")),
            "format",
            &[
                "must be \"trackride-project\"",
                "\"trackride-link\"",
                "not a trackride project file",
            ],
        );
        assert_project_refused(
            &edit(false, &|v| v["format"] = json!(1)),
            "format",
            &["got 1"],
        );
        assert_project_refused(
            &edit(false, &|v| {
                v.as_object_mut().unwrap().remove("format");
            }),
            "format",
            &["missing"],
        );
        assert_project_refused(
            &edit(false, &|v| v["schema"] = json!(2)),
            "schema",
            &["newer version", "schema 2", "reads schema 1"],
        );
        assert_project_refused(
            &edit(false, &|v| v["schema"] = json!("1")),
            "schema",
            &["whole number 1"],
        );
        assert_project_refused(
            &edit(false, &|v| v["schema"] = json!(0)),
            "schema",
            &["whole number 1", "got 0"],
        );
        assert_project_refused(
            &edit(false, &|v| v["schema"] = json!(1.0)),
            "schema",
            &["whole number 1"],
        );
        assert_project_refused(
            &edit(false, &|v| {
                v.as_object_mut().unwrap().remove("schema");
            }),
            "schema",
            &["missing"],
        );
        assert_project_refused(
            &edit(false, &|v| {
                v.as_object_mut().unwrap().remove("setup");
            }),
            "setup",
            &["missing"],
        );
        assert_project_refused(
            &edit(false, &|v| v["notes"] = json!("hi")),
            "notes",
            &["not part of a project file"],
        );
        assert_project_refused(
            &edit(false, &|v| {
                v["setup"]["vehicle"]["wheels"][0]["mass_kg"] = json!(-1.0)
            }),
            "setup.vehicle.wheels[1].mass_kg",
            &["from 10 to 2000 kg"],
        );
        assert_project_refused(
            &edit(false, &|v| {
                v["setup"]["vehicle"]["wheels"][0]["mass_kg"] = json!("1")
            }),
            "setup.vehicle.wheels[1].mass_kg",
            &["expected a number"],
        );
        assert_project_refused(
            &edit(false, &|v| v["setup"]["pso"]["swarm"] = json!(1)),
            "setup.pso.swarm",
            &["not a known field"],
        );
        // Reports of the wrong shape.
        assert_project_refused(
            &edit(false, &|v| v["report"] = json!(5)),
            "report",
            &["expected an object", "the number 5"],
        );
        assert_project_refused(
            &edit(false, &|v| v["report"] = json!({"complete": "yes"})),
            "report.complete",
            &["expected true or false"],
        );
        assert_project_refused(
            &edit(false, &|v| v["report"] = json!({"complete": true})),
            "report.setup",
            &["missing"],
        );
        assert_project_refused(
            &edit(true, &|v| {
                v["report"]["table3"]["initial"] = json!([1, 2, 3])
            }),
            "report.table3.initial",
            &["a list of 5", "got a list of 3"],
        );
        assert_project_refused(
            &edit(true, &|v| v["report"]["baseline"]["pi"][2] = json!("x")),
            "report.baseline.pi[3]",
            &["expected a number"],
        );
        assert_project_refused(
            &edit(true, &|v| v["report"]["sweep"][0]["road"] = json!("moon")),
            "report.sweep[1].road",
            &["\"moon\" is not one of"],
        );
        assert_project_refused(
            &edit(true, &|v| v["report"]["singles"][0]["name"] = json!("PI9")),
            "report.singles[1].name",
            &["\"PI9\" is not one of: PI1, PI2, PI3, PI4, PI5, equal, expert"],
        );
        assert_project_refused(
            &edit(true, &|v| v["report"]["extra"] = json!(1)),
            "report.extra",
            &["not a known field"],
        );
        assert_project_refused(
            &edit(true, &|v| {
                v["report"]["setup"]["conditions"]["speed_kmh"] = json!(0.5)
            }),
            "report.setup.conditions.speed_kmh",
            &["from 1 to 150"],
        );
        // Not a project file at all.
        assert_project_refused("[]", "project", &["must be a JSON object"]);
        // The position is where the text stops being a JSON word ("tr" could start "true").
        assert_project_refused(
            "trackride",
            "project",
            &["not valid JSON", "unexpected word", "line 1, column 3"],
        );
        assert_project_refused(
            "{\n  \"format\": \"trackride-project\",\n  \"schema\": 1,,\n}",
            "project",
            &["not valid JSON", "line 3, column 15"],
        );
        assert_project_refused("", "project", &["not valid JSON", "truncated"]);
    }
}

case! {
    fn truncated_project_files_are_refused() {
        let text = encode_project(&tiny_setup(), Some(tiny_report()));
        let n = text.len();
        for cut in [1, 10, 100, n / 3, n / 2, n - 100, n - 2, n - 1] {
            let mut cut = cut;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            assert_project_refused(&text[..cut], "project", &["not valid JSON", "truncated"]);
        }
    }
}

case! {
    fn oversize_project_file_is_refused() {
        let text = encode_project(&Setup::default(), None);
        let big = format!("{text}{}", " ".repeat(MAX_PROJECT_BYTES + 1 - text.len()));
        assert_project_refused(&big, "project", &["too large", "33554432 bytes (32 MiB)"]);
        // At the limit it is read.
        assert!(decode_project(&big[..MAX_PROJECT_BYTES]).is_ok());
    }
}

case! {
    fn non_finite_report_numbers_read_back_as_nan() {
        // JSON has no NaN or infinity: serde_json writes them as null, and the project reader
        // takes null where a report float goes as NaN (an Option<f64> null stays None).
        let mut r = tiny_report().clone();
        r.table3.as_mut().unwrap().equal_reduction[4] = f64::NAN;
        r.baseline.pi[0] = f64::INFINITY;
        r.sweep.as_mut().unwrap()[1].violation[2] = f64::NEG_INFINITY;
        r.baseline.u_expert = None;
        let text = encode_project(&tiny_setup(), Some(&r));
        assert!(text.contains("null"));
        let (_, back) = decode_project(&text).unwrap();
        let back = back.unwrap();
        assert!(back.table3.as_ref().unwrap().equal_reduction[4].is_nan());
        assert!(back.baseline.pi[0].is_nan());
        assert!(back.sweep.as_ref().unwrap()[1].violation[2].is_nan());
        assert_eq!(back.baseline.u_expert, None);
        // Everything else keeps its bits.
        assert_eq!(
            serde_json::to_string(&back).unwrap(),
            serde_json::to_string(&r).unwrap()
        );
        // In a setup, null is still not a number.
        let mut p = project_value(true);
        p["report"]["setup"]["vehicle"]["body_mass_kg"] = json!(null);
        assert_project_refused(
            &p.to_string(),
            "report.setup.vehicle.body_mass_kg",
            &["must be a number from 500 to 200000 kg", "NaN"],
        );
        p["setup"]["vehicle"]["body_mass_kg"] = json!(null);
        assert_project_refused(
            &p.to_string(),
            "setup.vehicle.body_mass_kg",
            &["expected a number", "got null"],
        );
    }
}

case! {
    fn a_million_random_floats_keep_their_bits_through_json() {
        // The links and project files rely on serde_json's float_roundtrip parser: every
        // finite f64 (subnormals, 17-digit values, both zeros) written in shortest form reads
        // back with the same bits.
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut checked = 0;
        while checked < 1_000_000 {
            let chunk: Vec<f64> = (0..10_000)
                .map(|_| f64::from_bits(next()))
                .filter(|x| x.is_finite())
                .collect();
            let text = serde_json::to_string(&chunk).unwrap();
            let back: Vec<f64> = serde_json::from_str(&text).unwrap();
            assert_eq!(back.len(), chunk.len());
            for (a, b) in chunk.iter().zip(&back) {
                assert_eq!(a.to_bits(), b.to_bits(), "{a:e} came back as {b:e}");
            }
            checked += chunk.len();
        }
        // And through the strict reader, inside a setup.
        let mut r = Rng(11);
        for _ in 0..200 {
            let mut s = Setup::default();
            s.vehicle.body_mass_kg = r.between(1e3, 1e5);
            // A radius of gyration of 1 to 3 m, inside the validated range for any such mass.
            s.vehicle.pitch_inertia_kg_m2 = s.vehicle.body_mass_kg * r.between(1.0, 9.0);
            s.vehicle.roll_inertia_kg_m2 = s.vehicle.body_mass_kg * r.between(1.0, 9.0);
            s.conditions.road.n_lo_cycles_per_m = r.between(0.01, 0.02);
            s.weights.custom = Some(std::array::from_fn(|_| r.unit() + 1e-3));
            let back = trackride::share::decode_setup_json(&bits(&s)).unwrap();
            assert_eq!(bits(&back), bits(&s));
        }
    }
}

case! {
    fn a_struct_written_as_a_list_is_refused() {
        // serde would read a struct's fields by position from a list; the reader does not.
        let mut v = default_value();
        v["constraints"] = json!([true, 0.1]);
        assert_refused(
            &link_from_value(&v),
            "setup.constraints",
            &["expected an object", "got a list"],
        );
        let mut v = default_value();
        v["vehicle"]["wheels"][0] = json!([2.3, 1.25, 332.0, 6.1e6, 150.0]);
        assert_refused(
            &link_from_value(&v),
            "setup.vehicle.wheels[1]",
            &["expected an object", "got a list"],
        );
        let mut p = project_value(true);
        p["report"]["table3"] = json!([[1, 2, 3, 4, 5]]);
        assert_project_refused(&p.to_string(), "report.table3", &["expected an object"]);
    }
}

// ------------------------------------------------------------------------------------------
// CSV

/// Cells of a CSV, checking the line ends and that every row has as many cells as the header.
fn cells(csv: &str) -> Vec<Vec<String>> {
    assert!(csv.ends_with("\r\n") && csv.is_ascii(), "{csv}");
    let rows: Vec<Vec<String>> = csv
        .trim_end_matches("\r\n")
        .split("\r\n")
        .map(|r| r.split(',').map(str::to_string).collect())
        .collect();
    assert!(rows.iter().all(|r| r.len() == rows[0].len()), "{csv}");
    rows
}

fn num(s: &str) -> u64 {
    s.parse::<f64>()
        .unwrap_or_else(|_| panic!("not a number: {s}"))
        .to_bits()
}

case! {
    fn table3_csv_has_the_reports_exact_numbers() {
        let report = tiny_report();
        let t = report.table3.as_ref().unwrap();
        let rows = cells(&table3_csv(report).unwrap());
        assert_eq!(
            rows[0].join(","),
            "index,unit,initial,equal,equal_difference,equal_reduction_percent,expert,expert_difference,expert_reduction_percent"
        );
        assert_eq!(rows.len(), 6);
        let units = ["m/s^2", "m", "m/s", "rad/s^2", "-"];
        for j in 0..5 {
            let r = &rows[j + 1];
            assert_eq!(r[0], format!("PI{}", j + 1));
            assert_eq!(r[1], units[j]);
            let want = [
                t.initial[j],
                t.equal[j],
                t.equal_difference[j],
                t.equal_reduction[j] * 100.0,
                t.expert[j],
                t.expert_difference[j],
                t.expert_reduction[j] * 100.0,
            ];
            let got: Vec<u64> = r[2..].iter().map(|c| num(c)).collect();
            assert_eq!(got, want.map(f64::to_bits).to_vec(), "row PI{}", j + 1);
        }
    }
}

case! {
    fn sweep_csv_has_a_row_per_road_speed_and_allocation() {
        let report = tiny_report();
        let sweep = report.sweep.as_ref().unwrap();
        let rows = cells(&sweep_csv(report).unwrap());
        assert_eq!(
            rows[0].join(","),
            "road,speed_kmh,allocation,PI1,PI2,PI3,PI4,PI5,violation"
        );
        assert_eq!(rows.len(), 1 + 3 * sweep.len());
        assert_eq!(sweep.len(), 4, "four GJB roads at one speed");
        for (k, p) in sweep.iter().enumerate() {
            for (a, (name, pi)) in [
                ("baseline", p.baseline),
                ("equal", p.equal),
                ("expert", p.expert),
            ]
            .into_iter()
            .enumerate()
            {
                let r = &rows[1 + 3 * k + a];
                assert_eq!((r[0].as_str(), r[2].as_str()), (p.road.name(), name));
                assert_eq!(num(&r[1]), p.speed_kmh.to_bits());
                let got: Vec<u64> = r[3..8].iter().map(|c| num(c)).collect();
                assert_eq!(got, pi.map(f64::to_bits).to_vec());
                assert_eq!(num(&r[8]), p.violation[a].to_bits());
            }
        }
    }
}

case! {
    fn csv_is_none_without_table3_or_sweep() {
        let mut r = tiny_report().clone();
        r.table3 = None;
        r.sweep = None;
        assert_eq!(table3_csv(&r), None);
        assert_eq!(sweep_csv(&r), None);
        r.sweep = Some(Vec::new());
        assert_eq!(
            sweep_csv(&r).unwrap(),
            "road,speed_kmh,allocation,PI1,PI2,PI3,PI4,PI5,violation\r\n"
        );
    }
}

case! {
    fn setup_json_is_read_strictly_with_validation_field_names() {
        use trackride::share::decode_setup_json;
        let ok = serde_json::to_string(&trackride::setup::Setup::default()).unwrap();
        assert_eq!(
            decode_setup_json(&ok).unwrap(),
            trackride::setup::Setup::default()
        );
        let six = ok.replace("\"custom\":null", "\"custom\":[0.2,0.2,0.2,0.2,0.2,0.2]");
        assert_ne!(six, ok);
        assert_eq!(decode_setup_json(&six).unwrap_err().field, "weights.custom");
        let bad_mass = ok.replacen("\"body_mass_kg\":24500.0", "\"body_mass_kg\":-1.0", 1);
        assert_ne!(bad_mass, ok);
        assert_eq!(
            decode_setup_json(&bad_mass).unwrap_err().field,
            "vehicle.body_mass_kg"
        );
    }
}

case! {
    /// A setup with the most starts a study takes (`search.starts`, 16 allocations of
    /// full-precision values, as "Search again, longer" hands over) still fits a link,
    /// and comes back bit for bit.
    fn the_most_starts_fit_a_link_and_round_trip() {
        let mut s = Setup::default();
        s.design.mode = Mode::Free;
        let [klo, khi] = s.design.ks_bounds_n_per_m;
        let [clo, chi] = s.design.cs_bounds_ns_per_m;
        let n = s.vehicle.wheel_count();
        let frac = |k: usize, i: usize| ((k * 31 + i * 17) % 97) as f64 / 97.0 + 1.0 / 3.0e3;
        s.search.starts = (0..trackride::pso::MAX_STARTS)
            .map(|k| trackride::vehicle::Allocation {
                ks_n_per_m: (0..n).map(|i| klo + (khi - klo) * frac(k, i)).collect(),
                cs_ns_per_m: (0..n).map(|i| clo + (chi - clo) * frac(i, k)).collect(),
            })
            .collect();
        s.validate().expect("valid starts");
        let link = format!("#{}", encode_setup(&s));
        assert!(link.len() <= MAX_FRAGMENT_BYTES, "{} bytes", link.len());
        let back = decode_setup(&link);
        assert_eq!(bits(&back), bits(&s));
    }
}
