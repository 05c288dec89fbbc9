//! Prescribed face-velocity fields for the advection benchmarks.
//!
//! The 2-D fields come from a stream function evaluated at cell corners, with
//! the convention `u = -dpsi/dy`, `v = dpsi/dx`: the face-averaged velocity of
//! an x-face is `-(psi(top) - psi(bottom)) / h` and of a y-face
//! `(psi(right) - psi(left)) / h`, so the discrete divergence of every cell
//! telescopes to zero (exactly divergence-free up to round-off; see e.g.
//! Rider & Kothe 1998, J. Comput. Phys. 141:112, section 5). The 3-D LeVeque
//! (1996, SIAM J. Numer. Anal. 33:627) deformation uses exact face integrals of
//! its (separable, divergence-free) velocity, which are divergence-free by the
//! divergence theorem applied to each cell.

use super::VofError;
use crate::mesh::layout::face_index;
use crate::mesh::Grid;
use std::f64::consts::PI;

/// What lies beyond the box faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// The box wraps in every direction; the last face of a row is the same
    /// face as the first (its velocity is taken from the first).
    Periodic,
    /// Walls: the normal velocity on the box faces is zero and the space
    /// beyond is treated as empty (zero-gradient for normals).
    Closed,
}

/// Face-averaged normal velocity on a uniform grid (Arakawa C grid), m/s.
///
/// Layouts: `u` on x-faces, index `i + (nx + 1) * (j + ny * k)` for
/// `i in 0..=nx`; `v` on y-faces, `i + nx * (j + (ny + 1) * k)`; `w` on
/// z-faces, `i + nx * (j + ny * k)` for `k in 0..=nz`; for 2-D grids
/// (`nz = 1`) `w` may be empty (no z motion), which is what
/// [`FaceVelocity::zeros`] and the stream-function fields give.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceVelocity {
    /// x-face velocity, m/s.
    pub u: Vec<f64>,
    /// y-face velocity, m/s.
    pub v: Vec<f64>,
    /// z-face velocity, m/s (empty or all zero for 2-D fields).
    pub w: Vec<f64>,
    /// Boundary treatment the field was built for.
    pub boundary: Boundary,
}

impl FaceVelocity {
    /// A zero field on `grid`.
    pub fn zeros(grid: &Grid, boundary: Boundary) -> FaceVelocity {
        let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
        FaceVelocity {
            u: vec![0.0; (nx + 1) * ny * nz],
            v: vec![0.0; nx * (ny + 1) * nz],
            w: if nz == 1 { Vec::new() } else { vec![0.0; nx * ny * (nz + 1)] },
            boundary,
        }
    }

    /// Index of x-face `i` (left of cell `i`) of row (j, k).
    #[inline]
    pub fn iu(grid: &Grid, i: usize, j: usize, k: usize) -> usize {
        face_index([grid.nx, grid.ny, grid.nz], 0, [i, j, k])
    }

    /// Index of y-face `j` (below cell row `j`) at (i, k).
    #[inline]
    pub fn iv(grid: &Grid, i: usize, j: usize, k: usize) -> usize {
        face_index([grid.nx, grid.ny, grid.nz], 1, [i, j, k])
    }

    /// Index of z-face `k` (below cell layer `k`) at (i, j).
    #[inline]
    pub fn iw(grid: &Grid, i: usize, j: usize, k: usize) -> usize {
        face_index([grid.nx, grid.ny, grid.nz], 2, [i, j, k])
    }

