//! Tests of the native DEM against theory (run with the optimised test profile).

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

const RHO: f64 = 4430.0;

fn params(e: f64, mu: f64, young: f64, dt: f64) -> DemParams {
    DemParams {
        young_modulus: young,
        poisson_ratio: 0.3,
        restitution: e,
        friction: mu,
        rolling_friction: 0.0,
        rolling_model: RollingModel::Off,
        rolling_damping: 0.3,
        density: RHO,
        gravity: [0.0; 3],
        dt,
        skin: 0.0,
        drag: None,
    }
}

fn mass(r: f64) -> f64 {
    RHO * 4.0 / 3.0 * PI * r * r * r
}

/// Head-on collision of two equal spheres: (restitution, contact time, t_c theory).
fn head_on(e: f64, steps_per_tc: f64) -> (f64, f64, f64) {
    let (r, young, nu, v) = (1.0e-4, 1.0e8, 0.3, 0.5);
    let ystar = young / (2.0 * (1.0 - nu * nu));
    let (mstar, rstar) = (0.5 * mass(r), 0.5 * r);
    let vrel = 2.0 * v;
    let tc = 2.87 * (mstar * mstar / (rstar * ystar * ystar * vrel)).powf(0.2);
    let mut p = params(e, 0.0, young, tc / steps_per_tc);
    p.skin = 0.2 * r;
    let l = 40.0 * r;
    let c = [[0.5 * l - 1.01 * r, 0.5 * l, 0.0], [0.5 * l + 1.01 * r, 0.5 * l, 0.0]];
    let mut s = DemSystem::new(p, l, l, &c, &[r, r], &[[v, 0.0, 0.0], [-v, 0.0, 0.0]], vec![]).expect("valid");
    let mut in_contact = 0u64;
    let mut was = false;
    for _ in 0..(20.0 * steps_per_tc) as u64 {
        s.step();
        let now = s.contact_pairs() > 0;
        if now {
            in_contact += 1;
        }
        if was && !now {
            break;
        }
        was = now;
    }
    let vr = s.velocities()[1][0] - s.velocities()[0][0];
    (vr / vrel, in_contact as f64 * s.params().dt, tc)
}

#[test]
fn head_on_restitution_and_hertz_contact_time() {
    for e in [0.3, 0.5, 0.9] {
        let (got, _, _) = head_on(e, 2000.0);
        let err = (got - e).abs() / e;
        eprintln!("restitution asked {e}: got {got:.5}, relative error {err:.2e}");
        assert!(err < 0.01, "e = {e}: got {got}");
    }
    let (got, t, tc) = head_on(1.0, 2000.0);
    let err = (t - tc).abs() / tc;
    eprintln!("elastic: e {got:.8}, contact time {t:.4e} s vs Hertz {tc:.4e} s, relative error {err:.2e}");
    assert!(err < 0.02, "t = {t}, tc = {tc}");
    assert!((got - 1.0).abs() < 1e-4);
}

#[test]
fn undamped_oblique_collision_conserves_energy_and_momentum() {
    let (r1, r2) = (1.0e-4, 0.7e-4);
    let mut p = params(1.0, 0.0, 1.0e8, 0.0);
    let tr = rayleigh_time(r2, RHO, 1.0e8, 0.3);
    p.dt = 0.01 * tr;
    p.skin = 0.3 * r2;
    let l = 40.0 * r1;
    let c = [[0.5 * l - 1.2 * r1, 0.5 * l, 0.5 * l], [0.5 * l + 1.2 * r2, 0.5 * l + 0.8 * r2, 0.5 * l + 0.1 * r2]];
    let v = [[0.4, 0.05, -0.02], [-0.6, -0.1, 0.03]];
    let mut s = DemSystem::new(p, l, l, &c, &[r1, r2], &v, vec![]).expect("valid");
    let mom = |s: &DemSystem| {
        let mut m = [0.0; 3];
        for (v, mm) in s.velocities().iter().zip(s.masses()) {
            for a in 0..3 {
                m[a] += mm * v[a];
            }
        }
        m
    };
    let (e0, p0) = (s.kinetic_energy() + s.rotational_energy(), mom(&s));
    let mut touched = false;
    for _ in 0..200_000 {
        s.step();
        touched |= s.contact_pairs() > 0;
        if touched && s.contact_pairs() == 0 {
            break;
        }
    }
    assert!(touched);
    let (e1, p1) = (s.kinetic_energy() + s.rotational_energy(), mom(&s));
    let drift = (e1 - e0).abs() / e0;
    let pscale = mass(r1) * 0.6;
    let dp = (0..3).map(|a| (p1[a] - p0[a]).abs()).fold(0.0, f64::max) / pscale;
    eprintln!("oblique elastic collision: energy drift {drift:.2e}, momentum change {dp:.2e} (relative)");
    assert!(drift < 1e-6, "{drift}");
    assert!(dp < 1e-12, "{dp}");
}

