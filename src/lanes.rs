//! A vector of [`LANES`] f64 lanes, for the loops that take several harmonics at once (one
//! per lane, every lane through the same operations): natively an array, which LLVM compiles
//! to one AVX2 register where the caller enables AVX2; in wasm two `simd128` registers, two
//! lanes each, written with the intrinsics.
//!
//! Hand-written because of the bits: each operation is the scalar IEEE operation lane by lane
//! (no fused multiply-add, no reordering), so a lane's result does not depend on the width,
//! and wasm and native agree. In wasm, LLVM left about half of the solve's portable array
//! arithmetic scalar, with its arrays in linear memory; the intrinsics keep every value in
//! vector registers, and the two registers of a value give V8's code two independent chains
//! (one register per value, two lanes at a time, was slower).

use crate::fft::LANES;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// One value per lane.
#[derive(Clone, Copy, Debug)]
pub struct Lanes(
    #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))] [core::arch::wasm32::v128; 2],
    #[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))] [f64; Lanes::WIDTH],
);

impl Lanes {
    /// Lanes in one value: [`LANES`], as many as a lane group of the FFT has.
    pub const WIDTH: usize = LANES;

    /// Bit `l` set where lane `l` is above `floor` and at least `prev` and `next`.
    #[inline(always)]
    pub fn peak_bits(self, floor: Lanes, prev: Lanes, next: Lanes) -> u32 {
        #[cfg(target_arch = "x86_64")]
        {
            self.peak_bits_sse2(floor, prev, next)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self.gt(floor).and(self.ge(prev)).and(self.ge(next)).bits()
        }
    }
}

/// One flag per lane, from a comparison.
#[derive(Clone, Copy, Debug)]
pub struct Mask(
    #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))] [core::arch::wasm32::v128; 2],
    #[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))] [bool; Lanes::WIDTH],
);

#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
mod imp {
    use super::{Lanes, Mask, LANES};
    use core::arch::wasm32::*;

    // Two registers of two lanes each.
    const _: () = assert!(LANES == 4);

    #[inline(always)]
    fn each(a: [v128; 2], b: [v128; 2], f: impl Fn(v128, v128) -> v128) -> [v128; 2] {
        [f(a[0], b[0]), f(a[1], b[1])]
    }

    impl Lanes {
        #[inline(always)]
        pub fn splat(x: f64) -> Lanes {
            Lanes([f64x2_splat(x); 2])
        }

        /// Lanes from the first [`Lanes::WIDTH`] entries of `s`.
        #[inline(always)]
        pub fn load(s: &[f64]) -> Lanes {
            assert!(s.len() >= Lanes::WIDTH);
            // SAFETY: the loads lie within `s`, checked above; wasm loads need no alignment.
            unsafe {
                Lanes([
                    v128_load(s.as_ptr().cast()),
                    v128_load(s.as_ptr().add(2).cast()),
                ])
            }
        }

        /// Stores the lanes into the first [`Lanes::WIDTH`] entries of `s`.
        #[inline(always)]
        pub fn store(self, s: &mut [f64]) {
            assert!(s.len() >= Lanes::WIDTH);
            // SAFETY: the stores lie within `s`, checked above; wasm stores need no alignment.
            unsafe {
                v128_store(s.as_mut_ptr().cast(), self.0[0]);
                v128_store(s.as_mut_ptr().add(2).cast(), self.0[1]);
            }
        }

        #[inline(always)]
        pub fn abs(self) -> Lanes {
            Lanes(self.0.map(|a| f64x2_abs(a)))
        }

        /// `x` where `x > self`, else `self`, lane by lane (`f64x2.pmax`, whose definition
        /// this is).
        #[inline(always)]
        pub fn max_with(self, x: Lanes) -> Lanes {
            Lanes(each(self.0, x.0, |a, b| f64x2_pmax(a, b)))
        }

        #[inline(always)]
        pub fn to_array(self) -> [f64; Lanes::WIDTH] {
            let [a, b] = self.0;
            [
                f64x2_extract_lane::<0>(a),
                f64x2_extract_lane::<1>(a),
                f64x2_extract_lane::<0>(b),
                f64x2_extract_lane::<1>(b),
            ]
        }

        #[inline(always)]
        pub fn gt(self, other: Lanes) -> Mask {
            Mask(each(self.0, other.0, |a, b| f64x2_gt(a, b)))
        }

