//! `formats::liggghts` and `formats::stl` against files LIGGGHTS 3.8.0 itself wrote (in
//! tests/liggghts-samples, made by the `in.*` scripts there), the malformed corpus in
//! tests/liggghts-samples/malformed, a property test of the dump parser (random column and row
//! order), and live runs: LIGGGHTS reads a data file and an STL floor our writers produced and
//! dumps the particles back.
//!
//! The live tests skip with a printed reason when `liggghts` is not on PATH, except with
//! CI=true, where they fail.

use proptest::prelude::*;
use slmsim::formats::liggghts::{
    last_snapshot, parse_dump, parse_log, read_dump, read_log, DataFile, DataParticle, DumpError, DumpSnapshot,
};
use slmsim::formats::stl::{read_stl, StlMesh};
use std::path::{Path, PathBuf};
use std::process::Command;

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/liggghts-samples").join(name)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

// ---------------------------------------------------------------- real dumps

#[test]
fn real_sorted_dump_three_snapshots() {
    let s = read_dump(sample("fall.dump")).expect("fall.dump parses");
    assert_eq!(s.iter().map(|s| s.timestep).collect::<Vec<_>>(), [0, 20000, 40000]);
    for snap in &s {
        assert_eq!(snap.boundary_flags, ["pp", "pp", "fm"]);
        assert_eq!(snap.box_bounds, [[0.0, 0.01], [0.0, 0.008], [0.0, 0.01]]);
        assert_eq!(snap.tilt, None);
        assert_eq!(snap.columns, ["id", "type", "x", "y", "z", "radius", "vx", "vy", "vz"]);
        assert_eq!(snap.rows.len(), 20);
    }
    let input = slmsim::formats::liggghts::read_data(sample("fall.data")).expect("fall.data parses");
    let first = s[0].particles().expect("particles");
    let last = s[2].particles().expect("particles");
    assert_eq!(last.iter().map(|p| p.id).collect::<Vec<_>>(), (1..=20).collect::<Vec<u64>>());
    for ((p0, p), d) in first.iter().zip(&last).zip(&input.particles) {
        // The dump was written with %.9e: ten significant digits.
        assert!(rel(p0.radius, d.radius) < 1e-9, "radius {} vs data {}", p0.radius, d.radius);
        for a in 0..3 {
            assert!(rel(p0.centre[a], d.centre[a]) < 1e-9);
        }
        assert_eq!(p.kind, d.kind);
        // Settled on the floor z = 0 under gravity: centre at one radius (soft contact, E = 1e7).
        assert!((p.centre[2] - p.radius).abs() < 1e-3 * p.radius, "id {} z {} r {}", p.id, p.centre[2], p.radius);
        assert!(p.velocity[2].abs() < 1e-10);
    }
}

#[test]
fn real_dump_any_column_and_row_order_agrees() {
    let sorted = read_dump(sample("fall.dump")).expect("parses");
    let mixed = read_dump(sample("fall_mixed.dump")).expect("parses");
    let mpi = read_dump(sample("fall_mixed_mpi.dump")).expect("parses");
    let scaled = read_dump(sample("fall_scaled.dump")).expect("parses");
    assert_eq!(mixed[0].columns, ["vz", "radius", "z", "id", "y", "type", "x", "vx", "vy"]);
    let ids: Vec<f64> = mixed[0].column_values("id").expect("id column");
    assert_ne!(ids, (1..=20).map(f64::from).collect::<Vec<_>>(), "rows are unsorted in the sample");
    let ids: Vec<f64> = mpi[2].column_values("id").expect("id column");
    assert!(ids.windows(2).any(|w| w[0] > w[1]), "2-rank dump rows are unsorted");
    assert_eq!(scaled[0].columns, ["id", "type", "xs", "ys", "zs", "radius"]);
    for k in 0..3 {
        let a = sorted[k].particles().expect("sorted");
        for other in [&mixed[k], &mpi[k], &scaled[k]] {
            assert_eq!(other.timestep, sorted[k].timestep);
            let b = other.particles().expect("other");
            assert_eq!(a.len(), b.len());
            for (p, q) in a.iter().zip(&b) {
                assert_eq!((p.id, p.kind), (q.id, q.kind));
                // Default %g: six significant digits (scaled: six digits of the box length).
                assert!(rel(p.radius, q.radius) < 1e-5);
                for ax in 0..3 {
                    assert!((p.centre[ax] - q.centre[ax]).abs() < 1e-7, "{p:?} vs {q:?}");
                }
            }
        }
    }
}