/// A flat square mesh [-l, 2l]^2 at z = 0 of two triangles.
fn floor(l: f64) -> Wall {
    let (a, b) = (-l, 2.0 * l);
    Wall::Mesh { triangles: vec![[[a, a, 0.0], [b, a, 0.0], [b, b, 0.0]], [[a, a, 0.0], [b, b, 0.0], [a, b, 0.0]]] }
}

/// A sphere on a horizontal mesh with gravity tilted by `theta` (the same as
/// an inclined plane): its mean acceleration along the slope, m/s2, and its
/// displacement along the slope, m.
fn incline(theta: f64, mu: f64, rolling: RollingModel, mur: f64) -> (f64, f64) {
    let (r, young, g) = (5.0e-5, 1.0e9, 9.81);
    let mut p = params(0.5, mu, young, 0.05 * rayleigh_time(r, RHO, young, 0.3));
    p.rolling_model = rolling;
    p.rolling_friction = mur;
    p.gravity = [g * theta.sin(), 0.0, -g * theta.cos()];
    p.skin = 0.2 * r;
    let l = 2000.0 * r;
    // start at the normal equilibrium overlap
    let ystar = young / (2.0 * (1.0 - 0.09));
    let fnorm = mass(r) * g * theta.cos();
    let delta = (fnorm / (4.0 / 3.0 * ystar * r.sqrt())).powf(2.0 / 3.0);
    let c = [[0.5 * l, 0.5 * l, r - delta]];
    let mut s = DemSystem::new(p, l, l, &c, &[r], &[[0.0; 3]], vec![floor(l)]).expect("valid");
    let dt = s.params().dt;
    let n1 = (0.002 / dt) as u64;
    s.run(n1);
    let (v1, x1, t1) = (s.velocities()[0][0], s.positions()[0][0], s.time());
    s.run(n1);
    let (v2, x2, t2) = (s.velocities()[0][0], s.positions()[0][0], s.time());
    let _ = x1;
    ((v2 - v1) / (t2 - t1), x2 - 0.5 * l)
}

#[test]
fn inclined_plane_rolling_sliding_and_rolling_resistance() {
    let g = 9.81;
    let th = 20f64.to_radians();
    let (a, _) = incline(th, 0.5, RollingModel::Off, 0.0);
    let theory = 5.0 / 7.0 * g * th.sin();
    eprintln!("rolling, 20 deg, mu 0.5: a = {a:.5} vs 5/7 g sin = {theory:.5} ({:.2e})", (a - theory) / theory);
    assert!(((a - theory) / theory).abs() < 0.02, "{a} vs {theory}");

    let th = 30f64.to_radians();
    let (a, _) = incline(th, 0.1, RollingModel::Off, 0.0);
    let theory = g * (th.sin() - 0.1 * th.cos());
    eprintln!("sliding, 30 deg, mu 0.1: a = {a:.5} vs g(sin - mu cos) = {theory:.5} ({:.2e})", (a - theory) / theory);
    assert!(((a - theory) / theory).abs() < 0.02, "{a} vs {theory}");

    // cdt: at rest while tan(theta) < mu_r, otherwise a = 5/7 g (sin - mu_r cos)
    let r = 5.0e-5;
    let th = 10f64.to_radians();
    let (a, dx) = incline(th, 0.5, RollingModel::Cdt, 0.3);
    eprintln!("cdt mu_r 0.3, 10 deg: a = {a:.3e}, displacement {:.3e} r", dx / r);
    assert!(dx.abs() < 1e-2 * r && a.abs() < 1e-2, "{a} {dx}");
    let (a, dx) = incline(th, 0.5, RollingModel::Epsd, 0.3);
    eprintln!("epsd mu_r 0.3, 10 deg: a = {a:.3e}, displacement {:.3e} r", dx / r);
    assert!(dx.abs() < 1e-2 * r && a.abs() < 1e-2, "{a} {dx}");
    let th = 25f64.to_radians();
    let (a, _) = incline(th, 0.5, RollingModel::Cdt, 0.3);
    let theory = 5.0 / 7.0 * g * (th.sin() - 0.3 * th.cos());
    eprintln!(
        "cdt mu_r 0.3, 25 deg: a = {a:.5} vs 5/7 g (sin - mu_r cos) = {theory:.5} ({:.2e})",
        (a - theory) / theory
    );
    assert!(((a - theory) / theory).abs() < 0.03, "{a} vs {theory}");
}

