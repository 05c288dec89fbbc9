//! OpenFOAM's own iso-surface of a slmsim field: the reference for slmsim's
//! marching-tetrahedra interface surface.
//!
//! [`openfoam_isosurface`] writes a metal-fraction field (one value per cell
//! of a [`Grid`], dimensionless) into a one-block OpenFOAM case, meshes it
//! with `blockMesh`, runs the `surfaces` function object through
//! `postProcess -dict system/isoSurfaceDict -fields '(alpha.metal)' -time 0`
//! and reads back the STL it writes, `postProcessing/iso/0/iso.stl` (found
//! by searching `postProcessing/`, since the folder layout differs between
//! OpenFOAM versions). The case skeleton is `case-templates/isosurface/`,
//! embedded with `include_str!`; every utility logs to `log.<utility>` in
//! the case directory, and the logs are kept.
//!
//! # What OpenFOAM v1912 offers, and the choice made
//!
//! In v1912 the sampled surface's `type` picks the algorithm:
//! `isoSurfaceTopo` (the newest; tet-decomposes each cell from its centre
//! and cuts the point-interpolated field), `isoSurfaceCell` (cell by cell)
//! and `isoSurface` (the classic point/cell-centre dual). `isoMethod` and
//! `isoAlgorithm` are silently ignored by all three. `regularise` takes
//! `none`, `cell`, `diagcell`, `partial`, `full` (or `true` / `false`);
//! `interpolate` only says whether the *sampled fields* are interpolated
//! to the vertices: it leaves the geometry of `isoSurfaceTopo` and
//! `isoSurfaceCell` unchanged, and `isoSurface` refuses `interpolate false`
//! ("Non-interpolated iso surface not supported since triangles span
//! across cells").
//!
//! On the exact volume fraction of a sphere (R = 9 cells, centre off the
//! lattice, 32^3 cells; `tests/openfoam_isosurface.rs`) the vertex
//! deviations r - R, in cells, and the enclosed volume were:
//!
//! | surface, `regularise`             | max \|r - R\| | RMS   | mean   | volume  | triangles (slivers) |
//! |-----------------------------------|---------------|-------|--------|---------|---------------------|
//! | `isoSurfaceTopo`, `diagcell`      | 0.070         | 0.049 | -0.048 | -2.13 % | 3032 (17)           |
//! | `isoSurfaceTopo`, `cell`/`partial`| 0.144         | 0.053 | -0.049 | -2.08 % | 7288 (475)          |
//! | `isoSurfaceTopo`, `none`          | 0.166         | 0.064 | -0.039 | -1.38 % | 14288 (677)         |
//! | `isoSurfaceCell`, `diagcell`      | 0.134         | 0.059 | -0.054 | -2.12 % | 6786 (135)          |
//! | `isoSurfaceCell`, `none`          | 0.144         | 0.058 | -0.053 | -2.00 % | 14232 (591)         |
//! | `isoSurface`, `diagcell`/`full`   | 0.157         | 0.067 | -0.027 | -1.23 % | 3784 (0)            |
//! | `isoSurface`, `none`              | 0.166         | 0.064 | -0.029 | -1.07 % | 13076 (574)         |
//!
//! (slivers: area below 1e-3 cell faces; `full` and `true` gave the same
//! surface as `diagcell`, `interpolate false` the same as `true`.)
//!
//! The default here is `isoSurfaceTopo` with `regularise diagcell` (its own
//! default): the smallest largest and RMS deviation, the fewest triangles,
//! few slivers, and a flat interface reproduced exactly (a substrate top at
//! z = 5.3 cells comes out at 5.3 to 1e-9 cells everywhere, where
//! `isoSurface`, which also interpolates between cell centres, puts some
//! vertices at 5.21, the linear interpolation between the centres at 4.5
//! and 5.5). All variants sit slightly inside a convex metal
//! body (the mean is negative: the cell-to-point averaging smooths the
//! field once more), so the enclosed volume is about 2 % small for that
//! sphere; `isoSurface` halves that bias at the price of a larger scatter.
//! [`IsoSurfaceOptions`] selects the others.
//!
//! # Boundaries
//!
//! The box faces are plain `patch`es (`bottom`, `top`, `sides`) with
//! `zeroGradient` alpha, not cyclic, even where slmsim's x and y are
//! periodic: the surface is cut at the box faces rather than wrapped. It
//! does reach the faces (the boundary points take the adjacent cells'
//! values), so an interface crossing a side face ends on that face, not
//! half a cell inside it.
//!
//! # Output conventions
//!
//! The STL is ASCII with `writePrecision` (17) digits, in metres, and
//! triangles are kept as OpenFOAM wrote them: their right-hand normals
//! point up the field gradient, i.e. into the metal, so a closed metal body
//! has a negative signed volume. A field that does not cross the iso value
//! anywhere gives no STL at all (postProcess then exits successfully
//! without writing `postProcessing/`); that is returned as an empty
//! surface.

