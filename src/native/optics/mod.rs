//! Ray-traced Fresnel absorption of the laser on the reconstructed metal
//! surface (docs/physics.md#ray-traced-fresnel-absorption).
//!
//! - [`fresnel`]: unpolarised Fresnel absorptance of a metal with complex
//!   index `n + i k` (Born & Wolf sec. 14.2).
//! - [`trace`]: rays marched cell by cell (Amanatides & Woo 1987) through the
//!   metal fraction, hitting the PLIC plane of mixed cells (Youngs normal,
//!   plane constant from [`crate::native::vof::plic3d`]) or the entry face of
//!   full cells, absorbing `A(theta)` and reflecting specularly.
//! - [`rays`]: equal-power rays sampled from the Gaussian beam of
//!   [`crate::native::laser::Beam`], on straight skew lines that follow its
//!   caustic.
//!
//! Pure functions, no I/O.

pub mod fresnel;
pub mod rays;
pub mod trace;

#[cfg(test)]
mod tests;

pub use fresnel::{fresnel_absorptance, fresnel_reflectance, RefractiveIndex, TITANIUM_1070NM};
pub use rays::beam_rays;
pub use trace::{trace, Ray, TraceLedger, TraceSettings};

/// How the energy equation absorbs the laser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Absorption {
    /// The beam's constant absorptivity times the Gaussian flux (Eq. 12),
    /// put into cells by its `Deposition`.
    Constant,
    /// `rays` rays of the beam ([`beam_rays`]) traced from the top of the
    /// box onto the surface ([`trace`]).
    Fresnel {
        /// The metal's complex index at the wavelength.
        index: RefractiveIndex,
        /// Rays per step.
        rays: usize,
        /// Bounce limit and tolerances.
        settings: TraceSettings,
    },
}

/// Errors of the optics: inputs that cannot be traced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OpticsError {
    /// An array does not match the grid.
    #[error("{what}: expected length {expected}, got {got}")]
    SizeMismatch {
        /// Which array.
        what: &'static str,
        /// Expected length (cells of the grid).
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The grid has no cells or a cell size that is not positive and finite.
    #[error("grid {nx} x {ny} x {nz} with cell size {cell_size} m cannot be traced")]
    BadGrid {
        /// Cells in x.
        nx: usize,
        /// Cells in y.
        ny: usize,
        /// Cells in z.
        nz: usize,
        /// Cell edge, m.
        cell_size: f64,
    },
    /// The refractive index is not physical.
    #[error("refractive index n = {n}, k = {k}: need n > 0 and k >= 0, finite")]
    InvalidIndex {
        /// Real part.
        n: f64,
        /// Extinction coefficient.
        k: f64,
    },
    /// A trace setting is out of range.
    #[error("trace setting {name} = {value}: {why}")]
    InvalidSetting {
        /// Which setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The range it must lie in.
        why: &'static str,
    },
    /// A ray cannot be traced.
    #[error("ray {index}: {why}")]
    InvalidRay {
        /// Position in the ray list.
        index: usize,
        /// What is wrong.
        why: &'static str,
    },
}