/// Settle a sphere above (x0, y0) on `wall`, then run long: (rest height,
/// displacement during the long run, lowest height seen), m.
fn rest_on(wall: Wall, l: f64, x0: f64, y0: f64) -> (f64, f64, f64) {
    let (r, young) = (5.0e-5, 1.0e6);
    let mut p = params(0.3, 0.5, young, 0.05 * rayleigh_time(r, RHO, young, 0.3));
    p.gravity = [0.0, 0.0, -9.81];
    p.skin = 0.2 * r;
    let mut s = DemSystem::new(p, l, l, &[[x0, y0, 1.001 * r]], &[r], &[[0.0; 3]], vec![wall]).expect("valid");
    let mut zmin = f64::INFINITY;
    for _ in 0..40 {
        s.run(1000);
        zmin = zmin.min(s.positions()[0][2]);
    }
    let a = s.positions()[0];
    for _ in 0..200 {
        s.run(1000);
        zmin = zmin.min(s.positions()[0][2]);
    }
    let b = s.positions()[0];
    let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
    (b[2], d, zmin)
}

#[test]
fn sphere_rests_on_an_edge_a_vertex_and_a_seam_as_on_a_plane() {
    let r = 5.0e-5;
    let l = 20.0 * r;
    let (zp, dp, _) = rest_on(Wall::PlaneZ { z: 0.0 }, l, 0.5 * l, 0.5 * l);
    let delta = r - zp;
    eprintln!("plane: rest overlap {:.3e} r, drift {:.1e} r", delta / r, dp / r);
    assert!(delta > 1e-4 * r);
    let c = 0.5 * l;
    // square [0,l]^2 split along its diagonal: rest on the diagonal edge
    let edge = Wall::Mesh {
        triangles: vec![[[0.0, 0.0, 0.0], [l, 0.0, 0.0], [l, l, 0.0]], [[0.0, 0.0, 0.0], [l, l, 0.0], [0.0, l, 0.0]]],
    };
    // six triangles around the vertex (c, c)
    let mut fan = Vec::new();
    for k in 0..6 {
        let (a0, a1) = (k as f64 * PI / 3.0, (k + 1) as f64 * PI / 3.0);
        let rr = 0.7 * l;
        fan.push([
            [c, c, 0.0],
            [c + rr * a0.cos(), c + rr * a0.sin(), 0.0],
            [c + rr * a1.cos(), c + rr * a1.sin(), 0.0],
        ]);
    }
    // two separate coplanar triangles (duplicated vertices) meeting at x = c;
    // the sphere sits off the seam: a face contact with one, an edge contact with the other
    let seam = Wall::Mesh {
        triangles: vec![
            [[-l, -l, 0.0], [c, -l, 0.0], [c, 2.0 * l, 0.0]],
            [[c, -l, 0.0], [2.0 * l, 0.5 * l, 0.0], [c, 2.0 * l, 0.0]],
        ],
    };
    let cases = [
        ("edge", edge, c, c),
        ("vertex", Wall::Mesh { triangles: fan }, c, c),
        ("seam", seam, c - 0.3 * r, c),
        ("seam (other side)", Wall::Mesh { triangles: vec![] }, c + 0.3 * r, c),
    ];
    for (name, wall, x0, y0) in cases {
        let wall = if let Wall::Mesh { triangles } = &wall {
            if triangles.is_empty() {
                Wall::Mesh {
                    triangles: vec![
                        [[-l, -l, 0.0], [c, -l, 0.0], [c, 2.0 * l, 0.0]],
                        [[c, -l, 0.0], [2.0 * l, 0.5 * l, 0.0], [c, 2.0 * l, 0.0]],
                    ],
                }
            } else {
                wall
            }
        } else {
            wall
        };
        let (z, d, zmin) = rest_on(wall, l, x0, y0);
        eprintln!(
            "{name}: height - plane height {:.2e} r, drift {:.2e} r, lowest {:.4} r",
            (z - zp) / r,
            d / r,
            zmin / r
        );
        assert!(d < 1e-3 * r, "{name}: moved {d}");
        assert!((z - zp).abs() < 1e-3 * r && (z - zp).abs() < 0.05 * delta, "{name}: z {z} vs {zp}");
        assert!(zmin > 0.9 * r, "{name}: fell to {zmin}");
    }
}

