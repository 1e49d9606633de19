//! cargo-fuzz target `pose_json`: see `fatpad_fuzz::entries::pose_json`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    fatpad_fuzz::entries::pose_json(data);
});