    /// A 2-D field (every z-layer the same, `w = 0`) from the stream function
    /// `psi(x, y)` (m2/s) at cell corners, `u = -dpsi/dy`, `v = dpsi/dx`.
    /// With `Boundary::Closed` the box-face velocities are set to zero (psi
    /// should be constant along the walls for the field to stay
    /// divergence-free; check with [`FaceVelocity::max_divergence`]); with
    /// `Boundary::Periodic` the last face of each row copies the first.
    pub fn from_stream_function(grid: &Grid, boundary: Boundary, psi: impl Fn(f64, f64) -> f64) -> FaceVelocity {
        let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
        let h = grid.cell_size;
        let corner: Vec<f64> = (0..=ny)
            .flat_map(|j| (0..=nx).map(move |i| (i, j)))
            .map(|(i, j)| psi(i as f64 * h, j as f64 * h))
            .collect();
        let c = |i: usize, j: usize| corner[i + (nx + 1) * j];
        let mut f = FaceVelocity::zeros(grid, boundary);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..=nx {
                    f.u[Self::iu(grid, i, j, k)] = -(c(i, j + 1) - c(i, j)) / h;
                }
            }
            for j in 0..=ny {
                for i in 0..nx {
                    f.v[Self::iv(grid, i, j, k)] = (c(i + 1, j) - c(i, j)) / h;
                }
            }
        }
        f.apply_boundary(grid);
        f
    }

    /// Enforce the boundary treatment on the box faces (zero normal velocity
    /// for walls, last face = first face for periodic boxes).
    pub fn apply_boundary(&mut self, grid: &Grid) {
        let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
        for k in 0..nz {
            for j in 0..ny {
                let (a, b) = (Self::iu(grid, 0, j, k), Self::iu(grid, nx, j, k));
                match self.boundary {
                    Boundary::Closed => {
                        self.u[a] = 0.0;
                        self.u[b] = 0.0;
                    }
                    Boundary::Periodic => self.u[b] = self.u[a],
                }
            }
            for i in 0..nx {
                let (a, b) = (Self::iv(grid, i, 0, k), Self::iv(grid, i, ny, k));
                match self.boundary {
                    Boundary::Closed => {
                        self.v[a] = 0.0;
                        self.v[b] = 0.0;
                    }
                    Boundary::Periodic => self.v[b] = self.v[a],
                }
            }
        }
        let wrows = if self.w.is_empty() { 0 } else { ny };
        for j in 0..wrows {
            for i in 0..nx {
                let (a, b) = (Self::iw(grid, i, j, 0), Self::iw(grid, i, j, nz));
                match self.boundary {
                    Boundary::Closed => {
                        self.w[a] = 0.0;
                        self.w[b] = 0.0;
                    }
                    Boundary::Periodic => self.w[b] = self.w[a],
                }
            }
        }
    }

    /// The field as a borrowed view (what the advection schemes read).
    #[inline]
    pub fn view(&self) -> FaceView<'_> {
        FaceView { u: &self.u, v: &self.v, w: &self.w, boundary: self.boundary }
    }

    /// Check the array lengths against `grid`.
    pub fn check(&self, grid: &Grid) -> Result<(), VofError> {
        self.view().check(grid)
    }

    /// Largest |net outflow| of a cell divided by its volume, 1/s.
    pub fn max_divergence(&self, grid: &Grid) -> f64 {
        self.view().max_divergence(grid)
    }

    /// Largest face Courant number `|u| dt / h`.
    pub fn max_courant(&self, grid: &Grid, dt: f64) -> f64 {
        self.view().max_courant(grid, dt)
    }

    /// `out = s * self` (same layout), for time-modulated fields.
    pub fn scaled_into(&self, s: f64, out: &mut FaceVelocity) {
        out.boundary = self.boundary;
        for (dst, src) in [(&mut out.u, &self.u), (&mut out.v, &self.v), (&mut out.w, &self.w)] {
            dst.clear();
            dst.extend(src.iter().map(|x| s * x));
        }
    }
}

/// A face-velocity field borrowed in the [`FaceVelocity`] layout: an owned
/// [`FaceVelocity`] ([`FaceVelocity::view`]) or the flow solver's own face
/// velocities, read in place by the advection schemes without a copy.
#[derive(Debug, Clone, Copy)]
pub struct FaceView<'a> {
    /// x-face velocity, m/s.
    pub u: &'a [f64],
    /// y-face velocity, m/s.
    pub v: &'a [f64],
    /// z-face velocity, m/s (empty for 2-D fields).
    pub w: &'a [f64],
    /// Boundary treatment the field was built for.
    pub boundary: Boundary,
}

