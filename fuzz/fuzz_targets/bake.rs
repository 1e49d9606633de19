//! cargo-fuzz target `bake`: see `fatpad_fuzz::entries::bake`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    fatpad_fuzz::entries::bake(data);
});
