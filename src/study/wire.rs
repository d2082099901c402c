//! The wire form of a particle job's output between the page's workers: one flat `f64` array.
//!
//! Why by hand: a study sends about 1 700 of these from a pool worker through the main thread
//! to the driver's worker. As serde-wasm-bindgen objects (an object and two arrays per
//! particle, and per condition on a duty cycle) each one cost about 2.3 ms of CPU in
//! conversions and structured clones, a third of the job itself, on the two cores the
//! workers and the page share. A `Float64Array` converts with one copy and is handed over
//! without one. A binary serde format does not fit [`Indexes`]: its `ride` field is skipped
//! when absent, which formats without field names cannot read back. The numbers travel as
//! their bits, so the driver sees exactly what the worker computed, as a native run does.
//!
//! Layout: `[kind, count, wheels, groups]`, then `count × groups` records of `pi[0..5],
//! violation, cg_acc_rms, has_ride, aw, power, max_disp[0..wheels], limit_hits[0..wheels]`.
//! Kind 0 is [`JobOutput::Indexes`] (one record a particle, groups 1); kind 1 is
//! [`JobOutput::DutyIndexes`] (a particle's conditions in order, then its overall indexes).

use super::JobOutput;
use crate::duty::DutyIndexes;
use crate::error::InputError;
use crate::indexes::{Indexes, RideIndexes};

/// Numbers per particle for `wheels` wheels.
fn record_len(wheels: usize) -> usize {
    10 + 2 * wheels
}

/// Most wheels a record may carry: far more than any vehicle the setup accepts.
const MAX_WHEELS: usize = 1_000;

/// Most conditions a duty record may carry: far more than a duty cycle accepts.
const MAX_GROUPS: usize = 1_000;

fn push_record(out: &mut Vec<f64>, ix: &Indexes) {
    out.extend_from_slice(&ix.pi);
    out.push(ix.violation);
    out.push(ix.cg_acc_rms);
    match ix.ride {
        Some(r) => out.extend_from_slice(&[1.0, r.aw_m_per_s2, r.absorbed_power_w]),
        None => out.extend_from_slice(&[0.0, 0.0, 0.0]),
    }
    out.extend_from_slice(&ix.max_disp);
    out.extend(ix.limit_hits.iter().map(|&n| n as f64));
}

/// The wire form of a particle job's output (`None` for the other outputs, which stay
/// objects). Every record must have the same number of wheels (one vehicle per job).
pub fn encode_output(output: &JobOutput) -> Option<Vec<f64>> {
    let (kind, groups, records): (f64, usize, Vec<&Indexes>) = match output {
        JobOutput::Indexes { indexes } => (0.0, 1, indexes.iter().collect()),
        JobOutput::DutyIndexes { indexes } => {
            let groups = indexes.first().map_or(1, |d| d.per_condition.len() + 1);
            let records = indexes
                .iter()
                .flat_map(|d| d.per_condition.iter().chain(std::iter::once(&d.overall)))
                .collect();
            (1.0, groups, records)
        }
        JobOutput::Responses { .. } | JobOutput::TravelPolish { .. } => return None,
    };
    let wheels = records.first().map_or(0, |ix| ix.max_disp.len());
    let count = records.len() / groups;
    let mut out = Vec::with_capacity(4 + records.len() * record_len(wheels));
    out.extend_from_slice(&[kind, count as f64, wheels as f64, groups as f64]);
    for ix in records {
        debug_assert_eq!(ix.max_disp.len(), wheels);
        debug_assert_eq!(ix.limit_hits.len(), wheels);
        push_record(&mut out, ix);
    }
    Some(out)
}

/// A count on the wire: a whole number from 0 to `max`.
fn count(field: &str, x: f64, max: usize) -> Result<usize, InputError> {
    if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= max as f64 {
        Ok(x as usize)
    } else {
        Err(InputError::new(
            field,
            format!("must be a whole number from 0 to {max}, got {x}"),
        ))
    }
}

fn read_record(r: &[f64], wheels: usize) -> Result<Indexes, InputError> {
    let ride = match r[7] {
        0.0 => None,
        1.0 => Some(RideIndexes {
            aw_m_per_s2: r[8],
            absorbed_power_w: r[9],
        }),
        x => {
            return Err(InputError::new(
                "job output ride flag",
                format!("must be 0 or 1, got {x}"),
            ))
        }
    };
    let limit_hits = r[10 + wheels..]
        .iter()
        .map(|&x| count("job output limit hits", x, usize::MAX >> 11))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Indexes {
        pi: [r[0], r[1], r[2], r[3], r[4]],
        violation: r[5],
        cg_acc_rms: r[6],
        ride,
        max_disp: r[10..10 + wheels].to_vec(),
        limit_hits,
    })
}

