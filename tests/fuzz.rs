#![cfg(not(target_arch = "wasm32"))]
//! A byte-level fuzzer on everything that reads untrusted input (issue 6, item 3). Nightly
//! `cargo fuzz` is not available here, so proptest drives it, with bounded case counts (the
//! whole file runs in a few seconds; `PROPTEST_CASES=100000 cargo test --release --test fuzz`
//! runs longer).
//!
//! Inputs: random bytes, JSON-ish token soup, and valid setups, links and project files with
//! random edits (bit flips, deletions, duplications, inserted tokens, numbers swapped for
//! extreme ones, tampered DEFLATE streams). Targets: `serde_json` into `Setup` then
//! `Setup::validate`, `StudyDriver::new`, the `share` decoders (`decode_fragment`,
//! `decode_project`, `decode_setup_json`), and the job outputs' wire form (`decode_output`,
//! from real outputs with entries replaced, cut short or lengthened: in one run about a
//! quarter of them still decode). Every target must return, never panic; and
//! whatever it accepts must evaluate to finite numbers (or be refused with a typed error by
//! the evaluator, which also checks the allocation).
//!
//! Crashes proptest finds are kept in `proptest-regressions/fuzz.txt` and re-run first.

use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;
mod common;
use common::{tiny_report, tiny_setup};
use trackride::setup::Setup;
use trackride::share::{
    decode_fragment, decode_project, decode_setup_json, encode_fragment, encode_project,
    encode_setup, Fragment,
};
use trackride::study::StudyDriver;
use trackride::InputError;

fn config(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "proptest-regressions/fuzz.txt",
        ))),
        max_shrink_iters: 2048,
        rng_seed: common::proptest_seed(),
        ..ProptestConfig::default()
    }
}

/// Runs `f`, turning a panic into a test failure that names the target and the input.
fn no_panic<T>(target: &str, input: &str, f: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(e) => {
            let what = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            let cut: String = input.chars().take(300).collect();
            panic!("{target} panicked ({what}) on {cut:?}");
        }
    }
}

/// An accepted setup must be usable: the evaluator rates its baseline with finite numbers
/// (or refuses the allocation with a typed error), and a study starts or is refused.
fn usable(setup: &Setup, input: &str) {
    no_panic("Evaluator", input, || {
        let ev = trackride::response::Evaluator::new(
            &setup.vehicle,
            &setup.conditions,
            &setup.constraints,
        )
        .expect("a validated setup must give an evaluator");
        match ev.evaluate(&setup.design.baseline(&setup.vehicle)) {
            Ok(ix) => {
                assert!(
                    ix.pi.iter().chain(&ix.max_disp).all(|x| x.is_finite()),
                    "{ix:?}"
                );
                assert!(
                    ix.violation.is_finite() && ix.cg_acc_rms.is_finite(),
                    "{ix:?}"
                );
            }
            Err(e) => assert_eq!(e.field, "allocation", "{e}"),
        }
    });
    no_panic("StudyDriver::new", input, || {
        match StudyDriver::new(setup) {
            Ok(d) => assert!(!d.is_finished()),
            Err(e) => assert!(!e.field.is_empty() && !e.message.is_empty()),
        }
    });
}

fn typed(e: &InputError) {
    assert!(!e.field.is_empty(), "an error without a field: {e:?}");
    assert!(!e.message.is_empty(), "an error without a message: {e:?}");
}

/// Every target on one input.
fn every_target(text: &str) {
    let parsed = no_panic("serde_json → Setup", text, || {
        serde_json::from_str::<Setup>(text)
    });
    if let Ok(setup) = parsed {
        match no_panic("Setup::validate", text, || setup.validate()) {
            Ok(()) => usable(&setup, text),
            Err(e) => {
                typed(&e);
                let refused = no_panic("StudyDriver::new", text, || StudyDriver::new(&setup).err());
                assert_eq!(refused, Some(e));
            }
        }
    }
    match no_panic("decode_setup_json", text, || decode_setup_json(text)) {
        Ok(setup) => usable(&setup, text),
        Err(e) => typed(&e),
    }
    match no_panic("decode_fragment", text, || decode_fragment(text)) {
        Ok(f) => {
            if let Some(s) = &f.setup {
                usable(s, text);
            }
            if let Ok(s) = no_panic("Fragment::apply_to", text, || f.apply_to(&Setup::default())) {
                usable(&s, text);
            }
        }
        Err(e) => typed(&e),
    }
    match no_panic("decode_project", text, || decode_project(text)) {
        Ok((s, _)) => usable(&s, text),
        Err(e) => typed(&e),
    }
}

// ---------------------------------------------------------------------------------------------
// Seeds: valid inputs to mutate
// ---------------------------------------------------------------------------------------------