/// Two spheres approaching along x, centred on `xc`: the velocities after.
fn pair_at(xc: f64, l: f64) -> [[f64; 3]; 2] {
    let r = 1.0e-4;
    let mut p = params(0.5, 0.3, 1.0e8, 0.02 * rayleigh_time(r, RHO, 1.0e8, 0.3));
    p.skin = 0.2 * r;
    let c = [[xc - 1.05 * r, 0.5 * l, 0.0], [xc + 1.05 * r, 0.5 * l + 0.3 * r, 0.0]];
    let mut s = DemSystem::new(p, l, l, &c, &[r, r], &[[0.3, 0.0, 0.0], [-0.3, 0.05, 0.0]], vec![]).expect("valid");
    s.run(20_000);
    [s.velocities()[0], s.velocities()[1]]
}

#[test]
fn a_pair_straddling_the_periodic_boundary_collides_like_one_inside() {
    let l = 12.0e-4;
    let inside = pair_at(0.5 * l, l);
    let across = pair_at(0.0, l);
    eprintln!("inside {inside:?}\nacross {across:?}");
    assert!((inside[0][0] - 0.3).abs() > 0.1, "no collision happened");
    for k in 0..2 {
        for a in 0..3 {
            assert!((inside[k][a] - across[k][a]).abs() < 1e-9, "{inside:?} {across:?}");
        }
    }
}

/// A cloud of `n` particles on a jittered lattice above a plane at z = 0.
fn cloud(n: usize, seed: u64, lx: f64, rmin: f64, rmax: f64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pitch = 2.0 * rmax * 1.25;
    let per = (lx / pitch).floor() as usize;
    let mut c = Vec::with_capacity(n);
    let mut r = Vec::with_capacity(n);
    for k in 0..n {
        let (ix, iy, iz) = (k % per, (k / per) % per, k / (per * per));
        let j = 0.1 * rmax;
        c.push([
            (ix as f64 + 0.5) * pitch + rng.random_range(-j..j),
            (iy as f64 + 0.5) * pitch + rng.random_range(-j..j),
            rmax * 1.1 + iz as f64 * pitch + rng.random_range(-j..j),
        ]);
        r.push(rng.random_range(rmin..rmax));
    }
    (c, r)
}

/// Soft spheres (E = 1e7) under gravity with cdt rolling, dt = 0.1 Rayleigh time of `rmin`.
fn settling_params(rmin: f64) -> DemParams {
    let young = 1.0e7;
    let mut p = params(0.3, 0.5, young, 0.1 * rayleigh_time(rmin, RHO, young, 0.3));
    p.gravity = [0.0, 0.0, -9.81];
    p.rolling_model = RollingModel::Cdt;
    p.rolling_friction = 0.1;
    p.skin = 0.3 * rmin;
    p
}

fn pile(threads: usize) -> Vec<[f64; 3]> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    pool.install(|| {
        let (rmin, rmax) = (8.0e-6, 15.0e-6);
        let lx = 20.0 * rmax;
        let (c, r) = cloud(200, 7, lx, rmin, rmax);
        let p = settling_params(rmin);
        let v = vec![[0.0, 0.0, -0.1]; c.len()];
        let mut s = DemSystem::new(p, lx, lx, &c, &r, &v, vec![Wall::PlaneZ { z: 0.0 }]).expect("valid");
        s.run(5000);
        s.positions().to_vec()
    })
}

#[test]
fn runs_are_bit_identical_and_independent_of_the_thread_count() {
    let a = pile(2);
    let b = pile(2);
    assert!(a.iter().zip(&b).all(|(p, q)| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits())));
    let c = pile(1);
    let same = a.iter().zip(&c).all(|(p, q)| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits()));
    eprintln!("1 vs 2 threads bit-identical: {same}");
    assert!(same);
}

fn pile_with_skin(skin: f64) -> (Vec<[f64; 3]>, u64) {
    let (rmin, rmax) = (8.0e-6, 15.0e-6);
    let lx = 20.0 * rmax;
    let (c, r) = cloud(200, 5, lx, rmin, rmax);
    let young = 1.0e7;
    let mut p = params(0.3, 0.5, young, 0.1 * rayleigh_time(rmin, RHO, young, 0.3));
    p.gravity = [0.0, 0.0, -9.81];
    p.rolling_model = RollingModel::Epsd;
    p.rolling_friction = 0.1;
    p.skin = skin;
    let v = vec![[0.0, 0.0, -0.1]; c.len()];
    let mut s = DemSystem::new(p, lx, lx, &c, &r, &v, vec![Wall::PlaneZ { z: 0.0 }]).expect("valid");
    s.run(8000);
    (s.positions().to_vec(), s.neighbour_rebuilds())
}

