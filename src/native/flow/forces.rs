//! The body and interface forces of Eq. 9 (Wang et al. 2018, as corrected in
//! docs/physics.md#corrections-to-the-paper), each a function named after its term, evaluated on
//! the velocity faces so that they meet the pressure gradient where it acts
//! (balanced force: Francois et al. 2006, J. Comput. Phys. 213:141).

use super::momentum::par_fill;
use crate::material::flow::FlowLaw;
use crate::mesh::layout::Layout;
use crate::native::vof::height::face_curvature;
use rayon::prelude::*;

/// CSF surface tension `sigma(T) kappa grad alpha` (Brackbill, Kothe & Zemach
/// 1992, J. Comput. Phys. 100:335) with the face gradient of alpha and the
/// face curvature of [`face_curvature`] (the mean of the defined sides), N/m3, added to `force` on interior
/// faces. `curvature` is per cell, 1/m (NaN where undefined), positive for a
/// metal drop; sigma at the mean face temperature (Eq. 15 corrected).
pub fn surface_tension_force(
    l: &Layout,
    law: &FlowLaw,
    alpha: &[f64],
    temperature: &[f64],
    curvature: &[f64],
    force: [&mut [f64]; 3],
) {
    interface_face_force(l, alpha, force, |a, b| {
        face_curvature(curvature[a], curvature[b]) * law.surface_tension(0.5 * (temperature[a] + temperature[b]))
    });
}

/// The cells whose curvature [`surface_tension_force`] reads with a non-zero
/// weight, into `wanted`: both cells of every interior face with a jump of
/// alpha and `sigma(T_face) != 0`. Below the freezing range the surface
/// tension is zero ([`FlowLaw::surface_tension`]: `f_l = 0` exactly), so the
/// solid powder and the solidified track need no curvature; the force is
/// the same bits with the curvature taken in these cells only (a
/// zero-weight face adds zero either way).
pub fn surface_tension_cells(
    l: &Layout,
    law: &FlowLaw,
    alpha: &[f64],
    temperature: &[f64],
    tol: f64,
    wanted: &mut [bool],
) {
    let n = l.n;
    let st = [1, n[0], n[0] * n[1]];
    let dims = l.dims;
    let loaded = |a: usize, b: usize| {
        alpha[a] != alpha[b] && law.surface_tension(0.5 * (temperature[a] + temperature[b])) != 0.0
    };
    wanted.par_chunks_mut(n[0]).with_min_len(8).enumerate().for_each(|(row, w)| {
        let (j, k) = (row % n[1], row / n[1]);
        for (i, v) in w.iter_mut().enumerate() {
            let c = [i, j, k];
            let a = row * n[0] + i;
            // Only a cell that may be an interface cell of the heights has a
            // curvature to read (traces of metal in the gas have none).
            let x = alpha[a];
            let opposite = |p: usize, q: usize| {
                let (y, z) = (alpha[p], alpha[q]);
                (y >= 1.0 - tol && z <= tol) || (y <= tol && z >= 1.0 - tol)
            };
            let any_face = |f: &dyn Fn(usize, usize) -> bool| {
                (0..dims).any(|d| (c[d] > 0 && f(a - st[d], a)) || (c[d] + 1 < n[d] && f(a, a + st[d])))
            };
            *v = ((x > tol && x < 1.0 - tol) || any_face(&opposite)) && any_face(&loaded);
        }
    });
}

/// `coefficient(a, b) (alpha_b - alpha_a) / h` on every interior face with
/// a jump of alpha between its cells `a` (low side) and `b`, N/m3, added to
/// `force`: the shape every normal interface stress takes on the velocity
/// faces (balanced force).
fn interface_face_force<F>(l: &Layout, alpha: &[f64], force: [&mut [f64]; 3], coefficient: F)
where
    F: Fn(usize, usize) -> f64 + Sync,
{
    for (d, f_d) in force.into_iter().enumerate().take(l.dims) {
        par_fill(l.face_dims(d), f_d, |q, f| {
            if q[d] == 0 || q[d] == l.n[d] {
                return;
            }
            let mut cm = q;
            cm[d] -= 1;
            let (a, b) = (l.cell(cm), l.cell(q));
            let jump = alpha[b] - alpha[a];
            if jump == 0.0 {
                return;
            }
            *f += coefficient(a, b) * jump / l.h;
        });
    }
}