fn setup_json() -> &'static str {
    static JSON: OnceLock<String> = OnceLock::new();
    JSON.get_or_init(|| serde_json::to_string(&Setup::default()).unwrap())
}

fn project_text() -> &'static str {
    static TEXT: OnceLock<String> = OnceLock::new();
    TEXT.get_or_init(|| encode_project(&tiny_setup(), Some(tiny_report())))
}

fn link() -> &'static str {
    static LINK: OnceLock<String> = OnceLock::new();
    LINK.get_or_init(|| {
        let f = Fragment {
            weights: Some([0.3, 0.1, 0.2, 0.3, 0.1]),
            expert_table: Some(vec![[0.2; 5], [0.1, 0.2, 0.3, 0.2, 0.2]]),
            setup: Some(Setup::default()),
        };
        format!("#{}", encode_fragment(&f))
    })
}

/// Tokens that stress JSON readers and the setup's fields.
const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ":",
    ",",
    "\"",
    "\\",
    "\\u0000",
    "\\ud800",
    "null",
    "true",
    "false",
    "0",
    "-0",
    "1",
    "-1",
    "2.0",
    "1e308",
    "1e309",
    "-1e309",
    "5e-324",
    "1e-400",
    "NaN",
    "Infinity",
    "18446744073709551616",
    "4294967296",
    "9007199254740993",
    "0.1",
    "1E+2",
    "00",
    "01",
    ".5",
    "\"version\"",
    "\"vehicle\"",
    "\"wheels\"",
    "\"lz_m\"",
    "\"ly_m\"",
    "\"mass_kg\"",
    "\"conditions\"",
    "\"road\"",
    "\"spectrum\"",
    "\"kind\"",
    "\"rational\"",
    "\"power_law\"",
    "\"gjb\"",
    "\"iso\"",
    "\"harmonics\"",
    "\"speed_kmh\"",
    "\"seed\"",
    "\"time_step_s\"",
    "\"min_window_s\"",
    "\"pso\"",
    "\"particles\"",
    "\"weights\"",
    "\"custom\"",
    "\"expert_table\"",
    "\"design\"",
    "\"mode\"",
    "\"study\"",
    "\"sweep_speeds_kmh\"",
    "\"format\"",
    "\"trackride-project\"",
    "\"schema\"",
    "\"setup\"",
    "\"report\"",
    "#",
    "s=1.",
    "w=",
    "e=",
    "&",
    "=",
    ";",
    "%2C",
    "%",
    "%zz",
    "é",
    "\u{feff}",
    "<script>",
    " ",
    "\n",
];

