use super::*;
use crate::geometry::alpha::{add_spheres, sphere_box_volume};
use std::f64::consts::PI;

const H: f64 = 2e-6;

/// Metal below `k_top` (exclusive), gas above; spherical holes (centres and
/// radii in cells) carved with exact fractions.
fn holed_block(grid: &Grid, k_top: usize, holes: &[([f64; 3], f64)]) -> Vec<f64> {
    let centres: Vec<[f64; 3]> = holes.iter().map(|(c, _)| c.map(|x| x * H)).collect();
    let radii: Vec<f64> = holes.iter().map(|(_, r)| r * H).collect();
    let mut frac = vec![0.0; grid.cells()];
    add_spheres(grid, &centres, &radii, &mut frac);
    let plane = grid.plane();
    frac.iter().enumerate().map(|(idx, f)| if idx / plane < k_top { 1.0 - f } else { 0.0 }).collect()
}

fn ball(r_cells: f64) -> f64 {
    4.0 / 3.0 * PI * (r_cells * H).powi(3)
}

fn check_accounting(rep: &PoreReport) {
    let parts = rep.total_volume_m3 + rep.open_gas_volume_m3 + rep.shared_gas_volume_m3 + rep.unassigned_gas_volume_m3;
    assert!((parts - rep.total_gas_volume_m3).abs() <= 1e-9 * rep.total_gas_volume_m3.max(H * H * H));
}

#[test]
fn three_spherical_holes_are_found_with_their_volumes() {
    let grid = Grid { nx: 64, ny: 56, nz: 44, cell_size: H };
    let holes = [([12.3, 14.7, 12.2], 4.0), ([44.1, 15.6, 18.9], 6.0), ([30.4, 38.2, 20.5], 9.0)];
    let alpha = holed_block(&grid, 36, &holes);
    let rep = find_pores(&grid, &alpha, DEFAULT_GAS_THRESHOLD).unwrap();
    assert_eq!(rep.pores.len(), 3);
    assert_eq!(rep.open_components, 1);
    check_accounting(&rep);
    // largest first
    for (p, (c, r)) in rep.pores.iter().zip(holes.iter().rev()) {
        let exact = ball(*r);
        let err = (p.volume_m3 - exact) / exact;
        let core_err = (p.core_volume_m3 - exact) / exact;
        let d_err = (p.equivalent_diameter_m - 2.0 * r * H) / (2.0 * r * H);
        let off: Vec<f64> = (0..3).map(|d| (p.centroid_m[d] - c[d] * H) / H).collect();
        println!(
            "r = {r} cells: volume error {err:.2e} (core only {core_err:.2e}), diameter error {d_err:.2e}, \
             centroid offset {off:.3?} cells, {} cells + {} shell",
            p.cells, p.shell_cells
        );
        assert!(err.abs() < 0.01, "volume error {err}");
        assert!(d_err.abs() < 0.004);
        assert!(off.iter().all(|o| o.abs() < 0.5));
        assert!(!p.touches_bottom && !p.spans_period);
        for (d, cd) in c.iter().enumerate() {
            assert!(p.bbox_lo_m[d] <= (cd - r + 1.0) * H && p.bbox_hi_m[d] >= (cd + r - 1.0) * H);
        }
    }
    let open_exact = 64.0 * 56.0 * 8.0 * H * H * H;
    assert!((rep.open_gas_volume_m3 - open_exact).abs() < 1e-9 * open_exact);
}

#[test]
fn pore_across_the_periodic_corner_is_found_once() {
    let grid = Grid { nx: 40, ny: 36, nz: 30, cell_size: H };
    let c = [1.3, 0.7, 12.4];
    let alpha = holed_block(&grid, 24, &[(c, 5.0)]);
    let rep = find_pores(&grid, &alpha, 0.5).unwrap();
    assert_eq!(rep.pores.len(), 1);
    let p = &rep.pores[0];
    let err = (p.volume_m3 - ball(5.0)) / ball(5.0);
    let off: Vec<f64> = (0..3).map(|d| (p.centroid_m[d] - c[d] * H) / H).collect();
    println!("periodic pore: volume error {err:.2e}, centroid offset {off:.3?} cells");
    assert!(err.abs() < 0.01);
    assert!(off.iter().all(|o| o.abs() < 0.5));
    // the box straddles x = 0 and y = 0: its upper corner lies beyond the period
    assert!(p.bbox_hi_m[0] > 40.0 * H && p.bbox_hi_m[1] > 36.0 * H);
    assert!(!p.spans_period);
    check_accounting(&rep);
}

#[test]
fn channel_to_the_top_makes_a_hole_open() {
    let grid = Grid { nx: 32, ny: 32, nz: 32, cell_size: H };
    let mut alpha = holed_block(&grid, 26, &[([16.0, 16.0, 12.0], 6.0)]);
    let closed = find_pores(&grid, &alpha, 0.5).unwrap();
    assert_eq!(closed.pores.len(), 1);
    for k in 12..26 {
        alpha[grid.index(16, 16, k)] = 0.0;
    }
    let rep = find_pores(&grid, &alpha, 0.5).unwrap();
    assert!(rep.pores.is_empty());
    assert_eq!(rep.total_volume_m3, 0.0);
    assert_eq!(rep.open_components, 1);
    let atmosphere = 32.0 * 32.0 * 6.0 * H * H * H;
    assert!(rep.open_gas_volume_m3 > atmosphere + 0.99 * ball(6.0));
    check_accounting(&rep);
}

