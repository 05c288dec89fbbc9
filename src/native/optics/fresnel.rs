//! Fresnel reflectance and absorptance of an absorbing medium (a metal with
//! complex refractive index `N = n + i k`) for light arriving from vacuum or a
//! gas (index 1), after Born & Wolf, *Principles of Optics* (7th ed.),
//! sec. 14.2, in the real form used in laser processing (Bergström, Powell &
//! Kaplan 2007, Appl. Surf. Sci. 253:5017, eqs. 4-7):
//!
//! ```text
//! X   = n^2 - k^2 - sin^2 theta
//! a^2 = (sqrt(X^2 + 4 n^2 k^2) + X) / 2,   b^2 = (sqrt(X^2 + 4 n^2 k^2) - X) / 2
//! R_s = ((a - cos)^2 + b^2) / ((a + cos)^2 + b^2)
//! R_p = R_s ((a - sin tan)^2 + b^2) / ((a + sin tan)^2 + b^2)
//! A   = 1 - (R_s + R_p) / 2                      (unpolarised)
//! ```
//!
//! `a + i b = sqrt(N^2 - sin^2 theta)` (principal root). `R_p` is evaluated with
//! numerator and denominator multiplied by `cos^2`,
//! `((a cos - sin^2)^2 + b^2 cos^2) / ((a cos + sin^2)^2 + b^2 cos^2)`, which
//! has no singularity at grazing incidence, and the smaller of `a^2`, `b^2` is
//! taken as `2 n^2 k^2 / (sqrt(..) + |X|)` so that neither cancels. Whatever is
//! not reflected counts as absorbed (an opaque medium: no transmission).

use super::OpticsError;

/// Complex refractive index `n + i k` of the metal (the gas side is 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefractiveIndex {
    /// Real part n (> 0).
    pub n: f64,
    /// Extinction coefficient k (>= 0).
    pub k: f64,
}

/// Titanium at 1.07 um: Ordal et al. (1988), Appl. Opt. 27:1203, as tabulated
/// in the refractiveindex.info database (`main/Ti/nk/Ordal.yml`, public
/// domain): n = 3.4440, k = 3.2990 at 1.05 um and n = 3.5179, k = 3.3610 at
/// 1.11 um, linearly interpolated to 1.07 um (n = 3.4687, k = 3.3197) and
/// rounded. Room temperature; normal-incidence absorptance 0.4477.
pub const TITANIUM_1070NM: RefractiveIndex = RefractiveIndex { n: 3.47, k: 3.32 };

impl RefractiveIndex {
    /// A checked index: `n > 0`, `k >= 0`, both finite.
    pub fn new(n: f64, k: f64) -> Result<RefractiveIndex, OpticsError> {
        let idx = RefractiveIndex { n, k };
        idx.check()?;
        Ok(idx)
    }

    /// Whether the index is physical (`n > 0`, `k >= 0`, finite).
    pub fn check(&self) -> Result<(), OpticsError> {
        if self.n.is_finite() && self.k.is_finite() && self.n > 0.0 && self.k >= 0.0 {
            Ok(())
        } else {
            Err(OpticsError::InvalidIndex { n: self.n, k: self.k })
        }
    }
}

/// `(a, b)` with `a + i b = sqrt(N^2 - sin^2 theta)`, both >= 0.
fn ab(index: RefractiveIndex, sin2: f64) -> (f64, f64) {
    let (n, k) = (index.n, index.k);
    let x = n * n - k * k - sin2;
    let y = 2.0 * n * k;
    let root = x.hypot(y);
    // The larger of a^2, b^2 directly, the smaller from a^2 b^2 = n^2 k^2.
    let (a2, b2) = if x >= 0.0 {
        let a2 = 0.5 * (root + x);
        (a2, if a2 > 0.0 { 0.25 * y * y / a2 } else { 0.0 })
    } else {
        let b2 = 0.5 * (root - x);
        (if b2 > 0.0 { 0.25 * y * y / b2 } else { 0.0 }, b2)
    };
    (a2.sqrt(), b2.sqrt())
}

/// Fresnel power reflectances `(R_s, R_p)` at incidence cosine
/// `cos_incidence` (clamped to [0, 1]; 1 is normal incidence, 0 grazing).
pub fn fresnel_reflectance(index: RefractiveIndex, cos_incidence: f64) -> (f64, f64) {
    let c = if cos_incidence.is_nan() { 0.0 } else { cos_incidence.clamp(0.0, 1.0) };
    let s2 = (1.0 - c * c).max(0.0);
    let (a, b) = ab(index, s2);
    let b2 = b * b;
    let rs = ((a - c).powi(2) + b2) / ((a + c).powi(2) + b2);
    let cc = c * c;
    let rp = rs * ((a * c - s2).powi(2) + b2 * cc) / ((a * c + s2).powi(2) + b2 * cc);
    (rs, rp)
}

