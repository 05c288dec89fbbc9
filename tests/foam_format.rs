//! `formats::foam` against files OpenFOAM itself wrote (ascii, binary,
//! compressed), OpenFOAM reading what our writer wrote, the malformed
//! corpus in tests/foam-malformed, a no-panic property test on random and
//! mutated input, and the 1M-cell timing.
//!
//! The OpenFOAM tests skip with a printed reason when `blockMesh` is not on
//! PATH, except with CI=true, where they fail.

use proptest::prelude::*;
use slmsim::formats::foam::{
    self, parse_bytes, parse_str, parse_vol_field, read_file, read_vol_field, write_file, write_vol_field, Dict,
    FieldData, FoamError, FoamFile, Format, Value, VolField,
};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Whether OpenFOAM can be run; panics in CI when it cannot.
fn openfoam(test: &str) -> bool {
    let found =
        std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("blockMesh").is_file()));
    if !found {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{test}: blockMesh is not on PATH, and CI=true requires OpenFOAM (scripts/test.sh installs it)");
        }
        println!("skipping {test}: blockMesh is not on PATH (apt-get install openfoam)");
    }
    found
}

/// Run an OpenFOAM utility in `case`; panics with its log on failure.
fn run(case: &Path, args: &[&str]) -> String {
    let wm = std::env::var("WM_PROJECT_DIR").unwrap_or_else(|_| "/usr/share/openfoam".into());
    let out = Command::new(args[0])
        .args(&args[1..])
        .arg("-case")
        .arg(case)
        .env("WM_PROJECT_DIR", wm)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", args[0]));
    let log = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success() && !log.contains("FOAM FATAL"), "{args:?} failed:\n{log}");
    log
}

/// Write a dictionary given as text through our parser and writer, so that
/// OpenFOAM reads the writer's output.
fn put(case: &Path, rel: &str, class: &str, body: &str) {
    let mut f = parse_str(body, Path::new(rel)).unwrap_or_else(|e| panic!("{e}"));
    let name = rel.rsplit('/').next().unwrap_or(rel);
    f.header = FoamFile::new(class, name).header;
    let path = case.join(rel);
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    std::fs::write(&path, write_file(&f)).expect("write");
}

const CELLS: [usize; 3] = [2, 3, 4];
const SIZE_MM: [f64; 3] = [2.0, 3.0, 4.0];

/// A 2 x 3 x 4 mm box of 2 x 3 x 4 cells, one wall patch, icoFoam settings.
fn make_case(dir: &Path, write_format: &str, compression: &str) -> PathBuf {
    let case = dir.join(format!("box-{write_format}-{compression}"));
    let [x, y, z] = SIZE_MM;
    let [nx, ny, nz] = CELLS;
    put(
        &case,
        "system/blockMeshDict",
        "dictionary",
        &format!(
            "convertToMeters 0.001;\nvertices ((0 0 0) ({x} 0 0) ({x} {y} 0) (0 {y} 0) (0 0 {z}) ({x} 0 {z}) ({x} {y} {z}) (0 {y} {z}));\n\
             blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} {nz}) simpleGrading (1 1 1));\n\
             boundary (walls {{ type wall; faces ((0 4 7 3) (2 6 5 1) (1 5 4 0) (3 7 6 2) (0 3 2 1) (4 5 6 7)); }});\n"
        ),
    );
    put(
        &case,
        "system/controlDict",
        "dictionary",
        &format!(
            "application icoFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\nendTime 0.001;\ndeltaT 0.001;\n\
             writeControl timeStep;\nwriteInterval 1;\nwriteFormat {write_format};\nwritePrecision 17;\n\
             writeCompression {compression};\ntimeFormat general;\ntimePrecision 6;\nrunTimeModifiable false;\n"
        ),
    );
    put(
        &case,
        "system/fvSchemes",
        "dictionary",
        "ddtSchemes { default Euler; }\ngradSchemes { default Gauss linear; }\n\
         divSchemes { default none; div(phi,U) Gauss linear; }\nlaplacianSchemes { default Gauss linear corrected; }\n\
         interpolationSchemes { default linear; }\nsnGradSchemes { default corrected; }\n",
    );
    put(
        &case,
        "system/fvSolution",
        "dictionary",
        "solvers\n{\n    p { solver PCG; preconditioner DIC; tolerance 1e-8; relTol 0.05; }\n    \"pFinal\" { $p; relTol 0; }\n\
         \"(U|k)\" { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-8; relTol 0; }\n}\n\
         PISO { nCorrectors 2; nNonOrthogonalCorrectors 0; pRefCell 0; pRefValue 0; }\n",
    );
    put(&case, "constant/transportProperties", "dictionary", "transportModel Newtonian;\nnu [0 2 -1 0 0 0 0] 0.01;\n");
    std::fs::create_dir_all(case.join("0")).expect("0/");
    case
}

