//! A small FFT whose every bit is fixed by this file.
//!
//! Why not `rustfft`: its planner picks SIMD kernels by the CPU it finds and computes its
//! twiddles with `std`'s `sin`/`cos`, which call the platform's libm natively and another
//! implementation in wasm. Either breaks the promise that native and wasm give the same bits.
//! Here the twiddles come from `libm` and the butterflies are plain IEEE arithmetic in a fixed
//! order. Sizes are any product of primes; the evaluators only ask for 2-, 3- and 5-smooth ones.

use num_complex::Complex64;
use std::f64::consts::PI;

/// A synthesis plan for one size: `out[j] = Σ_k x[k] e^{+2πi jk/n}` (no 1/n factor).
#[derive(Debug, Clone)]
pub struct Synthesis {
    n: usize,
    /// `e^{+2πi k/n}` for k in 0..n.
    twiddle: Vec<Complex64>,
    /// Bit-reversal permutation when n is a power of two; empty otherwise.
    bitrev: Vec<usize>,
    factors: Vec<usize>,
}

impl Synthesis {
    pub fn new(n: usize) -> Synthesis {
        let n = n.max(1);
        let libm_twiddle = |k: usize| {
            let a = 2.0 * PI * k as f64 / n as f64;
            Complex64::new(libm::cos(a), libm::sin(a))
        };
        // For n divisible by 4, the first quarter comes from libm and each later entry is
        // the one a quarter before turned by `i` exactly: `e^{2πi (k + n/4)/n} = i e^{2πi k/n}`
        // holds bit for bit, so a butterfly whose twiddle is a quarter on can multiply by the
        // earlier one and turn the product ([`Row::butterfly_i`]), with the same bits.
        let twiddle = if n % 4 == 0 {
            let mut t: Vec<Complex64> = (0..n / 4).map(libm_twiddle).collect();
            for k in n / 4..n {
                let w = t[k - n / 4];
                t.push(Complex64::new(-w.im, w.re));
            }
            t
        } else {
            (0..n).map(libm_twiddle).collect()
        };
        let bitrev = if n.is_power_of_two() {
            let bits = n.trailing_zeros();
            (0..n)
                .map(|i| {
                    if bits == 0 {
                        0
                    } else {
                        i.reverse_bits() >> (usize::BITS - bits)
                    }
                })
                .collect()
        } else {
            Vec::new()
        };
        Synthesis {
            n,
            twiddle,
            bitrev,
            factors: factorise(n),
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Transforms `data` (length n) in place.
    pub fn run(&self, data: &mut [Complex64]) {
        debug_assert_eq!(data.len(), self.n);
        if !self.bitrev.is_empty() {
            self.radix2(data);
        } else {
            let input = data.to_vec();
            let mut scratch = vec![Complex64::new(0.0, 0.0); self.n];
            self.mixed(&input, 1, data, &mut scratch, 0);
        }
    }

    fn radix2(&self, data: &mut [Complex64]) {
        let n = self.n;
        for i in 0..n {
            let j = self.bitrev[i];
            if j > i {
                data.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let half = len / 2;
            let step = n / len;
            for start in (0..n).step_by(len) {
                for k in 0..half {
                    let w = self.twiddle[k * step];
                    let a = data[start + k];
                    let b = data[start + k + half] * w;
                    data[start + k] = a + b;
                    data[start + k + half] = a - b;
                }
            }
            len *= 2;
        }
    }

    /// Recursive decimation in time: `out` gets the transform of `input[0], input[stride], …`
    /// of length `out.len()`. `scratch` (at least as long as `out`) is shared by the whole
    /// recursion, so a transform allocates nothing beyond its two buffers.
    fn mixed(
        &self,
        input: &[Complex64],
        stride: usize,
        out: &mut [Complex64],
        scratch: &mut [Complex64],
        depth: usize,
    ) {
        let m = out.len();
        if m == 1 {
            out[0] = input[0];
            return;
        }
        let p = self.factors[depth];
        let q = m / p;
        // Sub-transforms of the p interleaved subsequences, stored one after another in `out`.
        for r in 0..p {
            self.mixed(
                &input[r * stride..],
                stride * p,
                &mut out[r * q..(r + 1) * q],
                scratch,
                depth + 1,
            );
        }
        // Twiddle step for size m is n/m in the size-n table.
        let tw = self.n / m;
        let dest = &mut scratch[..m];
        if p == 2 {
            // The common case gets a plain butterfly; w^(k + m/2) = −w^k.
            for k in 0..q {
                let a = out[k];
                let b = out[q + k] * self.twiddle[k * tw];
                dest[k] = a + b;
                dest[k + q] = a - b;
            }
            out.copy_from_slice(dest);
            return;
        }
        for k in 0..q {
            for s in 0..p {
                let j = k + s * q;
                let mut acc = out[k];
                let mut t = 0;
                let dt = j * tw % self.n;
                for r in 1..p {
                    // t = r·dt mod n, kept in range by subtraction: a division per term
                    // would cost more than the butterfly itself.
                    t += dt;
                    if t >= self.n {
                        t -= self.n;
                    }
                    acc += out[r * q + k] * self.twiddle[t];
                }
                dest[j] = acc;
            }
        }
        out.copy_from_slice(dest);
    }
}

/// Lanes of one batched transform: [`Synthesis::run_lanes`] transforms this many signals at
/// once, each lane through the very operations [`Synthesis::run`] applies to one signal.
pub const LANES: usize = 4;

/// One row of the lane layout: `[re; LANES]` then `[im; LANES]`.
const ROW: usize = 2 * LANES;

impl Synthesis {
    /// Transforms [`LANES`] signals at once, for a power-of-two size. `coef` holds the inputs
    /// that may be nonzero, `nonzero` rows of `[re; LANES]` then `[im; LANES]` (row k is
    /// coefficient k of every lane); every later input is zero. `out` (n rows, the same
    /// layout) receives the transforms.
    ///
    /// Each lane sees the radix-2 butterflies of [`Synthesis::run`] in the same order, so a
    /// lane's bits do not depend on the SIMD width the loop compiles to (Rust never fuses a
    /// multiply and an add), and every platform gives the same bits. The first stages, whose
    /// partners are all zero inputs, are skipped: a block of `2^s` outputs whose inputs
    /// `r + j n/2^s` are zero for `j ≥ 1` is `x_r` throughout. Butterflies whose twiddle is 1
    /// or `i`, or whose partner is a zero input, are a sum and a difference or a copy
    /// (`Row::quad`): equal in value to [`Synthesis::run`]'s, where only the sign of a zero
    /// can differ.
    pub fn run_lanes(&self, coef: &[f64], nonzero: usize, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                unsafe { self.run_lanes_avx2(coef, nonzero, out) };
                return;
            }
        }
        self.run_lanes_body(coef, nonzero, out)
    }

    /// The same loops compiled for AVX2: one register holds the four lanes. Each lane still
    /// sees the same multiplies and adds in the same order, so the bits do not change.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_lanes_avx2(&self, coef: &[f64], nonzero: usize, out: &mut [f64]) {
        self.run_lanes_body(coef, nonzero, out)
    }