#[test]
fn real_triclinic_dump() {
    let s = last_snapshot(sample("tri.dump")).expect("parses");
    assert_eq!(s.tilt, Some([0.002, 0.0, 0.0]));
    assert_eq!(s.box_bounds, [[0.0, 0.01], [0.0, 0.008], [0.0, 0.01]]);
    let p = s.particles().expect("particles");
    // x y z and xs ys zs are both in the file: the unscaled xs must agree with x.
    let (xs, ys, zs) = (s.column("xs").expect("xs"), s.column("ys").expect("ys"), s.column("zs").expect("zs"));
    for (row, q) in s.rows.iter().zip(&p) {
        let c = s.unscale([row[xs], row[ys], row[zs]]);
        for a in 0..3 {
            assert!((c[a] - q.centre[a]).abs() < 1e-12, "{c:?} vs {:?}", q.centre);
        }
    }
}

// ---------------------------------------------------------------- real logs

#[test]
fn real_log_two_runs() {
    let log = read_log(sample("fall.log")).expect("reads");
    assert_eq!(log.thermo.len(), 2);
    for b in &log.thermo {
        assert_eq!(b.columns, ["Step", "Atoms", "KinEng", "CPU"]);
        assert_eq!(b.rows.len(), 5);
    }
    assert_eq!(log.thermo[1].rows[0][0], 20000.0);
    assert_eq!(log.last_value("Step"), Some(40000.0));
    assert_eq!(log.last_value("Atoms"), Some(20.0));
    assert!(log.last_value("KinEng").is_some_and(|k| k < 1e-20));
    assert_eq!(log.last_value("Volume"), None);
    assert_eq!(log.loops.len(), 2);
    assert_eq!((log.loops[0].procs, log.loops[0].steps, log.loops[0].atoms), (1, 20000, 20));
    assert!(log.error.is_none() && log.warnings.is_empty() && log.lost_atoms.is_empty());
    let mpi = read_log(sample("fall_mpi.log")).expect("reads");
    assert!(mpi.loops.iter().all(|l| l.procs == 2 && l.atoms == 20));
}

#[test]
fn real_lost_atoms_warning_in_stdout_and_log() {
    // stdout: the warning interrupts the thermo block, which goes on.
    let out = parse_log(&std::fs::read_to_string(sample("lost_warn.stdout")).expect("reads"));
    assert_eq!(out.warnings.len(), 1);
    assert_eq!(out.warnings[0].message, "Lost atoms: original 13 current 13");
    assert_eq!(out.warnings[0].location.as_deref(), Some("./src/thermo.cpp:454"));
    assert_eq!(out.lost_atoms.len(), 1);
    assert_eq!((out.lost_atoms[0].original, out.lost_atoms[0].current, out.lost_atoms[0].fatal), (13, 13, false));
    assert_eq!(out.thermo.len(), 2);
    assert_eq!(out.thermo[0].rows.len(), 7);
    assert_eq!(out.thermo[0].rows.iter().map(|r| r[1]).collect::<Vec<_>>(), [20.0, 20.0, 20.0, 20.0, 20.0, 13.0, 13.0]);
    assert_eq!(out.last_value("Atoms"), Some(0.0));
    assert!(out.error.is_none());
    // The log file does not get the warning; the Atoms column shows the loss.
    let log = read_log(sample("lost_warn.log")).expect("reads");
    assert!(log.warnings.is_empty());
    assert_eq!(log.thermo[0].rows.len(), 7);
    assert_eq!(log.loops.iter().map(|l| l.atoms).collect::<Vec<_>>(), [13, 0]);
}