impl FaceView<'_> {
    /// Check the array lengths against `grid`.
    pub fn check(&self, grid: &Grid) -> Result<(), VofError> {
        let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
        let w_ok = self.w.len() == nx * ny * (nz + 1) || (nz == 1 && self.w.is_empty());
        if self.u.len() != (nx + 1) * ny * nz || self.v.len() != nx * (ny + 1) * nz || !w_ok {
            return Err(VofError::SizeMismatch {
                what: "face velocity",
                expected: (nx + 1) * ny * nz,
                got: self.u.len(),
            });
        }
        Ok(())
    }

    /// Largest |net outflow| of a cell divided by its volume, 1/s.
    pub fn max_divergence(&self, grid: &Grid) -> f64 {
        let h = grid.cell_size;
        let mut worst: f64 = 0.0;
        for k in 0..grid.nz {
            for j in 0..grid.ny {
                for i in 0..grid.nx {
                    let d = self.u[FaceVelocity::iu(grid, i + 1, j, k)] - self.u[FaceVelocity::iu(grid, i, j, k)]
                        + self.v[FaceVelocity::iv(grid, i, j + 1, k)]
                        - self.v[FaceVelocity::iv(grid, i, j, k)]
                        + if self.w.is_empty() {
                            0.0
                        } else {
                            self.w[FaceVelocity::iw(grid, i, j, k + 1)] - self.w[FaceVelocity::iw(grid, i, j, k)]
                        };
                    worst = worst.max((d / h).abs());
                }
            }
        }
        worst
    }

    /// Largest face Courant number `|u| dt / h`.
    pub fn max_courant(&self, grid: &Grid, dt: f64) -> f64 {
        let m = self.u.iter().chain(self.v).chain(self.w).fold(0.0f64, |m, x| m.max(x.abs()));
        m * dt / grid.cell_size
    }
}

/// A prescribed benchmark flow: a steady spatial field times a time factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Flow {
    /// Solid-body rotation, counter-clockwise, about `centre` with `period`
    /// (s): `psi = omega r^2 / 2` (Zalesak 1979, J. Comput. Phys. 31:335).
    /// The stream function is capped at `r = cap_radius` (zero velocity
    /// beyond) so a closed box keeps psi constant on its walls and the field
    /// stays discretely divergence-free; pick the cap outside the shape.
    SolidRotation {
        /// Rotation centre, m.
        centre: [f64; 2],
        /// One revolution, s.
        period: f64,
        /// Radius beyond which the fluid is at rest, m.
        cap_radius: f64,
    },
    /// LeVeque / Rider-Kothe single (reversed) vortex on the unit box:
    /// `psi = sin^2(pi x) sin^2(pi y) cos(pi t / T) / pi`, so
    /// `u = -sin^2(pi x) sin(2 pi y) cos(pi t/T)`, `v = sin(2 pi x) sin^2(pi y) cos(pi t/T)`
    /// (Rider & Kothe 1998, J. Comput. Phys. 141:112, eq. 31).
    ReversedVortex {
        /// Reversal period T, s (the flow returns the shape at t = T).
        period: f64,
    },
    /// Constant translation, m/s: `psi = v0 x - u0 y`.
    Translation {
        /// (u0, v0), m/s.
        velocity: [f64; 2],
    },
    /// Constant 3-D translation, m/s (uniform face velocities; every cell
    /// is exactly divergence-free).
    Translation3d {
        /// (u0, v0, w0), m/s.
        velocity: [f64; 3],
    },
    /// LeVeque (1996, SIAM J. Numer. Anal. 33:627, section 9) 3-D deformation
    /// on the unit cube: `u = 2 sin^2(pi x) sin(2 pi y) sin(2 pi z) g(t)`,
    /// `v = -sin(2 pi x) sin^2(pi y) sin(2 pi z) g(t)`,
    /// `w = -sin(2 pi x) sin(2 pi y) sin^2(pi z) g(t)`, `g = cos(pi t / T)`.
    Deformation3d {
        /// Reversal period T, s.
        period: f64,
    },
}

impl Flow {
    /// The 2-D stream function (spatial part), m2/s; `None` for 3-D flows.
    pub fn stream_function(&self, x: f64, y: f64) -> Option<f64> {
        match *self {
            Flow::SolidRotation { centre, period, cap_radius } => {
                let omega = 2.0 * PI / period;
                let r2 = ((x - centre[0]).powi(2) + (y - centre[1]).powi(2)).min(cap_radius * cap_radius);
                Some(0.5 * omega * r2)
            }
            Flow::ReversedVortex { .. } => Some((PI * x).sin().powi(2) * (PI * y).sin().powi(2) / PI),
            Flow::Translation { velocity } => Some(velocity[1] * x - velocity[0] * y),
            Flow::Deformation3d { .. } | Flow::Translation3d { .. } => None,
        }
    }