    #[inline(always)]
    fn run_lanes_body(&self, coef: &[f64], nonzero: usize, out: &mut [f64]) {
        let n = self.n;
        debug_assert!(self.bitrev.len() == n && out.len() == n * ROW);
        debug_assert!(coef.len() >= nonzero * ROW);
        let mut len0 = 1;
        while len0 * 2 <= n && n / (len0 * 2) >= nonzero.max(1) {
            len0 *= 2;
        }
        // Block `b` of `len0` rows holds input `bitrev[b len0]` on every row, or zeros
        // (`None`).
        let source = |b: usize| -> Option<&[f64; ROW]> {
            let r = self.bitrev[b * len0];
            (r < nonzero).then(|| coef[r * ROW..(r + 1) * ROW].try_into().expect("a row"))
        };
        let stages = (n / len0).trailing_zeros();
        if stages == 0 {
            for (b, block) in out.chunks_exact_mut(len0 * ROW).enumerate() {
                for row in block.chunks_exact_mut(ROW) {
                    match source(b) {
                        Some(x) => row.copy_from_slice(x),
                        None => row.fill(0.0),
                    }
                }
            }
            return;
        }
        // The stages left after the skipped ones. An odd count takes one stage alone; the
        // rest go two to a pass over the buffer: the pass holds the four rows two stages
        // combine and applies each row's two butterflies in the stage order, so every row
        // sees the very operations of one stage at a time, with half the memory traffic.
        // The first pass reads its blocks' constant rows from `coef` itself.
        let mut len = len0 * 2;
        if stages % 2 == 1 {
            self.first_stage_lanes(len, out, |b| [source(2 * b), source(2 * b + 1)]);
            len *= 2;
        } else {
            let quarters = |b: usize| std::array::from_fn(|t| source(4 * b + t));
            self.first_two_stages_lanes(len, out, quarters);
            len *= 4;
        }
        while len * 2 <= n {
            self.two_stages_lanes(len, out);
            len *= 4;
        }
    }