/// A random edit of a text: at a random place, flip a byte, delete or duplicate a range,
/// insert a token, or swap a number for an extreme one.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Delete(usize, usize),
    Duplicate(usize, usize),
    Insert(usize, usize),
    Number(usize, usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            (any::<usize>(), 1..=255u8).prop_map(|(at, x)| Edit::Flip(at, x)),
            (any::<usize>(), 1..64usize).prop_map(|(at, n)| Edit::Delete(at, n)),
            (any::<usize>(), 1..64usize).prop_map(|(at, n)| Edit::Duplicate(at, n)),
            (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, t)| Edit::Insert(at, t)),
            (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, t)| Edit::Number(at, t)),
        ],
        1..6,
    )
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut b = text.as_bytes().to_vec();
    for e in edits {
        let len = b.len().max(1);
        match *e {
            Edit::Flip(at, x) => {
                if !b.is_empty() {
                    b[at % len] ^= x;
                }
            }
            Edit::Delete(at, n) => {
                let at = at % len;
                let end = (at + n).min(b.len());
                b.drain(at.min(b.len())..end);
            }
            Edit::Duplicate(at, n) => {
                let at = at % len;
                let end = (at + n).min(b.len());
                let piece = b[at.min(b.len())..end].to_vec();
                b.splice(at.min(b.len())..at.min(b.len()), piece);
            }
            Edit::Insert(at, t) => {
                let at = (at % len).min(b.len());
                b.splice(at..at, TOKENS[t].bytes());
            }
            Edit::Number(at, t) => {
                // Replace the next run of number characters after `at` by a token.
                let start = (at % len..b.len()).find(|&i| b[i].is_ascii_digit());
                if let Some(s) = start {
                    let end = (s..b.len())
                        .find(|&i| !matches!(b[i], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+'))
                        .unwrap_or(b.len());
                    b.splice(s..end, TOKENS[t].bytes());
                }
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

// ---------------------------------------------------------------------------------------------
// The fuzzers
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(config(1500))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        every_target(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn json_ish_token_soup_never_panics(tokens in prop::collection::vec(0..TOKENS.len(), 0..64)) {
        let text: String = tokens.iter().map(|&t| TOKENS[t]).collect();
        every_target(&text);
    }

    #[test]
    fn edited_setup_json_never_panics_and_what_passes_evaluates(e in edits()) {
        let text = apply(setup_json(), &e);
        every_target(&text);
    }

    #[test]
    fn edited_links_never_panic_and_what_passes_evaluates(e in edits()) {
        let text = apply(link(), &e);
        every_target(&text);
    }
}

/// JSON pointers to every number, and to every array, in a document.
fn leaves(v: &serde_json::Value, at: String, numbers: &mut Vec<String>, arrays: &mut Vec<String>) {
    match v {
        serde_json::Value::Number(_) => numbers.push(at),
        serde_json::Value::Array(a) => {
            a.iter()
                .enumerate()
                .for_each(|(i, x)| leaves(x, format!("{at}/{i}"), numbers, arrays));
            arrays.push(at);
        }
        serde_json::Value::Object(o) => o
            .iter()
            .for_each(|(k, x)| leaves(x, format!("{at}/{k}"), numbers, arrays)),
        _ => {}
    }
}

/// Factors and values a number is swapped for: near the valid edges and far beyond them.
const SCALES: &[f64] = &[0.0, -1.0, 0.5, 0.9, 0.999, 1.001, 1.1, 2.0, 10.0, 1e3, 1e-3];
const VALUES: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    1e-300,
    1e300,
    f64::MAX,
    f64::MIN_POSITIVE,
    4096.0,
    4097.0,
];

proptest! {
    #![proptest_config(config(1500))]

    /// Edits at the level of values, so most edited setups still parse: each of a few
    /// numbers is scaled or replaced, or an array loses or repeats an element. Many of these
    /// pass validation, and those must evaluate.
    #[test]
    fn setups_with_edited_values_are_refused_or_evaluate(
        picks in prop::collection::vec((any::<usize>(), 0..SCALES.len() + VALUES.len() + 2), 1..4),
    ) {
        let mut v: serde_json::Value = serde_json::from_str(setup_json()).unwrap();
        for (at, how) in picks {
            let (mut numbers, mut arrays) = (Vec::new(), Vec::new());
            leaves(&v, String::new(), &mut numbers, &mut arrays);
            if how < SCALES.len() + VALUES.len() {
                let p = &numbers[at % numbers.len()];
                let old = v.pointer(p).and_then(|x| x.as_f64()).unwrap_or(0.0);
                let new = if how < SCALES.len() { old * SCALES[how] } else { VALUES[how - SCALES.len()] };
                let is_int = v.pointer(p).is_some_and(|x| x.is_u64() || x.is_i64());
                *v.pointer_mut(p).unwrap() = if is_int && new.fract() == 0.0 && new.abs() < 1.8e19 {
                    if new >= 0.0 { serde_json::json!(new as u64) } else { serde_json::json!(new as i64) }
                } else {
                    serde_json::json!(new)
                };
            } else if let Some(serde_json::Value::Array(a)) = v.pointer_mut(&arrays[at % arrays.len()]) {
                if how == SCALES.len() + VALUES.len() {
                    if !a.is_empty() {
                        let i = at % a.len();
                        a.remove(i);
                    }
                } else if let Some(x) = a.get(at % a.len().max(1)).cloned() {
                    a.push(x);
                }
            }
        }
        let text = serde_json::to_string(&v).unwrap();
        every_target(&text);
        let link = format!("#s=1.{}", URL_SAFE_NO_PAD.encode(miniz_oxide::deflate::compress_to_vec(text.as_bytes(), 6)));
        every_target(&link);
    }
}

proptest! {
    #![proptest_config(config(300))]

    /// The DEFLATE stream inside `s=` carries no checksum: flipped bits either fail to
    /// inflate or inflate to some other bytes, which the strict reader then judges.
    #[test]
    fn tampered_deflate_payloads_never_panic(flips in prop::collection::vec((any::<usize>(), 1..=255u8), 1..8)) {
        let json = serde_json::to_vec(&Setup::default()).unwrap();
        let mut deflated = miniz_oxide::deflate::compress_to_vec(&json, 9);
        for (at, x) in flips {
            let n = deflated.len();
            deflated[at % n] ^= x;
        }
        let text = format!("#s=1.{}", URL_SAFE_NO_PAD.encode(&deflated));
        every_target(&text);
    }

    /// Also edits of a whole project file with its report (a larger document).
    #[test]
    fn edited_project_files_never_panic_and_what_passes_evaluates(e in edits()) {
        let text = apply(project_text(), &e);
        match no_panic("decode_project", &text, || decode_project(&text)) {
            Ok((s, _)) => usable(&s, &text),
            Err(e) => typed(&e),
        }
    }
}

/// The seeds themselves decode (otherwise the edits above would only ever test refusals).
#[test]
fn the_seeds_are_valid() {
    every_target(setup_json());
    let f = decode_fragment(link()).unwrap();
    assert_eq!(f.setup.as_ref(), Some(&Setup::default()));
    let (setup, report) = decode_project(project_text()).unwrap();
    assert_eq!(setup, tiny_setup());
    assert!(report.is_some());
    assert_eq!(decode_setup_json(setup_json()).unwrap(), Setup::default());
    assert!(encode_setup(&Setup::default()).starts_with("s=1."));
}

/// A deflate bomb: a few kilobytes in the link that inflate to megabytes. Inflation stops at
/// the cap, so it is refused without holding the whole thing.
#[test]
fn a_deflate_bomb_in_a_link_is_refused() {
    let bomb = vec![b' '; 8 * 1024 * 1024];
    let deflated = miniz_oxide::deflate::compress_to_vec(&bomb, 9);
    let text = format!("#s=1.{}", URL_SAFE_NO_PAD.encode(&deflated));
    assert!(
        text.len() <= trackride::share::MAX_FRAGMENT_BYTES,
        "{} bytes",
        text.len()
    );
    let e = decode_fragment(&text).unwrap_err();
    typed(&e);
    assert!(
        e.message
            .contains(&trackride::share::MAX_SETUP_JSON_BYTES.to_string()),
        "{e}"
    );
}

/// Deep nesting must not overflow the stack of any reader.
#[test]
fn deep_nesting_is_refused_without_overflowing_the_stack() {
    for depth in [100, 10_000, 200_000] {
        for (open, close) in [("[", "]"), ("{\"a\":", "}")] {
            let text = format!("{}{}{}", open.repeat(depth), "0", close.repeat(depth));
            every_target(&text);
            let project =
                format!("{{\"format\":\"trackride-project\",\"schema\":1,\"setup\":{text}}}");
            assert!(decode_project(&project).is_err());
        }
    }
}

/// Numbers a wire-form edit writes: the header's boundaries and what no count may be.
const WIRE_VALUES: [f64; 12] = [
    0.0,
    1.0,
    2.0,
    -1.0,
    0.5,
    12.0,
    1e9,
    1e300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -0.0,
];

/// A real particle job's and a duty job's outputs in their wire form, from a tiny study.
fn wire_forms() -> &'static [Vec<f64>] {
    static WIRE: OnceLock<Vec<Vec<f64>>> = OnceLock::new();
    WIRE.get_or_init(|| {
        use trackride::study::{encode_output, JobOutput, JobRunner};
        let mut forms = Vec::new();
        for duty in [false, true] {
            let mut setup = tiny_setup();
            if duty {
                setup.duty = Some(trackride::duty::DutyCycle::default());
            }
            let mut driver = StudyDriver::new(&setup).unwrap();
            let job = driver.next_jobs(3).remove(0);
            let out = JobRunner::new().run(&setup, &job).unwrap();
            assert!(matches!(
                out,
                JobOutput::Indexes { .. } | JobOutput::DutyIndexes { .. }
            ));
            forms.push(encode_output(&out).unwrap());
        }
        forms
    })
}

proptest! {
    #![proptest_config(config(3000))]

    /// The page hands the driver's worker whatever array arrives as a job's output: edited,
    /// cut short or lengthened, it is decoded or refused with a typed error, never a panic,
    /// and what decodes has the shape its header states.
    #[test]
    fn edited_wire_forms_are_refused_or_read_back_whole(
        which in 0..2usize,
        edits in prop::collection::vec((any::<usize>(), 0..WIRE_VALUES.len()), 0..4),
        cut in any::<usize>(),
        grow in prop_oneof![Just(0usize), 1..30usize],
    ) {
        use trackride::study::{decode_output, JobOutput};
        let mut w = wire_forms()[which].clone();
        for (at, v) in edits {
            let at = at % w.len();
            w[at] = WIRE_VALUES[v];
        }
        if cut % 3 == 0 {
            w.truncate(cut % (w.len() + 1));
        }
        w.extend(std::iter::repeat_n(1.0, grow));
        let text = format!("{:?}", &w[..w.len().min(8)]);
        match no_panic("decode_output", &text, || decode_output(&w)) {
            Ok(JobOutput::Indexes { indexes }) => {
                prop_assert_eq!(indexes.len() as f64, w[1]);
                let wheels = w[2] as usize;
                prop_assert!(indexes.iter().all(|ix| ix.max_disp.len() == wheels && ix.limit_hits.len() == wheels));
            }
            Ok(JobOutput::DutyIndexes { indexes }) => {
                prop_assert_eq!(indexes.len() as f64, w[1]);
                prop_assert!(indexes.iter().all(|d| d.per_condition.len() as f64 == w[3] - 1.0));
            }
            Ok(JobOutput::Responses { .. } | JobOutput::TravelPolish { .. }) => {
                prop_assert!(false, "a wire form only decodes as indexes")
            }
            Err(e) => typed(&e),
        }
    }
}
