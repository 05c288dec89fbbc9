//! The ghosted fraction field, Youngs' gradient on it, and the height
//! columns with their curvature and normal (Cummins, Francois & Kothe 2005,
//! Comput. Struct. 83:425, section 3; Popinet 2009, J. Comput. Phys.
//! 228:5838, section 3.1).

use crate::mesh::vector::{norm, v3};
use crate::mesh::Grid;
use crate::native::vof::velocity::Boundary;

/// A box of fraction values with `g` ghost layers on each side (none in z for
/// 2-D grids), the boundary applied once: periodic boxes wrap; closed boxes
/// mirror the cells next to the wall (`ghost -m` = cell `m - 1`), so the first
/// ghost layer is the zero-gradient copy of the boundary cell used by
/// [`crate::native::vof::normals`] and deeper layers stay symmetric.
#[derive(Debug, Clone, Default)]
pub(crate) struct Ghosted {
    /// Values; position of interior cell (i, j, k) is [`Ghosted::pos`].
    pub a: Vec<f64>,
    /// Strides of x, y, z (z stride unused in 2-D).
    pub st: [isize; 3],
    /// Ghost layers in x, y, z.
    pub g: [usize; 3],
    /// Padded sizes.
    pub size: [usize; 3],
    /// 2 or 3.
    pub dim: usize,
}

/// Interior index of coordinate `q` (may lie outside `0..n`).
#[inline]
pub(crate) fn map_index(q: isize, n: usize, boundary: Boundary) -> usize {
    let n = n as isize;
    match boundary {
        Boundary::Periodic => q.rem_euclid(n) as usize,
        Boundary::Closed => {
            let r = q.rem_euclid(2 * n);
            (if r >= n { 2 * n - 1 - r } else { r }) as usize
        }
    }
}

impl Ghosted {
    /// Fill the whole grid with `ghost` layers.
    pub fn fill(&mut self, grid: &Grid, alpha: &[f64], boundary: Boundary, ghost: usize) {
        let dim = if grid.nz == 1 { 2 } else { 3 };
        let g = [ghost, ghost, if dim == 3 { ghost } else { 0 }];
        let lo = [-(g[0] as isize), -(g[1] as isize), -(g[2] as isize)];
        let size = [grid.nx + 2 * g[0], grid.ny + 2 * g[1], grid.nz + 2 * g[2]];
        self.fill_box(grid, alpha, boundary, lo, size, g, dim);
    }

    /// A box of `2 ghost + 1` cells a side around cell (i, j, k) only (for
    /// one-cell queries); cell (i, j, k) is then at `pos(0, 0, 0)`.
    pub fn patch(grid: &Grid, alpha: &[f64], boundary: Boundary, c: [usize; 3], ghost: usize) -> Ghosted {
        let dim = if grid.nz == 1 { 2 } else { 3 };
        let g = [ghost, ghost, if dim == 3 { ghost } else { 0 }];
        let lo = [c[0] as isize - g[0] as isize, c[1] as isize - g[1] as isize, c[2] as isize - g[2] as isize];
        let size = [2 * g[0] + 1, 2 * g[1] + 1, 2 * g[2] + 1];
        let mut f = Ghosted::default();
        f.fill_box(grid, alpha, boundary, lo, size, g, dim);
        f
    }

    #[allow(clippy::too_many_arguments)]
    fn fill_box(
        &mut self,
        grid: &Grid,
        alpha: &[f64],
        boundary: Boundary,
        lo: [isize; 3],
        size: [usize; 3],
        g: [usize; 3],
        dim: usize,
    ) {
        self.dim = dim;
        self.g = g;
        self.size = size;
        self.st = [1, size[0] as isize, (size[0] * size[1]) as isize];
        self.a.clear();
        self.a.reserve(size[0] * size[1] * size[2]);
        let xs: Vec<usize> = (0..size[0]).map(|q| map_index(lo[0] + q as isize, grid.nx, boundary)).collect();
        for kk in 0..size[2] {
            let k = if dim == 2 { 0 } else { map_index(lo[2] + kk as isize, grid.nz, boundary) };
            for jj in 0..size[1] {
                let j = map_index(lo[1] + jj as isize, grid.ny, boundary);
                let row = grid.nx * (j + grid.ny * k);
                self.a.extend(xs.iter().map(|&i| alpha[row + i]));
            }
        }
    }

    /// Position of cell (i, j, k) relative to the box's own origin (interior
    /// cell of the whole-grid fill, or the offset from the patch centre minus
    /// the ghost width).
    #[inline]
    pub fn pos(&self, i: usize, j: usize, k: usize) -> usize {
        (i + self.g[0]) + self.size[0] * ((j + self.g[1]) + self.size[1] * (k + self.g[2]))
    }

    /// Value at `p + off`.
    #[inline(always)]
    pub fn at(&self, p: usize, off: isize) -> f64 {
        self.a[(p as isize + off) as usize]
    }