        #[inline(always)]
        pub fn ge(self, other: Lanes) -> Mask {
            Mask(each(self.0, other.0, |a, b| f64x2_ge(a, b)))
        }

        #[inline(always)]
        pub fn eq(self, other: Lanes) -> Mask {
            Mask(each(self.0, other.0, |a, b| f64x2_eq(a, b)))
        }

        #[inline(always)]
        pub(super) fn add(self, o: Lanes) -> Lanes {
            Lanes(each(self.0, o.0, |a, b| f64x2_add(a, b)))
        }
        #[inline(always)]
        pub(super) fn sub(self, o: Lanes) -> Lanes {
            Lanes(each(self.0, o.0, |a, b| f64x2_sub(a, b)))
        }
        #[inline(always)]
        pub(super) fn mul(self, o: Lanes) -> Lanes {
            Lanes(each(self.0, o.0, |a, b| f64x2_mul(a, b)))
        }
        #[inline(always)]
        pub(super) fn div(self, o: Lanes) -> Lanes {
            Lanes(each(self.0, o.0, |a, b| f64x2_div(a, b)))
        }
        #[inline(always)]
        pub(super) fn neg(self) -> Lanes {
            Lanes(self.0.map(|a| f64x2_neg(a)))
        }
    }

    impl Mask {
        #[inline(always)]
        pub fn none() -> Mask {
            Mask([u64x2_splat(0); 2])
        }
        #[inline(always)]
        pub fn or(self, o: Mask) -> Mask {
            Mask(each(self.0, o.0, |a, b| v128_or(a, b)))
        }
        #[inline(always)]
        pub fn and(self, o: Mask) -> Mask {
            Mask(each(self.0, o.0, |a, b| v128_and(a, b)))
        }
        /// The lanes flagged here and not in `o`.
        #[inline(always)]
        pub fn and_not(self, o: Mask) -> Mask {
            Mask(each(self.0, o.0, |a, b| v128_andnot(a, b)))
        }
        /// Whether any lane is flagged.
        #[inline(always)]
        pub fn any(self) -> bool {
            v128_any_true(v128_or(self.0[0], self.0[1]))
        }
        /// Bit `l` set where lane `l` is flagged.
        #[inline(always)]
        pub fn bits(self) -> u32 {
            i64x2_bitmask(self.0[0]) as u32 | (i64x2_bitmask(self.0[1]) as u32) << 2
        }
        /// `a` on the flagged lanes, `b` on the others.
        #[inline(always)]
        pub fn select(self, a: Lanes, b: Lanes) -> Lanes {
            let [m0, m1] = self.0;
            Lanes([
                v128_bitselect(a.0[0], b.0[0], m0),
                v128_bitselect(a.0[1], b.0[1], m1),
            ])
        }
    }
}

#[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))]
mod imp {
    use super::{Lanes, Mask};
    use std::array::from_fn;

    impl Lanes {
        #[inline(always)]
        pub fn splat(x: f64) -> Lanes {
            Lanes([x; Lanes::WIDTH])
        }

        /// Lanes from the first [`Lanes::WIDTH`] entries of `s`.
        #[inline(always)]
        pub fn load(s: &[f64]) -> Lanes {
            let lanes: &[f64; Lanes::WIDTH] = s[..Lanes::WIDTH].try_into().expect("WIDTH entries");
            Lanes(*lanes)
        }

        /// Stores the lanes into the first [`Lanes::WIDTH`] entries of `s`.
        #[inline(always)]
        pub fn store(self, s: &mut [f64]) {
            s[..Lanes::WIDTH].copy_from_slice(&self.0);
        }

        #[inline(always)]
        pub fn abs(self) -> Lanes {
            Lanes(self.0.map(f64::abs))
        }

        /// `x` where `x > self`, else `self`, lane by lane.
        #[inline(always)]
        pub fn max_with(self, x: Lanes) -> Lanes {
            Lanes(from_fn(|l| {
                if x.0[l] > self.0[l] {
                    x.0[l]
                } else {
                    self.0[l]
                }
            }))
        }

        #[inline(always)]
        pub fn to_array(self) -> [f64; Lanes::WIDTH] {
            self.0
        }

        #[inline(always)]
        pub fn gt(self, other: Lanes) -> Mask {
            Mask(from_fn(|l| self.0[l] > other.0[l]))
        }

        #[inline(always)]
        pub fn ge(self, other: Lanes) -> Mask {
            Mask(from_fn(|l| self.0[l] >= other.0[l]))
        }

