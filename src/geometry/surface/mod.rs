//! The `alpha = iso` isosurface of a cell-centred metal-fraction field as an
//! oriented, manifold, indexed triangle mesh (coordinates in m).
//!
//! # Method
//!
//! The sample lattice is the set of cell centres `((i + 0.5) h, (j + 0.5) h,
//! (k + 0.5) h)`, extended by one layer on padded and periodic sides (see
//! [`Side`]). Every lattice cube is split into tetrahedra ([`Tetrahedra`]),
//! the same way in every cube, so that the faces of neighbouring cubes are
//! triangulated alike and the tetrahedral mesh is conforming:
//!
//! - [`Tetrahedra::Symmetric24`] (the default): 24 tetrahedra, each made of
//!   the cube's body centre, the centre of one face and the two ends of one
//!   edge of that face. The value at a face centre is the mean of the face's
//!   four corners and at the body centre the mean of the eight (the bilinear
//!   and trilinear values there; computed from the sorted values, so both
//!   cubes on a face get the same bits). The split is invariant under the
//!   48 symmetries of the cube, so the surface of a mirrored or rotated
//!   field is the mirrored or rotated surface, and concave corners (the
//!   necks where spheres meet a substrate) are not biased along a diagonal.
//!   About 2.4x the triangles of Kuhn.
//! - [`Tetrahedra::Kuhn6`]: the six Kuhn (Freudenthal) tetrahedra that share
//!   the cube's main diagonal `(0,0,0)-(1,1,1)`; the face diagonals of
//!   neighbouring cubes match. Fewer triangles, but the interpolant depends
//!   on the diagonal direction.
//!
//! Each tetrahedron is then contoured on its own with a linear interpolant
//! ("marching tetrahedra": A. Doi and A. Koide, "An efficient method of
//! triangulating equi-valued surfaces by using tetrahedral cells", IEICE
//! Trans. E74(1), 1991; the cube variant is W. E. Lorensen and H. E. Cline,
//! "Marching cubes", SIGGRAPH 1987, whose ambiguous faces do not arise here).
//! The crossing on each tetrahedron edge is placed by linear interpolation
//! from the edge's lower end, and there is exactly one vertex per crossed
//! edge (keyed by the pair of sample points: lattice points, face centres and
//! body centres, numbered on the lattice of doubled coordinates), so shared
//! edges are truly shared and the mesh is a combinatorial 2-manifold. Any
//! linear field is reproduced exactly by either scheme.
//!
//! A sample counts as metal ("inside") when `value >= iso`. A sample exactly
//! at `iso` therefore never splits an edge ambiguously, and the topology stays
//! manifold; the price is that the triangles around such a sample collapse to
//! zero area (their vertices coincide at the sample while keeping distinct
//! indices). Such triangles are counted in [`EdgeReport::degenerate_triangles`]
//! and are harmless for area, volume and STL output; the tests use fields that
//! avoid exact hits. With [`Tetrahedra::Symmetric24`] the means at face and
//! body centres hit 0.5 exactly wherever a face has two corners at 1 and two
//! at 0 (e.g. metal next to a pad of 0), so a field of pure 0 and 1 values
//! gives such triangles ([`simplify`] removes them).
//!
//! Triangles are counter-clockwise seen from the gas side: their right-hand
//! normals point from metal (`alpha > iso`) towards gas.
//!
//! On periodic axes the lattice wraps (ghost centres at `i = -1` and `i = n`
//! carry the values of `n - 1` and `0`), the surface is built over
//! `[-h/2, L + h/2]` and then clipped to the periodic box `[0, L]` with
//! Sutherland-Hodgman polygon clipping; the clipped polygons are fanned back
//! into triangles, and the vertices created on the cut planes are keyed by the
//! mesh edge they cut, so they are welded too. The result tiles periodically
//! and is open only on the periodic box sides.
//!
//! Optional simplification ([`simplify`]) is quadric-error edge collapse
//! (M. Garland and P. S. Heckbert, "Surface simplification using quadric
//! error metrics", SIGGRAPH 1997) with a hard bound on the geometric error.

mod clip;
mod march;
mod mesh;
mod simplify;
#[cfg(test)]
mod tests;

pub use mesh::{EdgeReport, Surface};
pub use simplify::simplify;

use crate::mesh::Grid;

