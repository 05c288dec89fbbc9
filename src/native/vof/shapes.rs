//! Exact cut-cell area fractions of the benchmark shapes (disc, Zalesak's
//! slotted disc), for initialising alpha without sub-sampling error.
//!
//! The area of a disc inside an axis-aligned rectangle is integrated in x
//! piece by piece between the abscissae where the chord ends cross the
//! rectangle's edges, with the closed form
//! `int sqrt(r^2 - x^2) dx = (x sqrt(r^2 - x^2) + r^2 asin(x / r)) / 2`, so the
//! fractions are exact to round-off.

use crate::mesh::Grid;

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
    /// Sphere (3-D) of `radius` about `centre`, m; its cell fractions are the
    /// exact disc/rectangle sections integrated over z by adaptive Simpson
    /// quadrature to 1e-13 of the cell volume.
    Sphere {
        /// Centre, m.
        centre: [f64; 3],
        /// Radius, m.
        radius: f64,
    },
}

/// Adaptive Simpson quadrature of `f` on [a, b] to absolute `tol`
/// (Lyness 1969, J. ACM 16:483).
fn adaptive_simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    #[allow(clippy::too_many_arguments)]
    fn rec(f: &dyn Fn(f64) -> f64, a: f64, b: f64, fa: f64, fm: f64, fb: f64, whole: f64, tol: f64, depth: u32) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        let delta = left + right - whole;
        if depth == 0 || delta.abs() <= 15.0 * tol {
            left + right + delta / 15.0
        } else {
            rec(f, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1)
                + rec(f, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1)
        }
    }
    let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
    rec(f, a, b, fa, fm, fb, (b - a) / 6.0 * (fa + 4.0 * fm + fb), tol, 40)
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
    /// Exact area of the shape inside `[x0, x1] x [y0, y1]`, m2 (a sphere:
    /// of its section through the centre).
    pub fn rect_area(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        match *self {
            Shape::Disc { centre, radius } => disc_rect_area(centre, radius, x0, x1, y0, y1),
            Shape::Sphere { centre, radius } => disc_rect_area([centre[0], centre[1]], radius, x0, x1, y0, y1),
            Shape::SlottedDisc { centre, radius, slot_width, slot_top } => {
                let full = disc_rect_area(centre, radius, x0, x1, y0, y1);
                let (sx0, sx1) = ((centre[0] - 0.5 * slot_width).max(x0), (centre[0] + 0.5 * slot_width).min(x1));
                let sy1 = slot_top.min(y1);
                let slot = if sx0 < sx1 && y0 < sy1 { disc_rect_area(centre, radius, sx0, sx1, y0, sy1) } else { 0.0 };
                (full - slot).max(0.0)
            }
        }
    }

    /// Exact area of the whole shape, m2 (for a sphere: its volume, m3).
    pub fn area(&self) -> f64 {
        let (c, r) = match *self {
            Shape::Disc { centre, radius } | Shape::SlottedDisc { centre, radius, .. } => (centre, radius),
            Shape::Sphere { radius, .. } => return 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        };
        self.rect_area(c[0] - r, c[0] + r, c[1] - r, c[1] + r)
    }

    /// Cell fractions: for 2-D shapes the area inside each cell over the
    /// cell's area (every z-layer the same); for a sphere the volume fraction.
    pub fn fractions(&self, grid: &Grid) -> Vec<f64> {
        let h = grid.cell_size;
        if let Shape::Sphere { centre, radius } = *self {
            return sphere_fractions(grid, centre, radius);
        }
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

fn sphere_fractions(grid: &Grid, c: [f64; 3], r: f64) -> Vec<f64> {
    let h = grid.cell_size;
    let mut a = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let lo = [i as f64 * h, j as f64 * h, k as f64 * h];
                let hi = [lo[0] + h, lo[1] + h, lo[2] + h];
                let (mut near, mut far) = (0.0, 0.0);
                for d in 0..3 {
                    let q = c[d].clamp(lo[d], hi[d]) - c[d];
                    near += q * q;
                    let f = (lo[d] - c[d]).abs().max((hi[d] - c[d]).abs());
                    far += f * f;
                }
                let v = if near >= r * r {
                    0.0
                } else if far <= r * r {
                    1.0
                } else {
                    let sec = |z: f64| {
                        let rz2 = r * r - (z - c[2]).powi(2);
                        if rz2 <= 0.0 {
                            0.0
                        } else {
                            disc_rect_area([c[0], c[1]], rz2.sqrt(), lo[0], hi[0], lo[1], hi[1])
                        }
                    };
                    let (za, zb) = (lo[2].max(c[2] - r), hi[2].min(c[2] + r));
                    let mut vol = 0.0;
                    if zb > za {
                        // Split at the section's kinks: where the section
                        // circle passes the cell's edges and corners.
                        let mut cuts = vec![za, zb];
                        let dxs = [lo[0] - c[0], hi[0] - c[0]];
                        let dys = [lo[1] - c[1], hi[1] - c[1]];
                        let mut ds: Vec<f64> = dxs.iter().chain(&dys).map(|d| d * d).collect();
                        for dx in dxs {
                            for dy in dys {
                                ds.push(dx * dx + dy * dy);
                            }
                        }
                        for d2 in ds {
                            if d2 < r * r {
                                let t = (r * r - d2).sqrt();
                                for z in [c[2] - t, c[2] + t] {
                                    if z > za && z < zb {
                                        cuts.push(z);
                                    }
                                }
                            }
                        }
                        cuts.sort_by(f64::total_cmp);
                        for w in cuts.windows(2) {
                            if w[1] > w[0] {
                                vol += adaptive_simpson(&sec, w[0], w[1], 1e-14 * h * h * h);
                            }
                        }
                    }
                    (vol / (h * h * h)).clamp(0.0, 1.0)
                };
                a[grid.index(i, j, k)] = v;
            }
        }
    }
    a
}

/// LeVeque's (1996) 3-D deformation sphere: radius 0.15 at (0.35, 0.35, 0.35).
pub const LEVEQUE_SPHERE: Shape = Shape::Sphere { centre: [0.35, 0.35, 0.35], radius: 0.15 };

/// The 3-D translation sphere: radius 0.15 at the centre of the unit cube.
pub const TRANSLATION_SPHERE: Shape = Shape::Sphere { centre: [0.5, 0.5, 0.5], radius: 0.15 };

/// Zalesak's slotted disc as used here: radius 0.15 at (0.5, 0.75), slot 0.06
/// wide up to y = 0.85 (unit box).
pub const ZALESAK_DISC: Shape =
    Shape::SlottedDisc { centre: [0.5, 0.75], radius: 0.15, slot_width: 0.06, slot_top: 0.85 };

/// The reversed-vortex disc: radius 0.15 at (0.5, 0.75) (Rider & Kothe 1998).
pub const VORTEX_DISC: Shape = Shape::Disc { centre: [0.5, 0.75], radius: 0.15 };

/// The translated disc: radius 0.15 at the centre of the unit periodic box.
pub const TRANSLATION_DISC: Shape = Shape::Disc { centre: [0.5, 0.5], radius: 0.15 };
