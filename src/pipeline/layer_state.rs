//! What one layer hands to the next: the solidified metal fraction, the
//! temperature after the dwell, the surface the next powder lands on and the
//! room left under the next recoat plane, all in the next layer's frame.

use super::artifacts::{read_fields, write_fields, ArtifactError};
use super::deposit::FloorGeometry;
use crate::formats::stl::StlMesh;
use crate::geometry::heightfield;
use crate::mesh::triangle::Tri;
use crate::mesh::Grid;
use crate::scene::schema::{FloorSpec, LayerFrame};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// File names in a surface stage folder.
pub const STATE_FILE: &str = "state.bin";
pub const FLOOR_FILE: &str = "floor.stl";

/// The carried state (next layer's frame).
#[derive(Debug, Clone)]
pub struct LayerState {
    pub grid: Grid,
    pub alpha: Vec<f64>,
    /// K per cell.
    pub temperature: Vec<f64>,
    /// Mean height of the solidified top, m.
    pub surface_height: f64,
    /// Volume between the solidified top and the next recoat plane, m3.
    pub gap_volume_m3: f64,
    /// The solidified top the next powder settles on (the STL file and its triangles, m).
    pub floor: FloorGeometry,
}

impl LayerState {
    /// Write `state.bin` and `floor.stl` into `dir`; returns both paths.
    pub fn save(&self, dir: &Path) -> Result<Vec<PathBuf>, ArtifactError> {
        let state = dir.join(STATE_FILE);
        let header = serde_json::json!({
            "kind": "layer-state",
            "grid": self.grid,
            "surface_height": self.surface_height,
            "gap_volume_m3": self.gap_volume_m3,
        });
        write_fields(&state, &header, &[("alpha", &self.alpha), ("temperature", &self.temperature)])?;
        let floor = dir.join(FLOOR_FILE);
        let triangles = match &self.floor {
            FloorGeometry::Mesh { triangles, .. } => triangles.clone(),
            FloorGeometry::Plate { .. } => Vec::new(),
        };
        let mesh = StlMesh { name: "slmsim_floor".into(), triangles };
        let io = |source| ArtifactError::Io { path: floor.clone(), source };
        let tmp = floor.with_extension("partial");
        let mut buf = Vec::new();
        mesh.write_ascii(1.0, &mut buf)
            .map_err(|e| ArtifactError::Format { path: floor.clone(), reason: e.to_string() })?;
        std::fs::write(&tmp, &buf).map_err(io)?;
        std::fs::rename(&tmp, &floor).map_err(io)?;
        Ok(vec![state, floor])
    }

    /// Read what [`Self::save`] wrote.
    pub fn load(dir: &Path) -> Result<LayerState, ArtifactError> {
        let state = dir.join(STATE_FILE);
        let bad = |p: &Path, reason: &str| ArtifactError::Format { path: p.to_path_buf(), reason: reason.to_string() };
        let (h, fields) = read_fields(&state)?;
        let grid: Grid = serde_json::from_value(h["grid"].clone()).map_err(|_| bad(&state, "no grid"))?;
        let get = |name: &str| fields.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone());
        let alpha = get("alpha").filter(|v| v.len() == grid.cells()).ok_or_else(|| bad(&state, "no alpha"))?;
        let temperature =
            get("temperature").filter(|v| v.len() == grid.cells()).ok_or_else(|| bad(&state, "no temperature"))?;
        let surface_height = h["surface_height"].as_f64().ok_or_else(|| bad(&state, "no surface height"))?;
        let gap_volume_m3 = h["gap_volume_m3"].as_f64().ok_or_else(|| bad(&state, "no gap volume"))?;
        let path = dir.join(FLOOR_FILE);
        let mesh = crate::formats::stl::read_stl(&path).map_err(|e| bad(&path, &e.to_string()))?;
        Ok(LayerState {
            grid,
            alpha,
            temperature,
            surface_height,
            gap_volume_m3,
            floor: FloorGeometry::Mesh { path, scale: 1.0, triangles: mesh.triangles },
        })
    }
}