    /// The stride offset of `(di, dj, dk)`.
    #[inline]
    pub fn off(&self, d: [isize; 3]) -> isize {
        d[0] * self.st[0] + d[1] * self.st[1] + d[2] * self.st[2]
    }
}

/// Youngs' (1982) gradient of alpha at `p` (pointing into the metal, not
/// normalised): the 1-2-1 weighted central difference over the 3 x 3 (2-D)
/// or 3 x 3 x 3 (3-D) block, as in [`crate::native::vof::normals::youngs`]
/// and [`crate::native::vof::plic3d::youngs3`]; `[0, 0, 0]` where flat.
pub(crate) fn youngs_gradient(f: &Ghosted, p: usize) -> [f64; 3] {
    let w = [1.0, 2.0, 1.0];
    let mut g = [0.0; 3];
    for (d, gd) in g.iter_mut().enumerate().take(f.dim) {
        let (t1, t2) = tangents(f.dim, d);
        let mut acc = 0.0;
        for (x, wx) in w.iter().enumerate() {
            let o1 = (x as isize - 1) * f.st[t1];
            if f.dim == 2 {
                acc += wx * (f.at(p, o1 + f.st[d]) - f.at(p, o1 - f.st[d]));
                continue;
            }
            for (y, wy) in w.iter().enumerate() {
                let o = o1 + (y as isize - 1) * f.st[t2];
                acc += wx * wy * (f.at(p, o + f.st[d]) - f.at(p, o - f.st[d]));
            }
        }
        *gd = acc;
    }
    g
}

/// The tangential axes of column direction `d` (the second is unused in 2-D).
#[inline]
pub(crate) fn tangents(dim: usize, d: usize) -> (usize, usize) {
    if dim == 2 {
        (1 - d, 2)
    } else {
        ((d + 1) % 3, (d + 2) % 3)
    }
}

/// Height of the interface in the column through `p` along `step` (the
/// stride towards the empty side), in cells from the centre of `p`'s cell,
/// and how far the walk went. Walking up from `p` to the first empty cell
/// `T` (from an empty `p`: down to the lowest cell of its empty run) and
/// down from `T - 1` to the first full cell `B`, within `reach`
/// cells each way: the column is consistent when both exist and no empty
/// cell lies between them (full below, empty above, as Cummins et al. 2005
/// and Popinet 2009 require); then the height is `B - 1/2 + sum(alpha)` over
/// the cells from `B` to `T` (`B + 1/2` plus the partial cells' sum when the
/// ends are exactly 1 and 0). This equals the fixed-stencil sum of
/// Cummins et al. whenever their 7 cells contain the interface, and extends
/// it up to `reach` cells (Popinet 2009 uses 5) when they do not.
#[inline]
pub(crate) fn column_height(f: &Ghosted, p: usize, step: isize, reach: usize, tol: f64) -> Option<(f64, usize)> {
    let r = reach as isize;
    let mut top = None;
    for m in 0..=r {
        if f.at(p, m * step) <= tol {
            top = Some(m);
            break;
        }
    }
    let mut top = top?;
    // From an empty cell, go down to the lowest cell of its empty run.
    while top > -r && f.at(p, (top - 1) * step) <= tol {
        top -= 1;
    }
    // The end cells count with their own values (within `tol` of 0 and 1),
    // so the saturation tolerance does not bias the height.
    let mut sum = f.at(p, top * step);
    let mut m = top - 1;
    loop {
        if m < -r {
            return None;
        }
        let v = f.at(p, m * step);
        sum += v;
        if v >= 1.0 - tol {
            break;
        }
        if v <= tol {
            return None;
        }
        m -= 1;
    }
    Some((m as f64 - 0.5 + sum, top.max(-m) as usize))
}

/// The farthest the tangential neighbours' walks are shifted from the
/// cell's row (see [`heights`]).
pub(crate) const MAX_SHIFT: usize = 2;

/// The 3 (2-D) or 3 x 3 (3-D) heights around `p` in direction `d` with the
/// empty side towards `sign` (+1 or -1), relative to `p`'s cell centre, and
/// the farthest walk from `p`'s row; `None` if any column is inconsistent.
/// The neighbour columns are walked from the row nearest the centre
/// column's interface (at most [`MAX_SHIFT`] rows away) rather than from
/// `p`'s own row, so that a cell at the end of its column (a small or
/// nearly full fraction) and a steep 3-D interface, whose corner columns
/// lie about `|h_x| + |h_y|` (up to 2) rows away, still find their
/// interface within `reach`; a contained column's height does not depend on
/// where its walk starts. Layout: `h[(a + 1) + 3 (b + 1)]` for offsets `a`
/// along the first tangent and `b` along the second (`b = 0`, entries 3-5,
/// in 2-D).
pub(crate) fn heights(f: &Ghosted, p: usize, d: usize, sign: f64, reach: usize, tol: f64) -> Option<([f64; 9], usize)> {
    let step = if sign > 0.0 { f.st[d] } else { -f.st[d] };
    let (t1, t2) = tangents(f.dim, d);
    let mut h = [0.0; 9];
    let (h0, mut used) = column_height(f, p, step, reach, tol)?;
    h[4] = h0;
    let shift = (h0.round() as isize).clamp(-(MAX_SHIFT as isize), MAX_SHIFT as isize);
    let base = p as isize + shift * step;
    let bs: &[isize] = if f.dim == 2 { &[0] } else { &[-1, 0, 1] };
    for &b in bs {
        for a in -1isize..=1 {
            if a == 0 && b == 0 {
                continue;
            }
            let o = a * f.st[t1] + if f.dim == 3 { b * f.st[t2] } else { 0 };
            let (hv, u) = column_height(f, (base + o) as usize, step, reach, tol)?;
            h[((a + 1) + 3 * (b + 1)) as usize] = hv + shift as f64;
            used = used.max(u + shift.unsigned_abs());
        }
    }
    Some((h, used))
}