fn header_class(f: &FoamFile) -> &str {
    f.class().unwrap_or_default()
}

fn only_list(f: &FoamFile) -> &Value {
    match f.data.as_slice() {
        [v] => v,
        other => panic!("expected one bare list, found {other:?}"),
    }
}

fn len(v: &Value) -> usize {
    match v {
        Value::Scalars(s) => s.len(),
        Value::Vectors(s) => s.len(),
        Value::List(s) => s.len(),
        other => panic!("not a list: {other:?}"),
    }
}

/// Checks on the polyMesh and V of a meshed box, whatever the format.
fn check_mesh_and_volumes(case: &Path, format: Format) {
    let mesh = case.join("constant/polyMesh");
    let cells: usize = CELLS.iter().product();
    let points = read_file(&mesh.join("points")).expect("points");
    assert_eq!(points.format(), format);
    assert_eq!(header_class(&points), "vectorField");
    let Value::Vectors(p) = only_list(&points) else { panic!("points are not vectors") };
    assert_eq!(p.len(), (CELLS[0] + 1) * (CELLS[1] + 1) * (CELLS[2] + 1));
    let max = p.iter().fold([0.0f64; 3], |m, q| [m[0].max(q[0]), m[1].max(q[1]), m[2].max(q[2])]);
    for k in 0..3 {
        assert!((max[k] - SIZE_MM[k] * 1e-3).abs() < 1e-12, "box corner {max:?}");
    }
    let owner = read_file(&mesh.join("owner")).expect("owner");
    let note = owner.header.as_ref().and_then(|h| h.word("note")).expect("owner note").to_string();
    assert!(note.contains(&format!("nCells:{cells}")), "{note}");
    let Value::Scalars(own) = only_list(&owner) else { panic!("owner not labels") };
    assert_eq!(own.iter().fold(0.0f64, |a, &b| a.max(b)) as usize + 1, cells);
    let nb = read_file(&mesh.join("neighbour")).expect("neighbour");
    let internal = len(only_list(&nb));
    let faces = read_file(&mesh.join("faces")).expect("faces");
    let n_faces = match (header_class(&faces), faces.data.as_slice()) {
        ("faceCompactList", [offsets, labels]) => {
            assert_eq!(len(labels), 4 * (len(offsets) - 1), "hex faces have 4 points");
            len(offsets) - 1
        }
        ("faceList", [list]) => len(list),
        other => panic!("faces: {other:?}"),
    };
    assert_eq!(n_faces, own.len());
    let boundary = read_file(&mesh.join("boundary")).expect("boundary");
    let Value::List(patches) = only_list(&boundary) else { panic!("boundary") };
    let walls = patches[1].as_dict().expect("walls dict");
    assert_eq!(walls.word("type"), Some("wall"));
    let [a, b, c] = CELLS;
    let outer = 2 * (a * b + b * c + a * c);
    assert_eq!(walls.f64("nFaces"), Some(outer as f64));
    assert_eq!(walls.f64("startFace"), Some(internal as f64));
    assert_eq!(internal + outer, n_faces);
    let v = read_vol_field(&case.join("0/V")).expect("V");
    assert_eq!(v.class, "volScalarField");
    assert_eq!(v.dimensions.0, [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let FieldData::Scalars(vol) = &v.internal else { panic!("V not per cell: {:?}", v.internal) };
    assert_eq!(vol.len(), cells);
    let total: f64 = vol.iter().sum();
    let expect = SIZE_MM.iter().product::<f64>() * 1e-9;
    assert!((total / expect - 1.0).abs() < 1e-12, "cell volumes sum to {total}, box is {expect}");
}

/// A field with distinct per-cell values (negative ones too).
fn test_fields(cells: usize) -> (VolField, VolField) {
    let mut walls = Dict::new();
    walls.set("type", vec![Value::Word("zeroGradient".into())]);
    let mut bt = Dict::new();
    bt.insert("walls", foam::EntryValue::Dict(walls));
    let t = VolField {
        class: "volScalarField".into(),
        object: "T".into(),
        dimensions: foam::Dimensions([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
        internal: FieldData::Scalars((0..cells).map(|i| (i as f64 - 7.5) * 1.000_000_1e3 / 7.0).collect()),
        boundary: bt.clone(),
    };
    let u = VolField {
        class: "volVectorField".into(),
        object: "U".into(),
        dimensions: foam::Dimensions([0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0]),
        internal: FieldData::Vectors((0..cells).map(|i| [i as f64 * 0.1, -0.25, 1e-7 * i as f64]).collect()),
        boundary: bt,
    };
    (t, u)
}

/// Our fields written into the case (ascii or binary), read by OpenFOAM's
/// `mag` function object; its output must be |our values|.
fn check_openfoam_reads_our_fields(case: &Path, ascii: bool, gz: bool) {
    let cells: usize = CELLS.iter().product();
    let (t, u) = test_fields(cells);
    let ext = if gz { ".gz" } else { "" };
    write_vol_field(&case.join(format!("0/T{ext}")), &t, ascii).expect("T");
    write_vol_field(&case.join(format!("0/U{ext}")), &u, ascii).expect("U");
    run(case, &["postProcess", "-func", "mag(T)", "-time", "0"]);
    run(case, &["postProcess", "-func", "mag(U)", "-time", "0"]);
    let mag_t = read_vol_field(&case.join("0/mag(T)")).expect("mag(T)");
    let mag_u = read_vol_field(&case.join("0/mag(U)")).expect("mag(U)");
    let (FieldData::Scalars(t0), FieldData::Vectors(u0)) = (&t.internal, &u.internal) else { unreachable!() };
    let FieldData::Scalars(mt) = &mag_t.internal else { panic!("{:?}", mag_t.internal) };
    let FieldData::Scalars(mu) = &mag_u.internal else { panic!("{:?}", mag_u.internal) };
    for i in 0..cells {
        assert!((mt[i] - t0[i].abs()).abs() <= 1e-12 * t0[i].abs().max(1.0), "T[{i}]");
        let m = (u0[i][0].powi(2) + u0[i][1].powi(2) + u0[i][2].powi(2)).sqrt();
        assert!((mu[i] - m).abs() <= 1e-12 * m.max(1.0), "U[{i}]: {} vs {m}", mu[i]);
    }
}

#[test]
fn ascii_case_written_by_us_meshed_and_read_back() {
    if !openfoam("ascii_case_written_by_us_meshed_and_read_back") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let case = make_case(dir.path(), "ascii", "off");
    run(&case, &["blockMesh"]);
    run(&case, &["postProcess", "-func", "writeCellVolumes"]);
    check_mesh_and_volumes(&case, Format::Ascii);
    check_openfoam_reads_our_fields(&case, true, false);
    // foamDictionary reads our fvSolution and expands the `$p` we wrote;
    // we read what it prints.
    let out = Command::new("foamDictionary")
        .args(["-expand"])
        .arg(case.join("system/fvSolution"))
        .env("WM_PROJECT_DIR", "/usr/share/openfoam")
        .output()
        .expect("foamDictionary");
    let printed = parse_bytes(&out.stdout, Path::new("foamDictionary-output")).expect("its output parses");
    assert_eq!(printed.body.word("solvers/pFinal/solver"), Some("PCG"), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(printed.body.f64("solvers/pFinal/relTol"), Some(0.0));
    assert_eq!(printed.body.f64("PISO/nCorrectors"), Some(2.0));
    // A solver step on our U and p, then its output read back.
    let (_, u) = test_fields(24);
    let mut u0 = u.clone();
    u0.internal = FieldData::UniformVector([0.0; 3]);
    u0.boundary = parse_str("walls { type fixedValue; value uniform (1 0 0); }", Path::new("b")).expect("b").body;
    write_vol_field(&case.join("0/U"), &u0, true).expect("U");
    let p = parse_vol_field(
        b"FoamFile { class volScalarField; object p; }\ndimensions [0 2 -2 0 0 0 0];\ninternalField uniform 0;\n\
          boundaryField { walls { type zeroGradient; } }\n",
        Path::new("p"),
    )
    .expect("p");
    write_vol_field(&case.join("0/p"), &p, true).expect("p");
    run(&case, &["icoFoam"]);
    let u1 = read_vol_field(&case.join("0.001/U")).expect("U after a step");
    assert_eq!(u1.internal.count(), Some(24));
    assert_eq!(u1.boundary.word("walls/type"), Some("fixedValue"));
}

#[test]
fn binary_case_meshed_and_read_back() {
    if !openfoam("binary_case_meshed_and_read_back") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let case = make_case(dir.path(), "binary", "off");
    run(&case, &["blockMesh"]);
    run(&case, &["postProcess", "-func", "writeCellVolumes"]);
    let raw = std::fs::read(case.join("0/V")).expect("V bytes");
    let at = raw.windows(23).position(|w| w == b"nonuniform List<scalar>").expect("layout");
    assert_eq!(&raw[at..at + 29], b"nonuniform List<scalar> \n24\n(", "binary layout changed");
    check_mesh_and_volumes(&case, Format::Binary);
    check_openfoam_reads_our_fields(&case, false, false);
}

#[test]
fn compressed_case_meshed_and_read_back() {
    if !openfoam("compressed_case_meshed_and_read_back") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let case = make_case(dir.path(), "ascii", "on");
    run(&case, &["blockMesh"]);
    run(&case, &["postProcess", "-func", "writeCellVolumes"]);
    assert!(case.join("0/V.gz").is_file() && !case.join("0/V").exists(), "OpenFOAM wrote V.gz");
    assert!(case.join("constant/polyMesh/points.gz").is_file());
    check_mesh_and_volumes(&case, Format::Ascii);
    check_openfoam_reads_our_fields(&case, true, true);
}

/// (path, expected substring, line, col) for each corpus file.
fn corpus() -> Vec<(PathBuf, String, usize, usize)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/foam-malformed");
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .expect("tests/foam-malformed")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .map(|p| {
            let text = String::from_utf8_lossy(&std::fs::read(&p).expect("readable")).into_owned();
            let grab = |tag: &str| {
                text.lines()
                    .find_map(|l| l.strip_prefix(tag).map(|s| s.trim().to_string()))
                    .unwrap_or_else(|| panic!("{} has no `{tag}` line", p.display()))
            };
            let expect = grab("// expect:");
            let at = grab("// at:");
            let (l, c) = at.split_once(':').expect("line:col");
            (p, expect, l.parse().expect("line"), c.parse().expect("col"))
        })
        .collect();
    out.sort();
    out
}

/// Parse as the file says: a field file (class `*Field`) as a field.
fn parse_any(bytes: &[u8], path: &Path) -> Result<(), FoamError> {
    let f = parse_bytes(bytes, path)?;
    if f.class().is_some_and(|c| c.ends_with("Field")) {
        parse_vol_field(bytes, path)?;
    }
    Ok(())
}

#[test]
fn malformed_corpus_is_refused_with_located_errors() {
    let files = corpus();
    assert!(files.len() >= 20, "only {} malformed files", files.len());
    for (path, expect, line, col) in files {
        let bytes = std::fs::read(&path).expect("read");
        let got = std::panic::catch_unwind(|| parse_any(&bytes, &path));
        let err = match got {
            Err(_) => panic!("{}: the parser panicked", path.display()),
            Ok(Ok(())) => panic!("{}: accepted", path.display()),
            Ok(Err(e)) => e,
        };
        let msg = err.to_string();
        let FoamError::Syntax { line: l, col: c, .. } = err else { panic!("{}: not located: {msg}", path.display()) };
        assert_eq!((l, c), (line, col), "{}: located at {l}:{c}, expected {line}:{col}: {msg}", path.display());
        assert!(msg.contains(&expect), "{}: message lacks `{expect}`: {msg}", path.display());
        assert!(msg.starts_with(&format!("{}:{line}:{col}: expected ", path.display())), "{msg}");
    }
}

/// Valid inputs to mutate.
fn seeds() -> Vec<Vec<u8>> {
    let mut bin = b"FoamFile { version 2.0; format binary; class volScalarField; arch \"LSB;label=32;scalar=64\"; }\n\
                    dimensions [0 0 0 1 0 0 0];\ninternalField nonuniform List<scalar> 3("
        .to_vec();
    for x in [1.0f64, 2.0, 3.0] {
        bin.extend(x.to_le_bytes());
    }
    bin.extend(b");\nboundaryField { w { type calculated; value nonuniform List<scalar> 0(); } }\n");
    let mut owner = b"FoamFile { format binary; class labelList; }\n4\n(".to_vec();
    for l in [0i32, 1, 1, 2] {
        owner.extend(l.to_le_bytes());
    }
    owner.extend(b")\n");
    vec![
        b"FoamFile { version 2.0; format ascii; class dictionary; object d; }\n\
          a 1;\nb $a;\ns { x (1 2 3); \"p.*\" { $..a; } }\nL List<vector> 2((0 0 0) (1 2 3));\nu 3{0.5};\n\
          #include \"x\"\nc #calc \"1+2\";\ne #eval{ 2*pi() };\nv #{ code #};\nd [0 2 -1 0 0 0 0] 1e-6;\n\
          t table ((0 (1 2 3)) (1 (4 5 6)));\nb2 2(w1 { type wall; } w2 { type patch; });\n/* c */ // c\n"
            .to_vec(),
        b"FoamFile { class volVectorField; object U; }\ndimensions [0 1 -1 0 0 0 0];\n\
          internalField nonuniform List<vector> 2((1 0 0) (0 1 0));\nboundaryField { walls { type fixedValue; value $internalField; } }\n"
            .to_vec(),
        bin,
        owner,
    ]
}

/// What the fuzz target checks: no panic, and whatever parses is written as
/// text that parses again and writes the same text again; its binary
/// writing parses too.
fn check_written(f: &mut FoamFile) {
    let path = Path::new("fuzz");
    let text = write_file(f);
    let again = parse_str(&text, path).unwrap_or_else(|e| panic!("own output does not parse: {e}\n---\n{text}"));
    assert_eq!(write_file(&again), text, "writing is not stable");
    if let Err(e) = parse_bytes(&foam::write_bytes(f), path) {
        panic!("own binary output does not parse: {e}");
    }
    f.expand();
    let _ = write_file(f);
    let _ = f.body.lookup("a/b");
}

/// The body of fuzz/fuzz_targets/parse_foam.rs, on stable.
fn exercise(bytes: &[u8]) {
    let path = Path::new("fuzz");
    if let Ok(text) = std::str::from_utf8(bytes) {
        if let Ok(mut f) = parse_str(text, path) {
            check_written(&mut f);
        }
    }
    if let Ok(mut f) = parse_bytes(bytes, path) {
        check_written(&mut f);
    }
    let _ = parse_vol_field(bytes, path);
    let mut bin = b"FoamFile { format binary; class volScalarField; }\ndimensions [0 0 0 0 0 0 0];\n\
                    internalField nonuniform List<scalar> "
        .to_vec();
    bin.extend_from_slice(bytes);
    if let Ok(mut f) = parse_bytes(&bin, path) {
        check_written(&mut f);
    }
    let _ = parse_vol_field(&bin, path);
}

/// Cases per no-panic property: 3000, or `FOAM_FUZZ_CASES` for long runs.
fn fuzz_cases() -> u32 {
    std::env::var("FOAM_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(3000)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: fuzz_cases(), .. ProptestConfig::default() })]

    /// The stable stand-in for the cargo-fuzz target: random bytes never panic.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        exercise(&bytes);
    }

    /// Random text from the tokens the parser cares about never panics.
    #[test]
    fn random_token_soup_never_panics(parts in proptest::collection::vec(prop_oneof![
        Just("{"), Just("}"), Just("("), Just(")"), Just("["), Just("]"), Just(";"), Just(" "), Just("\n"),
        Just("\""), Just("$"), Just("#"), Just("#{"), Just("#}"), Just("//"), Just("/*"), Just("*/"), Just("3"),
        Just("-1.5e3"), Just("word"), Just("List<scalar>"), Just("List<vector>"), Just("nonuniform"),
        Just("uniform"), Just("FoamFile"), Just("format binary;"), Just("2{"), Just("0"), Just("\\"), Just(":"),
        Just("internalField"), Just("boundaryField"), Just("dimensions"), Just("$a.b"), Just("#eval")
    ], 0..60)) {
        exercise(parts.concat().as_bytes());
    }

    /// Mutations (overwrite, insert, delete, truncate) of valid files never panic.
    #[test]
    fn mutated_valid_files_never_panic(
        seed in 0usize..4,
        edits in proptest::collection::vec((any::<u16>(), any::<u8>(), 0u8..4), 1..8),
    ) {
        let mut bytes = seeds()[seed].clone();
        for (at, b, op) in edits {
            let i = at as usize % (bytes.len() + 1);
            match op {
                0 if i < bytes.len() => bytes[i] = b,
                1 => bytes.insert(i, b),
                2 if i < bytes.len() => { bytes.remove(i); }
                _ => bytes.truncate(i),
            }
        }
        exercise(&bytes);
    }
}

#[test]
fn seeds_are_valid() {
    for (k, s) in seeds().iter().enumerate() {
        parse_bytes(s, Path::new("seed")).unwrap_or_else(|e| panic!("seed {k}: {e}"));
    }
}

/// 1M-cell fields: parse time in release mode (reported; asserted under 1 s).
#[test]
fn million_cell_fields_parse_fast() {
    let n = 1_000_000;
    let mut t = VolField {
        class: "volScalarField".into(),
        object: "T".into(),
        dimensions: foam::Dimensions::NONE,
        internal: FieldData::Scalars((0..n).map(|i| 300.0 + (i as f64) * 1.234_567_890_123e-3).collect()),
        boundary: Dict::new(),
    };
    let text = write_file(&t.to_file(Format::Ascii));
    let t0 = Instant::now();
    let back = parse_vol_field(text.as_bytes(), Path::new("T")).expect("parse");
    let ascii_s = t0.elapsed().as_secs_f64();
    assert_eq!(back.internal, t.internal);
    let bin = foam::write_bytes(&t.to_file(Format::Binary));
    let t0 = Instant::now();
    let back = parse_vol_field(&bin, Path::new("T")).expect("parse binary");
    let binary_s = t0.elapsed().as_secs_f64();
    assert_eq!(back.internal, t.internal);
    t.internal = FieldData::Vectors((0..n).map(|i| [i as f64 * 1e-3, 0.5, -(i as f64) * 1e-7]).collect());
    t.class = "volVectorField".into();
    let vtext = write_file(&t.to_file(Format::Ascii));
    let t0 = Instant::now();
    let back = parse_vol_field(vtext.as_bytes(), Path::new("U")).expect("parse vectors");
    let vector_s = t0.elapsed().as_secs_f64();
    assert_eq!(back.internal, t.internal);
    println!(
        "1M cells: ascii scalars {ascii_s:.3} s ({:.1} MB), binary scalars {binary_s:.3} s, ascii vectors {vector_s:.3} s ({:.1} MB)",
        text.len() as f64 / 1e6,
        vtext.len() as f64 / 1e6
    );
    assert!(ascii_s < 1.0, "1M ascii scalars took {ascii_s} s");
}

/// Every file with a `FoamFile` header among OpenFOAM's own tutorials
/// (package openfoam-examples) parses, and writing it gives a file that
/// parses back equal. Known exceptions: m4 templates (not OpenFOAM syntax),
/// the dictionary-syntax tutorial's deliberately broken files, and one
/// file whose closing comment lost its first `/`. Skips when the tutorials
/// are not installed.
#[test]
fn openfoam_tutorial_files_parse_and_round_trip() {
    let root = Path::new("/usr/share/doc/openfoam-examples/examples");
    if !root.is_dir() {
        println!(
            "skipping openfoam_tutorial_files_parse_and_round_trip: no {} (apt-get install openfoam-examples)",
            root.display()
        );
        return;
    }
    let known_bad = |p: &Path| {
        let s = p.to_string_lossy();
        s.contains(".m4")
            || s.contains("/IO/dictionary/fatal-")
            || s.contains("/IO/dictionary/missed-")
            || s.ends_with("MPPICFoam/column/constant/kinematicCloudPositions.gz")
    };
    let (mut parsed, mut refused) = (0, 0);
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("readable") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let Ok(bytes) = foam::read_bytes(&path) else { continue };
            if !bytes.windows(8).any(|w| w == b"FoamFile") {
                continue;
            }
            match parse_bytes(&bytes, &path) {
                Ok(f) => {
                    assert!(!known_bad(&path), "{} parsed but is listed as known bad", path.display());
                    let again = parse_bytes(&foam::write_bytes(&f), &path).unwrap_or_else(|e| panic!("rewritten: {e}"));
                    assert!(again == f, "{}: differs after writing and reading", path.display());
                    parsed += 1;
                }
                Err(e) => {
                    assert!(known_bad(&path), "{e}");
                    refused += 1;
                }
            }
        }
    }
    println!("openfoam tutorials: {parsed} files parsed and round-tripped, {refused} known-bad refused");
    assert!(parsed > 1000, "only {parsed} tutorial files found");
}