use std::fs;
use std::path::{Path, PathBuf};

use super::env::{foam_command, openfoam_installed, INSTALL_HINT};
use crate::engines::runner::{self, EngineError, RunControl};
use crate::formats::foam::FoamError;
use crate::formats::stl::{read_stl, StlError, Triangle};
use crate::mesh::Grid;

/// The name of the field in the case (`0/alpha.metal`).
pub const FIELD: &str = "alpha.metal";

/// The function object's and the surface's name: the STL is `iso.stl`.
pub const SURFACE: &str = "iso";

const TEMPLATES: [(&str, &str); 5] = [
    ("system/controlDict", include_str!("../../../case-templates/isosurface/system/controlDict")),
    ("system/fvSchemes", include_str!("../../../case-templates/isosurface/system/fvSchemes")),
    ("system/fvSolution", include_str!("../../../case-templates/isosurface/system/fvSolution")),
    ("system/blockMeshDict", include_str!("../../../case-templates/isosurface/system/blockMeshDict")),
    ("system/isoSurfaceDict", include_str!("../../../case-templates/isosurface/system/isoSurfaceDict")),
];

/// Which of v1912's iso-surface algorithms (the sampled surface `type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IsoAlgorithm {
    /// `isoSurfaceTopo`: cells tet-decomposed from their centres, the
    /// point-interpolated field cut linearly (the default; see the module docs).
    #[default]
    Topo,
    /// `isoSurfaceCell`: cell by cell.
    Cell,
    /// `isoSurface`: the classic algorithm on cell centres and points.
    Point,
}

impl IsoAlgorithm {
    /// The sampled surface type OpenFOAM knows it by.
    pub fn foam_type(self) -> &'static str {
        match self {
            IsoAlgorithm::Topo => "isoSurfaceTopo",
            IsoAlgorithm::Cell => "isoSurfaceCell",
            IsoAlgorithm::Point => "isoSurface",
        }
    }
}

/// The `regularise` filter: how far OpenFOAM merges the pieces a cell's
/// surface is cut into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Regularise {
    /// `none`: every tet's piece kept (many slivers).
    None,
    /// `cell`.
    Cell,
    /// `diagcell` (the default; also what `true` and `full` gave in v1912
    /// for `isoSurfaceTopo`).
    #[default]
    DiagCell,
    /// `partial`.
    Partial,
    /// `full`.
    Full,
}

impl Regularise {
    /// The keyword value.
    pub fn foam_word(self) -> &'static str {
        match self {
            Regularise::None => "none",
            Regularise::Cell => "cell",
            Regularise::DiagCell => "diagcell",
            Regularise::Partial => "partial",
            Regularise::Full => "full",
        }
    }
}

/// How OpenFOAM builds the surface (the defaults are the most faithful
/// choice found; see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IsoSurfaceOptions {
    /// The algorithm.
    pub algorithm: IsoAlgorithm,
    /// The `regularise` filter.
    pub regularise: Regularise,
    /// `interpolate`: sampled fields at the vertices rather than per face.
    /// It does not move the surface; [`IsoAlgorithm::Point`] requires it.
    pub interpolate: bool,
}

impl Default for IsoSurfaceOptions {
    fn default() -> Self {
        Self { algorithm: IsoAlgorithm::Topo, regularise: Regularise::DiagCell, interpolate: true }
    }
}