#[test]
fn real_errors() {
    let log = read_log(sample("lost_error.log")).expect("reads");
    let e = log.error.clone().expect("error");
    assert_eq!((e.proc, e.message.as_str()), (None, "Lost atoms: original 13 current 13"));
    assert_eq!(e.location.as_deref(), Some("./src/thermo.cpp:445"));
    assert_eq!(log.lost_atoms.len(), 1);
    assert!(log.lost_atoms[0].fatal);
    assert_eq!(log.thermo.len(), 1);
    assert_eq!(log.last_value("Step"), Some(4000.0));
    assert!(log.loops.is_empty());

    let log = read_log(sample("unknown_command.log")).expect("reads");
    let e = log.error.clone().expect("error");
    assert_eq!(e.message, "Unknown command: frobnicate all 3");
    assert_eq!(e.location.as_deref(), Some("./src/input.cpp:259"));
    assert!(log.thermo.is_empty());

    let log = read_log(sample("mesh_outside.log")).expect("reads");
    let e = log.error.clone().expect("error");
    assert!(e.message.starts_with("Mesh (id floor): All 1 mesh elements have been lost / left the domain."), "{e:?}");
    assert!(e.message.contains("Please use 'boundary m m m'"));
    assert_eq!(e.message.lines().count(), 5);
    assert_eq!(e.location.as_deref(), Some("./src/multi_node_mesh_parallel_I.h:605"));

    let log = read_log(sample("bad_type_mpi.stdout")).expect("reads");
    let e = log.error.clone().expect("error");
    assert_eq!(e.proc, Some(0));
    assert_eq!(e.message, "Invalid atom type in Atoms section of data file");
    assert_eq!(e.location.as_deref(), Some("./src/atom_vec_sphere.cpp:1066"));
}

// ---------------------------------------------------------------- malformed corpus

#[test]
fn malformed_corpus_errors_without_panicking() {
    let dir = sample("malformed");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).expect("corpus").map(|e| e.expect("entry").path()).collect();
    files.sort();
    assert!(files.len() >= 12, "corpus has {} files", files.len());
    for f in &files {
        let result =
            read_dump(f).and_then(|snaps| snaps.iter().map(DumpSnapshot::particles).collect::<Result<Vec<_>, _>>());
        let name = f.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        let err = match result {
            Ok(_) => panic!("{name} must be rejected"),
            Err(e) => e,
        };
        let text = err.to_string();
        println!("{name}: {text}");
        match &err {
            DumpError::Syntax { file, line, message } => {
                assert!(file.ends_with(name) && *line >= 1 && !message.is_empty(), "{text}");
                assert!(text.contains(&format!("{name}:{line}:")), "{text}");
            }
            DumpError::Particles { message, .. } => assert!(!message.is_empty()),
            DumpError::Io { .. } => assert_eq!(name, "binary.dump", "only the non-UTF-8 file fails to read"),
        }
    }
    // Spot checks of what the messages say.
    let msg = |n: &str| {
        read_dump(dir.join(n))
            .and_then(|s| s.iter().map(DumpSnapshot::particles).collect::<Result<Vec<_>, _>>())
            .expect_err(n)
            .to_string()
    };
    assert!(msg("empty.dump").contains("empty file"));
    assert!(msg("count_too_high.dump").contains("NUMBER OF ATOMS says 21"));
    assert!(msg("count_too_low.dump").contains("more atom rows than NUMBER OF ATOMS (19"));
    assert!(msg("row_short.dump").contains("9 numbers, found 8"));
    assert!(msg("row_long.dump").contains("9 numbers, found 10"));
    assert!(msg("non_number.dump").contains("is not a number"));
    assert!(msg("truncated_rows.dump").contains("truncated snapshot"));
    assert!(msg("truncated_mid_row.dump").contains("truncated"));
    assert!(msg("missing_radius.dump").contains("no `radius` or `diameter`"));
    assert!(msg("missing_id.dump").contains("no `id` column"));
    assert!(msg("duplicate_id.dump").contains("id 1 appears more than once"));
    assert!(msg("duplicate_column.dump").contains("column `x` appears twice"));
    assert!(msg("bad_timestep.dump").contains("timestep"));
}

// ---------------------------------------------------------------- property test

