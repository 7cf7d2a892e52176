//! Fuzz target: the cell-file parser and validator must refuse or accept any
//! text without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = sim::cellfile::parse("fuzz.yaml", text);
});
