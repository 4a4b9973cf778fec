#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| geoskel_tests::fuzz::urdf(data));
