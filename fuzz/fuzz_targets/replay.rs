//! Bytes read as a script of mostly valid events, replayed batch by batch.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| sophie_fuzz::replay(data));
