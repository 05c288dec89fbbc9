//! Index arithmetic of the staggered (MAC, Arakawa C) grid: cell centres
//! carry alpha, T, p and rho; face centres carry the normal velocity
//! component, in the layout every face field of the crate uses
//! (x-faces `i + (nx + 1) (j + ny k)`, y-faces `i + nx (j + (ny + 1) k)`,
//! z-faces `i + nx (j + ny k)`, `k in 0..=nz`).

use crate::mesh::Grid;

/// The six faces of the box, in the order of every per-side array of the
/// crate (`[_; 6]`: the flow's [`Side`]s, the thermal boundaries, the
/// pressure solver's conditions): x-, x+, y-, y+, z-, z+.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxFace {
    XMin = 0,
    XMax = 1,
    YMin = 2,
    YMax = 3,
    ZMin = 4,
    ZMax = 5,
}

impl BoxFace {
    /// All six, in array order.
    pub const ALL: [BoxFace; 6] =
        [BoxFace::XMin, BoxFace::XMax, BoxFace::YMin, BoxFace::YMax, BoxFace::ZMin, BoxFace::ZMax];

    /// The face normal to `axis` (0 x, 1 y, 2 z) on the high side or the low one.
    #[inline]
    pub fn of(axis: usize, high: bool) -> BoxFace {
        BoxFace::ALL[2 * axis + usize::from(high)]
    }

    /// Its place in a per-side array.
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }
}

/// What bounds the box on one side for the flow (velocity, pressure and
/// interface), indexed by [`BoxFace`]. The pressure solver's conditions
/// (`native::flow::poisson::Side`) are the mathematical ones these map to
/// (a wall: zero flux; open: a fixed pressure).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// No-slip wall: zero velocity, zero pressure flux.
    Wall,
    /// Open (the paper's top, Fig. 1): fixed pressure (p_rgh = 0),
    /// zero-gradient velocity.
    Open,
}

/// Cell and face indexing of one grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Cells per direction.
    pub n: [usize; 3],
    /// Cube edge, m.
    pub h: f64,
    /// Number of active directions: 2 for `nz = 1`, else 3.
    pub dims: usize,
    /// Position of this grid's lowest cell in the whole domain, cells (zero
    /// unless the grid is an active region: [`crate::mesh::CellBox`]);
    /// face centres are measured from the domain's origin, so gravity's
    /// `g . x` and with it p_rgh do not depend on the region.
    pub origin: [usize; 3],
}

impl Layout {
    /// The layout of `grid`.
    pub fn new(grid: &Grid) -> Layout {
        Layout {
            n: [grid.nx, grid.ny, grid.nz],
            h: grid.cell_size,
            dims: if grid.nz == 1 { 2 } else { 3 },
            origin: [0; 3],
        }
    }

    /// Number of cells.
    #[inline]
    pub fn cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Index of cell `c`.
    #[inline]
    pub fn cell(&self, c: [usize; 3]) -> usize {
        c[0] + self.n[0] * (c[1] + self.n[1] * c[2])
    }

    /// Face counts per direction of the faces normal to `d`.
    #[inline]
    pub fn face_dims(&self, d: usize) -> [usize; 3] {
        let mut f = self.n;
        f[d] += 1;
        f
    }

    /// Number of faces normal to `d` (0 for z in 2-D).
    #[inline]
    pub fn faces(&self, d: usize) -> usize {
        if d >= self.dims {
            return 0;
        }
        let f = self.face_dims(d);
        f[0] * f[1] * f[2]
    }

    /// Index of the face normal to `d` at position `q` (`q[d]` is the face
    /// number: face `q[d]` lies below cell `q[d]` along `d`).
    #[inline]
    pub fn face(&self, d: usize, q: [usize; 3]) -> usize {
        face_index(self.n, d, q)
    }

    /// Centre of the face normal to `d` at `q`, m.
    #[inline]
    pub fn face_centre(&self, d: usize, q: [usize; 3]) -> [f64; 3] {
        let o = self.origin;
        let mut x: [f64; 3] = std::array::from_fn(|a| ((o[a] + q[a]) as f64 + 0.5) * self.h);
        x[d] = (o[d] + q[d]) as f64 * self.h;
        x
    }
}

/// Index of the face normal to `d` at position `q` on a grid of `n` cells
/// (`q[d]` in `0..=n[d]`): the one face indexing of the crate, x fastest
/// over the face counts `n` with `n[d] + 1` along `d`.
#[inline]
pub fn face_index(n: [usize; 3], d: usize, q: [usize; 3]) -> usize {
    let mut f = n;
    f[d] += 1;
    q[0] + f[0] * (q[1] + f[1] * q[2])
}

/// `q` moved by `s` (+1 or -1) along `d`; `None` when it leaves `0..lim`.
#[inline]
pub fn shift(q: [usize; 3], d: usize, s: isize, lim: usize) -> Option<[usize; 3]> {
    let v = q[d] as isize + s;
    if v < 0 || v as usize >= lim {
        None
    } else {
        let mut r = q;
        r[d] = v as usize;
        Some(r)
    }
}

/// Every position of a box of counts `dims`, x fastest.
pub fn positions(dims: [usize; 3]) -> impl Iterator<Item = [usize; 3]> {
    (0..dims[2]).flat_map(move |k| (0..dims[1]).flat_map(move |j| (0..dims[0]).map(move |i| [i, j, k])))
}