    /// The radix-2 stage that combines blocks of `len / 2` into blocks of `len`, on every
    /// lane, as the first stage left: each half of block `b` is a block whose rows are all
    /// one input row, `halves(b)`, or zeros (`None`). The second half holds the larger input
    /// indices, so it is the one that can be zero: then the block is its first half's row
    /// throughout (`a ± 0 w`). Rows `0` and `half/2` take their twiddles 1 and `i` as a sum
    /// and a difference.
    #[inline(always)]
    fn first_stage_lanes<'a>(
        &self,
        len: usize,
        out: &mut [f64],
        halves: impl Fn(usize) -> [Option<&'a [f64; ROW]>; 2],
    ) {
        // Sizes are powers of two here, so the step is a shift (V8 left a division by `len`
        // inside the wasm loop).
        let (half, step) = (
            len / 2,
            1 << (self.n.trailing_zeros() - len.trailing_zeros()),
        );
        const ZERO: [f64; ROW] = [0.0; ROW];
        for (bi, block) in out.chunks_exact_mut(len * ROW).enumerate() {
            let [from_a, from_b] = halves(bi);
            let (xa, xb) = (from_a.unwrap_or(&ZERO), from_b.unwrap_or(&ZERO));
            if from_b.is_none() {
                for row in block.chunks_exact_mut(ROW) {
                    row.copy_from_slice(xa);
                }
                continue;
            }
            let (lo, hi) = block.split_at_mut(half * ROW);
            let rows = lo.chunks_exact_mut(ROW).zip(hi.chunks_exact_mut(ROW));
            for (k, ((a, b), &w)) in rows.zip(self.twiddle.iter().step_by(step)).enumerate() {
                for part in 0..Row::PARTS {
                    let (mut ra, mut rb) = (Row::load(xa, part), Row::load(xb, part));
                    // One compare per row: this stage runs once per transform, and only for
                    // sizes with an odd count of stages left.
                    match Twiddle::of(k, half) {
                        Twiddle::One => Row::add_sub(&mut ra, &mut rb),
                        Twiddle::I => Row::add_sub_i(&mut ra, &mut rb),
                        Twiddle::Other => Row::butterfly(&mut ra, &mut rb, w),
                    }
                    ra.store(a, part);
                    rb.store(b, part);
                }
            }
        }
    }

    /// [`Synthesis::two_stages_lanes`] as the first pass: each quarter of block `b` is a
    /// block whose rows are all one input row, `quarters(b)`, or zeros (`None`).
    #[inline(always)]
    fn first_two_stages_lanes<'a>(
        &self,
        len: usize,
        out: &mut [f64],
        quarters: impl Fn(usize) -> [Option<&'a [f64; ROW]>; 4],
    ) {
        const ZERO: [f64; ROW] = [0.0; ROW];
        for (bi, block) in out.chunks_exact_mut(2 * len * ROW).enumerate() {
            let from = quarters(bi);
            let rows = from.map(|x| x.unwrap_or(&ZERO));
            // Quarters 1 and 3 hold the larger input indices (`N/2 + r`, `3N/4 + r` of the
            // `N` blocks), so they are the ones that can be zero, 3 before 1.
            match (from[1].is_none(), from[3].is_none()) {
                (false, false) => self.pass_block::<false, false>(len, block, Some(rows)),
                (false, true) => self.pass_block::<false, true>(len, block, Some(rows)),
                _ => self.pass_block::<true, true>(len, block, Some(rows)),
            }
        }
    }

