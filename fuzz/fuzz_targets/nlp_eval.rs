//! cargo-fuzz target `nlp_eval`: see `recede_fuzz::nlp_eval`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = recede_fuzz::nlp_eval(data);
});
