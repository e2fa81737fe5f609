//! Arbitrary bytes as the body of `POST /api/sessions/{id}/events`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| sophie_fuzz::event_log(data));