        /// [`Lanes::peak_bits`] with SSE2's compares and `movmskpd`, two lanes at a time
        /// (SSE2 is part of x86-64, so no feature test): LLVM turned the portable masks into
        /// bytes and shifted them together one lane at a time, in the window scan's busiest
        /// loop.
        #[cfg(target_arch = "x86_64")]
        #[inline(always)]
        pub(super) fn peak_bits_sse2(self, floor: Lanes, prev: Lanes, next: Lanes) -> u32 {
            use std::arch::x86_64::*;
            let mut bits = 0;
            for h in 0..2 {
                let at = 2 * h..2 * h + 2;
                let [c, f, p, n] = [self, floor, prev, next].map(|x| x.0);
                // SAFETY: each load reads lanes `2h, 2h + 1` of a four-lane array, and SSE2
                // is part of every x86-64 CPU.
                let m = unsafe {
                    let c = _mm_loadu_pd(c[at.clone()].as_ptr());
                    let above = _mm_cmpgt_pd(c, _mm_loadu_pd(f[at.clone()].as_ptr()));
                    let after_prev = _mm_cmpge_pd(c, _mm_loadu_pd(p[at.clone()].as_ptr()));
                    let before_next = _mm_cmpge_pd(c, _mm_loadu_pd(n[at].as_ptr()));
                    _mm_movemask_pd(_mm_and_pd(_mm_and_pd(above, after_prev), before_next))
                };
                bits |= (m as u32) << (2 * h);
            }
            bits
        }

        #[inline(always)]
        pub fn eq(self, other: Lanes) -> Mask {
            Mask(from_fn(|l| self.0[l] == other.0[l]))
        }

        #[inline(always)]
        pub(super) fn add(self, o: Lanes) -> Lanes {
            Lanes(from_fn(|l| self.0[l] + o.0[l]))
        }
        #[inline(always)]
        pub(super) fn sub(self, o: Lanes) -> Lanes {
            Lanes(from_fn(|l| self.0[l] - o.0[l]))
        }
        #[inline(always)]
        pub(super) fn mul(self, o: Lanes) -> Lanes {
            Lanes(from_fn(|l| self.0[l] * o.0[l]))
        }
        #[inline(always)]
        pub(super) fn div(self, o: Lanes) -> Lanes {
            Lanes(from_fn(|l| self.0[l] / o.0[l]))
        }
        #[inline(always)]
        pub(super) fn neg(self) -> Lanes {
            Lanes(from_fn(|l| -self.0[l]))
        }
    }

    impl Mask {
        #[inline(always)]
        pub fn none() -> Mask {
            Mask([false; Lanes::WIDTH])
        }
        #[inline(always)]
        pub fn or(self, o: Mask) -> Mask {
            Mask(from_fn(|l| self.0[l] | o.0[l]))
        }
        #[inline(always)]
        pub fn and(self, o: Mask) -> Mask {
            Mask(from_fn(|l| self.0[l] & o.0[l]))
        }
        /// The lanes flagged here and not in `o`.
        #[inline(always)]
        pub fn and_not(self, o: Mask) -> Mask {
            Mask(from_fn(|l| self.0[l] & !o.0[l]))
        }
        /// Bit `l` set where lane `l` is flagged.
        #[inline(always)]
        pub fn bits(self) -> u32 {
            (0..Lanes::WIDTH).fold(0, |b, l| b | (self.0[l] as u32) << l)
        }
        /// Whether any lane is flagged.
        #[inline(always)]
        pub fn any(self) -> bool {
            // Without a branch per lane: the search for candidate peaks asks it of every row.
            self.0.iter().fold(false, |any, &f| any | f)
        }
        /// `a` on the flagged lanes, `b` on the others.
        #[inline(always)]
        pub fn select(self, a: Lanes, b: Lanes) -> Lanes {
            Lanes(from_fn(|l| if self.0[l] { a.0[l] } else { b.0[l] }))
        }
    }
}