/// A tiny dump writer for the property test: LAMMPS layout, Rust's shortest round-trip floats.
fn write_dump(snaps: &[DumpSnapshot]) -> String {
    let mut s = String::new();
    for d in snaps {
        s += &format!("ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}\n", d.timestep, d.rows.len());
        s += &format!("ITEM: BOX BOUNDS {}\n", d.boundary_flags.join(" "));
        for [lo, hi] in d.box_bounds {
            s += &format!("{lo:e} {hi:e}\n");
        }
        s += &format!("ITEM: ATOMS {} \n", d.columns.join(" "));
        for r in &d.rows {
            let w: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
            s += &w.join(" ");
            s += " \n";
        }
    }
    s
}

fn snapshot_strategy() -> impl Strategy<Value = DumpSnapshot> {
    let columns = Just(vec!["id", "type", "x", "y", "z", "radius", "vx", "vy", "vz", "c_ke", "f_force[2]"])
        .prop_shuffle()
        .prop_flat_map(|cols| (Just(cols.clone()), 0usize..=cols.len()));
    (0u64..u64::MAX / 2, columns, 0usize..25, any::<u64>()).prop_flat_map(|(timestep, (cols, drop), n, seed)| {
        // Keep the required columns, drop some optional ones.
        let keep: Vec<String> = cols
            .iter()
            .enumerate()
            .filter(|(i, c)| ["id", "x", "y", "z", "radius"].contains(c) || *i < drop)
            .map(|(_, c)| c.to_string())
            .collect();
        let ncol = keep.len();
        let ids = Just((1..=n as u64).map(|i| i * 3 + (seed % 7)).collect::<Vec<_>>()).prop_shuffle();
        let values = proptest::collection::vec(proptest::collection::vec(-1e3f64..1e3, ncol), n);
        (Just(timestep), Just(keep), ids, values).prop_map(|(timestep, columns, ids, mut rows)| {
            for (r, id) in rows.iter_mut().zip(&ids) {
                for (c, v) in columns.iter().zip(r.iter_mut()) {
                    match c.as_str() {
                        "id" => *v = *id as f64,
                        "type" => *v = (id % 4) as f64,
                        "radius" => *v = v.abs() + 1e-9,
                        _ => {}
                    }
                }
            }
            DumpSnapshot {
                timestep,
                box_bounds: [[-1e3, 1e3], [-2e3, 2e3], [0.0, 1e3]],
                tilt: None,
                boundary_flags: vec!["pp".into(), "ff".into(), "fm".into()],
                columns,
                rows,
            }
        })
    })
}

proptest! {
    #[test]
    fn dump_round_trips_any_column_and_row_order(snaps in proptest::collection::vec(snapshot_strategy(), 1..4)) {
        let text = write_dump(&snaps);
        let back = parse_dump(&text, "prop").map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&back, &snaps);
        for (b, s) in back.iter().zip(&snaps) {
            let p = b.particles().map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(p.len(), s.rows.len());
            prop_assert!(p.windows(2).all(|w| w[0].id < w[1].id));
            let (ic, xc, rc) = (s.column("id").unwrap(), s.column("x").unwrap(), s.column("radius").unwrap());
            for row in &s.rows {
                let q = p.iter().find(|q| q.id as f64 == row[ic]).unwrap();
                prop_assert_eq!(q.centre[0], row[xc]);
                prop_assert_eq!(q.radius, row[rc]);
                let vz = s.column("vz").map_or(0.0, |c| row[c]);
                prop_assert_eq!(q.velocity[2], vz);
                let kind = s.column("type").map_or(1, |c| row[c] as u32);
                prop_assert_eq!(q.kind, kind);
            }
        }
    }

    #[test]
    fn random_text_never_panics(text in "(ITEM: |TIMESTEP|NUMBER OF ATOMS|BOX BOUNDS|ATOMS|id|x|y|z|radius|[0-9. e-]{1,6}|\n){0,60}") {
        let _ = parse_dump(&text, "fuzz").map(|s| s.iter().filter(|x| x.particles().is_ok()).count());
        let _ = parse_log(&text);
    }

    #[test]
    fn mutated_real_dump_never_panics(drop_line in 0usize..90, cut in 0.0f64..1.0, junk in "[a-z0-9 .-]{0,8}", at in 0usize..90) {
        let real = std::fs::read_to_string(sample("fall.dump")).expect("sample");
        let mut lines: Vec<String> = real.lines().map(str::to_string).collect();
        if drop_line < lines.len() {
            lines.remove(drop_line);
        }
        let n = lines.len();
        if let Some(l) = lines.get_mut(at % n.max(1)) {
            l.push_str(&junk);
        }
        let text = lines.join("\n");
        let end = text.char_indices().map(|(i, _)| i).nth((cut * text.len() as f64) as usize).unwrap_or(text.len());
        for t in [&text[..], &text[..end]] {
            if let Ok(snaps) = parse_dump(t, "mutated") {
                for s in &snaps {
                    let _ = s.particles();
                }
            }
        }
    }
}