/// What one iso-surface run leaves.
#[derive(Debug, Clone)]
pub struct IsoSurfaceRun {
    /// The surface triangles, m, as OpenFOAM wrote them (normals into the
    /// metal); empty when the field does not cross the iso value.
    pub triangles: Vec<Triangle>,
    /// The STL file read; `None` when OpenFOAM wrote none (empty surface).
    pub stl_path: Option<PathBuf>,
    /// The case directory (the logs `log.blockMesh`, `log.postProcess`).
    pub case_dir: PathBuf,
    /// Wall time of blockMesh plus postProcess, process start to exit, s.
    pub wall_time_s: f64,
    /// Wall time of postProcess alone (mesh and field reading included), s.
    pub postprocess_time_s: f64,
}

/// Why OpenFOAM's iso-surface could not be had.
#[derive(Debug, thiserror::Error)]
pub enum IsoSurfaceError {
    /// The request cannot describe a surface (grid, field length, iso value).
    #[error("OpenFOAM isosurface: {0}")]
    InvalidInput(String),
    /// blockMesh or postProcess is not installed.
    #[error("OpenFOAM isosurface: OpenFOAM is not installed; install it with `{INSTALL_HINT}`")]
    NotInstalled,
    /// A utility failed, timed out or was cancelled; the error names the
    /// stage and utility and points at its log, which is kept.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// A case file or directory could not be written or read.
    #[error("OpenFOAM isosurface: {what} {}: {source}", path.display())]
    Io {
        /// What the path is.
        what: &'static str,
        /// The path concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The field file could not be written.
    #[error("OpenFOAM isosurface: cannot write the field: {0}")]
    Field(#[source] FoamError),
    /// postProcess ran but wrote no STL, and its log does not show the
    /// surface being set up either.
    #[error(
        "OpenFOAM isosurface: postProcess exited successfully but wrote no STL under {} and its log {} does not show the surface `{SURFACE}` being set up",
        dir.display(), log.display()
    )]
    MissingStl {
        /// The folder searched.
        dir: PathBuf,
        /// postProcess's log.
        log: PathBuf,
    },
    /// The STL OpenFOAM wrote could not be parsed.
    #[error("OpenFOAM isosurface: cannot read {}: {source}", path.display())]
    Stl {
        /// The STL file.
        path: PathBuf,
        /// The parse error.
        #[source]
        source: StlError,
    },
}

/// OpenFOAM's `iso` iso-surface of `alpha` (one value per cell of `grid`,
/// cell centred, dimensionless) with the default [`IsoSurfaceOptions`],
/// computed in the case directory `work_dir` (created; the files of an
/// earlier case there are replaced). `control` cancels the utilities and
/// receives their output lines.
pub fn openfoam_isosurface(
    grid: &Grid,
    alpha: &[f64],
    iso: f64,
    work_dir: &Path,
    control: &RunControl<'_>,
) -> Result<IsoSurfaceRun, IsoSurfaceError> {
    openfoam_isosurface_with(grid, alpha, iso, work_dir, control, &IsoSurfaceOptions::default())
}

/// [`openfoam_isosurface`] with the algorithm and filter of `options`.
pub fn openfoam_isosurface_with(
    grid: &Grid,
    alpha: &[f64],
    iso: f64,
    work_dir: &Path,
    control: &RunControl<'_>,
    options: &IsoSurfaceOptions,
) -> Result<IsoSurfaceRun, IsoSurfaceError> {
    if !openfoam_installed() {
        return Err(IsoSurfaceError::NotInstalled);
    }
    write_case(work_dir, grid, alpha, iso, options)?;
    let dir = std::path::absolute(work_dir).unwrap_or_else(|_| work_dir.to_path_buf());
    let fields = format!("({FIELD})");
    let stage = |utility: &str| format!("OpenFOAM isosurface, {utility}");
    let mesh = foam_command("blockMesh", &dir).log_name("log.blockMesh").stage(stage("blockMesh"));
    let post = foam_command("postProcess", &dir)
        .args(["-dict", "system/isoSurfaceDict", "-fields", fields.as_str(), "-time", "0"])
        .log_name("log.postProcess")
        .stage(stage("postProcess"));
    let meshed = runner::run_blocking(&mesh, control)?;
    let posted = runner::run_blocking(&post, control)?;
    let post_dir = dir.join("postProcessing");
    let (triangles, stl_path) = match find_stl(&post_dir, SURFACE) {
        Some(path) => {
            let mesh = read_stl(&path).map_err(|source| IsoSurfaceError::Stl { path: path.clone(), source })?;
            (mesh.triangles, Some(path))
        }
        None => {
            // No crossing: OpenFOAM writes nothing. Anything else is a failure.
            let log = posted.log_path.clone();
            let text = fs::read_to_string(&log).unwrap_or_default();
            let set_up = text.lines().any(|l| l.trim_start().starts_with(&format!("{SURFACE} ->")));
            if !set_up {
                return Err(IsoSurfaceError::MissingStl { dir: post_dir, log });
            }
            (Vec::new(), None)
        }
    };
    let postprocess_time_s = posted.wall_time.as_secs_f64();
    Ok(IsoSurfaceRun {
        triangles,
        stl_path,
        case_dir: dir,
        wall_time_s: meshed.wall_time.as_secs_f64() + postprocess_time_s,
        postprocess_time_s,
    })
}

