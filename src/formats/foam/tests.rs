//! Unit tests on hand-written text, one construct at a time.

use super::*;
use std::path::Path;

fn p(text: &str) -> FoamFile {
    match parse_str(text, Path::new("t")) {
        Ok(f) => f,
        Err(e) => panic!("{e}\n---\n{text}"),
    }
}

fn e(text: &str) -> String {
    match parse_str(text, Path::new("t")) {
        Ok(f) => panic!("accepted: {f:?}"),
        Err(e) => e.to_string(),
    }
}

fn num(x: f64) -> Value {
    Value::Num(x)
}

fn word(w: &str) -> Value {
    Value::Word(w.into())
}

/// write_file then parse_str gives the same file.
fn round_trip(f: &FoamFile) {
    let text = write_file(f);
    let back = parse_str(&text, Path::new("w")).unwrap_or_else(|e| panic!("{e}\n---\n{text}"));
    assert_eq!(&back, f, "\n---\n{text}");
}

#[test]
fn header_and_dimensioned_value() {
    let f = p(
        "FoamFile\n{\n    version 2.0;\n    format ascii;\n    class dictionary;\n    object transportProperties;\n}\n\
               nu [0 2 -1 0 0 0 0] 1e-6;\nrho rho [1 -3 0 0 0] 1000;\n",
    );
    assert_eq!(f.class(), Some("dictionary"));
    assert_eq!(f.format(), Format::Ascii);
    let (d, v) = f.body.dimensioned("nu").expect("nu");
    assert_eq!(d.0, [0.0, 2.0, -1.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(v, 1e-6);
    assert_eq!(f.body.dimensioned("rho").map(|x| x.1), Some(1000.0));
    assert_eq!(f.body.len(), 2, "the header is not a body entry");
    round_trip(&f);
}

#[test]
fn nested_dicts_and_paths() {
    let f = p("PIMPLE { nCorrectors 2; momentumPredictor no; inner { x 1.5; } }\nsolvers {}\n");
    assert_eq!(f.body.f64("PIMPLE/nCorrectors"), Some(2.0));
    assert_eq!(f.body.value("PIMPLE/momentumPredictor").and_then(Value::as_bool), Some(false));
    assert_eq!(f.body.f64("PIMPLE/inner/x"), Some(1.5));
    assert!(f.body.dict("solvers").is_some_and(Dict::is_empty));
    assert!(f.body.lookup("PIMPLE/missing").is_none());
    assert_eq!(f.body.loc("solvers"), Some(Loc { line: 2, col: 1 }));
    round_trip(&f);
}

#[test]
fn multi_token_values_and_word_keys() {
    let f =
        p("div(phi,U) Gauss linearUpwind grad(U);\ndefault Gauss linear corrected;\ninternalField uniform (0 0 1);\n");
    assert_eq!(f.body.tokens("div(phi,U)"), Some(&[word("Gauss"), word("linearUpwind"), word("grad(U)")][..]));
    assert_eq!(f.body.tokens("internalField").map(|t| t.len()), Some(2));
    assert_eq!(f.body.tokens("internalField").and_then(|t| t[1].as_vector()), Some([0.0, 0.0, 1.0]));
    round_trip(&f);
}

#[test]
fn lists_counted_typed_uniform_and_nested() {
    let f = p("a 3(1 2 3);\nb List<scalar> 3(1.5 2 3);\nc 4{0.5};\nd ((0 0 0) (1 0 0));\ne (inlet outlet);\n\
               f 2(4(0 1 2 3) 3(0 1 2));\ng List<scalar> 3 (1 2 3);\nh ();\ni 0();\nj List<vector> 2{(1 2 3)};\n\
               k 24\n(\n1\n2\n);\n");
    let b = &f.body;
    assert_eq!(b.value("a"), Some(&Value::Scalars(vec![1.0, 2.0, 3.0])));
    assert_eq!(b.tokens("b"), Some(&[word("List<scalar>"), Value::Scalars(vec![1.5, 2.0, 3.0])][..]));
    assert_eq!(b.value("c"), Some(&Value::Scalars(vec![0.5; 4])));
    assert_eq!(b.value("d"), Some(&Value::Vectors(vec![[0.0; 3], [1.0, 0.0, 0.0]])));
    assert_eq!(b.value("e"), Some(&Value::List(vec![word("inlet"), word("outlet")])));
    let faces = Value::List(vec![Value::Scalars(vec![0.0, 1.0, 2.0, 3.0]), Value::Scalars(vec![0.0, 1.0, 2.0])]);
    assert_eq!(b.value("f"), Some(&faces));
    assert_eq!(b.tokens("g").map(|t| t.len()), Some(2), "a count after List<T> is the list's, spaces or not");
    assert_eq!(b.value("h"), Some(&Value::List(vec![])));
    assert_eq!(b.value("i"), Some(&Value::List(vec![])));
    assert_eq!(b.tokens("j").map(|t| &t[1]), Some(&Value::Vectors(vec![[1.0, 2.0, 3.0]; 2])));
    assert_eq!(b.tokens("k"), Some(&[num(24.0), Value::Scalars(vec![1.0, 2.0])][..]), "24\\n( with 2 items");
    round_trip(&f);
}

#[test]
fn a_number_before_a_spaced_list_is_a_table_row_not_a_count() {
    let f = p("values table ((0 (1 2 3)) (1 (4 5 6)) (3 (7 8 9)));\n");
    let Some(Value::List(rows)) = f.body.tokens("values").map(|t| &t[1]) else { panic!("{f:?}") };
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[2], Value::List(vec![num(3.0), Value::Scalars(vec![7.0, 8.0, 9.0])]));
    round_trip(&f);
}

#[test]
fn counted_list_with_wrong_count_is_refused_at_its_end() {
    let msg = e("a 3(1 2);\n");
    assert!(msg.starts_with("t:1:8: expected 3 items in the list opened at 1:4"), "{msg}");
    let msg = e("internalField nonuniform List<scalar> 2(1 abc);\n");
    assert!(msg.starts_with("t:1:43: expected a scalar in List<scalar>, found `abc`"), "{msg}");
    let msg = e("v List<vector> 1((1 2));\n");
    assert!(msg.contains("expected a vector in List<vector>"), "{msg}");
}

#[test]
fn macros_expand_against_the_same_file() {
    let mut f = p("a 1;\nb $a;\ns { x 2; t { y 3; } }\nc $s.x;\nd $:s.t.y;\ne ${s.x};\n\
                   solvers { p { solver PCG; tol 1e-6; } \"pFinal\" { $p; tol 0; } }\n\
                   g { h $..a; }\ncopy $s;\nz $nowhere;\nw ($a $c 7);\nf ${/s/t/y};\nalpha.water 0.5;\nu $alpha.water;\n");
    assert_eq!(f.body.value("b"), Some(&Value::Var("a".into())), "parse keeps references");
    let missing = f.expand();
    let b = &f.body;
    assert_eq!(b.f64("b"), Some(1.0));
    assert_eq!(b.f64("c"), Some(2.0));
    assert_eq!(b.f64("d"), Some(3.0));
    assert_eq!(b.f64("e"), Some(2.0));
    assert_eq!(b.word("solvers/pFinal/solver"), Some("PCG"));
    assert_eq!(b.f64("solvers/pFinal/tol"), Some(0.0));
    assert_eq!(b.f64("g/h"), Some(1.0));
    assert_eq!(b.f64("copy/t/y"), Some(3.0), "a reference to a dictionary copies it");
    assert_eq!(b.value("w"), Some(&Value::Scalars(vec![1.0, 2.0, 7.0])));
    assert_eq!(b.f64("f"), Some(3.0));
    assert_eq!(b.f64("u"), Some(0.5));
    assert_eq!(missing, vec!["nowhere".to_string()]);
    assert_eq!(b.value("z"), Some(&Value::Var("nowhere".into())));
}

#[test]
fn macros_see_only_earlier_entries() {
    let mut f = p("b $a;\na 1;\n");
    assert_eq!(f.expand(), vec!["a".to_string()]);
}

#[test]
fn directives_are_recorded_not_executed() {
    let f = p("#include \"initialConditions\"\n#includeEtc \"caseDicts/setConstraintTypes\"\n\
               x #calc \"$a * 2\";\nL #eval{ 20*pi() };\n#inputMode merge\n#remove (a b);\n\
               code #{ return 1; #};\nm #codeStream { code #{ os << 1; #}; };\n#if #eval \"1\"\nk 1;\n#else\nk 2;\n#endif\n\
               #includeFunc mag(U)\n");
    let ents = f.body.entries();
    assert_eq!(ents[0], Entry::Directive("include".into(), vec![Value::Str("initialConditions".into())]));
    assert_eq!(ents[1], Entry::Directive("includeEtc".into(), vec![Value::Str("caseDicts/setConstraintTypes".into())]));
    assert_eq!(f.body.tokens("x"), Some(&[Value::Directive("calc".into()), Value::Str("$a * 2".into())][..]));
    assert_eq!(f.body.tokens("L"), Some(&[Value::Directive("eval".into()), Value::Braced(" 20*pi() ".into())][..]));
    assert_eq!(ents[4], Entry::Directive("inputMode".into(), vec![word("merge")]));
    assert_eq!(ents[5], Entry::Directive("remove".into(), vec![Value::List(vec![word("a"), word("b")])]));
    assert_eq!(f.body.value("code"), Some(&Value::Verbatim(" return 1; ".into())));
    assert!(matches!(f.body.tokens("m"), Some([Value::Directive(_), Value::Dict(_)])));
    assert_eq!(ents[8], Entry::Directive("if".into(), vec![Value::Directive("eval".into()), Value::Str("1".into())]));
    assert_eq!(ents.last(), Some(&Entry::Directive("includeFunc".into(), vec![word("mag(U)")])));
    round_trip(&f);
}

#[test]
fn comments_anywhere() {
    let f = p("/* block\n comment */ a /* in */ 1 // tail\n; // x\nb ( 1 // one\n 2 /* two */ );\n// end");
    assert_eq!(f.body.f64("a"), Some(1.0));
    assert_eq!(f.body.value("b"), Some(&Value::Scalars(vec![1.0, 2.0])));
    assert!(e("a 1; /* never closed").contains("expected `*/` to close the comment, found end of file"));
}

#[test]
fn pattern_keys_match_after_literal_ones() {
    let f = p("\".*\" { type zeroGradient; }\n\"(U|k)Final\" { relTol 0; }\nwalls { type wall; }\n\"wall[0-9]+\" x;\n");
    assert_eq!(f.body.word("walls/type"), Some("wall"));
    assert_eq!(f.body.word("inlet/type"), Some("zeroGradient"));
    assert_eq!(f.body.f64("kFinal/relTol"), Some(0.0));
    assert_eq!(f.body.word("wall12"), Some("x"));
    round_trip(&f);
}

#[test]
fn strings_words_numbers_punctuation() {
    let f = p("s \"a \\\"quoted\\\" b\";\nr \"div\\(phi\\)\";\nn -1.5e-3;\nbig 123456789012345678901;\ni 7;\n\
               p a , b = c;\nt yes;\n");
    assert_eq!(f.body.word("s"), Some("a \"quoted\" b"));
    assert_eq!(f.body.word("r"), Some("div\\(phi\\)"));
    assert_eq!(f.body.f64("n"), Some(-1.5e-3));
    assert_eq!(f.body.value("big"), Some(&word("123456789012345678901")), "no digits lost");
    assert_eq!(f.body.value("i").and_then(Value::as_i64), Some(7));
    assert_eq!(f.body.tokens("p").map(|t| t[1].clone()), Some(Value::Punct(',')));
    assert_eq!(f.body.value("t").and_then(Value::as_bool), Some(true));
    round_trip(&f);
}

#[test]
fn dimension_sets() {
    let f = p("a [0 1 -1 0 0];\nb [m^2 s^-1] 1;\n");
    assert_eq!(f.body.value("a"), Some(&Value::Dims(Dimensions([0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0]))));
    assert_eq!(f.body.tokens("b").map(|t| t[0].clone()), Some(Value::Units("m^2 s^-1".into())));
    assert!(e("a [0 1 -1];\n").contains("t:1:3: expected 5 or 7 dimension exponents"));
    assert!(e("a [0 1 -1 0 0 0 0;\n").contains("t:1:18: expected `]` to close the dimensions opened at 1:3"));
}

#[test]
fn the_example_message_of_the_brief() {
    let text = "FoamFile\n{\n    version 2.0;\n    format ascii;\n    class dictionary;\n    object transportProperties;\n}\n\n\
                sub\n{\n    nu [0 2 -1 0 0 0 0] 1e-6\n    }\n";
    let msg = parse_str(text, Path::new("constant/transportProperties")).expect_err("no ;").to_string();
    assert_eq!(msg, "constant/transportProperties:12:5: expected `;` after the value of `nu`, found `}`");
}

#[test]
fn stray_and_missing_braces() {
    assert!(e("a { b 1; }\n}\n").starts_with("t:2:1: expected a keyword or the end of the file, found `}`"));
    assert!(e("a { b 1;\n").starts_with("t:2:1: expected `}` to close the dictionary opened at 1:3, found end of file"));
    assert!(e("a { { b 1; } }\n").starts_with("t:1:5: expected a keyword, found `{`"));
    assert!(e("a (1 2;\n").starts_with("t:1:7: expected `)` to close the list opened at 1:3, found `;`"));
    let deep = format!("a {}{};", "(".repeat(500), ")".repeat(500));
    assert!(e(&deep).contains("nested at most"));
    p("a { b 1; };\n;\n");
}

#[test]
fn bare_lists_of_polymesh_files() {
    let f = p("FoamFile { version 2.0; format ascii; class polyBoundaryMesh; object boundary; }\n\
               2\n(\n    walls\n    {\n        type wall;\n        inGroups 1(wall);\n        nFaces 52;\n    }\n\
               top { type patch; }\n)\n");
    let [Value::List(items)] = f.data.as_slice() else { panic!("{f:?}") };
    assert_eq!(items.len(), 4, "name, dict, name, dict");
    assert_eq!(items[1].as_dict().and_then(|d| d.f64("nFaces")), Some(52.0));
    round_trip(&f);
    let g = p("FoamFile { class faceCompactList; }\n3\n(\n0\n4\n8\n)\n\n8\n(\n0 1 2 3 4 5 6 7\n)\n");
    assert_eq!(g.data.len(), 2);
    round_trip(&g);
}

/// A binary field as OpenFOAM v1912 lays it out.
fn binary_field(values: &[f64]) -> Vec<u8> {
    let mut b = b"FoamFile\n{\n    version     2.0;\n    format      binary;\n    class       volScalarField;\n    \
                  arch        \"LSB;label=32;scalar=64\";\n    object      V;\n}\n\ndimensions      [0 3 0 0 0 0 0];\n\n\
                  internalField   nonuniform List<scalar> \n"
        .to_vec();
    b.extend(format!("{}\n(", values.len()).bytes());
    for v in values {
        b.extend(v.to_le_bytes());
    }
    b.extend(
        b");\n\nboundaryField\n{\n    walls\n    {\n        type calculated;\n        value uniform 0;\n    }\n}\n",
    );
    b
}

#[test]
fn binary_scalar_list() {
    let vals = [1.0, -2.5, 1e-300, 41.0, f64::MAX];
    let bytes = binary_field(&vals);
    let f = parse_bytes(&bytes, Path::new("0/V")).expect("binary");
    assert_eq!(f.format(), Format::Binary);
    assert_eq!(f.body.tokens("internalField").map(|t| t[2].clone()), Some(Value::Scalars(vals.to_vec())));
    let v = parse_vol_field(&bytes, Path::new("0/V")).expect("field");
    assert_eq!(v.internal, FieldData::Scalars(vals.to_vec()));
    let again = parse_bytes(&write_bytes(&f), Path::new("x")).expect("re-read");
    assert_eq!(again, f);
    let text = write_file(&f);
    assert!(text.contains("format          ascii;"), "{text}");
    assert_eq!(parse_str(&text, Path::new("a")).expect("text").body, f.body);
    let mut short = bytes.clone();
    let at = short.windows(2).position(|w| w == b");").expect("end");
    short.remove(at - 1);
    let msg = parse_bytes(&short, Path::new("0/V")).expect_err("short").to_string();
    assert!(msg.contains("expected `)` after 5 binary scalar items (8 bytes each)"), "{msg}");
}

#[test]
fn binary_polymesh_lists_without_type_words() {
    let head = |class: &str| {
        format!("FoamFile {{ version 2.0; format binary; class {class}; arch \"LSB;label=32;scalar=64\"; }}\n\n")
    };
    let mut owner = head("labelList").into_bytes();
    owner.extend(b"4\n(");
    for l in [0i32, 0, 1, 2] {
        owner.extend(l.to_le_bytes());
    }
    owner.extend(b")\n");
    let f = parse_bytes(&owner, Path::new("owner")).expect("owner");
    assert_eq!(f.data, vec![Value::Scalars(vec![0.0, 0.0, 1.0, 2.0])]);
    assert_eq!(parse_bytes(&write_bytes(&f), Path::new("o")).expect("again"), f);
    let mut points = head("vectorField").into_bytes();
    points.extend(b"2\n(");
    for x in [0.0f64, 0.0, 0.0, 1e-3, 2e-3, 3e-3] {
        points.extend(x.to_le_bytes());
    }
    points.extend(b")\n");
    let f = parse_bytes(&points, Path::new("points")).expect("points");
    assert_eq!(f.data, vec![Value::Vectors(vec![[0.0; 3], [1e-3, 2e-3, 3e-3]])]);
    let boundary = format!(
        "{}1\n(\n    walls\n    {{\n        type wall;\n        inGroups 1(wall);\n    }}\n)\n",
        head("polyBoundaryMesh")
    );
    let f = parse_bytes(boundary.as_bytes(), Path::new("boundary")).expect("boundary");
    assert!(matches!(&f.data[..], [Value::List(items)] if items.len() == 2));
}

#[test]
fn gzip_files_read_by_name_and_content() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("T.gz");
    let mut f = FoamFile::new("dictionary", "T");
    f.body.set("a", vec![num(1.0)]);
    write_path(&path, &f).expect("write");
    let raw = std::fs::read(&path).expect("read");
    assert_eq!(&raw[..2], &[0x1f, 0x8b]);
    assert_eq!(read_file(&path).expect("gz"), f);
    assert_eq!(read_file(&dir.path().join("T")).expect("T finds T.gz"), f);
    let err = read_file(&dir.path().join("none")).expect_err("missing").to_string();
    assert!(err.starts_with(&format!("{}:", dir.path().join("none").display())), "{err}");
}