// ---------------------------------------------------------------- live LIGGGHTS

fn liggghts_available() -> bool {
    // `-log none` and a temp cwd: LIGGGHTS writes log.liggghts to the cwd even for `-h`.
    let ok = Command::new("liggghts").args(["-log", "none", "-h"]).current_dir(std::env::temp_dir()).output().is_ok();
    if !ok {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "liggghts is required in CI (apt-get install liggghts)");
        println!("skipping: liggghts not on PATH (apt-get install liggghts)");
    }
    ok
}

fn run_liggghts(dir: &Path, script: &str, mpi: bool) -> std::process::Output {
    std::fs::write(dir.join("in.test"), script).expect("script");
    let mut cmd = if mpi {
        let mut c = Command::new("mpirun");
        c.args(["--allow-run-as-root", "-np", "2", "liggghts"]);
        c
    } else {
        Command::new("liggghts")
    };
    cmd.args(["-in", "in.test", "-log", "log.test"]).current_dir(dir);
    cmd.output().expect("liggghts starts")
}

/// Non-round sizes and positions so that digits are really checked.
fn data_file() -> DataFile {
    let mut particles = Vec::new();
    let mut id = 1;
    for i in 0..5 {
        for j in 0..4 {
            let f = (id as f64 * 0.618_033_988_749_895).fract();
            particles.push(DataParticle {
                id: 100 + 7 * id,
                kind: 1 + (id % 2) as u32,
                centre: [1.1e-3 + 2.0e-3 * i as f64 + 1e-5 * f, 0.93e-3 + 1.9e-3 * j as f64, 1.7e-3 + 3.1e-4 * f],
                radius: 3.3e-4 + 1.7e-4 * f,
                density: 2500.0 + 1000.0 * f,
            });
            id += 1;
        }
    }
    DataFile {
        title: "slmsim test".into(),
        box_bounds: [[0.0, 1e-2], [0.0, 8e-3], [0.0, 1e-2]],
        atom_types: 2,
        particles,
    }
}

const HEAD: &str = "atom_style granular\natom_modify map array\nboundary p p fm\nnewton off\ncommunicate single vel yes\n\
units si\nread_data in.data\nneighbor 0.0002 bin\nneigh_modify delay 0\npair_style gran model hertz tangential history\n\
pair_coeff * *\nfix m1 all property/global youngsModulus peratomtype 1e7 1e7\n\
fix m2 all property/global poissonsRatio peratomtype 0.3 0.3\n\
fix m3 all property/global coefficientRestitution peratomtypepair 2 0.5 0.5 0.5 0.5\n\
fix m4 all property/global coefficientFriction peratomtypepair 2 0.5 0.5 0.5 0.5\ntimestep 5e-6\n\
fix integr all nve/sphere\nthermo_style custom step atoms ke cpu\nthermo 1000\n";