/// Recoil pressure of the vapour, `p_r(T) grad alpha` with `p_r = 0.54
/// p_sat(T)` ([`crate::material::vapour`]; Anisimov 1968, Knight 1979;
/// not in the paper), N/m3, added to `force` on interior faces: a normal
/// stress that pushes the liquid surface into the metal, on the same faces
/// and with the same face gradient of alpha as the CSF term, so that a
/// uniform recoil on a closed surface is balanced by the pressure
/// (balanced force). `p_r` at the mean face temperature, like sigma.
pub fn recoil_force(l: &Layout, law: &FlowLaw, alpha: &[f64], temperature: &[f64], force: [&mut [f64]; 3]) {
    let vapour = law.vapour;
    interface_face_force(l, alpha, force, |a, b| vapour.recoil_pressure(0.5 * (temperature[a] + temperature[b])));
}

/// Gravity in the p_rgh form of Eq. 9, `-(g . x_f) grad rho` on each
/// interior face (x_f the face centre), N/m3, added to `force`. With
/// `p = p_rgh + rho g . x` this balances hydrostatics exactly on the grid.
pub fn gravity_force(l: &Layout, law: &FlowLaw, rho: &[f64], force: [&mut [f64]; 3]) {
    let g = law.gravity;
    for (d, f_d) in force.into_iter().enumerate().take(l.dims) {
        par_fill(l.face_dims(d), f_d, |q, f| {
            if q[d] == 0 || q[d] == l.n[d] {
                return;
            }
            let mut cm = q;
            cm[d] -= 1;
            let (rb, ra) = (rho[l.cell(q)], rho[l.cell(cm)]);
            if rb == ra {
                // Adds +-0 to a force that is never -0: nothing.
                return;
            }
            let x = l.face_centre(d, q);
            let gx = g[0] * x[0] + g[1] * x[1] + if l.dims == 3 { g[2] * x[2] } else { 0.0 };
            *f += -gx * (rb - ra) / l.h;
        });
    }
}

/// Central difference of a cell field along `d` at cell `c` (one-sided at
/// the box), per m.
#[inline]
fn gradient(l: &Layout, field: &[f64], c: [usize; 3], d: usize) -> f64 {
    let lo = if c[d] > 0 {
        let mut m = c;
        m[d] -= 1;
        Some(m)
    } else {
        None
    };
    let hi = if c[d] + 1 < l.n[d] {
        let mut p = c;
        p[d] += 1;
        Some(p)
    } else {
        None
    };
    match (lo, hi) {
        (Some(m), Some(p)) => (field[l.cell(p)] - field[l.cell(m)]) / (2.0 * l.h),
        (None, Some(p)) => (field[l.cell(p)] - field[l.cell(c)]) / l.h,
        (Some(m), None) => (field[l.cell(c)] - field[l.cell(m)]) / l.h,
        (None, None) => 0.0,
    }
}

