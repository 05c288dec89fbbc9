//! Exact cut-cell area fractions of the benchmark shapes (disc, Zalesak's
//! slotted disc), for initialising alpha without sub-sampling error.
//!
//! The area of a disc inside an axis-aligned rectangle is integrated in x
//! piece by piece between the abscissae where the chord ends cross the
//! rectangle's edges, with the closed form
//! `int sqrt(r^2 - x^2) dx = (x sqrt(r^2 - x^2) + r^2 asin(x / r)) / 2`, so the
//! fractions are exact to round-off.

use crate::native::Grid;

/// A 2-D shape whose cell fractions can be computed exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Disc of `radius` about `centre`, m.
    Disc {
        /// Centre, m.
        centre: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
    /// Zalesak's (1979, J. Comput. Phys. 31:335) slotted disc: the disc minus
    /// the slot `|x - centre_x| <= slot_width / 2, y <= slot_top`.
    SlottedDisc {
        /// Centre, m.
        centre: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Slot width, m.
        slot_width: f64,
        /// Height of the slot's closed end, m.
        slot_top: f64,
    },
}

/// `int_0^x sqrt(r^2 - s^2) ds` for `|x| <= r`.
fn half_chord_integral(x: f64, r: f64) -> f64 {
    let x = x.clamp(-r, r);
    0.5 * (x * (r * r - x * x).max(0.0).sqrt() + r * r * (x / r).clamp(-1.0, 1.0).asin())
}

/// Exact area of the disc (centre `c`, radius `r`) inside the rectangle
/// `[x0, x1] x [y0, y1]`, m2.
pub fn disc_rect_area(c: [f64; 2], r: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    // Work relative to the centre.
    let (x0, x1, y0, y1) = (x0 - c[0], x1 - c[0], y0 - c[1], y1 - c[1]);
    let (a, b) = (x0.max(-r), x1.min(r));
    if a >= b || y0 >= r || y1 <= -r || y0 >= y1 {
        return 0.0;
    }
    let mut cuts = [a, b, 0.0, 0.0, 0.0, 0.0];
    let mut n = 2;
    for y in [y0, y1] {
        if y.abs() < r {
            let s = (r * r - y * y).sqrt();
            for x in [-s, s] {
                if x > a && x < b {
                    cuts[n] = x;
                    n += 1;
                }
            }
        }
    }
    let cuts = &mut cuts[..n];
    cuts.sort_by(f64::total_cmp);
    let mut area = 0.0;
    for w in cuts.windows(2) {
        let (p, q) = (w[0], w[1]);
        if q <= p {
            continue;
        }
        let m = 0.5 * (p + q);
        let s = (r * r - m * m).max(0.0).sqrt();
        // On this piece the upper end is either y1 or the circle, the lower
        // either y0 or the circle, by the ordering at the midpoint.
        let upper_circle = s < y1;
        let lower_circle = -s > y0;
        if (if upper_circle { s } else { y1 }) <= (if lower_circle { -s } else { y0 }) {
            continue;
        }
        let int_s = half_chord_integral(q, r) - half_chord_integral(p, r);
        let top = if upper_circle { int_s } else { y1 * (q - p) };
        let bottom = if lower_circle { -int_s } else { y0 * (q - p) };
        area += top - bottom;
    }
    area.max(0.0)
}

impl Shape {
    /// Exact area of the shape inside `[x0, x1] x [y0, y1]`, m2.
    pub fn rect_area(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        match *self {
            Shape::Disc { centre, radius } => disc_rect_area(centre, radius, x0, x1, y0, y1),
            Shape::SlottedDisc { centre, radius, slot_width, slot_top } => {
                let full = disc_rect_area(centre, radius, x0, x1, y0, y1);
                let (sx0, sx1) = ((centre[0] - 0.5 * slot_width).max(x0), (centre[0] + 0.5 * slot_width).min(x1));
                let sy1 = slot_top.min(y1);
                let slot = if sx0 < sx1 && y0 < sy1 { disc_rect_area(centre, radius, sx0, sx1, y0, sy1) } else { 0.0 };
                (full - slot).max(0.0)
            }
        }
    }

    /// Exact area of the whole shape, m2.
    pub fn area(&self) -> f64 {
        let (c, r) = match *self {
            Shape::Disc { centre, radius } | Shape::SlottedDisc { centre, radius, .. } => (centre, radius),
        };
        self.rect_area(c[0] - r, c[0] + r, c[1] - r, c[1] + r)
    }

    /// Cell fractions on the (2-D, `nz = 1`) grid: area inside each cell over
    /// the cell's area.
    pub fn fractions(&self, grid: &Grid) -> Vec<f64> {
        let h = grid.cell_size;
        let mut a = vec![0.0; grid.cells()];
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let (x0, y0) = (i as f64 * h, j as f64 * h);
                let f = self.rect_area(x0, x0 + h, y0, y0 + h) / (h * h);
                let f = f.clamp(0.0, 1.0);
                for k in 0..grid.nz {
                    a[grid.index(i, j, k)] = f;
                }
            }
        }
        a
    }
}

/// Zalesak's slotted disc as used here: radius 0.15 at (0.5, 0.75), slot 0.06
/// wide up to y = 0.85 (unit box).
pub const ZALESAK_DISC: Shape = Shape::SlottedDisc { centre: [0.5, 0.75], radius: 0.15, slot_width: 0.06, slot_top: 0.85 };

/// The reversed-vortex disc: radius 0.15 at (0.5, 0.75) (Rider & Kothe 1998).
pub const VORTEX_DISC: Shape = Shape::Disc { centre: [0.5, 0.75], radius: 0.15 };

/// The translated disc: radius 0.15 at the centre of the unit periodic box.
pub const TRANSLATION_DISC: Shape = Shape::Disc { centre: [0.5, 0.5], radius: 0.15 };