/// Write the iso-surface case for `alpha` on `grid` into `dir`: the
/// dictionaries of `case-templates/isosurface/` and `0/alpha.metal`. The
/// mesh and `postProcessing/` of an earlier case in `dir` are removed so
/// that no stale surface can be read back.
pub fn write_case(
    dir: &Path,
    grid: &Grid,
    alpha: &[f64],
    iso: f64,
    options: &IsoSurfaceOptions,
) -> Result<(), IsoSurfaceError> {
    let bad = |m: String| Err(IsoSurfaceError::InvalidInput(m));
    if grid.nx == 0 || grid.ny == 0 || grid.nz == 0 {
        return bad(format!("the grid {} x {} x {} has no cells", grid.nx, grid.ny, grid.nz));
    }
    if !(grid.cell_size > 0.0 && grid.cell_size.is_finite()) {
        return bad(format!("cell size {} m is not positive and finite", grid.cell_size));
    }
    if alpha.len() != grid.cells() {
        return bad(format!("{} alpha values for a grid of {} cells", alpha.len(), grid.cells()));
    }
    if let Some(i) = alpha.iter().position(|a| !a.is_finite()) {
        return bad(format!("alpha[{i}] = {} is not finite", alpha[i]));
    }
    if !iso.is_finite() {
        return bad(format!("iso value {iso} is not finite"));
    }
    if options.algorithm == IsoAlgorithm::Point && !options.interpolate {
        return bad("the isoSurface algorithm requires interpolate true".into());
    }
    let io = |what, path: &Path| {
        let path = path.to_path_buf();
        move |source| IsoSurfaceError::Io { what, path, source }
    };
    for stale in ["postProcessing", "constant/polyMesh"] {
        let path = dir.join(stale);
        if path.exists() {
            fs::remove_dir_all(&path).map_err(io("cannot remove the old", &path))?;
        }
    }
    // Shortest round-trip form: OpenFOAM reads back the same doubles.
    let [lx, ly, lz] = grid.extent().map(|l| format!("{l:e}"));
    let (nx, ny, nz) = (grid.nx.to_string(), grid.ny.to_string(), grid.nz.to_string());
    let iso_value = format!("{iso:e}");
    let subs: [(&str, &str); 11] = [
        ("@NX@", &nx),
        ("@NY@", &ny),
        ("@NZ@", &nz),
        ("@LX@", &lx),
        ("@LY@", &ly),
        ("@LZ@", &lz),
        ("@FIELD@", FIELD),
        ("@ISO_VALUE@", &iso_value),
        ("@SURFACE_TYPE@", options.algorithm.foam_type()),
        ("@INTERPOLATE@", if options.interpolate { "true" } else { "false" }),
        ("@REGULARISE@", options.regularise.foam_word()),
    ];
    super::write_templates(dir, &TEMPLATES, &subs).map_err(|(path, e)| io("cannot write", &path)(e))?;
    let constant = dir.join("constant");
    fs::create_dir_all(&constant).map_err(io("cannot create", &constant))?;
    let field = dir.join("0").join(FIELD);
    if let Some(parent) = field.parent() {
        fs::create_dir_all(parent).map_err(io("cannot create", parent))?;
    }
    crate::geometry::alpha::write_openfoam_alpha(&field, grid, alpha, FIELD).map_err(IsoSurfaceError::Field)?;
    // ParaView opens the case through an empty <case>.foam file.
    let foam = dir.join("case.foam");
    fs::write(&foam, "").map_err(io("cannot write", &foam))?;
    Ok(())
}