/// How the lattice ends on the two sides of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Side {
    /// One extra lattice layer of constant values at distance `h` beyond the
    /// outermost cell centres (i.e. at the box face + h/2): `low` below cell 0,
    /// `high` above cell `n - 1`. With a pad value on the gas side of `iso`
    /// the surface closes. A cell of metal (alpha = 1) next to a pad of 0 puts
    /// the surface exactly on the box face (the crossing is half-way), and the
    /// surface of a body that does not touch the box does not depend on the
    /// pad at all. Where a body touches two padded sides, the piecewise
    /// linear interpolant cuts the box edge: with [`Tetrahedra::Symmetric24`]
    /// every edge, by a cross-section of h^2/12 (and the face and body
    /// centres on the box faces sit exactly at 0.5 for a metal fraction of 1
    /// next to a pad of 0, which gives zero-area triangles there); with
    /// [`Tetrahedra::Kuhn6`] half of the edges (those not along the Kuhn
    /// diagonal) by a 45-degree chamfer of legs h/2 (h^2/8). The faces are
    /// reproduced exactly.
    Pad {
        /// Value of the layer below the first cell.
        low: f64,
        /// Value of the layer above the last cell.
        high: f64,
    },
    /// The lattice wraps (the cube between the last centre and the first one
    /// shifted by the box length is included) and the surface is clipped to
    /// the box `[0, L]` (m), so it tiles periodically; it is open on the two
    /// box faces of this axis.
    Periodic,
    /// No extension: the surface ends at the outermost cell centres and is
    /// open there.
    Open,
}

impl Side {
    /// The same pad value on both ends.
    pub fn pad(value: f64) -> Side {
        Side::Pad { low: value, high: value }
    }
}

/// How to build the isosurface.
///
/// Where pad layers of several axes meet (lattice edges and corners outside
/// the box), the z pad wins over the y pad and the y pad over the x pad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceOptions {
    /// The iso value; for [`isosurface`] it must lie in (0, 1).
    pub iso: f64,
    /// The two x sides.
    pub x: Side,
    /// The two y sides.
    pub y: Side,
    /// The two z sides (bottom `low`, top `high`).
    pub z: Side,
    /// How each lattice cube is split into tetrahedra.
    pub tetrahedra: Tetrahedra,
}

/// How each lattice cube is split into the tetrahedra that are contoured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Tetrahedra {
    /// The six Kuhn (Freudenthal) tetrahedra sharing the cube's main diagonal
    /// `(0,0,0)-(1,1,1)`. Fewest triangles, but anisotropic: the interpolant
    /// depends on the diagonal direction, which biases concave corners and
    /// breaks mirror symmetry.
    Kuhn6,
    /// Twenty-four tetrahedra (body centre, face centre, two corners of a
    /// face edge), with the value at a face centre the mean of its four
    /// corners and at the body centre the mean of the eight (the bilinear and
    /// trilinear values there). Invariant under the symmetries of the cube;
    /// about 2.4 times the triangles of [`Tetrahedra::Kuhn6`]. The default.
    #[default]
    Symmetric24,
}

impl SurfaceOptions {
    /// Closed mode: the `iso = 0.5` surface with every side padded with
    /// `pad` (use 0 to close metal bodies, pores included). Watertight for
    /// any field when `pad < 0.5`.
    pub fn closed(pad: f64) -> SurfaceOptions {
        SurfaceOptions {
            iso: 0.5,
            x: Side::pad(pad),
            y: Side::pad(pad),
            z: Side::pad(pad),
            tetrahedra: Tetrahedra::default(),
        }
    }

    /// Floor mode: the `iso = 0.5` surface periodic in x and y, padded with one
    /// lattice layer of 1 (solid) at z = -h/2 and one of 0 (gas) at z = Lz + h/2: the surface the
    /// next powder layer is deposited on, clipped to `[0, Lx] x [0, Ly]`.
    pub fn floor() -> SurfaceOptions {
        SurfaceOptions {
            iso: 0.5,
            x: Side::Periodic,
            y: Side::Periodic,
            z: Side::Pad { low: 1.0, high: 0.0 },
            tetrahedra: Tetrahedra::default(),
        }
    }
}

impl Default for SurfaceOptions {
    /// [`SurfaceOptions::closed`] with pad 0.
    fn default() -> Self {
        SurfaceOptions::closed(0.0)
    }
}

/// Why no isosurface was built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurfaceError {
    /// `alpha.len()` is not `grid.cells()`.
    #[error("alpha has {got} values but the grid has {expected} cells")]
    LengthMismatch {
        /// `grid.cells()`.
        expected: usize,
        /// `alpha.len()`.
        got: usize,
    },
    /// The iso value is NaN or outside (0, 1) ([`isosurface`]) or not finite
    /// ([`isosurface_with`]).
    #[error("iso value {0} is not usable (must be finite, and inside (0, 1) for a metal fraction)")]
    BadIso(f64),
    /// A field value is NaN or infinite.
    #[error("field value {value} at cell index {index} (i = {i}, j = {j}, k = {k}) is not finite")]
    NotFinite {
        /// The value.
        value: f64,
        /// Linear cell index `i + nx (j + ny k)` (for a sampler: of the wrapped cell, or the
        /// unwrapped ghost position if outside).
        index: usize,
        /// Cell indices; -1 or n for the ghost layers of periodic axes.
        i: isize,
        /// See `i`.
        j: isize,
        /// See `i`.
        k: isize,
    },
    /// A pad value is NaN or infinite.
    #[error("pad value {value} on the {axis} axis is not finite")]
    BadPad {
        /// "x", "y" or "z".
        axis: &'static str,
        /// The value.
        value: f64,
    },
    /// No cells or a cell size that is not positive and finite.
    #[error("grid {nx} x {ny} x {nz} with cell size {cell_size} m is not usable")]
    BadGrid {
        /// Cells along x.
        nx: usize,
        /// Cells along y.
        ny: usize,
        /// Cells along z.
        nz: usize,
        /// Cell edge, m.
        cell_size: f64,
    },
    /// More vertices or lattice points than 32-bit indices can address.
    #[error("the surface would need more than 2^32 vertices")]
    TooLarge,
}