#[test]
fn gas_on_the_floor_is_a_pore_touching_the_bottom() {
    let grid = Grid { nx: 30, ny: 30, nz: 24, cell_size: H };
    let c = [15.2, 14.6, 2.0];
    let alpha = holed_block(&grid, 18, &[(c, 5.0)]);
    let rep = find_pores(&grid, &alpha, 0.5).unwrap();
    assert_eq!(rep.pores.len(), 1);
    let p = &rep.pores[0];
    assert!(p.touches_bottom);
    let centre = c.map(|x| x * H);
    let inside = sphere_box_volume(centre, 5.0 * H, [-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]);
    let err = (p.volume_m3 - inside) / inside;
    println!("pore on the floor: volume error {err:.2e}");
    assert!(err.abs() < 0.01);
}

#[test]
fn empty_and_full_fields() {
    let grid = Grid { nx: 8, ny: 7, nz: 6, cell_size: H };
    let rep = find_pores(&grid, &vec![0.0; grid.cells()], 0.5).unwrap();
    assert!(rep.pores.is_empty());
    assert_eq!(rep.open_components, 1);
    assert_eq!(rep.gas_cells, grid.cells());
    let vol = grid.cells() as f64 * grid.cell_volume();
    assert!((rep.open_gas_volume_m3 - vol).abs() < 1e-12 * vol);

    let rep = find_pores(&grid, &vec![1.0; grid.cells()], 0.5).unwrap();
    assert!(rep.pores.is_empty());
    assert_eq!((rep.open_components, rep.gas_cells), (0, 0));
    assert_eq!(rep.total_gas_volume_m3, 0.0);

    let empty = Grid { nx: 0, ny: 3, nz: 3, cell_size: H };
    assert!(find_pores(&empty, &[], 0.5).unwrap().pores.is_empty());
}

#[test]
fn pores_sorted_and_independent_of_thread_count() {
    let grid = Grid { nx: 48, ny: 40, nz: 30, cell_size: H };
    // two equal holes: the tie is broken by the first cell
    let holes = [([30.0, 20.0, 10.0], 4.0), ([10.0, 20.0, 10.0], 4.0), ([24.0, 10.0, 18.0], 3.0)];
    let alpha = holed_block(&grid, 26, &holes);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| find_pores(&grid, &alpha, 0.5))
    };
    let one = run(1).unwrap();
    assert_eq!(one, run(4).unwrap());
    assert_eq!(one.pores.len(), 3);
    assert!(one.pores[0].volume_m3 >= one.pores[1].volume_m3 && one.pores[1].volume_m3 > one.pores[2].volume_m3);
    if one.pores[0].volume_m3 == one.pores[1].volume_m3 {
        assert!(one.pores[0].first_cell < one.pores[1].first_cell);
    }
}

#[test]
fn bad_input_is_an_error() {
    let grid = Grid { nx: 4, ny: 4, nz: 4, cell_size: H };
    let a = vec![0.0; 64];
    assert_eq!(find_pores(&grid, &a[..10], 0.5), Err(PoreError::FieldSize { expected: 64, got: 10 }));
    assert!(matches!(find_pores(&grid, &a, 0.0), Err(PoreError::Threshold(_))));
    assert!(matches!(find_pores(&grid, &a, f64::NAN), Err(PoreError::Threshold(_))));
    let mut b = a.clone();
    b[5] = f64::NAN;
    assert!(matches!(find_pores(&grid, &b, 0.5), Err(PoreError::NonFinite { index: 5, .. })));
    let bad = Grid { cell_size: 0.0, ..grid };
    assert!(matches!(find_pores(&bad, &a, 0.5), Err(PoreError::CellSize(_))));
}

#[test]
#[ignore = "timing on 10^7 cells; run with --ignored --nocapture"]
fn ten_million_cells_timing() {
    let grid = Grid { nx: 256, ny: 256, nz: 160, cell_size: H };
    let holes: Vec<([f64; 3], f64)> =
        (0..200).map(|n| ([(n * 37 % 256) as f64, (n * 91 % 256) as f64, 20.0 + (n * 13 % 100) as f64], 3.5)).collect();
    let alpha = holed_block(&grid, 130, &holes);
    let t = std::time::Instant::now();
    let rep = find_pores(&grid, &alpha, 0.5).unwrap();
    println!("{} cells: {} pores in {:.2} s", grid.cells(), rep.pores.len(), t.elapsed().as_secs_f64());
    let t = std::time::Instant::now();
    let map = crate::geometry::layer_metrics::height_map(&grid, &alpha, 0.5);
    println!("height map in {:.3} s (mean {:.3e} m)", t.elapsed().as_secs_f64(), map.heights[0]);
}
