use super::*;
use crate::geometry::substrate_alpha;
use std::f64::consts::PI;

const H: f64 = 2e-6;

#[test]
fn flat_surface_height_map_is_exact_on_faces_and_centres() {
    let grid = Grid { nx: 10, ny: 8, nz: 20, cell_size: H };
    for level in [7.0, 7.5, 12.0] {
        let alpha = substrate_alpha(&grid, level * H);
        let map = height_map(&grid, &alpha, 0.5);
        let worst = map.heights.iter().map(|z| (z - level * H).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-12 * level * H, "level {level}: error {worst}");
        let r = roughness(&map);
        assert_eq!((r.sz_m, r.columns), (0.0, 80));
        assert!([r.sa_m, r.sq_m, r.sp_m, r.sv_m].iter().all(|v| v.abs() < 1e-12 * H));
        assert!((r.mean_height_m - level * H).abs() < 1e-12 * level * H);
        if level.fract() == 0.0 {
            // (at 7.5 h the cut cell's 0.5 may round either side of iso)
            assert!(map.top_cell.iter().all(|k| *k == Some(level as usize - 1)));
        }
    }
    // Between face and centre the interpolated crossing is biased; the column sum is exact.
    let mut worst_bias: f64 = 0.0;
    for f in 1..20 {
        let level = 7.0 + f as f64 / 20.0;
        let alpha = substrate_alpha(&grid, level * H);
        let bias = (height_map(&grid, &alpha, 0.5).heights[0] - level * H) / H;
        worst_bias = worst_bias.max(bias.abs());
        let sum = column_metal_height(&grid, &alpha).heights[0];
        assert!((sum - level * H).abs() < 1e-12 * level * H);
    }
    println!("flat surface: largest interpolation bias {worst_bias:.4} cells");
    assert!(worst_bias < 0.087);
}

#[test]
fn empty_and_full_columns() {
    let grid = Grid { nx: 2, ny: 1, nz: 5, cell_size: H };
    let mut alpha = vec![0.0; 10];
    for k in 0..5 {
        alpha[grid.index(1, 0, k)] = 1.0;
    }
    let map = height_map(&grid, &alpha, 0.5);
    assert_eq!(map.heights, vec![0.0, 5.0 * H]);
    assert_eq!(map.top_cell, vec![None, Some(4)]);
}

#[test]
fn sinusoidal_surface_roughness() {
    let (nx, a) = (128, 10.0 * H);
    let grid = Grid { nx, ny: 4, nz: 64, cell_size: H };
    let lx = nx as f64 * H;
    let surface = |i: usize| 32.0 * H + a * (2.0 * PI * (i as f64 + 0.5) * H / lx).sin();
    let mut alpha = vec![0.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..nx {
                alpha[grid.index(i, j, k)] = ((surface(i) - k as f64 * H) / H).clamp(0.0, 1.0);
            }
        }
    }
    let (sa, sq) = (2.0 * a / PI, a / 2f64.sqrt());
    for (name, map) in
        [("iso crossing", height_map(&grid, &alpha, 0.5)), ("column sum", column_metal_height(&grid, &alpha))]
    {
        let r = roughness(&map);
        let (ea, eq) = ((r.sa_m - sa) / sa, (r.sq_m - sq) / sq);
        let ez = (r.sz_m - 2.0 * a) / (2.0 * a);
        println!("sine A = 10 cells, {name}: Sa error {ea:.2e}, Sq error {eq:.2e}, Sz error {ez:.2e}");
        assert!(ea.abs() < 0.02 && eq.abs() < 0.02 && ez.abs() < 0.02);
        assert!((r.mean_height_m - 32.0 * H).abs() < 0.02 * H);
    }
}

#[test]
fn roughness_parameters_and_regions() {
    let map = HeightMap {
        nx: 4,
        ny: 2,
        cell_size: 1.0,
        heights: vec![1.0, 2.0, 3.0, 6.0, 100.0, 100.0, f64::NAN, 100.0],
        top_cell: vec![None; 8],
    };
    let r = roughness_masked(&map, &[true, true, true, true, false, false, true, false]);
    assert_eq!(r.columns, 4);
    assert_eq!((r.mean_height_m, r.sa_m, r.sz_m, r.sp_m, r.sv_m), (3.0, 1.5, 5.0, 3.0, 2.0));
    assert!((r.sq_m - 3.5f64.sqrt()).abs() < 1e-15);
    let rect = roughness_in(&map, &Rect { lo: [0.0, 0.0], hi: [4.0, 1.0] });
    assert_eq!(rect, r);
    let none = roughness_masked(&map, &[false; 8]);
    assert_eq!(none.columns, 0);
    assert!(none.sa_m.is_nan());
}

