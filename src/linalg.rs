//! Dense products and the matrix exponential, written out so that every platform sums in the
//! same order.
//!
//! nalgebra's own `*` on dynamic f64 matrices hands large products to `matrixmultiply`, which
//! picks FMA kernels at run time on x86 and plain ones in wasm: the same setup would give
//! different bits. These loops use only IEEE `+` and `*` in a fixed order.

use nalgebra::DMatrix;

/// `a * b`, column by column as axpy sweeps (vectorisable, order fixed per element).
pub fn mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, m) = (a.nrows(), b.ncols());
    let inner = a.ncols();
    debug_assert_eq!(inner, b.nrows());
    let mut out = DMatrix::zeros(n, m);
    let av = a.as_slice();
    for j in 0..m {
        let col = &mut out.as_mut_slice()[j * n..(j + 1) * n];
        for k in 0..inner {
            let bkj = b[(k, j)];
            if bkj == 0.0 {
                continue;
            }
            for (o, &x) in col.iter_mut().zip(&av[k * n..(k + 1) * n]) {
                *o += x * bkj;
            }
        }
    }
    out
}

/// Matrix exponential by scaling and squaring of a degree-14 Taylor polynomial. After scaling
/// the 1-norm is at most 1/4, where the truncation error (≤ 0.25¹⁵/15!) is far below f64
/// rounding, so no Padé machinery is needed.
pub fn expm(a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let norm = (0..n)
        .map(|j| a.column(j).iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0f64, f64::max);
    let mut squarings = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.25 && squarings < 64 {
        scale *= 0.5;
        squarings += 1;
    }
    let x = a * scale;
    // Horner: I + X(I + X/2(I + X/3(…))).
    let mut p = DMatrix::identity(n, n);
    for k in (1..=14).rev() {
        p = mul(&x, &p) / k as f64;
        for i in 0..n {
            p[(i, i)] += 1.0;
        }
    }
    for _ in 0..squarings {
        p = mul(&p, &p);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_of_a_rotation_generator_is_the_rotation() {
        let w = 3.7;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, -w, w, 0.0]);
        let e = expm(&a);
        assert!((e[(0, 0)] - w.cos()).abs() < 1e-13);
        assert!((e[(1, 0)] - w.sin()).abs() < 1e-13);
    }

    #[test]
    fn exponential_of_a_nilpotent_matrix_is_its_finite_series() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 5.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0]);
        let e = expm(&a);
        // I + A + A²/2 with A² = [[0,0,6],[0,0,0],[0,0,0]].
        let want = [1.0, 2.0, 5.0 + 3.0, 0.0, 1.0, 3.0, 0.0, 0.0, 1.0];
        for (i, w) in want.iter().enumerate() {
            assert!((e[(i / 3, i % 3)] - w).abs() < 1e-12);
        }
    }
}