/// The STL of surface `surface` under `post_dir` (`postProcessing/`):
/// v1912 writes `<function>/<time>/<surface>.stl`, other versions
/// `surfaces/<time>/...` or `<function>/<surface>_<time>.stl`. Prefers a
/// file named `<surface>.stl`, then any name starting with `<surface>`,
/// then any `.stl`; among equals, the first in path order. `None` when
/// there is no STL (or no `post_dir`).
pub fn find_stl(post_dir: &Path, surface: &str) -> Option<PathBuf> {
    let mut found = Vec::new();
    collect_stl(post_dir, 0, &mut found);
    let exact = format!("{surface}.stl");
    let rank = |p: &PathBuf| {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_ascii_lowercase();
        if name == exact.to_ascii_lowercase() {
            0
        } else if name.starts_with(&surface.to_ascii_lowercase()) {
            1
        } else {
            2
        }
    };
    found.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    found.into_iter().next()
}

/// Deep enough for `postProcessing/<function>/<time>/<file>` and a
/// processor or region level more.
const MAX_DEPTH: usize = 6;

fn collect_stl(dir: &Path, depth: usize, found: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(kind) = entry.file_type() else { continue };
        if kind.is_dir() && depth < MAX_DEPTH {
            collect_stl(&path, depth + 1, found);
        } else if kind.is_file() && path.extension().is_some_and(|e| e.eq_ignore_ascii_case("stl")) {
            found.push(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid { nx: 3, ny: 4, nz: 5, cell_size: 2e-6 }
    }

    #[test]
    fn case_dictionaries_are_filled_in() {
        let tmp = tempfile::tempdir().expect("tmp");
        let g = grid();
        let alpha = vec![0.25; g.cells()];
        let opts = IsoSurfaceOptions { algorithm: IsoAlgorithm::Cell, regularise: Regularise::None, interpolate: true };
        write_case(tmp.path(), &g, &alpha, 0.5, &opts).expect("write");
        let read = |rel: &str| fs::read_to_string(tmp.path().join(rel)).expect(rel);
        let block = read("system/blockMeshDict");
        assert!(block.contains("(3 4 5)") && block.contains("(6e-6 8e-6 9.999999999999999e-6)"), "{block}");
        let iso = read("system/isoSurfaceDict");
        assert!(iso.contains("type        isoSurfaceCell;") && iso.contains("regularise  none;"), "{iso}");
        assert!(iso.contains("fields          (alpha.metal);"), "{iso}");
        for (rel, _) in TEMPLATES {
            assert!(!read(rel).contains('@'), "{rel} has an unfilled placeholder");
        }
        assert!(tmp.path().join("0/alpha.metal").is_file());
    }

    #[test]
    fn bad_requests_are_refused_before_anything_is_written() {
        let tmp = tempfile::tempdir().expect("tmp");
        let g = grid();
        let opts = IsoSurfaceOptions::default();
        let short = vec![0.0; g.cells() - 1];
        assert!(matches!(write_case(tmp.path(), &g, &short, 0.5, &opts), Err(IsoSurfaceError::InvalidInput(_))));
        let mut nan = vec![0.0; g.cells()];
        nan[7] = f64::NAN;
        let err = write_case(tmp.path(), &g, &nan, 0.5, &opts).expect_err("NaN");
        assert!(err.to_string().contains("alpha[7]"), "{err}");
        let point = IsoSurfaceOptions { algorithm: IsoAlgorithm::Point, interpolate: false, ..opts };
        assert!(write_case(tmp.path(), &g, &vec![0.0; g.cells()], 0.5, &point).is_err());
        assert!(!tmp.path().join("system").exists());
    }

    #[test]
    fn the_stl_is_found_wherever_the_version_puts_it() {
        let tmp = tempfile::tempdir().expect("tmp");
        let post = tmp.path().join("postProcessing");
        assert_eq!(find_stl(&post, "iso"), None);
        fs::create_dir_all(post.join("surfaces/0")).expect("dir");
        fs::write(post.join("surfaces/0/other.stl"), "").expect("write");
        assert_eq!(find_stl(&post, "iso"), Some(post.join("surfaces/0/other.stl")));
        fs::create_dir_all(post.join("iso/0")).expect("dir");
        fs::write(post.join("iso/0/iso.stl"), "").expect("write");
        assert_eq!(find_stl(&post, "iso"), Some(post.join("iso/0/iso.stl")));
    }
}