/// The `alpha = opts.iso` surface of a cell-centred metal-fraction field
/// (`alpha[i + nx (j + ny k)]`, cell centres at `(i + 0.5) h` etc., m).
///
/// Deterministic: the same output, bit for bit, for any number of rayon
/// threads.
///
/// # Errors
///
/// [`SurfaceError`] when `alpha.len() != grid.cells()`, the iso value is not
/// inside (0, 1), a value of `alpha` or a pad value is NaN or infinite (the
/// first such cell in index order is named), or the grid is empty.
pub fn isosurface(grid: &Grid, alpha: &[f64], opts: &SurfaceOptions) -> Result<Surface, SurfaceError> {
    check_grid(grid)?;
    if alpha.len() != grid.cells() {
        return Err(SurfaceError::LengthMismatch { expected: grid.cells(), got: alpha.len() });
    }
    if !(opts.iso > 0.0 && opts.iso < 1.0) {
        return Err(SurfaceError::BadIso(opts.iso));
    }
    if let Some(index) = alpha.iter().position(|v| !v.is_finite()) {
        let (i, j, k) = (index % grid.nx, (index / grid.nx) % grid.ny, index / grid.plane());
        return Err(SurfaceError::NotFinite {
            value: alpha[index],
            index,
            i: i as isize,
            j: j as isize,
            k: k as isize,
        });
    }
    let (nx, ny, nz) = (grid.nx as isize, grid.ny as isize, grid.nz as isize);
    let sample = |i: isize, j: isize, k: isize| {
        let (i, j, k) = (i.rem_euclid(nx) as usize, j.rem_euclid(ny) as usize, k.rem_euclid(nz) as usize);
        alpha[grid.index(i, j, k)]
    };
    build(grid, &sample, opts)
}

/// The `opts.iso` surface of a field given by a sampler: `sample(i, j, k)` is
/// the value at the centre of cell (i, j, k), `((i + 0.5) h, ...)` (m).
///
/// On a [`Side::Periodic`] axis the sampler is also asked for the ghost
/// layers `i = -1` and `i = n` (return the wrapped values for a periodic
/// field, or an analytic continuation); on padded axes the pad values come
/// from `opts`, and only `0 <= i < n` is asked. Any finite iso value is
/// accepted. Deterministic for any number of rayon threads.
///
/// # Errors
///
/// As [`isosurface`]; a non-finite sample is named by its cell indices.
pub fn isosurface_with<F>(grid: &Grid, sample: &F, opts: &SurfaceOptions) -> Result<Surface, SurfaceError>
where
    F: Fn(isize, isize, isize) -> f64 + Sync,
{
    check_grid(grid)?;
    if !opts.iso.is_finite() {
        return Err(SurfaceError::BadIso(opts.iso));
    }
    build(grid, sample, opts)
}

fn check_grid(grid: &Grid) -> Result<(), SurfaceError> {
    let h = grid.cell_size;
    if grid.cells() == 0 || !(h > 0.0 && h.is_finite()) {
        return Err(SurfaceError::BadGrid { nx: grid.nx, ny: grid.ny, nz: grid.nz, cell_size: h });
    }
    Ok(())
}

fn build<F>(grid: &Grid, sample: &F, opts: &SurfaceOptions) -> Result<Surface, SurfaceError>
where
    F: Fn(isize, isize, isize) -> f64 + Sync,
{
    for (axis, side) in [("x", opts.x), ("y", opts.y), ("z", opts.z)] {
        if let Side::Pad { low, high } = side {
            for value in [low, high] {
                if !value.is_finite() {
                    return Err(SurfaceError::BadPad { axis, value });
                }
            }
        }
    }
    let lattice = march::Lattice::new(grid, sample, opts)?;
    let raw = lattice.contour()?;
    let extent = grid.extent();
    let mut planes = Vec::new();
    for (axis, side) in [opts.x, opts.y, opts.z].into_iter().enumerate() {
        if side == Side::Periodic {
            let tolerance = 1e-12 * extent[axis];
            planes.push(clip::Plane { axis, value: 0.0, lower: true, tolerance });
            planes.push(clip::Plane { axis, value: extent[axis], lower: false, tolerance });
        }
    }
    if planes.is_empty() {
        Ok(raw)
    } else {
        clip::clip(&raw, &planes)
    }
}