const LIQUIDUS: f64 = 1600.0;
const G: f64 = 100.0 / H; // K per m

/// Flat metal up to 10 cells, peak T melted in a band of half-width `a` about
/// the line through `p0` along `dir`, down to `b` below the surface, plus
/// an optional second band offset along the normal.
fn track_field(grid: &Grid, p0: [f64; 2], dir: [f64; 2], a: f64, b: f64, second: Option<f64>) -> (Vec<f64>, Vec<f64>) {
    let alpha = substrate_alpha(grid, 10.0 * H);
    let n = [-dir[1], dir[0]];
    let mut peak = vec![300.0; grid.cells()];
    for k in 0..grid.nz {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let c = grid.centre(i, j, k);
                let s = (c[0] - p0[0]) * n[0] + (c[1] - p0[1]) * n[1];
                let depth = 10.0 * H - c[2];
                let band = |off: f64| LIQUIDUS + G * (a - (s - off).abs()).min(b - depth);
                let t = second.map_or(band(0.0), |o| band(0.0).max(band(o)));
                peak[grid.index(i, j, k)] = t.max(300.0);
            }
        }
    }
    (alpha, peak)
}

#[test]
fn synthetic_tracks_at_0_and_67_degrees() {
    let grid = Grid { nx: 96, ny: 96, nz: 16, cell_size: H };
    let (a, b) = (7.3 * H, 4.0 * H);
    let reference = 8.0 * H;
    let angle = 67f64.to_radians();
    let cases = [
        ("0 deg", [10.0 * H, 40.3 * H], [1.0, 0.0], 76.0 * H, None),
        ("0 deg, separate neighbour", [10.0 * H, 40.3 * H], [1.0, 0.0], 76.0 * H, Some(20.0 * H)),
        ("67 deg", [20.0 * H, 20.0 * H], [angle.cos(), angle.sin()], 60.0 * H, None),
    ];
    for (name, p0, dir, len, second) in cases {
        let (alpha, peak) = track_field(&grid, p0, dir, a, b, second);
        let track = Track { from: p0, to: [p0[0] + len * dir[0], p0[1] + len * dir[1]] };
        let m = &track_metrics(&grid, &alpha, &peak, LIQUIDUS, &[track], reference, 0.2)[0];
        let ew = (m.width_mean_m - 2.0 * a) / H;
        let eh = (m.height_m - 2.0 * H) / H;
        let ed = (m.depth_m - (reference - (10.0 * H - b))) / H;
        println!(
            "track {name}: {} stations, width error {ew:.2e} cells (std {:.2e} cells), height error {eh:.2e}, \
             depth error {ed:.2e} cells",
            m.stations,
            m.width_std_m / H
        );
        assert_eq!(m.stations, (0.6 * len / H).round() as usize);
        assert_eq!((m.gap_stations, m.saturated_stations, m.depth_stations), (0, 0, m.stations));
        assert!(ew.abs() < 1e-6 && m.width_std_m < 1e-6 * H);
        assert!(eh.abs() < 1e-9 && ed.abs() < 1e-9);
        assert!((m.length_m - len).abs() < 1e-12 * len);
    }
}

#[test]
fn cold_and_degenerate_tracks() {
    let grid = Grid { nx: 32, ny: 32, nz: 16, cell_size: H };
    let alpha = substrate_alpha(&grid, 10.0 * H);
    let peak = vec![300.0; grid.cells()];
    let tracks = [Track { from: [2.0 * H, 5.0 * H], to: [30.0 * H, 5.0 * H] }, Track { from: [H, H], to: [H, H] }];
    let m = track_metrics(&grid, &alpha, &peak, LIQUIDUS, &tracks, 9.0 * H, 0.2);
    assert_eq!(m[0].gap_stations, m[0].stations);
    assert_eq!(m[0].width_mean_m, 0.0);
    assert!(m[0].depth_m.is_nan() && (m[0].height_m - H).abs() < 1e-12 * H);
    assert_eq!(m[1].stations, 0);
    assert!(m[1].width_mean_m.is_nan());
    // everything melted: the run is cut at half the box each way
    let hot = vec![2000.0; grid.cells()];
    let m = track_metrics(&grid, &alpha, &hot, LIQUIDUS, &tracks[..1], 9.0 * H, 0.2);
    assert_eq!(m[0].saturated_stations, m[0].stations);
    assert!((m[0].width_mean_m - 32.0 * H).abs() < 1e-9 * H);
    assert_eq!(m[0].depth_m, 9.0 * H); // melted down to the floor
}