    /// The stages of `len` and `2 len` in one pass: for each `k` below `q = len / 2`, rows
    /// `k, k + q, k + 2q, k + 3q` of a block of `2 len` take the first stage's butterflies
    /// (`k` with `k + q`, `k + 2q` with `k + 3q`, twiddle `k n/len`), then the second's (`k`
    /// with `k + 2q`, twiddle `k n/2len`; `k + q` with `k + 3q`, twiddle `(k + q) n/2len`).
    #[inline(always)]
    fn two_stages_lanes(&self, len: usize, out: &mut [f64]) {
        for block in out.chunks_exact_mut(2 * len * ROW) {
            self.pass_block::<false, false>(len, block, None);
        }
    }

    /// One block of `2 len` rows of [`Synthesis::two_stages_lanes`]. Its rows are read from
    /// the block itself, or, with `from`, quarter `t`'s every row is `from[t]`; `Z1`, `Z3`:
    /// quarter 1, 3 is zero. Rows `0` and `q/2` take their twiddles 1 and `i` as sums and
    /// differences ([`Row::quad`]).
    #[inline(always)]
    fn pass_block<const Z1: bool, const Z3: bool>(
        &self,
        len: usize,
        block: &mut [f64],
        from: Option<[&[f64; ROW]; 4]>,
    ) {
        let q = len / 2;
        // Sizes are powers of two here, so the steps are shifts (V8 left a division by `len`
        // inside the wasm loop).
        let step_b = 1 << (self.n.trailing_zeros() - 1 - len.trailing_zeros());
        let step_a = 2 * step_b;
        let (first, second) = block.split_at_mut(len * ROW);
        let (q0, q1) = first.split_at_mut(q * ROW);
        let (q2, q3) = second.split_at_mut(q * ROW);
        let mut quarters = [q0, q1, q2, q3];
        // A closure here would not inherit the caller's target features (AVX2), so the
        // rows at 1 and `i` go through a method of their own.
        self.special_row::<Z1, Z3>(&mut quarters, 0, Twiddle::One, from, step_a, step_b);
        if q < 2 {
            return;
        }
        let mid = q / 2;
        self.general_rows::<Z1, Z3>(&mut quarters, 1..mid, from, step_a, step_b);
        self.special_row::<Z1, Z3>(&mut quarters, mid, Twiddle::I, from, step_a, step_b);
        self.general_rows::<Z1, Z3>(&mut quarters, mid + 1..q, from, step_a, step_b);
    }

    /// Row `k` of a block's quarters in [`Synthesis::pass_block`], whose first-stage
    /// twiddle is `first`.
    #[inline(always)]
    fn special_row<const Z1: bool, const Z3: bool>(
        &self,
        quarters: &mut [&mut [f64]; 4],
        k: usize,
        first: Twiddle,
        from: Option<[&[f64; ROW]; 4]>,
        step_a: usize,
        step_b: usize,
    ) {
        let at = k * ROW..(k + 1) * ROW;
        let (wa, wb) = (self.twiddle[k * step_a], self.twiddle[k * step_b]);
        for part in 0..Row::PARTS {
            let [q0, q1, q2, q3] = &mut *quarters;
            let rows = [q0, q1, q2, q3].map(|x| &mut x[at.clone()]);
            Self::quad_in_place::<Z1, Z3>(rows, from, part, first, k == 0, wa, wb);
        }
    }

    /// Rows `ks` of a block's quarters in [`Synthesis::pass_block`], none of them at a
    /// twiddle of 1 or `i`.
    #[inline(always)]
    fn general_rows<const Z1: bool, const Z3: bool>(
        &self,
        quarters: &mut [&mut [f64]; 4],
        ks: std::ops::Range<usize>,
        from: Option<[&[f64; ROW]; 4]>,
        step_a: usize,
        step_b: usize,
    ) {
        let span = ks.start * ROW..ks.end * ROW;
        let [q0, q1, q2, q3] = quarters;
        let rows = q0[span.clone()]
            .chunks_exact_mut(ROW)
            .zip(q1[span.clone()].chunks_exact_mut(ROW))
            .zip(
                q2[span.clone()]
                    .chunks_exact_mut(ROW)
                    .zip(q3[span].chunks_exact_mut(ROW)),
            );
        // Twiddles `k n/len` and `k n/2len`, walked rather than indexed.
        let twiddles = self.twiddle[ks.start * step_a..].iter().step_by(step_a);
        let twiddles = twiddles.zip(self.twiddle[ks.start * step_b..].iter().step_by(step_b));
        for (((s0, s1), (s2, s3)), (&wa, &wb)) in rows.zip(twiddles) {
            // The second butterfly's twiddle `(k + q) n/2len` is `k n/2len + n/4`: `i wb`
            // exactly (see `new`), so it needs no registers of its own.
            for part in 0..Row::PARTS {
                let rows = [&mut *s0, &mut *s1, &mut *s2, &mut *s3];
                Self::quad_in_place::<Z1, Z3>(rows, from, part, Twiddle::Other, false, wa, wb);
            }
        }
    }