/// Marangoni stress, the last term of Eq. 9:
/// `|grad alpha| dsigma/dT (grad T - n (n . grad T))`, `n = grad alpha /
/// |grad alpha|`, evaluated per cell with central differences and averaged to
/// the faces, N/m3, added to `force`.
///
/// `dsigma/dT` is the material constant of Eq. 9 and Appendix A (the slope
/// of the liquid branch of Eq. 15), not the derivative of Eq. 15's erf
/// branch below the liquidus: that derivative peaks at `sigma_l / (1 + erf
/// 2) 2/sqrt(pi) 4 / (T_l - T_s)`, 250 times the liquid slope for the
/// literature Ti-6Al-4V (50 K freezing range), in the mushy zone where the
/// Darcy term is still weak (D dt << rho for f_l > 0.2), and drove the
/// particle-melting test to 35 m/s and spatter out of the box. The erf
/// branch still sets sigma itself (the normal force), which is what makes
/// the solid's surface inert. `cell_force` is a buffer of
/// `3 * cells`.
///
/// Density-scaled (Brackbill, Kothe & Zemach 1992, section 2.3; Yokoi 2014,
/// J. Comput. Phys. 278:221): the face value is weighted by `rho_f / <rho>`,
/// `<rho> = (rho_1 + rho_2) / 2`. Across the interface `int rho/<rho>
/// |grad alpha| dn = 1`, so the total stress is unchanged, but it acts on
/// the metal side: unscaled, the gas faces beside a Ti-6Al-4V surface (4500
/// times lighter) would take accelerations of ~1e8 m/s2 and a Courant
/// number above one in a single step. The tangential stress is not balanced
/// by a pressure gradient, so where it is applied matters.
pub fn marangoni_force(
    l: &Layout,
    law: &FlowLaw,
    alpha: &[f64],
    temperature: &[f64],
    cell_force: &mut [f64],
    force: [&mut [f64]; 3],
) {
    let nx = l.n[0];
    let stride = [1, nx, nx * l.n[1]];
    cell_force.par_chunks_mut(3 * nx).with_min_len(8).enumerate().for_each(|(r, row)| {
        let (j, k) = (r % l.n[1], r / l.n[1]);
        for (ii, out) in row.chunks_exact_mut(3).enumerate() {
            let c = [ii, j, k];
            let i = l.cell(c);
            // Away from the interface (alpha equal to all its neighbours')
            // every difference of alpha is exactly 0, so is the force.
            let a0 = alpha[i];
            let uniform = (0..l.dims).all(|d| {
                let s = stride[d];
                (c[d] == 0 || alpha[i - s] == a0) && (c[d] + 1 >= l.n[d] || alpha[i + s] == a0)
            });
            if uniform {
                out.fill(0.0);
                continue;
            }
            let mut ga = [0.0; 3];
            for (d, g) in ga.iter_mut().enumerate().take(l.dims) {
                *g = gradient(l, alpha, c, d);
            }
            let norm = (ga[0] * ga[0] + ga[1] * ga[1] + ga[2] * ga[2]).sqrt();
            if norm == 0.0 {
                out.fill(0.0);
                continue;
            }
            let mut gt = [0.0; 3];
            for (d, g) in gt.iter_mut().enumerate().take(l.dims) {
                *g = gradient(l, temperature, c, d);
            }
            let n = [ga[0] / norm, ga[1] / norm, ga[2] / norm];
            let nt = n[0] * gt[0] + n[1] * gt[1] + n[2] * gt[2];
            let s = norm * law.surface_tension_gradient;
            for d in 0..3 {
                out[d] = s * (gt[d] - n[d] * nt);
            }
        }
    });
    let rho_mean = 0.5 * (law.metal_density + law.gas_density);
    let cell_force = &*cell_force;
    for (d, f_d) in force.into_iter().enumerate().take(l.dims) {
        par_fill(l.face_dims(d), f_d, |q, f| {
            if q[d] == 0 || q[d] == l.n[d] {
                return;
            }
            let mut cm = q;
            cm[d] -= 1;
            let (a, b) = (l.cell(cm), l.cell(q));
            let weight = (law.density(alpha[a]) + law.density(alpha[b])) / rho_mean;
            *f += 0.25 * weight * (cell_force[3 * a + d] + cell_force[3 * b + d]);
        });
    }
}

