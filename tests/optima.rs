//! The references `trackride bench --optima` compares the default search with (tests/optima):
//! each is the best allocation a search 20 times longer (than the default study, or than one of
//! `--length 8`) found for one optimum of one case.
//! They are only worth keeping while the model rates them as it did when they were found, so
//! every saved optimum is rated again here, natively and in wasm, and its indexes must come
//! out as saved.

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use trackride::objective::fused;
use trackride::response::Evaluator;
use trackride::study::{Optimum, StudyReport};
use trackride::vehicle::Allocation;

#[macro_use]
mod common;
use common::rel;

/// Every case `bench --optima` checks (four road/speed pairs, symmetric and free), with the
/// references of the default search (20 times its length) and of a search 8 times as long
/// (`--length 8`: 20 times that).
const REFERENCES: [(&str, &str); 16] = [
    (
        "gobi-50-symmetric-x20",
        include_str!("optima/gobi-50-symmetric-x20.json"),
    ),
    (
        "gobi-50-free-x20",
        include_str!("optima/gobi-50-free-x20.json"),
    ),
    (
        "rough-30-symmetric-x20",
        include_str!("optima/rough-30-symmetric-x20.json"),
    ),
    (
        "rough-30-free-x20",
        include_str!("optima/rough-30-free-x20.json"),
    ),
    (
        "paved-70-symmetric-x20",
        include_str!("optima/paved-70-symmetric-x20.json"),
    ),
    (
        "paved-70-free-x20",
        include_str!("optima/paved-70-free-x20.json"),
    ),
    (
        "gravel-20-symmetric-x20",
        include_str!("optima/gravel-20-symmetric-x20.json"),
    ),
    (
        "gravel-20-free-x20",
        include_str!("optima/gravel-20-free-x20.json"),
    ),
    (
        "gobi-50-symmetric-x20-l8",
        include_str!("optima/gobi-50-symmetric-x20-l8.json"),
    ),
    (
        "gobi-50-free-x20-l8",
        include_str!("optima/gobi-50-free-x20-l8.json"),
    ),
    (
        "rough-30-symmetric-x20-l8",
        include_str!("optima/rough-30-symmetric-x20-l8.json"),
    ),
    (
        "rough-30-free-x20-l8",
        include_str!("optima/rough-30-free-x20-l8.json"),
    ),
    (
        "paved-70-symmetric-x20-l8",
        include_str!("optima/paved-70-symmetric-x20-l8.json"),
    ),
    (
        "paved-70-free-x20-l8",
        include_str!("optima/paved-70-free-x20-l8.json"),
    ),
    (
        "gravel-20-symmetric-x20-l8",
        include_str!("optima/gravel-20-symmetric-x20-l8.json"),
    ),
    (
        "gravel-20-free-x20-l8",
        include_str!("optima/gravel-20-free-x20-l8.json"),
    ),
];

case! {
    fn every_saved_optimum_rates_as_saved() {
        for (name, text) in REFERENCES {
            let r: StudyReport = serde_json::from_str(text)
                .unwrap_or_else(|e| panic!("{name} does not read as a report: {e}"));
            let s = &r.setup;
            let ev = Evaluator::new(&s.vehicle, &s.conditions, &s.constraints).unwrap();
            let optima: Vec<&Optimum> = r
                .singles
                .iter()
                .chain([&r.equal, &r.expert])
                .flatten()
                .collect();
            assert_eq!(optima.len(), 7, "{name}: seven optima");
            let allocs: Vec<Allocation> = optima
                .iter()
                .map(|o| Allocation {
                    ks_n_per_m: o.ks.clone(),
                    cs_ns_per_m: o.cs.clone(),
                })
                .collect();
            for (o, got) in optima.iter().zip(ev.evaluate_batch(&allocs)) {
                let got = got.unwrap();
                for j in 0..5 {
                    // The steady evaluator's own tolerance against its reference sum (maxima 1e-9).
                    assert!(
                        rel(got.pi[j], o.pi[j]) <= 1e-9,
                        "{name} {:?}: PI{} {} now, {} saved",
                        o.name,
                        j + 1,
                        got.pi[j],
                        o.pi[j]
                    );
                }
                assert_eq!(got.violation, 0.0, "{name} {:?} is feasible", o.name);
                assert!(o.violation == 0.0);
            }
            // e0 is the single-index optima's own index, and each fused U is the fused objective
            // of its indexes under that e0: the report is consistent with itself.
            let e0 = r.e0.unwrap();
            for (j, (e, single)) in e0.iter().zip(&r.singles).enumerate() {
                assert_eq!(*e, single.as_ref().unwrap().pi[j], "{name}: e0_{}", j + 1);
            }
            for (o, w) in [(&r.equal, r.weights_equal.w), (&r.expert, r.weights_expert.w)] {
                let o = o.as_ref().unwrap();
                let u = fused(&w, &e0, &o.pi);
                assert!(rel(u, o.u.unwrap()) <= 1e-12, "{name} {:?}: U {u} vs {:?}", o.name, o.u);
            }
        }
    }
}
