//! Fuzz `formats::foam`: arbitrary UTF-8 through `parse_str`, arbitrary
//! bytes through `parse_bytes` / `parse_vol_field`, and the same bytes
//! behind a binary-field header (so they land in binary list reading).
//! Beyond "no panic": whatever parses must be written as text that parses
//! again, and writing that again must give the same text.

#![no_main]

use libfuzzer_sys::fuzz_target;
use slmsim::formats::foam::{parse_bytes, parse_str, parse_vol_field, write_bytes, write_file, FoamFile};
use std::path::Path;

fn check(f: &mut FoamFile) {
    let path = Path::new("fuzz");
    let text = write_file(f);
    let again = match parse_str(&text, path) {
        Ok(g) => g,
        Err(e) => panic!("our own output does not parse: {e}\n---\n{text}"),
    };
    assert_eq!(write_file(&again), text, "writing is not stable");
    if let Err(e) = parse_bytes(&write_bytes(f), path) {
        panic!("our own binary output does not parse: {e}");
    }
    f.expand();
    let _ = write_file(f);
}

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz");
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(mut f) = parse_str(text, path) {
            check(&mut f);
        }
    }
    if let Ok(mut f) = parse_bytes(data, path) {
        check(&mut f);
    }
    let _ = parse_vol_field(data, path);
    let mut bin = b"FoamFile { format binary; class volScalarField; }\ndimensions [0 0 0 0 0 0 0];\n\
                    internalField nonuniform List<scalar> "
        .to_vec();
    bin.extend_from_slice(data);
    if let Ok(mut f) = parse_bytes(&bin, path) {
        check(&mut f);
    }
    let _ = parse_vol_field(&bin, path);
});
