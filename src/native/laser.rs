//! The Gaussian laser of Eq. 12 (Wang et al. 2018) with its beam caustic:
//!
//! `S_l = 2 eta P / (pi R_l^2) exp(-2 ((x - X_l)^2 + (y - Y_l)^2) / R_l^2)`,
//! `R_l^2 = R0^2 + (lambda / (pi R0) (z - z_f))^2`.
//!
//! Two ways to put it into cells: the paper's `|grad alpha| S_l` on every
//! interface cell (`Deposition::Interface`), or all of it into the first cell
//! from the top whose metal fraction reaches one half (`Deposition::FirstHit`).

use crate::scene::schema::Deposition;

/// Beam optics, fixed for a run.
#[derive(Debug, Clone, Copy)]
pub struct Beam {
    /// R0, 1/e^2 radius at focus, m.
    pub radius: f64,
    /// eta, absorbed fraction.
    pub absorptivity: f64,
    /// lambda, m.
    pub wavelength: f64,
    /// z_f, m.
    pub focus_height: f64,
    /// Where the heat goes.
    pub deposition: Deposition,
}

/// Radius beyond which the Gaussian is cut, in units of R_l
/// (exp(-2 * 4^2) = 1.3e-14 of the peak).
pub const CUT_RADII: f64 = 4.0;

impl Beam {
    /// R_l(z)^2, m2.
    #[inline]
    pub fn radius_sq(&self, z: f64) -> f64 {
        let r0 = self.radius;
        let zr = self.wavelength / (std::f64::consts::PI * r0) * (z - self.focus_height);
        r0 * r0 + zr * zr
    }

    /// Absorbed surface flux S_l at (x, y, z) for a beam of `power` W centred at `centre`, W/m2.
    #[inline]
    pub fn flux(&self, power: f64, centre: [f64; 2], x: f64, y: f64, z: f64) -> f64 {
        let r2 = self.radius_sq(z);
        let d2 = (x - centre[0]).powi(2) + (y - centre[1]).powi(2);
        2.0 * self.absorptivity * power / (std::f64::consts::PI * r2) * (-2.0 * d2 / r2).exp()
    }

    /// Largest R_l over heights [z0, z1], m.
    pub fn max_radius(&self, z0: f64, z1: f64) -> f64 {
        self.radius_sq(z0).max(self.radius_sq(z1)).sqrt()
    }
}
