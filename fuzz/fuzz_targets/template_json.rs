//! cargo-fuzz target `template_json`: see `fatpad_fuzz::template::fuzz_entry`
//! (the fat pad template reader of `fatpad bake --template`, compiled from the
//! command's own source file).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    fatpad_fuzz::template::fuzz_entry(data);
});