    /// Part `part` of four rows through [`Row::quad`], read from `from` when given (the
    /// first pass) or from the rows themselves, and stored back into the rows. A method,
    /// not a closure, so it keeps the caller's target features; `from`'s rows stay
    /// fixed-size arrays, whose loads need no bounds test in wasm.
    #[inline(always)]
    fn quad_in_place<const Z1: bool, const Z3: bool>(
        rows: [&mut [f64]; 4],
        from: Option<[&[f64; ROW]; 4]>,
        part: usize,
        first: Twiddle,
        k0: bool,
        wa: Complex64,
        wb: Complex64,
    ) {
        let [s0, s1, s2, s3] = rows;
        let loaded = match from {
            Some([f0, f1, f2, f3]) => [
                Row::load(f0, part),
                Row::load(f1, part),
                Row::load(f2, part),
                Row::load(f3, part),
            ],
            None => [
                Row::load(s0, part),
                Row::load(s1, part),
                Row::load(s2, part),
                Row::load(s3, part),
            ],
        };
        let [r0, r1, r2, r3] = Row::quad::<Z1, Z3>(loaded, first, k0, wa, wb);
        r0.store(s0, part);
        r1.store(s1, part);
        r2.store(s2, part);
        r3.store(s3, part);
    }
}

/// What a butterfly's twiddle `e^{2πi k/(2 half)}` is: 1 at `k = 0` and `i` at a quarter
/// turn (`2k = half`), where the product `b w` is `b` or `i b` up to the sign of a zero
/// (`b·1 − 0` and `b·0 + b`), so the butterfly is a sum and a difference; any other.
#[derive(Clone, Copy)]
enum Twiddle {
    One,
    I,
    Other,
}

impl Twiddle {
    #[inline(always)]
    fn of(k: usize, half: usize) -> Twiddle {
        if k == 0 {
            Twiddle::One
        } else if 2 * k == half {
            Twiddle::I
        } else {
            Twiddle::Other
        }
    }
}

impl Row {
    /// The first stage's butterfly `a, b ← a ± b w` where `w` is `first`; `ZERO`: `b` is a
    /// zero row.
    #[inline(always)]
    fn first_butterfly<const ZERO: bool>(a: &mut Row, b: &mut Row, first: Twiddle, w: Complex64) {
        if ZERO {
            *b = *a;
            return;
        }
        match first {
            Twiddle::One => Row::add_sub(a, b),
            Twiddle::I => Row::add_sub_i(a, b),
            Twiddle::Other => Row::butterfly(a, b, w),
        }
    }

    /// The four butterflies of a two-stage pass on rows `k, k + q, k + 2q, k + 3q`: twiddle
    /// `wa` (`first` says when it is 1 or `i`) for the first stage, `wb` and `i wb` for the
    /// second (`k0`: `k = 0`, where `wb` is 1). A butterfly whose twiddle is 1 or `i` is a
    /// sum and a difference, and one whose partner is a zero row (`Z1`, `Z3`: rows `k + q`,
    /// `k + 3q` before the pass) leaves its row in both places. Each is equal in value to
    /// the full butterfly: only the sign of a zero can differ, which no later sum, square
    /// or comparison of a nonzero value sees.
    #[inline(always)]
    fn quad<const Z1: bool, const Z3: bool>(
        [mut r0, mut r1, mut r2, mut r3]: [Row; 4],
        first: Twiddle,
        k0: bool,
        wa: Complex64,
        wb: Complex64,
    ) -> [Row; 4] {
        Row::first_butterfly::<Z1>(&mut r0, &mut r1, first, wa);
        Row::first_butterfly::<Z3>(&mut r2, &mut r3, first, wa);
        if k0 {
            Row::add_sub(&mut r0, &mut r2);
            Row::add_sub_i(&mut r1, &mut r3);
        } else {
            Row::butterfly(&mut r0, &mut r2, wb);
            Row::butterfly_i(&mut r1, &mut r3, wb);
        }
        [r0, r1, r2, r3]
    }
}