#[test]
fn contact_histories_survive_neighbour_rebuilds() {
    // The same pile with a thin and a thick skin: different rebuild counts,
    // but every touching pair is evaluated with the same history, so the
    // trajectories are bit-identical (adding the zero forces of extra
    // non-touching list entries changes nothing). Dropping histories at a
    // rebuild would break this.
    let (a, na) = pile_with_skin(0.02 * 8.0e-6);
    let (b, nb) = pile_with_skin(0.6 * 8.0e-6);
    eprintln!("rebuilds: thin skin {na}, thick skin {nb}");
    assert!(na > 2 * nb, "{na} {nb}");
    assert!(a.iter().zip(&b).all(|(p, q)| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits())));
}

#[test]
fn stokes_and_schiller_naumann_drag_give_the_terminal_velocity() {
    let r = 10.0e-6;
    let (rho_g, mu) = (1.2, 1.8e-5);
    let g = 9.81;
    for law in [DragLaw::Stokes, DragLaw::SchillerNaumann] {
        let mut p = params(0.5, 0.0, 1e8, 2.0e-6);
        p.gravity = [0.0, 0.0, -g];
        p.drag = Some((law, rho_g, mu, [0.01, 0.0, 0.0]));
        let mut s = DemSystem::new(p, 1e-3, 1e-3, &[[5e-4, 5e-4, 0.0]], &[r], &[[0.0; 3]], vec![]).expect("valid");
        s.run(50_000);
        let v = s.velocities()[0];
        // terminal: m g = 3 pi mu d |u - v| (1 + 0.15 Re^0.687), solved by fixed point
        let (m, d) = (mass(r), 2.0 * r);
        let mut vt = m * g / (3.0 * PI * mu * d);
        if law == DragLaw::SchillerNaumann {
            for _ in 0..100 {
                let re = rho_g * vt * d / mu;
                vt = m * g / (3.0 * PI * mu * d * (1.0 + 0.15 * re.powf(0.687)));
            }
        }
        eprintln!("{law:?}: vz = {:.6e} vs terminal {:.6e}, vx = {:.4e}", v[2], -vt, v[0]);
        assert!((v[2] + vt).abs() < 1e-3 * vt, "{v:?} vs {vt}");
        assert!((v[0] - 0.01).abs() < 1e-3 * 0.01);
    }
}

#[test]
fn a_loose_cloud_settles_on_a_plane_floor() {
    let (rmin, rmax) = (10.0e-6, 15.0e-6);
    let lx = 24.0 * rmax;
    let (c, r) = cloud(300, 11, lx, rmin, rmax);
    let p = settling_params(rmin);
    let v = vec![[0.0; 3]; c.len()];
    let mut s = DemSystem::new(p, lx, lx, &c, &r, &v, vec![Wall::PlaneZ { z: 0.0 }]).expect("valid");
    let mut below = false;
    let mut settled = false;
    for _ in 0..400 {
        s.run(1000);
        below |= s.positions().iter().any(|p| p[2] <= 0.0);
        if s.time() > 0.005 && s.max_speed() < 2e-3 {
            settled = true;
            break;
        }
    }
    let ov = s.max_overlap();
    let wall_ov = s.positions().iter().zip(s.radii()).map(|(p, r)| (r - p[2]) / r).fold(f64::NEG_INFINITY, f64::max);
    eprintln!(
        "cloud: settled {settled} at t = {:.4} s ({} steps), max speed {:.2e} m/s, max overlap {:.2e} r_min, wall {:.2e} r, rebuilds {}, contacts {}",
        s.time(),
        s.steps(),
        s.max_speed(),
        ov / rmin,
        wall_ov,
        s.neighbour_rebuilds(),
        s.contact_pairs()
    );
    assert!(settled && !below);
    assert!(ov < 0.01 * rmin && wall_ov < 0.01);
}

