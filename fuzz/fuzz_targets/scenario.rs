//! cargo-fuzz target `scenario`: see `recede_fuzz::scenario`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = recede_fuzz::scenario(data);
});