/// Values of one row of the lane layout, `[re; LANES]` then `[im; LANES]`, or of a part of
/// its lanes, as the passes hold them between their loads and their stores. Natively the
/// whole row, an array LLVM vectorises (two AVX2 registers); in wasm `simd128` (where LLVM
/// leaves the portable loop scalar) two lanes at a time, a vector of their real parts and
/// one of their imaginary parts, so that the four rows of a two-stage pass fit in the 16
/// vector registers V8 has on x86-64 without spilling.
#[derive(Clone, Copy)]
struct Row(
    #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))] [core::arch::wasm32::v128; 2],
    #[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))] [f64; ROW],
);

#[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))]
impl Row {
    /// Parts a row is handled in.
    const PARTS: usize = 1;

    #[inline(always)]
    fn load(s: &[f64], _part: usize) -> Row {
        Row(std::array::from_fn(|i| s[i]))
    }

    #[inline(always)]
    fn store(self, s: &mut [f64], _part: usize) {
        s[..ROW].copy_from_slice(&self.0);
    }

    /// `b w` on every lane, formed as `num_complex` forms it: `[re; LANES]`, `[im; LANES]`.
    #[inline(always)]
    fn times(b: &Row, w: Complex64) -> ([f64; LANES], [f64; LANES]) {
        let (br, bi) = b.0.split_at(LANES);
        (
            std::array::from_fn(|l| br[l] * w.re - bi[l] * w.im),
            std::array::from_fn(|l| br[l] * w.im + bi[l] * w.re),
        )
    }

    /// `a, b ← a + b w, a − b w` on every lane.
    #[inline(always)]
    fn butterfly(a: &mut Row, b: &mut Row, w: Complex64) {
        let (tr, ti) = Row::times(b, w);
        for l in 0..LANES {
            let (pr, pi) = (a.0[l], a.0[LANES + l]);
            a.0[l] = pr + tr[l];
            a.0[LANES + l] = pi + ti[l];
            b.0[l] = pr - tr[l];
            b.0[LANES + l] = pi - ti[l];
        }
    }

    /// [`Row::butterfly`] with twiddle `i w`, as `a ± i (b w)`: the bits of `b (i w)` formed as
    /// `num_complex` forms it, since negation is exact and rounding is symmetric in sign.
    #[inline(always)]
    fn butterfly_i(a: &mut Row, b: &mut Row, w: Complex64) {
        let (tr, ti) = Row::times(b, w);
        for l in 0..LANES {
            let (pr, pi) = (a.0[l], a.0[LANES + l]);
            a.0[l] = pr - ti[l];
            a.0[LANES + l] = pi + tr[l];
            b.0[l] = pr + ti[l];
            b.0[LANES + l] = pi - tr[l];
        }
    }

    /// `a, b ← a + b, a − b` on every lane: [`Row::butterfly`] with twiddle 1.
    #[inline(always)]
    fn add_sub(a: &mut Row, b: &mut Row) {
        for l in 0..LANES {
            let (pr, pi) = (a.0[l], a.0[LANES + l]);
            let (br, bi) = (b.0[l], b.0[LANES + l]);
            a.0[l] = pr + br;
            a.0[LANES + l] = pi + bi;
            b.0[l] = pr - br;
            b.0[LANES + l] = pi - bi;
        }
    }

    /// `a, b ← a + i b, a − i b` on every lane: [`Row::butterfly_i`] with twiddle 1.
    #[inline(always)]
    fn add_sub_i(a: &mut Row, b: &mut Row) {
        for l in 0..LANES {
            let (pr, pi) = (a.0[l], a.0[LANES + l]);
            let (br, bi) = (b.0[l], b.0[LANES + l]);
            a.0[l] = pr - bi;
            a.0[LANES + l] = pi + br;
            b.0[l] = pr + bi;
            b.0[LANES + l] = pi - br;
        }
    }
}