/// Darcy damping coefficient per face, the mean of the two cells' `D(alpha,
/// T)` ([`FlowLaw::darcy`]), kg/(m3 s); applied implicitly by the projection.
pub fn darcy_coefficient(
    l: &Layout,
    law: &FlowLaw,
    alpha: &[f64],
    temperature: &[f64],
    cell: &mut [f64],
    out: [&mut [f64]; 3],
) {
    // In the gas (alpha = 0) D is exactly 0, and below `t_cold` the erf of
    // Eq. 18 is exactly -1 in floating point (argument below -6.4; libm
    // returns -(1 - 2^-1022) = -1 for |x| >= 6), so f_l = 0: both skip the
    // erf with bit-identical results.
    let t_cold = 0.5 * (law.solidus + law.liquidus) - 1.6 * (law.liquidus - law.solidus);
    cell.par_iter_mut().with_min_len(1024).enumerate().for_each(|(i, c)| {
        let (a, t) = (alpha[i], temperature[i]);
        *c = if a == 0.0 {
            0.0
        } else if t < t_cold {
            let fl = 0.0;
            law.darcy_constant * a * (1.0 - fl) * (1.0 - fl) / (fl * fl * fl + law.darcy_epsilon)
        } else {
            law.darcy(a, t)
        };
    });
    let cell = &*cell;
    for (d, o) in out.into_iter().enumerate().take(l.dims) {
        par_fill(l.face_dims(d), o, |q, o_f| {
            *o_f = if q[d] == 0 {
                cell[l.cell(q)]
            } else if q[d] == l.n[d] {
                let mut cm = q;
                cm[d] -= 1;
                cell[l.cell(cm)]
            } else {
                let mut cm = q;
                cm[d] -= 1;
                0.5 * (cell[l.cell(cm)] + cell[l.cell(q)])
            };
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::TI64_PAPER;
    use crate::mesh::Grid;
    use crate::native::vof::height::HeightWork;
    use crate::native::vof::shapes::Shape;
    use crate::native::vof::Boundary;

    #[test]
    fn surface_tension_from_the_wanted_cells_only_has_the_bits_of_the_whole_field() {
        // A drop of metal across the freezing range (150 K a cell; the
        // paper's alloy has f_l = 0 only 690 K below the middle of its
        // 459 K range): solid on one side, liquid on the other, so part of
        // its surface carries no tension.
        let grid = Grid { nx: 20, ny: 16, nz: 16, cell_size: 8e-6 };
        let l = Layout::new(&grid);
        let law = FlowLaw::new(&TI64_PAPER);
        let h = grid.cell_size;
        let alpha = Shape::Sphere { centre: [10.2 * h, 7.9 * h, 8.1 * h], radius: 6.0 * h }.fractions(&grid);
        let mid = 0.5 * (law.solidus + law.liquidus);
        let temperature: Vec<f64> = (0..grid.cells()).map(|c| mid + 150.0 * ((c % grid.nx) as f64 - 14.0)).collect();
        let mut wanted = vec![false; grid.cells()];
        surface_tension_cells(&l, &law, &alpha, &temperature, 1e-8, &mut wanted);
        // All molten, every cell beside a jump of alpha is wanted.
        let mut molten = vec![false; grid.cells()];
        surface_tension_cells(&l, &law, &alpha, &vec![law.liquidus + 100.0; grid.cells()], 1e-8, &mut molten);
        let count = |w: &[bool]| w.iter().filter(|&&w| w).count();
        let (chosen, all) = (count(&wanted), count(&molten));
        assert!(chosen > all / 4 && chosen < 3 * all / 4, "{chosen} of {all} cells wanted");
        let settings = crate::native::vof::height::HeightSettings::default();
        let forces = |mask: Option<&[bool]>| {
            let mut kappa = vec![0.0; grid.cells()];
            HeightWork::new().curvature_where(&grid, &alpha, Boundary::Closed, &settings, mask, &mut kappa).unwrap();
            let mut f = [vec![0.0; l.faces(0)], vec![0.0; l.faces(1)], vec![0.0; l.faces(2)]];
            let [fx, fy, fz] = &mut f;
            surface_tension_force(&l, &law, &alpha, &temperature, &kappa, [fx, fy, fz]);
            f
        };
        let (whole, part) = (forces(None), forces(Some(&wanted)));
        let mut loaded = 0;
        for d in 0..3 {
            for (q, (a, b)) in whole[d].iter().zip(&part[d]).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "axis {d} face {q}: {a} against {b}");
                loaded += (*a != 0.0) as usize;
            }
        }
        assert!(loaded > 0);
    }
}