macro_rules! lane_op {
    ($trait:ident, $f:ident, $assign:ident, $fa:ident) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                Lanes::$f(self, o)
            }
        }
        impl $assign for Lanes {
            #[inline(always)]
            fn $fa(&mut self, o: Lanes) {
                *self = Lanes::$f(*self, o);
            }
        }
    };
}
lane_op!(Add, add, AddAssign, add_assign);
lane_op!(Sub, sub, SubAssign, sub_assign);
lane_op!(Mul, mul, MulAssign, mul_assign);
lane_op!(Div, div, DivAssign, div_assign);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        Lanes::neg(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation gives each lane the scalar operation's bits, and the masks pick lanes.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn each_lane_is_the_scalar_operation() {
        let xs: Vec<f64> = (0..8).map(|i| (i as f64 * 0.77 - 2.1) * 1.3e3).collect();
        let ys: Vec<f64> = (0..8).map(|i| 1.0 / (i as f64 + 0.37) - 0.9).collect();
        let (x, y) = (Lanes::load(&xs), Lanes::load(&ys));
        type Scalar = fn(f64, f64) -> f64;
        let cases: [(Lanes, Scalar); 5] = [
            (x + y, |a, b| a + b),
            (x - y, |a, b| a - b),
            (x * y, |a, b| a * b),
            (x / y, |a, b| a / b),
            (-x, |a, _| -a),
        ];
        for (got, op) in cases {
            for (l, g) in got.to_array().into_iter().enumerate() {
                assert_eq!(g.to_bits(), op(xs[l], ys[l]).to_bits(), "lane {l}");
            }
        }
        let (mut stored, neg) = ([0.0; 8], -x);
        neg.abs().max_with(y).store(&mut stored);
        for l in 0..Lanes::WIDTH {
            let a = (-xs[l]).abs();
            let want = if ys[l] > a { ys[l] } else { a };
            assert_eq!(stored[l].to_bits(), want.to_bits(), "lane {l}");
        }
        assert!(x.gt(y).any() && !x.gt(x).any());
        let (above, second) = (x.gt(y), x.eq(Lanes::splat(xs[1])));
        let either = above.or(second).select(x, y).to_array();
        let only_second = second
            .and_not(above)
            .or(Mask::none())
            .select(x, y)
            .to_array();
        for l in 0..Lanes::WIDTH {
            let want = if xs[l] > ys[l] || l == 1 {
                xs[l]
            } else {
                ys[l]
            };
            assert_eq!(either[l], want, "lane {l}");
            let want = if l == 1 && xs[l] <= ys[l] {
                xs[l]
            } else {
                ys[l]
            };
            assert_eq!(only_second[l], want, "lane {l}");
        }
        // `ge` keeps the scalar `>=` (ties and NaN included), `and` both flags, and `bits`
        // puts lane l at bit l.
        let mut zs = ys.clone();
        zs[2] = xs[2];
        zs[3] = f64::NAN;
        let z = Lanes::load(&zs);
        let (at_least, both) = (x.ge(z), x.ge(z).and(second.or(x.gt(y))));
        let want =
            |f: &dyn Fn(usize) -> bool| (0..Lanes::WIDTH).fold(0, |b, l| b | (f(l) as u32) << l);
        assert_eq!(at_least.bits(), want(&|l| xs[l] >= zs[l]));
        assert_eq!(
            both.bits(),
            want(&|l| xs[l] >= zs[l] && (l == 1 || xs[l] > ys[l]))
        );
        assert_eq!(Mask::none().bits(), 0);
    }

    /// `peak_bits` is the scalar test `c > floor && c >= prev && c >= next` at bit `l`, for
    /// every combination of the three comparisons in every lane, ties and NaN included.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn peak_bits_is_the_scalar_peak_test_per_lane() {
        let values = [-1.0, 0.0, 0.5, 1.0, 2.0, f64::NAN];
        let pick = |i: usize, shift: u32| values[(i / 6usize.pow(shift)) % 6];
        for i in 0..6usize.pow(4) {
            let cur: [f64; 4] = std::array::from_fn(|l| pick(i, l as u32));
            let floor: [f64; 4] = std::array::from_fn(|l| pick(i * 7 + l, 1));
            let prev: [f64; 4] = std::array::from_fn(|l| pick(i * 13 + 3 * l, 2));
            let next: [f64; 4] = std::array::from_fn(|l| pick(i * 29 + 5 * l, 3));
            let want = (0..Lanes::WIDTH).fold(0, |b, l| {
                let c = cur[l];
                b | ((c > floor[l] && c >= prev[l] && c >= next[l]) as u32) << l
            });
            let [c, f, p, n] = [cur, floor, prev, next].map(|a| Lanes::load(&a));
            assert_eq!(c.peak_bits(f, p, n), want, "case {i}");
        }
    }
}
