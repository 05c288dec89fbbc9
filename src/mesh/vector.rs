//! Small 3-vector helpers. Every stage stores its vectors as `[f64; 3]`
//! (positions, normals, triangle vertices, the serde formats); the
//! arithmetic goes through `nalgebra::Vector3<f64>`, so these are thin
//! wrappers for code that keeps `[f64; 3]` at hand. Code that chains many
//! operations can use [`v3`] and nalgebra's operators directly.
//!
//! The results are bit for bit those of the written-out formulas (Rust
//! contracts nothing to FMA), which the tests below check:
//! - `+`, `-` and `* s` are componentwise;
//! - nalgebra's `dot` special-cases 3-vectors as `a0 b0 + a1 b1 + a2 b2`,
//!   summed left to right;
//! - `cross` is `[a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0]`;
//! - `norm` is `sqrt(0 + a . a)`: the leading `0 +` changes only a `-0`,
//!   and a sum of squares is never `-0`.
//!
//! Measured against the written-out helpers on the DEM and the ray tracer:
//! no slowdown (docs/performance.md, "Small vectors").

use nalgebra::Vector3;

/// `a` as a nalgebra vector.
#[inline]
pub fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}
/// a - b.
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    (v3(a) - v3(b)).into()
}
/// a . b.
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    v3(a).dot(&v3(b))
}
/// a x b.
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    v3(a).cross(&v3(b)).into()
}
/// a + b.
#[inline]
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    (v3(a) + v3(b)).into()
}
/// s a.
#[inline]
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    (v3(a) * s).into()
}
/// |a|.
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    v3(a).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Values that expose any change of operation order: mixed magnitudes
    /// and signs, signed zeros, subnormals, infinities and NaN.
    fn samples() -> Vec<[f64; 3]> {
        let special =
            [0.0, -0.0, 1.0, -1.0, 1e-310, -3e-320, 1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut out = Vec::new();
        for _ in 0..4000 {
            out.push(std::array::from_fn(|_| {
                let m: f64 = rng.random_range(-1.0..1.0);
                m * 10f64.powi(rng.random_range(-30..30))
            }));
        }
        for &x in &special {
            for &y in &special {
                out.push([x, y, 1.5]);
                out.push([0.25, x, y]);
            }
        }
        out
    }

    fn same(x: f64, y: f64) -> bool {
        x.to_bits() == y.to_bits()
    }

    #[test]
    fn the_nalgebra_forms_give_the_bits_of_the_written_out_formulas() {
        let s = samples();
        for (i, &a) in s.iter().enumerate() {
            let b = s[(i * 7 + 13) % s.len()];
            let c = 0.37 - 1.0e-3 * i as f64;
            let want_dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            let want_cross = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
            let want_norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            assert!(same(dot(a, b), want_dot), "dot {a:?} {b:?}");
            assert!(same(norm(a), want_norm), "norm {a:?}");
            for d in 0..3 {
                assert!(same(sub(a, b)[d], a[d] - b[d]), "sub {a:?} {b:?}");
                assert!(same(add(a, b)[d], a[d] + b[d]), "add {a:?} {b:?}");
                assert!(same(scale(a, c)[d], a[d] * c), "scale {a:?} {c}");
                assert!(same(cross(a, b)[d], want_cross[d]), "cross {a:?} {b:?}");
            }
        }
    }
}