/// Decodes [`encode_output`]'s array, refusing one whose length does not match its header.
pub fn decode_output(wire: &[f64]) -> Result<JobOutput, InputError> {
    let header = |i: usize| wire.get(i).copied().unwrap_or(f64::NAN);
    let kind = count("job output kind", header(0), 1)?;
    let wheels = count("job output wheels", header(2), MAX_WHEELS)?;
    let groups = count("job output groups", header(3), MAX_GROUPS)?;
    if groups == 0 || (kind == 0 && groups != 1) {
        return Err(InputError::new(
            "job output groups",
            format!("must be 1 for plain indexes and at least 1 for a duty cycle, got {groups}"),
        ));
    }
    let len = record_len(wheels) * groups;
    let n = count("job output count", header(1), wire.len() / len)?;
    if wire.len() != 4 + n * len {
        return Err(InputError::new(
            "job output",
            format!(
                "expected {} numbers for {n} particles of {groups} × {wheels} wheels, got {}",
                4 + n * len,
                wire.len()
            ),
        ));
    }
    let mut records = wire[4..]
        .chunks_exact(record_len(wheels))
        .map(|r| read_record(r, wheels));
    if kind == 0 {
        return Ok(JobOutput::Indexes {
            indexes: records.collect::<Result<_, _>>()?,
        });
    }
    let mut indexes = Vec::with_capacity(n);
    for _ in 0..n {
        let mut per_condition = Vec::with_capacity(groups - 1);
        for _ in 1..groups {
            per_condition.push(records.next().expect("length checked")?);
        }
        let overall = records.next().expect("length checked")?;
        indexes.push(DutyIndexes {
            per_condition,
            overall,
        });
    }
    Ok(JobOutput::DutyIndexes { indexes })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: usize, ride: bool) -> Indexes {
        let f = k as f64;
        Indexes {
            pi: [1.0 + f, 0.03, f64::NAN, -0.0, f64::INFINITY],
            violation: 1e-300 * f,
            cg_acc_rms: 0.5,
            max_disp: (0..12).map(|i| 0.01 * i as f64 + f).collect(),
            limit_hits: (0..12).map(|i| i * k).collect(),
            ride: ride.then_some(RideIndexes {
                aw_m_per_s2: 0.7,
                absorbed_power_w: 3.5 + f,
            }),
        }
    }

    fn bits(ix: &Indexes) -> Vec<u64> {
        let r = ix
            .ride
            .map_or([0.0; 2], |r| [r.aw_m_per_s2, r.absorbed_power_w]);
        ix.pi
            .iter()
            .chain([ix.violation, ix.cg_acc_rms].iter())
            .chain(r.iter())
            .chain(ix.max_disp.iter())
            .map(|x| x.to_bits())
            .chain(ix.limit_hits.iter().map(|&n| n as u64))
            .collect()
    }

    fn duty(k: usize, conditions: usize) -> DutyIndexes {
        DutyIndexes {
            per_condition: (0..conditions).map(|c| sample(k + c, c % 2 == 0)).collect(),
            overall: sample(k + 100, false),
        }
    }

    #[test]
    fn a_round_trip_keeps_every_bit_nan_and_signed_zero_included() {
        let ix: Vec<Indexes> = (0..40).map(|k| sample(k, k % 3 == 0)).collect();
        let back = match decode_output(
            &encode_output(&JobOutput::Indexes {
                indexes: ix.clone(),
            })
            .unwrap(),
        ) {
            Ok(JobOutput::Indexes { indexes }) => indexes,
            other => panic!("{other:?}"),
        };
        assert_eq!(back.len(), ix.len());
        for (a, b) in ix.iter().zip(&back) {
            assert_eq!(bits(a), bits(b));
            assert_eq!(a.ride.is_some(), b.ride.is_some());
        }
        let empty = encode_output(&JobOutput::Indexes { indexes: vec![] }).unwrap();
        assert!(
            matches!(decode_output(&empty), Ok(JobOutput::Indexes { indexes }) if indexes.is_empty())
        );
    }

    #[test]
    fn a_duty_round_trip_keeps_each_condition_and_the_overall_indexes() {
        let d: Vec<DutyIndexes> = (0..7).map(|k| duty(k, 4)).collect();
        let back = match decode_output(
            &encode_output(&JobOutput::DutyIndexes { indexes: d.clone() }).unwrap(),
        ) {
            Ok(JobOutput::DutyIndexes { indexes }) => indexes,
            other => panic!("{other:?}"),
        };
        assert_eq!(back.len(), d.len());
        for (a, b) in d.iter().zip(&back) {
            assert_eq!(a.per_condition.len(), b.per_condition.len());
            for (x, y) in a.per_condition.iter().zip(&b.per_condition) {
                assert_eq!(bits(x), bits(y));
            }
            assert_eq!(bits(&a.overall), bits(&b.overall));
        }
    }

    #[test]
    fn a_malformed_array_is_refused_with_the_field_named() {
        let wire = encode_output(&JobOutput::Indexes {
            indexes: vec![sample(1, false), sample(2, true)],
        })
        .unwrap();
        let short = &wire[..wire.len() - 1];
        assert!(decode_output(short)
            .unwrap_err()
            .to_string()
            .contains("job output"));
        // The error for `wire` with entry `at` set to `value` (it must be refused).
        let refusal = |at: usize, value: f64| {
            let mut w = wire.clone();
            w[at] = value;
            decode_output(&w).unwrap_err().to_string()
        };
        refusal(1, 2.5);
        assert!(refusal(0, 2.0).contains("kind"));
        refusal(3, 2.0);
        assert!(refusal(4 + 7, 0.5).contains("ride flag"));
        refusal(4 + 10 + 12, -1.0);
        assert!(decode_output(&[]).is_err());
        assert!(decode_output(&[0.0, f64::NAN, 12.0, 1.0]).is_err());
        let duty_wire = encode_output(&JobOutput::DutyIndexes {
            indexes: vec![duty(0, 3)],
        })
        .unwrap();
        assert!(decode_output(&duty_wire[..duty_wire.len() - 3]).is_err());
    }
}
