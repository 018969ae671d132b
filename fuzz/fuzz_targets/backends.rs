//! cargo-fuzz target `backends`: see `recede_fuzz::backends`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = recede_fuzz::backends(data);
});
