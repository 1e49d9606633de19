//! cargo-fuzz target `mesh`: see `fatpad_fuzz::entries::mesh`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    fatpad_fuzz::entries::mesh(data);
});