#[test]
fn bad_inputs_are_refused() {
    let p = params(0.5, 0.5, 1e8, 1e-8);
    let l = 1e-3;
    let mut q = p.clone();
    q.dt = 0.0;
    assert!(matches!(DemSystem::new(q, l, l, &[], &[], &[], vec![]), Err(DemError::BadParameter { name: "dt", .. })));
    assert!(matches!(
        DemSystem::new(p.clone(), l, l, &[[0.0; 3]], &[], &[], vec![]),
        Err(DemError::LengthMismatch { .. })
    ));
    assert!(matches!(
        DemSystem::new(p.clone(), l, l, &[[0.0; 3]], &[-1.0], &[[0.0; 3]], vec![]),
        Err(DemError::BadParticle { .. })
    ));
    assert!(matches!(
        DemSystem::new(p, l, l, &[[0.0; 3]], &[0.3 * l], &[[0.0; 3]], vec![]),
        Err(DemError::ParticleTooWide { .. })
    ));
}

#[test]
#[ignore]
fn benchmark_settled_bed() {
    let (rmin, rmax) = (10.0e-6, 15.0e-6);
    let lx = 60.0 * rmax;
    let n = 3000;
    let (c, r) = cloud(n, 3, lx, rmin, rmax);
    let p = settling_params(rmin);
    let v = vec![[0.0; 3]; c.len()];
    let mut s = DemSystem::new(p, lx, lx, &c, &r, &v, vec![Wall::PlaneZ { z: 0.0 }]).expect("valid");
    let t0 = std::time::Instant::now();
    s.run(2000);
    let el = t0.elapsed().as_secs_f64();
    eprintln!("falling cloud: {:.3e} particle-steps/s", 2000.0 * n as f64 / el);
    for _ in 0..400 {
        s.run(1000);
        if s.time() > 0.01 && s.max_speed() < 1e-2 {
            break;
        }
    }
    eprintln!("settled after {} steps: max speed {:.2e} m/s, {} contacts", s.steps(), s.max_speed(), s.contact_pairs());
    let (x, v) = (s.positions().to_vec(), s.velocities().to_vec());
    for skin in [0.3 * rmin, 0.1 * rmin] {
        let mut q = s.params().clone();
        q.skin = skin;
        let mut b = DemSystem::new(q, lx, lx, &x, &r, &v, vec![Wall::PlaneZ { z: 0.0 }]).expect("valid");
        b.run(200);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            let rb = b.neighbour_rebuilds();
            let t0 = std::time::Instant::now();
            pool.install(|| b.run(2000));
            let el = t0.elapsed().as_secs_f64();
            eprintln!(
                "settled bed, skin {:.2} r_min, {threads} thread(s): {:.3e} particle-steps/s, {:.3} ms/step ({} contacts, {} rebuilds in 2000 steps)",
                skin / rmin,
                2000.0 * n as f64 / el,
                1e3 * el / 2000.0,
                b.contact_pairs(),
                b.neighbour_rebuilds() - rb
            );
        }
    }
}

/// A loaded sphere sliding across the periodic side on a mesh floor keeps
/// its floor contact: crossing x = lx moves it away from the mesh
/// candidates found for it, so the wrap must trigger a rebuild (without it,
/// the sphere loses the floor for up to skin/2 of travel and sinks
/// through it under load, then is shot out of the bed).
#[test]
fn a_loaded_sphere_crossing_the_periodic_side_stays_on_a_mesh_floor() {
    let (r, lx, young) = (10.0e-6, 100.0e-6, 1.0e7);
    let mut p = params(0.3, 0.0, young, 0.1 * rayleigh_time(r, RHO, young, 0.3));
    // The load of a powder pile, as a strong gravity.
    p.gravity = [0.0, 0.0, -1.0e4];
    p.skin = 0.5 * r;
    let floor = crate::mesh::triangle::triangulate_height_field(lx, lx, 4, 4, |_, _| 0.0);
    let mut s = DemSystem::new(
        p,
        lx,
        lx,
        &[[lx - 2.0e-6, 50.0e-6, r]],
        &[r],
        &[[0.05, 0.0, 0.0]],
        vec![Wall::Mesh { triangles: floor }],
    )
    .expect("valid");
    let (mut z_min, mut z_max, mut crossed) = (f64::INFINITY, 0.0f64, false);
    for _ in 0..400 {
        s.run(5);
        let x = s.positions()[0];
        z_min = z_min.min(x[2]);
        z_max = z_max.max(x[2]);
        crossed |= x[0] < 0.5 * lx;
    }
    assert!(crossed, "the sphere never crossed x = lx");
    assert!(z_min > 0.95 * r && z_max < 1.05 * r, "height left [{z_min:e}, {z_max:e}] around r = {r:e}");
}