/// Curvature times the cell size from the heights of [`heights`] (empty
/// side up): 2-D `-h'' / (1 + h'^2)^(3/2)`; 3-D the mean-curvature sum
/// `-((1 + h_y^2) h_xx + (1 + h_x^2) h_yy - 2 h_x h_y h_xy) / (1 + h_x^2 + h_y^2)^(3/2)`
/// (Popinet 2009, eq. 5 and its 3-D form), central differences; in 3-D
/// `h_xx` (`h_yy`) is the second difference of the middle row plus `filter`
/// times those of the two side rows, over `1 + 2 filter` (Basilisk's
/// `curvature.h` uses 0.2 to damp a numerical mode of surface-tension
/// flows; any filter keeps second order). Positive for a bump of metal into
/// the empty side (a metal drop).
pub(crate) fn kappa_from_heights(dim: usize, h: &[f64; 9], filter: f64) -> f64 {
    if dim == 2 {
        let (hm, h0, hp) = (h[3], h[4], h[5]);
        let d1 = 0.5 * (hp - hm);
        let d2 = hp - 2.0 * h0 + hm;
        return -d2 / (1.0 + d1 * d1).powf(1.5);
    }
    let v = |a: usize, b: usize| h[a + 3 * b];
    let hx = 0.5 * (v(2, 1) - v(0, 1));
    let hy = 0.5 * (v(1, 2) - v(1, 0));
    let sxx = |b: usize| v(2, b) - 2.0 * v(1, b) + v(0, b);
    let syy = |a: usize| v(a, 2) - 2.0 * v(a, 1) + v(a, 0);
    let hxx = (sxx(1) + filter * (sxx(0) + sxx(2))) / (1.0 + 2.0 * filter);
    let hyy = (syy(1) + filter * (syy(0) + syy(2))) / (1.0 + 2.0 * filter);
    let hxy = 0.25 * (v(2, 2) - v(2, 0) - v(0, 2) + v(0, 0));
    -((1.0 + hy * hy) * hxx + (1.0 + hx * hx) * hyy - 2.0 * hx * hy * hxy) / (1.0 + hx * hx + hy * hy).powf(1.5)
}

/// Unit normal out of the metal from the heights (2-D: `(-h', 1)` in the
/// column frame; 3-D: `(-h_x, -h_y, 1)`), in grid axes.
pub(crate) fn normal_from_heights(dim: usize, d: usize, sign: f64, h: &[f64; 9]) -> [f64; 3] {
    let (t1, t2) = tangents(dim, d);
    let mut n = [0.0; 3];
    n[d] = sign;
    n[t1] = -0.5 * (h[5] - h[3]);
    if dim == 3 {
        n[t2] = -0.5 * (h[7] - h[1]);
    }
    (v3(n) / norm(n)).into()
}

/// Heights in the directions of decreasing `|grad alpha|` component, the
/// first consistent one: (`kappa h`, unit normal out of the metal, whether
/// it was the first direction tried, farthest walk). A direction whose
/// gradient component is zero has no orientation and is skipped.
pub(crate) fn height_curvature(
    f: &Ghosted,
    p: usize,
    grad: [f64; 3],
    reach: usize,
    tol: f64,
    filter: f64,
) -> Option<(f64, [f64; 3], bool, usize)> {
    let mut order = [0usize, 1, 2];
    let order = &mut order[..f.dim];
    order.sort_by(|&a, &b| grad[b].abs().total_cmp(&grad[a].abs()));
    for (rank, &d) in order.iter().enumerate() {
        if grad[d] == 0.0 {
            continue;
        }
        // grad alpha points into the metal: the empty side is opposite.
        let sign = if grad[d] > 0.0 { -1.0 } else { 1.0 };
        if let Some((h, used)) = heights(f, p, d, sign, reach, tol) {
            let k = kappa_from_heights(f.dim, &h, filter);
            let n = normal_from_heights(f.dim, d, sign, &h);
            if k.is_finite() && n.iter().all(|c| c.is_finite()) {
                return Some((k, n, rank == 0, used));
            }
        }
    }
    None
}
