//! cargo-fuzz target `rig`: see `fatpad_fuzz::entries::rig`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    fatpad_fuzz::entries::rig(data);
});
