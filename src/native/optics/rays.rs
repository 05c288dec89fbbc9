//! Rays sampled from the Gaussian beam of [`Beam`] with its caustic.
//!
//! Profile: at height `z` the beam's intensity is
//! `I(r) = 2 P / (pi R(z)^2) exp(-2 r^2 / R(z)^2)` with
//! `R(z)^2 = R0^2 + theta^2 (z - z_f)^2`, `theta = lambda / (pi R0)`
//! ([`Beam::radius_sq`]; Siegman, *Lasers*, 1986, ch. 17). Each ray carries
//! `P / count`; ray `i` sits at the fraction `u_i = (i + 1/2) / count` of the
//! power inside the cut radius `r_c = CUT_RADII R(z_top)`, so its radius is
//! the inverse of the truncated cumulative power,
//! `r_i = R sqrt(-ln(1 - u_i (1 - exp(-2 r_c^2 / R^2))) / 2)`, and its
//! azimuth `psi_i = i pi (3 - sqrt 5)` (the golden angle): a deterministic
//! low-discrepancy (Vogel spiral) sampling, equal power per ray.
//!
//! Caustic: the hyperboloid `r = rho R(z)` is ruled by straight lines, the
//! skew rays
//! `x(s) = rho (R0 cos phi - h theta s sin phi, R0 sin phi + h theta s cos phi)`,
//! `z = z_f + s`, for which `|x(s)| = rho sqrt(R0^2 + theta^2 s^2) = rho R(z)`
//! exactly (`h = +-1` the handedness). A ray that starts at radius
//! `r = rho R(z_top)` at azimuth `psi` is put on the generator through that
//! point (`phi = psi - atan2(h theta s_top, R0)`), so at every height `z`
//! it lies at radius `r R(z) / R(z_top)`: the ray bundle reproduces the
//! Gaussian profile with the caustic's radius at every height, converging
//! to the waist `R0` at `z_f` and diverging below it, with no focal point.
//! Odd and even rays take opposite handedness so the bundle carries no net
//! twist. The rays are straight, so geometric optics holds (no diffraction
//! inside the grid beyond what the caustic encodes).

use super::trace::Ray;
use crate::mesh::vector::{norm, v3};
use crate::native::laser::{Beam, CUT_RADII};

/// `count` rays of `power / count` W each, starting at height `z_top` (m)
/// and heading down along the beam's caustic, centred at `centre` (x, y, m).
/// See the module docs for the sampling and the ray model.
pub fn beam_rays(beam: &Beam, power: f64, centre: [f64; 2], z_top: f64, count: usize) -> Vec<Ray> {
    if count == 0 {
        return Vec::new();
    }
    let r0 = beam.radius;
    let theta = beam.wavelength / (std::f64::consts::PI * r0);
    let s_top = z_top - beam.focus_height;
    let r_top = beam.radius_sq(z_top).sqrt();
    let cut = 1.0 - (-2.0 * CUT_RADII * CUT_RADII).exp();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let w = power / count as f64;
    (0..count)
        .map(|i| {
            let u = (i as f64 + 0.5) / count as f64;
            let rho = (-0.5 * (-u * cut).ln_1p()).sqrt();
            let psi = i as f64 * golden;
            let hand = if i % 2 == 0 { 1.0 } else { -1.0 };
            let phi = psi - (hand * theta * s_top).atan2(r0);
            let r = rho * r_top;
            let origin = [centre[0] + r * psi.cos(), centre[1] + r * psi.sin(), z_top];
            // d/ds of the generator is rho h theta (-sin phi, cos phi, 1 / (rho h theta)); heading down: minus it.
            let g = rho * hand * theta;
            let dir = [g * phi.sin(), -g * phi.cos(), -1.0];
            Ray { origin, direction: (v3(dir) / norm(dir)).into(), power: w }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::schema::Deposition;

    fn beam() -> Beam {
        Beam {
            radius: 40e-6,
            absorptivity: 0.4,
            wavelength: 1.07e-6,
            focus_height: 1.0e-4,
            deposition: Deposition::FirstHit,
        }
    }

    #[test]
    fn rays_carry_the_power_and_follow_the_caustic() {
        let b = beam();
        let (z_top, n) = (3.0e-3, 20_000);
        let rays = beam_rays(&b, 200.0, [1e-4, 2e-4], z_top, n);
        assert_eq!(rays.len(), n);
        let total: f64 = rays.iter().map(|r| r.power).sum();
        assert!((total - 200.0).abs() < 1e-12 * 200.0);
        let r_top = b.radius_sq(z_top).sqrt();
        let mut worst: f64 = 0.0;
        for z in [2.0e-3, 1.0e-4, -1.5e-3] {
            let rz = b.radius_sq(z).sqrt();
            let mut m2 = 0.0;
            for r in &rays {
                assert!(r.direction[2] < 0.0);
                assert!((r.direction.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-15);
                let t = (z - z_top) / r.direction[2];
                let x = r.origin[0] + t * r.direction[0] - 1e-4;
                let y = r.origin[1] + t * r.direction[1] - 2e-4;
                let r_at = x.hypot(y);
                let r_start = (r.origin[0] - 1e-4).hypot(r.origin[1] - 2e-4);
                worst = worst.max((r_at - r_start * rz / r_top).abs() / rz);
                m2 += r.power * r_at * r_at;
            }
            // Second moment of the Gaussian: <r^2> = R^2 / 2.
            let rel = (m2 / total) / (0.5 * rz * rz) - 1.0;
            println!("z = {z:e}: <r^2> / (R^2 / 2) - 1 = {rel:.2e}");
            assert!(rel.abs() < 1e-3, "second moment off by {rel}");
        }
        println!("caustic: worst |r(z) - r R(z) / R(z_top)| / R(z) = {worst:.2e}");
        // Round-off of the straight-line extrapolation over 4.5 mm.
        assert!(worst < 1e-10);
        assert!(beam_rays(&b, 1.0, [0.0; 2], z_top, 0).is_empty());
    }
}
