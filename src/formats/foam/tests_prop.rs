//! Property tests: random dictionary trees and fields survive write then
//! parse unchanged, in text and in binary.

use super::*;
use proptest::prelude::*;
use std::path::Path;

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        (-1000i64..1000).prop_map(|i| i as f64),
        (-1e6f64..1e6),
    ]
}

fn word() -> impl Strategy<Value = String> {
    "[A-Za-z_][A-Za-z0-9_.:,|]{0,8}"
        .prop_filter("not a number word", |w| !matches!(w.to_ascii_lowercase().as_str(), "nan" | "inf" | "infinity"))
}

fn key() -> impl Strategy<Value = Key> {
    prop_oneof![
        4 => "[a-z][A-Za-z0-9_]{0,6}".prop_map(Key::Word),
        1 => "[a-z][a-z0-9.|]{0,6}(\\([a-z,]{1,4}\\))?".prop_map(Key::Word),
        1 => "[a-z.*()|]{1,6}".prop_map(Key::Pattern),
        1 => "div\\(phi,[A-Z]\\)".prop_map(Key::Word),
    ]
}

fn var() -> impl Strategy<Value = String> {
    prop_oneof![
        "[A-Za-z_][A-Za-z0-9_.]{0,6}",
        "[A-Za-z_][A-Za-z0-9_]{0,6}".prop_map(|s| format!(":{s}")),
        "[A-Za-z_][A-Za-z0-9_.]{0,6}".prop_map(|s| format!("{{{s}}}")),
    ]
}

/// Values without nesting.
fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => num().prop_map(Value::Num),
        4 => word().prop_map(Value::Word),
        2 => "[a-zA-Z0-9 _.,;:{}()#$/*+=-]{0,10}".prop_map(Value::Str),
        1 => var().prop_map(Value::Var),
        1 => "[a-df-z][a-z]{0,5}".prop_map(Value::Directive),
        1 => "[a-z ;{}()\n]{0,10}".prop_map(Value::Verbatim),
        1 => proptest::array::uniform7(num()).prop_map(|d| Value::Dims(Dimensions(d))),
        1 => "[a-z]{1,3}(\\^-?[1-3])?( [a-z]{1,3})?".prop_map(Value::Units),
        1 => prop_oneof![Just(','), Just('='), Just('*'), Just(':'), Just('+'), Just('-'), Just('/')].prop_map(Value::Punct),
        2 => proptest::collection::vec(num(), 1..15).prop_map(Value::Scalars),
        2 => proptest::collection::vec(proptest::array::uniform3(num()), 1..8).prop_map(Value::Vectors),
    ]
}

fn value() -> BoxedStrategy<Value> {
    leaf()
        .boxed()
        .prop_recursive(3, 40, 6, |inner| {
            prop_oneof![
                3 => proptest::collection::vec(inner.clone(), 0..6).prop_map(Value::list),
                1 => proptest::collection::vec(
                    prop_oneof![inner.clone(), dict_of(inner).prop_map(Value::Dict)], 0..5).prop_map(Value::list),
            ]
        })
        .boxed()
}

/// Tokens of a keyed entry: a dictionary cannot come first (that would be
/// a dictionary entry).
fn tokens(v: BoxedStrategy<Value>) -> impl Strategy<Value = Vec<Value>> {
    proptest::collection::vec(v, 0..4).prop_filter("no leading dict", |t| !matches!(t.first(), Some(Value::Dict(_))))
}

fn dict_of(v: BoxedStrategy<Value>) -> BoxedStrategy<Dict> {
    let entry = prop_oneof![
        5 => (key(), tokens(v.clone())).prop_map(|(k, t)| Entry::Keyed(k, EntryValue::Tokens(t))),
        1 => ("[a-z]{1,8}", proptest::collection::vec(
                prop_oneof![num().prop_map(Value::Num), word().prop_map(Value::Word),
                            "[a-z/ ]{0,8}".prop_map(Value::Str), var().prop_map(Value::Var)], 0..3))
            .prop_map(|(n, a)| Entry::Directive(n, a)),
        1 => var().prop_map(Entry::Macro),
    ];
    proptest::collection::vec(entry, 0..5)
        .prop_map(|es| {
            let mut d = Dict::new();
            for e in es {
                d.push(e);
            }
            d
        })
        .boxed()
}

fn tree() -> impl Strategy<Value = Dict> {
    let leafy = dict_of(value());
    leafy.prop_recursive(3, 30, 4, |inner| {
        (dict_of(value()), proptest::collection::vec((key(), inner), 0..3)).prop_map(|(mut d, subs)| {
            for (k, s) in subs {
                d.push(Entry::Keyed(k, EntryValue::Dict(s)));
            }
            d
        })
    })
}

fn field_data() -> impl Strategy<Value = FieldData> {
    prop_oneof![
        num().prop_map(FieldData::UniformScalar),
        proptest::array::uniform3(num()).prop_map(FieldData::UniformVector),
        proptest::collection::vec(num(), 0..60).prop_map(FieldData::Scalars),
        proptest::collection::vec(proptest::array::uniform3(num()), 0..40).prop_map(FieldData::Vectors),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, .. ProptestConfig::default() })]

    #[test]
    fn dict_trees_round_trip_through_text(body in tree(), header in any::<bool>()) {
        let mut f = if header { FoamFile::new("dictionary", "d") } else { FoamFile::default() };
        f.body = body;
        let text = write_file(&f);
        let back = parse_str(&text, Path::new("w"));
        prop_assert!(back.is_ok(), "{:?}\n---\n{}", back.err(), text);
        prop_assert_eq!(back.ok(), Some(f), "\n---\n{}", text);
    }

    #[test]
    fn dict_trees_round_trip_through_binary_files(body in tree()) {
        let mut f = FoamFile::new("dictionary", "d");
        if let Some(h) = f.header.as_mut() {
            h.set("format", vec![Value::Word("binary".into())]);
        }
        f.body = body;
        let bytes = write_bytes(&f);
        let back = parse_bytes(&bytes, Path::new("w"));
        prop_assert!(back.is_ok(), "{:?}\n---\n{}", back.err(), String::from_utf8_lossy(&bytes));
        prop_assert_eq!(back.ok(), Some(f));
    }

    #[test]
    fn fields_round_trip_ascii_and_binary(internal in field_data(), patch in field_data(), ascii in any::<bool>()) {
        let vector = internal.is_vector();
        let patch = if patch.is_vector() == vector { patch } else { internal.clone() };
        let mut walls = Dict::new();
        walls.set("type", vec![Value::Word("fixedValue".into())]);
        walls.set("value", patch.to_tokens());
        let mut boundary = Dict::new();
        boundary.insert("walls", EntryValue::Dict(walls));
        let v = VolField {
            class: if vector { "volVectorField" } else { "volScalarField" }.into(),
            object: "f".into(),
            dimensions: Dimensions([0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0]),
            internal,
            boundary,
        };
        let bytes = write_bytes(&v.to_file(if ascii { Format::Ascii } else { Format::Binary }));
        let back = parse_vol_field(&bytes, Path::new("f"));
        prop_assert!(back.is_ok(), "{:?}", back.err());
        prop_assert_eq!(back.ok(), Some(v));
    }
}