/// The cheap distance bound of the mesh contacts never calls a triangle far
/// that is within reach: random triangles (some slivers, some degenerate)
/// and points near them, against the exact closest point. It must also
/// reject most of the far ones, or it saves nothing.
#[test]
fn the_triangle_distance_bound_never_drops_a_triangle_within_reach() {
    use crate::mesh::triangle::closest_point_on_triangle;
    use crate::mesh::vector::{norm, sub};
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut far, mut rejected) = (0usize, 0usize);
    for k in 0..200_000 {
        let mut p3 = || [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        let mut t = [p3(), p3(), p3()];
        match k % 10 {
            // a sliver and a triangle collapsed to a segment
            0 => t[2] = [t[0][0] + 1e-9, t[0][1], t[0][2]],
            1 => t[2] = t[1],
            _ => {}
        }
        let t = t.map(|v| v.map(|c| 4.0e-6 * c));
        let p = [0, 1, 2].map(|_| 2.0e-5 * rng.random_range(-1.0..1.0));
        let reach = rng.random_range(1.0e-6..2.0e-5);
        let d = norm(sub(p, closest_point_on_triangle(p, &t)));
        let beyond = walls::TriBound::new(&t).surely_beyond(p, reach);
        assert!(!beyond || d >= reach, "case {k}: distance {d:e} < reach {reach:e} called far");
        if d > 1.5 * reach {
            far += 1;
            rejected += usize::from(beyond);
        }
    }
    eprintln!("rejected {rejected} of {far} triangles farther than 1.5 reach");
    assert!(rejected as f64 > 0.9 * far as f64, "{rejected} of {far}");
}

/// A pile settling on a bumpy mesh floor with a thin and a thick skin:
/// mesh candidates are gathered within r + skin/2, which holds every
/// triangle a particle can touch before the next rebuild, so both runs
/// find the same wall contacts and are bit-identical. A reach too short for
/// the thick skin would lose contacts there and the runs would differ.
#[test]
fn mesh_floor_contacts_are_the_same_for_a_thin_and_a_thick_skin() {
    let (rmin, rmax) = (8.0e-6, 15.0e-6);
    let lx = 20.0 * rmax;
    let (c, r) = cloud(200, 9, lx, rmin, rmax);
    let young = 1.0e7;
    let tau = std::f64::consts::TAU;
    let tris = crate::mesh::triangle::triangulate_height_field(lx, lx, 60, 60, |x, y| {
        -5.0e-6 + 3.0e-6 * (2.0 * tau * x / lx).sin() * (tau * y / lx).cos()
    });
    let run = |skin: f64| {
        let mut p = params(0.3, 0.5, young, 0.1 * rayleigh_time(rmin, RHO, young, 0.3));
        p.gravity = [0.0, 0.0, -9.81];
        p.skin = skin;
        let v = vec![[0.0, 0.0, -0.1]; c.len()];
        let mut s = DemSystem::new(p, lx, lx, &c, &r, &v, vec![Wall::Mesh { triangles: tris.clone() }]).expect("valid");
        s.run(8000);
        let low = s.positions().iter().zip(&r).filter(|(x, &ri)| x[2] < ri + 3.0e-6).count();
        (s.positions().to_vec(), s.neighbour_rebuilds(), low)
    };
    let (a, na, low) = run(0.02 * rmin);
    let (b, nb, _) = run(0.6 * rmin);
    eprintln!("rebuilds: thin skin {na}, thick skin {nb}; {low} particles on the floor");
    assert!(na > 2 * nb, "{na} {nb}");
    assert!(low > 20, "only {low} particles reached the floor: the test checks no floor contacts");
    assert!(a.iter().zip(&b).all(|(p, q)| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits())));
}