    /// Time factor multiplying the spatial field at time `t` (s).
    pub fn time_factor(&self, t: f64) -> f64 {
        match *self {
            Flow::ReversedVortex { period } | Flow::Deformation3d { period } => (PI * t / period).cos(),
            _ => 1.0,
        }
    }

    /// Whether the field changes in time (the time factor is not 1).
    pub fn is_unsteady(&self) -> bool {
        matches!(self, Flow::ReversedVortex { .. } | Flow::Deformation3d { .. })
    }

    /// The maximum speed used to set the time step (Courant number at the
    /// maximum speed), m/s, on the box `extent` (m): for solid rotation the
    /// speed at the box corner `omega |corner - centre|` as in the OpenFOAM
    /// set-up, 1 for the reversed vortex, |u| for translation (2-D and 3-D),
    /// 2 for the 3-D deformation.
    pub fn max_speed(&self, extent: [f64; 3]) -> f64 {
        match *self {
            Flow::SolidRotation { centre, period, .. } => {
                let dx = centre[0].max(extent[0] - centre[0]);
                let dy = centre[1].max(extent[1] - centre[1]);
                2.0 * PI / period * (dx * dx + dy * dy).sqrt()
            }
            Flow::ReversedVortex { .. } => 1.0,
            Flow::Translation { velocity } => velocity[0].hypot(velocity[1]),
            Flow::Translation3d { velocity } => velocity[0].hypot(velocity[1]).hypot(velocity[2]),
            Flow::Deformation3d { .. } => 2.0,
        }
    }

    /// The spatial face-velocity field on `grid` (multiply by
    /// [`Flow::time_factor`] for the value at a given time).
    pub fn face_velocity(&self, grid: &Grid, boundary: Boundary) -> FaceVelocity {
        match *self {
            Flow::Deformation3d { .. } => deformation3d(grid, boundary),
            Flow::Translation3d { velocity } => {
                let mut f = FaceVelocity::zeros(grid, boundary);
                f.w.resize(grid.nx * grid.ny * (grid.nz + 1), 0.0);
                f.u.iter_mut().for_each(|x| *x = velocity[0]);
                f.v.iter_mut().for_each(|x| *x = velocity[1]);
                f.w.iter_mut().for_each(|x| *x = velocity[2]);
                f.apply_boundary(grid);
                f
            }
            _ => FaceVelocity::from_stream_function(grid, boundary, |x, y| self.stream_function(x, y).unwrap_or(0.0)),
        }
    }
}

/// Exact face averages of LeVeque's 3-D deformation (spatial part).
fn deformation3d(grid: &Grid, boundary: Boundary) -> FaceVelocity {
    let h = grid.cell_size;
    // Mean of sin(2 pi s) over [a h, (a + 1) h] and sin^2(pi s) at s = a h.
    let msin = |a: usize| ((2.0 * PI * a as f64 * h).cos() - (2.0 * PI * (a + 1) as f64 * h).cos()) / (2.0 * PI * h);
    let sin2 = |a: usize| (PI * a as f64 * h).sin().powi(2);
    let mut f = FaceVelocity::zeros(grid, boundary);
    f.w.resize(grid.nx * grid.ny * (grid.nz + 1), 0.0);
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..=grid.nx {
                f.u[FaceVelocity::iu(grid, i, j, k)] = 2.0 * sin2(i) * msin(j) * msin(k);
            }
        }
        for j in 0..=grid.ny {
            for i in 0..grid.nx {
                f.v[FaceVelocity::iv(grid, i, j, k)] = -msin(i) * sin2(j) * msin(k);
            }
        }
    }
    for k in 0..=grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                f.w[FaceVelocity::iw(grid, i, j, k)] = -msin(i) * msin(j) * sin2(k);
            }
        }
    }
    f.apply_boundary(grid);
    f
}
