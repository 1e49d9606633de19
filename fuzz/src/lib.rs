//! Fuzzing entry points for fatpad's readers of untrusted input.
//!
//! Each entry takes arbitrary bytes, must never panic, hang or allocate past the
//! decode budget (libFuzzer's `-rss_limit_mb` and `-timeout` catch the last two).
//! `entries` is also compiled into the stable regression test that replays
//! `tests/fuzz-corpus/<target>/` (crates/fatpad-editor/tests/fuzz_corpus.rs).

pub mod entries;

/// The `fatpad bake --template` reader, from the command's own source.
#[path = "../../crates/fatpad-cli/src/template.rs"]
pub mod template;