/// Height the first layer's powder is spread from: the plate top, or the
/// mean height of the scene's STL floor, m.
pub fn base_height(scene: &Scene, floor: &FloorGeometry, grid: &Grid) -> f64 {
    match (&scene.spec.deposit.floor, floor) {
        (FloorSpec::Stl { .. }, FloorGeometry::Mesh { triangles, .. }) => {
            let e = grid.extent();
            let h = heightfield::mesh_heights(triangles, e[0], e[1], grid.nx, grid.ny);
            let known: Vec<f64> = h.into_iter().filter(|z| z.is_finite()).collect();
            if known.is_empty() {
                floor.top()
            } else {
                known.iter().sum::<f64>() / known.len() as f64
            }
        }
        _ => floor.top(),
    }
}

/// The recoat plane of `layer` (1-based) in that layer's frame, m: the
/// blade sweeps `layer` layer thicknesses above the base in the fixed
/// frame, always one above it in the platform frame.
pub fn recoat_height(scene: &Scene, base: f64, layer: u32) -> f64 {
    let t = scene.spec.powder.as_ref().map_or(0.0, |p| p.layer_thickness);
    match scene.spec.layers.frame {
        LayerFrame::Fixed => base + layer as f64 * t,
        LayerFrame::Platform => base + t,
    }
}

/// Space between a height map (one value per column, m) and the plane `z`, m3.
pub fn gap_volume(grid: &Grid, heights: &[f64], z: f64) -> f64 {
    let a = grid.cell_size * grid.cell_size;
    heights.iter().map(|h| (z - h).max(0.0)).sum::<f64>() * a
}

/// Shift a cell field down by `cells` z-planes; the planes entering at the
/// top take `fill`. Returns the sum of the values that left at the bottom.
pub fn shift_down(grid: &Grid, field: &mut [f64], cells: usize, fill: f64) -> f64 {
    let plane = grid.plane();
    let cells = cells.min(grid.nz);
    let left: f64 = field[..plane * cells].iter().sum();
    field.copy_within(plane * cells.., 0);
    let n = field.len();
    field[n - plane * cells..].fill(fill);
    left
}

/// Move triangles down by `dz` (m), dropping those wholly below the box.
pub fn shift_triangles(triangles: &[Tri], dz: f64) -> Vec<Tri> {
    triangles.iter().map(|t| t.map(|p| [p[0], p[1], p[2] - dz])).filter(|t| t.iter().any(|p| p[2] >= 0.0)).collect()
}

/// The temperature a layer's melt starts from: the previous layer's field,
/// with the metal of the new powder (at `powder_temperature`, K) mixed in
/// by metal volume where a cell gained metal.
pub fn blend_new_powder(
    previous_alpha: &[f64],
    previous_temperature: &[f64],
    alpha: &[f64],
    powder_temperature: f64,
) -> Vec<f64> {
    previous_alpha
        .iter()
        .zip(previous_temperature)
        .zip(alpha)
        .map(|((&a0, &t0), &a1)| {
            let gained = a1 - a0;
            if gained > 0.0 && a1 > 0.0 {
                (a0 * t0 + gained * powder_temperature) / a1
            } else {
                t0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shifting_moves_planes_down_and_books_what_leaves() {
        let g = Grid { nx: 2, ny: 1, nz: 4, cell_size: 1.0 };
        let mut f = vec![1.0, 1.0, 1.0, 0.5, 0.2, 0.0, 0.0, 0.0];
        let left = shift_down(&g, &mut f, 1, 0.0);
        assert_eq!(left, 2.0);
        assert_eq!(f, vec![1.0, 0.5, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn new_powder_mixes_in_by_metal_volume() {
        let t = blend_new_powder(&[1.0, 0.5, 0.0, 0.2], &[800.0, 600.0, 500.0, 700.0], &[1.0, 1.0, 0.4, 0.2], 400.0);
        assert_eq!(t, vec![800.0, 500.0, 400.0, 700.0]);
    }

    #[test]
    fn gap_volume_counts_only_room_below_the_plane() {
        let g = Grid { nx: 2, ny: 1, nz: 4, cell_size: 2.0 };
        assert_eq!(gap_volume(&g, &[1.0, 5.0], 3.0), 2.0 * 4.0);
    }
}
