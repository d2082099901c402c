//! The wire form of a particle job's output between the page's workers: one flat `f64` array.
//!
//! Why by hand: a study sends about 1 700 of these from a pool worker through the main thread
//! to the driver's worker. As serde-wasm-bindgen objects (an object and two arrays per
//! particle) each one cost about 1.2 ms of CPU in conversions and structured clones, about a
//! fifth of the job itself, on the two cores the workers and the page share. A
//! `Float64Array` converts with one copy and clones as one block of bytes. A binary serde
//! format does not fit [`Indexes`]: its `ride` field is skipped when absent, which formats
//! without field names cannot read back. The numbers travel as their bits, so the driver
//! sees exactly what the worker computed, as a native run does.
//!
//! Layout: `[count, wheels]`, then per particle `pi[0..5], violation, cg_acc_rms, has_ride,
//! aw, power, max_disp[0..wheels], limit_hits[0..wheels]`.

use crate::error::InputError;
use crate::indexes::{Indexes, RideIndexes};

/// Numbers per particle for `wheels` wheels.
fn record_len(wheels: usize) -> usize {
    10 + 2 * wheels
}

/// Most wheels a record may carry: far more than any vehicle the setup accepts.
const MAX_WHEELS: usize = 1_000;

/// Encodes the indexes of one job's particles. Every particle must have the same number of
/// wheels (one vehicle per job).
pub fn encode_indexes(indexes: &[Indexes]) -> Vec<f64> {
    let wheels = indexes.first().map_or(0, |ix| ix.max_disp.len());
    let mut out = Vec::with_capacity(2 + indexes.len() * record_len(wheels));
    out.push(indexes.len() as f64);
    out.push(wheels as f64);
    for ix in indexes {
        debug_assert_eq!(ix.max_disp.len(), wheels);
        debug_assert_eq!(ix.limit_hits.len(), wheels);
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
    out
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

/// Decodes [`encode_indexes`]'s array, refusing one whose length does not match its header.
pub fn decode_indexes(wire: &[f64]) -> Result<Vec<Indexes>, InputError> {
    let header = |i: usize| wire.get(i).copied().unwrap_or(f64::NAN);
    let wheels = count("job output wheels", header(1), MAX_WHEELS)?;
    let len = record_len(wheels);
    let n = count("job output count", header(0), wire.len() / len)?;
    if wire.len() != 2 + n * len {
        return Err(InputError::new(
            "job output",
            format!(
                "expected {} numbers for {n} particles of {wheels} wheels, got {}",
                2 + n * len,
                wire.len()
            ),
        ));
    }
    wire[2..]
        .chunks_exact(len)
        .map(|r| {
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
        })
        .collect()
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

    #[test]
    fn a_round_trip_keeps_every_bit_nan_and_signed_zero_included() {
        let ix: Vec<Indexes> = (0..40).map(|k| sample(k, k % 3 == 0)).collect();
        let back = decode_indexes(&encode_indexes(&ix)).unwrap();
        assert_eq!(back.len(), ix.len());
        for (a, b) in ix.iter().zip(&back) {
            assert_eq!(bits(a), bits(b));
            assert_eq!(a.ride.is_some(), b.ride.is_some());
        }
        assert!(decode_indexes(&encode_indexes(&[])).unwrap().is_empty());
    }

    #[test]
    fn a_malformed_array_is_refused_with_the_field_named() {
        let wire = encode_indexes(&[sample(1, false), sample(2, true)]);
        let short = &wire[..wire.len() - 1];
        assert!(decode_indexes(short)
            .unwrap_err()
            .to_string()
            .contains("job output"));
        let mut bad_count = wire.clone();
        bad_count[0] = 2.5;
        assert!(decode_indexes(&bad_count).is_err());
        let mut bad_flag = wire.clone();
        bad_flag[2 + 7] = 0.5;
        assert!(decode_indexes(&bad_flag)
            .unwrap_err()
            .to_string()
            .contains("ride flag"));
        let mut bad_hits = wire;
        bad_hits[2 + 10 + 12] = -1.0;
        assert!(decode_indexes(&bad_hits).is_err());
        assert!(decode_indexes(&[]).is_err());
        assert!(decode_indexes(&[f64::NAN, 12.0]).is_err());
    }
}