#[test]
fn vol_fields_typed_access() {
    let text = "FoamFile { version 2.0; format ascii; class volVectorField; object U; }\ndimensions [0 1 -1 0 0 0 0];\n\
                internalField nonuniform List<vector> 2((1 0 0) (0 0 1.5));\nboundaryField {\n walls { type fixedValue; \
                value uniform (0 0 0); }\n \".*\" { type zeroGradient; }\n}\n";
    let v = parse_vol_field(text.as_bytes(), Path::new("0/U")).expect("U");
    assert_eq!(v.class, "volVectorField");
    assert_eq!(v.object, "U");
    assert_eq!(v.internal, FieldData::Vectors(vec![[1.0, 0.0, 0.0], [0.0, 0.0, 1.5]]));
    assert_eq!(v.boundary.word("inlet/type"), Some("zeroGradient"));
    let dir = tempfile::tempdir().expect("tmp");
    for (ascii, name) in [(true, "U"), (false, "Ub"), (true, "U.gz")] {
        let path = dir.path().join(name);
        write_vol_field(&path, &v, ascii).expect("write");
        assert_eq!(read_vol_field(&path).expect("read back"), v, "{name}");
    }
    let s = "FoamFile { class volScalarField; object T; }\ndimensions [0 0 0 1 0 0 0];\ninternalField uniform 300;\n\
             boundaryField { top { type fixedValue; value $internalField; } }\n";
    let t = parse_vol_field(s.as_bytes(), Path::new("0/T")).expect("T");
    assert_eq!(t.internal, FieldData::UniformScalar(300.0));
    assert_eq!(t.boundary.tokens("top/value"), Some(&[word("uniform"), num(300.0)][..]));
    let bad = s.replace("uniform 300", "uniform (1 2 3)");
    let msg = parse_vol_field(bad.as_bytes(), Path::new("0/T")).expect_err("vector in scalar").to_string();
    assert!(msg.starts_with("0/T:3:1: expected `uniform <scalar>` or `nonuniform List<scalar> N(...)`"), "{msg}");
    let msg = parse_vol_field(b"FoamFile { class volScalarField; }\ndimensions [0 0 0 0 0 0 0];\n", Path::new("f"))
        .expect_err("no internalField")
        .to_string();
    assert_eq!(msg, "f:3:1: expected `internalField` entry, found end of file");
}