#[test]
fn particle_melt_fractions_exact_cases() {
    let grid = Grid { nx: 40, ny: 40, nz: 40, cell_size: H };
    let mut peak = vec![300.0; grid.cells()];
    for k in 0..40 {
        for j in 0..40 {
            for i in 20..40 {
                peak[grid.index(i, j, k)] = 2000.0;
            }
        }
    }
    let r = 5.0 * H;
    let centres = [
        [30.2 * H, 20.0 * H, 20.0 * H], // inside the hot half
        [8.3 * H, 17.0 * H, 21.0 * H],  // inside the cold half
        [20.0 * H, 13.7 * H, 22.1 * H], // cut by the face x = 20 h
        [0.0, 6.1 * H, 18.0 * H],       // cut by x = 0: the part x < 0 wraps into the hot cells
        [30.0 * H, 10.0 * H, 0.0],      // half below the box floor, the rest hot
        [30.0 * H, 10.0 * H, -9.0 * H], // wholly below the box
    ];
    let radii = [r; 6];
    let f = particle_melt_fractions(&grid, &centres, &radii, &peak, LIQUIDUS);
    println!("particle fractions {f:?}");
    assert!((f[0] - 1.0).abs() < 1e-12 && f[1] == 0.0);
    assert!((f[2] - 0.5).abs() < 1e-9 && (f[3] - 0.5).abs() < 1e-9);
    assert!((f[4] - 1.0).abs() < 1e-12 && f[5].is_nan());
    let s = summarize_particles(&f, &radii, 0.01, 0.99);
    let v = 4.0 / 3.0 * PI * r * r * r;
    assert_eq!((s.particles, s.unmelted, s.partly_melted, s.fully_melted, s.undefined), (6, 1, 2, 2, 1));
    assert!((s.unmelted_volume_m3 - v).abs() < 1e-12 * v);
    assert!((s.melted_volume_m3 - 3.0 * v).abs() < 1e-9 * v);
}

#[test]
fn relative_density_of_a_half_filled_slab() {
    let grid = Grid { nx: 12, ny: 10, nz: 16, cell_size: H };
    let region = Rect { lo: [2.0 * H, 1.0 * H], hi: [9.0 * H, 8.0 * H] };
    // metal up to 5 h, slab 3.3 h .. 6.7 h: half metal
    let alpha = substrate_alpha(&grid, 5.0 * H);
    let d = relative_density(&grid, &alpha, &region, 3.3 * H, 6.7 * H);
    assert!((d - 0.5).abs() < 1e-12, "{d}");
    // the cut cell holds 0.25: slab 3.3 h .. 7.2 h holds 1.95 h of metal in 3.9 h
    let alpha = substrate_alpha(&grid, 5.25 * H);
    let d = relative_density(&grid, &alpha, &region, 3.3 * H, 7.2 * H);
    assert!((d - 0.5).abs() < 1e-12, "{d}");
    let mask = region.mask(&grid);
    assert_eq!(mask.iter().filter(|m| **m).count(), 7 * 7);
    assert_eq!(relative_density_masked(&grid, &alpha, &mask, 3.3 * H, 7.2 * H), d);
    // up to the local surface (5.25 h by column sum): the cut cell counts its
    // alpha = 0.25 as uniform over its lowest quarter
    let surface = column_metal_height(&grid, &alpha);
    let local = relative_density_to_surface(&grid, &alpha, &mask, 3.3 * H, &surface);
    assert!((local - (1.7 + 0.25 * 0.25) / 1.95).abs() < 1e-12, "{local}");
    assert!(relative_density(&grid, &alpha, &region, 5.0 * H, 5.0 * H).is_nan());
}

#[test]
fn metrics_do_not_depend_on_the_thread_count() {
    let grid = Grid { nx: 48, ny: 40, nz: 16, cell_size: H };
    let angle = 67f64.to_radians();
    let (alpha, peak) = track_field(&grid, [10.0 * H, 8.0 * H], [angle.cos(), angle.sin()], 5.1 * H, 3.0 * H, None);
    let track =
        Track { from: [10.0 * H, 8.0 * H], to: [10.0 * H + 25.0 * H * angle.cos(), 8.0 * H + 25.0 * H * angle.sin()] };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let map = height_map(&grid, &alpha, 0.5);
            let t = track_metrics(&grid, &alpha, &peak, LIQUIDUS, &[track, track], 8.0 * H, 0.2);
            let f = particle_melt_fractions(&grid, &[[20.0 * H, 20.0 * H, 9.0 * H]], &[4.0 * H], &peak, LIQUIDUS);
            (map, t, f)
        })
    };
    assert_eq!(run(1), run(3));
}