/// A blade passing over a resting sphere: with the edge above the sphere's
/// top it passes without touching it; with the edge below the sphere's
/// centre the sphere is pushed along at the blade's speed and ends in front
/// of the blade's face.
#[test]
fn a_blade_passes_over_a_small_sphere_and_pushes_a_large_one() {
    let (r, lx, young) = (10.0e-6, 400.0e-6, 1.0e7);
    let mut p = params(0.3, 0.5, young, 0.1 * rayleigh_time(r, RHO, young, 0.3));
    p.gravity = [0.0, 0.0, -9.81];
    p.skin = 0.5 * r;
    let speed = 0.05;
    let run = |z_edge: f64| {
        let path = RecoaterPath { x0: 20.0e-6, speed, start: 0.0, stop_x: 300.0e-6 };
        let blade = Wall::Recoater { shape: RecoaterShape::Blade { thickness: 10.0e-6, z_edge }, path };
        let mut s = DemSystem::new(
            p.clone(),
            lx,
            lx,
            &[[100.0e-6, 100.0e-6, 0.999 * r]],
            &[r],
            &[[0.0; 3]],
            vec![Wall::PlaneZ { z: 0.0 }, blade],
        )
        .expect("valid");
        let steps = (4.0e-3 / p.dt) as u64;
        s.run(steps);
        (s.positions()[0], path.at(s.time()).0)
    };
    // Edge 5 % of r above the top: never touched.
    let (x, _) = run(2.1 * r);
    assert!((x[0] - 100.0e-6).abs() < 1e-3 * r, "the blade moved the sphere under it to x = {:e}", x[0]);
    // Edge below the centre: pushed ahead of the face (at 220 um after
    // 4 ms at 0.05 m/s from 20 um). Each hit sends the sphere off faster
    // than the blade (restitution), so it rolls ahead until the face
    // catches it again: it is in front of the face, not under it, and has
    // travelled most of the blade's 200 um.
    let (x, face) = run(0.5 * r);
    assert!(x[0] > face + 0.99 * r, "sphere at {:e} behind or under the face at {face:e}", x[0]);
    assert!(x[0] - 100.0e-6 > 100.0e-6, "sphere at {:e} was not carried", x[0]);
}

/// The recoater's contact geometry and surface velocity against hand
/// values: the blade's face, lower edge and corner; the roller's surface
/// point and `v + omega e_y x (q - c)` (at the lowest line `v - omega R`).
#[test]
fn recoater_contact_points_and_surface_velocities_are_the_hand_values() {
    let path = RecoaterPath { x0: 0.0, speed: 0.1, start: 1.0e-3, stop_x: 1.0e-3 };
    // At t = 2 ms the front is at 0.1 m/s x 1 ms = 100 um, moving.
    assert_eq!(path.at(2.0e-3), (1.0e-4, 0.1));
    assert_eq!(path.at(0.5e-3), (0.0, 0.0));
    assert_eq!(path.at(1.0), (1.0e-3, 0.0));
    let t = 2.0e-3;
    let blade = RecoaterShape::Blade { thickness: 20.0e-6, z_edge: 50.0e-6 };
    let r = 10.0e-6;
    // In front of the face, above the edge: the face point.
    let (q, d, v) = recoater_contact(&blade, &path, t, [105.0e-6, 3.0e-6, 80.0e-6], r).expect("touch");
    assert_eq!((q, v), ([100.0e-6, 3.0e-6, 80.0e-6], [0.1, 0.0, 0.0]));
    assert!((d - 5.0e-6).abs() < 1e-18);
    // Under the lower edge, between face and back: straight up.
    let (q, d, _) = recoater_contact(&blade, &path, t, [90.0e-6, 0.0, 42.0e-6], r).expect("touch");
    assert_eq!(q, [90.0e-6, 0.0, 50.0e-6]);
    assert!((d - 8.0e-6).abs() < 1e-18);
    // Beyond the lower front corner: the corner, at the diagonal distance.
    let (q, d, _) = recoater_contact(&blade, &path, t, [105.0e-6, 0.0, 43.0e-6], r).expect("touch");
    assert_eq!(q, [100.0e-6, 0.0, 50.0e-6]);
    assert!((d - 74.0f64.sqrt() * 1.0e-6).abs() < 1e-17, "{d:e}");
    assert!(recoater_contact(&blade, &path, t, [111.0e-6, 0.0, 80.0e-6], r).is_none(), "11 um off the face");
    let (radius, omega) = (50.0e-6, -2000.0);
    let roller = RecoaterShape::Roller { radius, z_axis: 100.0e-6, omega };
    // Straight below the axis: the lowest line, moving at v - omega R.
    let (q, d, v) = recoater_contact(&roller, &path, t, [100.0e-6, 0.0, 45.0e-6], r).expect("touch");
    assert!((q[0] - 100.0e-6).abs() < 1e-18 && (q[2] - 50.0e-6).abs() < 1e-18, "{q:?}");
    assert!((d - 5.0e-6).abs() < 1e-17);
    assert!((v[0] - (0.1 - omega * radius)).abs() < 1e-15 && v[2].abs() < 1e-15, "{v:?}");
    // In front, at axis height: the surface moves vertically at -omega R.
    let (_, _, v) = recoater_contact(&roller, &path, t, [155.0e-6, 0.0, 100.0e-6], r).expect("touch");
    assert!((v[0] - 0.1).abs() < 1e-15 && (v[2] + omega * radius).abs() < 1e-15, "{v:?}");
}