/// Unpolarised absorptance `A = 1 - (R_s + R_p) / 2` at incidence cosine
/// `cos_incidence` (clamped to [0, 1]). Zero at grazing incidence; at normal
/// incidence `1 - ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2)`.
pub fn fresnel_absorptance(index: RefractiveIndex, cos_incidence: f64) -> f64 {
    let (rs, rp) = fresnel_reflectance(index, cos_incidence);
    (1.0 - 0.5 * (rs + rp)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sqrt(z)` of a complex number (principal branch), independent of `ab`.
    fn csqrt(re: f64, im: f64) -> (f64, f64) {
        let r = re.hypot(im);
        let a = (0.5 * (r + re)).sqrt();
        let b = (0.5 * (r - re)).sqrt();
        (a, if im < 0.0 { -b } else { b })
    }

    /// Complex-amplitude Fresnel coefficients `r_s = (cos - w) / (cos + w)`,
    /// `r_p = (N^2 cos - w) / (N^2 cos + w)`, `w = sqrt(N^2 - sin^2)`.
    fn direct(idx: RefractiveIndex, c: f64) -> (f64, f64) {
        let s2 = 1.0 - c * c;
        let (n2r, n2i) = (idx.n * idx.n - idx.k * idx.k, 2.0 * idx.n * idx.k);
        let (wr, wi) = csqrt(n2r - s2, n2i);
        let abs2 = |r: f64, i: f64| r * r + i * i;
        let rs = abs2(c - wr, -wi) / abs2(c + wr, wi);
        let (pr, pi) = (n2r * c, n2i * c);
        let rp = abs2(pr - wr, pi - wi) / abs2(pr + wr, pi + wi);
        (rs, rp)
    }

    #[test]
    fn normal_incidence_matches_the_closed_form() {
        let mut worst: f64 = 0.0;
        for &(n, k) in &[(3.47, 3.32), (1.5, 0.0), (0.3, 7.0), (2.9, 4.1), (1.0, 0.0), (0.05, 12.0)] {
            let idx = RefractiveIndex::new(n, k).unwrap();
            let exact = 1.0 - ((n - 1.0f64).powi(2) + k * k) / ((n + 1.0f64).powi(2) + k * k);
            let err = (fresnel_absorptance(idx, 1.0) - exact).abs();
            worst = worst.max(err);
            let (rs, rp) = fresnel_reflectance(idx, 1.0);
            assert!((rs - rp).abs() < 1e-15, "s and p coincide at normal incidence");
        }
        println!("normal incidence: worst |A - closed form| = {worst:.2e}");
        assert!(worst < 1e-14);
    }

    #[test]
    fn grazing_incidence_absorbs_nothing() {
        for idx in [TITANIUM_1070NM, RefractiveIndex { n: 0.3, k: 7.0 }, RefractiveIndex { n: 1.5, k: 0.0 }] {
            assert_eq!(fresnel_absorptance(idx, 0.0), 0.0);
            assert!(fresnel_absorptance(idx, 1e-9) < 1e-7);
            // Out-of-range cosines are clamped.
            assert_eq!(fresnel_absorptance(idx, -0.5), 0.0);
            assert_eq!(fresnel_absorptance(idx, 1.5), fresnel_absorptance(idx, 1.0));
        }
    }

    #[test]
    fn dielectric_has_no_p_reflection_at_brewster() {
        for n in [1.33, 1.5, 2.4, 3.47] {
            let idx = RefractiveIndex::new(n, 0.0).unwrap();
            let c = 1.0 / (1.0f64 + n * n).sqrt(); // tan theta_B = n
            let (rs, rp) = fresnel_reflectance(idx, c);
            println!("n = {n}: R_p(Brewster) = {rp:.2e}, R_s = {rs:.4}");
            assert!(rp < 1e-15, "R_p = {rp}");
            // R_s at Brewster: ((n^2 - 1) / (n^2 + 1))^2.
            let rs_exact = ((n * n - 1.0) / (n * n + 1.0)).powi(2);
            assert!((rs - rs_exact).abs() < 1e-14);
        }
    }

    #[test]
    fn agrees_with_complex_amplitudes_at_every_angle() {
        let mut worst: f64 = 0.0;
        for idx in [TITANIUM_1070NM, RefractiveIndex { n: 0.3, k: 7.0 }, RefractiveIndex { n: 1.5, k: 0.0 }] {
            for i in 0..=90 {
                let c = (i as f64).to_radians().cos();
                let (rs, rp) = fresnel_reflectance(idx, c);
                let (ds, dp) = direct(idx, c);
                worst = worst.max((rs - ds).abs()).max((rp - dp).abs());
            }
        }
        println!("against complex amplitudes: worst |dR| = {worst:.2e}");
        assert!(worst < 1e-13);
    }

    /// Titanium (Ordal 1988, 1.07 um) by hand:
    /// normal: R = (2.47^2 + 3.32^2) / (4.47^2 + 3.32^2) = 17.1233 / 31.0033,
    /// A = 4 n / 31.0033 = 13.88 / 31.0033 = 0.447694.
    /// 60 deg: sin^2 = 3/4, X = 12.0409 - 11.0224 - 0.75 = 0.2685,
    /// 4 n^2 k^2 = 530.8785, root = 23.04236, a^2 = 11.65543, b^2 = 11.38693,
    /// a = 3.414005, b = 3.374453; R_s = (2.914005^2 + b^2) / (3.914005^2 + b^2)
    /// = 19.87836 / 26.70637 = 0.744330; sin tan = 1.5:
    /// R_p = R_s (1.914005^2 + b^2) / (4.914005^2 + b^2) = R_s 15.05035 / 35.53438
    /// = 0.315256; A = 1 - (0.744330 + 0.315256) / 2 = 0.470207.
    #[test]
    fn titanium_matches_the_hand_calculation() {
        let a0 = fresnel_absorptance(TITANIUM_1070NM, 1.0);
        let a60 = fresnel_absorptance(TITANIUM_1070NM, 0.5);
        println!("Ti 1.07 um: A(0) = {a0:.6}, A(60) = {a60:.6}");
        assert!((a0 - 0.447694).abs() < 1e-6, "A(0) = {a0}");
        assert!((a60 - 0.470207).abs() < 1e-6, "A(60) = {a60}");
    }
}