/// [`Row`] in wasm `simd128`: part `h` is lanes `2h, 2h + 1`. Each f64x2 multiply, add and
/// subtract is the scalar IEEE operation lane by lane, in the native loop's order, so the bits
/// are the same.
#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
impl Row {
    const PARTS: usize = LANES / 2;

    #[inline(always)]
    fn load(s: &[f64], part: usize) -> Row {
        use core::arch::wasm32::v128_load;
        assert!(s.len() >= ROW && part < Self::PARTS);
        // SAFETY: both loads lie within the row, checked above; wasm loads need no alignment.
        unsafe {
            let p = s.as_ptr().add(2 * part);
            Row([v128_load(p.cast()), v128_load(p.add(LANES).cast())])
        }
    }

    #[inline(always)]
    fn store(self, s: &mut [f64], part: usize) {
        use core::arch::wasm32::v128_store;
        assert!(s.len() >= ROW && part < Self::PARTS);
        // SAFETY: both stores lie within the row, checked above; wasm stores need no alignment.
        unsafe {
            let p = s.as_mut_ptr().add(2 * part);
            v128_store(p.cast(), self.0[0]);
            v128_store(p.add(LANES).cast(), self.0[1]);
        }
    }

    /// `b w` on both lanes of the part, as the native loop forms it: `[re, im]`.
    #[inline(always)]
    fn times(b: &Row, w: Complex64) -> [core::arch::wasm32::v128; 2] {
        use core::arch::wasm32::{f64x2_add, f64x2_mul, f64x2_splat, f64x2_sub};
        let (w_re, w_im) = (f64x2_splat(w.re), f64x2_splat(w.im));
        let [xr, xi] = b.0;
        [
            f64x2_sub(f64x2_mul(xr, w_re), f64x2_mul(xi, w_im)),
            f64x2_add(f64x2_mul(xr, w_im), f64x2_mul(xi, w_re)),
        ]
    }

    #[inline(always)]
    fn butterfly(a: &mut Row, b: &mut Row, w: Complex64) {
        use core::arch::wasm32::{f64x2_add, f64x2_sub};
        let [tr, ti] = Row::times(b, w);
        let [pr, pi] = a.0;
        a.0 = [f64x2_add(pr, tr), f64x2_add(pi, ti)];
        b.0 = [f64x2_sub(pr, tr), f64x2_sub(pi, ti)];
    }

    #[inline(always)]
    fn butterfly_i(a: &mut Row, b: &mut Row, w: Complex64) {
        use core::arch::wasm32::{f64x2_add, f64x2_sub};
        let [tr, ti] = Row::times(b, w);
        let [pr, pi] = a.0;
        a.0 = [f64x2_sub(pr, ti), f64x2_add(pi, tr)];
        b.0 = [f64x2_add(pr, ti), f64x2_sub(pi, tr)];
    }

    #[inline(always)]
    fn add_sub(a: &mut Row, b: &mut Row) {
        use core::arch::wasm32::{f64x2_add, f64x2_sub};
        let ([pr, pi], [br, bi]) = (a.0, b.0);
        a.0 = [f64x2_add(pr, br), f64x2_add(pi, bi)];
        b.0 = [f64x2_sub(pr, br), f64x2_sub(pi, bi)];
    }

    #[inline(always)]
    fn add_sub_i(a: &mut Row, b: &mut Row) {
        use core::arch::wasm32::{f64x2_add, f64x2_sub};
        let ([pr, pi], [br, bi]) = (a.0, b.0);
        a.0 = [f64x2_sub(pr, bi), f64x2_add(pi, br)];
        b.0 = [f64x2_add(pr, bi), f64x2_sub(pi, br)];
    }
}

fn factorise(mut n: usize) -> Vec<usize> {
    let mut f = Vec::new();
    let mut p = 2;
    while n > 1 {
        while n % p == 0 {
            f.push(p);
            n /= p;
        }
        p += 1;
        if p * p > n && n > 1 {
            f.push(n);
            break;
        }
    }
    f
}