#[test]
fn big_lists_are_written_one_item_per_line_with_their_count() {
    let mut f = FoamFile::new("volScalarField", "T");
    f.body.set("internalField", FieldData::Scalars((0..20).map(f64::from).collect()).to_tokens());
    let text = write_file(&f);
    assert!(text.contains("internalField   nonuniform List<scalar> \n20\n(\n0\n1\n"), "{text}");
    round_trip(&f);
}

#[test]
fn number_formatting_reads_back() {
    for x in [0.0, -0.0, 1.0, -7.0, 0.1, 1e-6, 1e15, 1.5e300, 5e-324, 123456.789, 9.999999999999999e14] {
        let s = write::fmt_num(x);
        assert_eq!(items::number(&s), Some(x), "{s}");
    }
    assert_eq!(write::fmt_num(2.0), "2");
}

/// Found by cargo-fuzz: a value before `FoamFile { }` makes it a plain
/// entry, and it must stay one when written and read again.
#[test]
fn foamfile_entry_after_a_bare_value_is_not_a_header() {
    let f = p("16 FoamFile { format binary; class vectorField; }\n");
    assert!(f.header.is_none());
    assert_eq!(f.body.word("FoamFile/format"), Some("binary"));
    round_trip(&f);
    let text = write_file(&f);
    assert_eq!(write_file(&p(&text)), text);
}

#[test]
fn non_finite_numbers_read_back_as_numbers() {
    let f = p("a (nan inf -inf 1);\nmaxCo Infinity;\n");
    let Some(Value::Scalars(v)) = f.body.value("a") else { panic!("{f:?}") };
    assert!(v[0].is_nan() && v[1] == f64::INFINITY && v[2] == f64::NEG_INFINITY);
    assert_eq!(f.body.f64("maxCo"), Some(f64::INFINITY));
    let text = write_file(&f);
    assert_eq!(write_file(&p(&text)), text);
}

/// Directive values holding dictionaries are written on one line and read
/// back the same (counts and directives inside included).
#[test]
fn inline_dictionaries_in_directive_values() {
    let long: Vec<String> = (0..15).map(|i| i.to_string()).collect();
    let f = p(&format!("#if {{ a ({}); #include \"x\" b 1; s {{ c 2; }} $m; }}\nk 1;\n", long.join(" ")));
    assert!(matches!(&f.body.entries()[0], Entry::Directive(n, a) if n == "if" && a.len() == 1));
    round_trip(&f);
}