#[test]
fn liggghts_reads_our_data_file_and_dumps_it_back() {
    if !liggghts_available() {
        return;
    }
    let data = data_file();
    for mpi in [false, true] {
        if mpi && Command::new("mpirun").arg("--version").output().is_err() {
            println!("skipping the 2-rank variant: mpirun not on PATH");
            continue;
        }
        let dir = tempfile::tempdir().expect("tmp");
        data.write_file(dir.path().join("in.data")).expect("write data");
        // No sort under MPI: rows come per rank, unsorted.
        let sort = if mpi { "" } else { "sort id " };
        let script = format!(
            "{HEAD}compute m all property/atom mass\ndump d all custom 1 out.dump id type x y z radius c_m vx\n\
             dump_modify d {sort}format \"%d %d %.17e %.17e %.17e %.17e %.17e %.17e\"\nrun 0\n"
        );
        let out = run_liggghts(dir.path(), &script, mpi);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "liggghts failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        let snap = last_snapshot(dir.path().join("out.dump")).expect("dump parses");
        let p = snap.particles().expect("particles");
        assert_eq!(p.len(), data.particles.len());
        assert_eq!(snap.rows.len(), data.particles.len());
        assert_eq!(snap.boundary_flags, ["pp", "pp", "fm"]);
        let mass = snap.column("c_m").expect("mass column");
        for q in &p {
            let d = data.particles.iter().find(|d| d.id == q.id).expect("id written");
            assert_eq!(q.kind, d.kind, "type of id {}", q.id);
            assert_eq!(q.radius, d.radius, "radius of id {} must survive exactly", q.id);
            for a in 0..3 {
                assert!(rel(q.centre[a], d.centre[a]) < 1e-9, "id {}: {:?} vs {:?}", q.id, q.centre, d.centre);
            }
            // Column order check: LIGGGHTS read the 3rd value as diameter and the 4th as density.
            let row = snap.rows.iter().find(|r| r[0] == q.id as f64).expect("row");
            let m = d.density * 4.0 / 3.0 * std::f64::consts::PI * d.radius.powi(3);
            assert!(rel(row[mass], m) < 1e-12, "mass of id {}: {} vs {m}", q.id, row[mass]);
        }
        let log = parse_log(&stdout);
        assert!(log.error.is_none());
        assert_eq!(log.loops.len(), 1);
        assert_eq!((log.loops[0].atoms, log.loops[0].procs), (20, if mpi { 2 } else { 1 }));
        let file_log = read_log(dir.path().join("log.test")).expect("log file");
        assert_eq!(file_log.thermo[0].columns, ["Step", "Atoms", "KinEng", "CPU"]);
    }
}

#[test]
fn liggghts_settles_particles_on_our_micrometre_stl_floor() {
    if !liggghts_available() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let data = data_file();
    data.write_file(dir.path().join("in.data")).expect("write data");
    // A floor at z = 200 um, in micrometres, covering the periodic box with element centres inside.
    let z = 200.0;
    let (x1, y1) = (1e4, 8e3);
    let floor = StlMesh {
        name: "floor".into(),
        triangles: vec![[[0.0, 0.0, z], [x1, 0.0, z], [x1, y1, z]], [[0.0, 0.0, z], [x1, y1, z], [0.0, y1, z]]],
    };
    let mut f = std::fs::File::create(dir.path().join("floor.stl")).expect("stl");
    floor.write_ascii(1.0, &mut f).expect("write stl");
    drop(f);
    let back = read_stl(dir.path().join("floor.stl")).expect("read back");
    assert_eq!(back.triangles, floor.triangles);
    let script = format!(
        "{HEAD}fix floor all mesh/surface file floor.stl type 1 scale 1e-6\n\
         fix w all wall/gran model hertz tangential history mesh n_meshes 1 meshes floor\n\
         fix gravi all gravity 9.81 vector 0.0 0.0 -1.0\ndump d all custom 40000 out.dump id type x y z radius vz\n\
         dump_modify d sort id format \"%d %d %.17e %.17e %.17e %.17e %.17e\"\nrun 40000\n"
    );
    let out = run_liggghts(dir.path(), &script, false);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "liggghts failed:\n{stdout}");
    let log = parse_log(&stdout);
    assert!(log.error.is_none() && log.lost_atoms.is_empty(), "{:?}", log.error);
    assert!(log.last_value("KinEng").is_some_and(|k| k < 1e-12), "not settled: {:?}", log.last_value("KinEng"));
    let p = last_snapshot(dir.path().join("out.dump")).expect("dump").particles().expect("particles");
    assert_eq!(p.len(), 20);
    for q in &p {
        // Resting on the floor at 2e-4 m: centre one radius above it (soft contact: 0.1% overlap).
        let gap = q.centre[2] - 2e-4 - q.radius;
        assert!(gap.abs() < 1e-3 * q.radius, "id {}: gap {gap} for radius {}", q.id, q.radius);
    }
}