/// Smallest 2-, 3- and 5-smooth number at least `n`: sizes the mixed-radix path handles well.
pub fn smooth_at_least(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3, 5] {
            while r % p == 0 {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn direct(x: &[Complex64]) -> Vec<Complex64> {
        let n = x.len();
        (0..n)
            .map(|j| {
                (0..n)
                    .map(|k| {
                        let a = 2.0 * PI * (j * k % n) as f64 / n as f64;
                        x[k] * Complex64::new(a.cos(), a.sin())
                    })
                    .sum()
            })
            .collect()
    }

    #[test]
    fn matches_the_direct_sum_for_smooth_prime_and_power_of_two_sizes() {
        for n in [1, 2, 8, 64, 12, 45, 60, 7, 49, 100] {
            let x: Vec<Complex64> = (0..n)
                .map(|k| Complex64::new((k as f64 * 0.37).sin(), (k as f64 * 1.3).cos()))
                .collect();
            let mut y = x.clone();
            Synthesis::new(n).run(&mut y);
            let z = direct(&x);
            for j in 0..n {
                assert!((y[j] - z[j]).norm() < 1e-10 * n as f64, "n = {n}, j = {j}");
            }
        }
    }

    #[test]
    fn the_lane_transform_gives_each_lane_the_bits_of_the_single_one() {
        const ROW: usize = 2 * LANES;
        for (n, nonzero) in [
            (1, 1),
            (2, 1),
            (8, 3),
            (64, 64),
            (1024, 200),
            (1024, 1),
            (256, 65),
            (32, 17),
            (2, 2),
            (4, 3),
            (16, 5),
            // Quarter 1 of the first pass zero in some blocks, quarter 3 in more.
            (16, 9),
            (64, 40),
        ] {
            let plan = Synthesis::new(n);
            let x = |l: usize, k: usize| {
                Complex64::new(
                    ((k * 7 + l) as f64 * 0.37).sin(),
                    ((k + 3 * l) as f64 * 1.3).cos(),
                )
            };
            let mut coef = vec![0.0; nonzero * ROW];
            for k in 0..nonzero {
                for l in 0..LANES {
                    coef[k * ROW + l] = x(l, k).re;
                    coef[k * ROW + LANES + l] = x(l, k).im;
                }
            }
            let mut out = vec![f64::NAN; n * ROW];
            plan.run_lanes(&coef, nonzero, &mut out);
            for l in 0..LANES {
                let mut one: Vec<Complex64> = (0..n)
                    .map(|k| {
                        if k < nonzero {
                            x(l, k)
                        } else {
                            Complex64::default()
                        }
                    })
                    .collect();
                plan.run(&mut one);
                for j in 0..n {
                    let got = Complex64::new(out[j * ROW + l], out[j * ROW + LANES + l]);
                    // Equal as numbers: a skipped butterfly with a zero partner may only
                    // differ in the sign of a zero.
                    assert!(
                        got == one[j],
                        "n = {n}, lane {l}, j = {j}: {got} vs {}",
                        one[j]
                    );
                }
            }
        }
    }

    #[test]
    fn a_twiddle_a_quarter_on_is_the_earlier_one_turned_by_i_and_agrees_with_libm() {
        for n in [4usize, 8, 12, 20, 1024, 4096] {
            let plan = Synthesis::new(n);
            for k in 0..n {
                let a = 2.0 * PI * k as f64 / n as f64;
                let t = plan.twiddle[k];
                // libm's own value carries the rounding of its angle, up to 2π ε ≈ 7e-16.
                assert!(
                    (t.re - libm::cos(a)).abs() <= 1e-15 && (t.im - libm::sin(a)).abs() <= 1e-15,
                    "n {n}, k {k}: {t}"
                );
                if k + n / 4 < n {
                    let later = plan.twiddle[k + n / 4];
                    assert_eq!(
                        (later.re.to_bits(), later.im.to_bits()),
                        ((-t.im).to_bits(), t.re.to_bits()),
                        "n {n}, k {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn smooth_sizes() {
        assert_eq!(smooth_at_least(5101), 5120);
        assert_eq!(smooth_at_least(7), 8);
        assert_eq!(smooth_at_least(1), 1);
    }
}
