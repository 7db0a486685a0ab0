//! Fuzz target: `NOISE.toml` on arbitrary bytes (see `ultrapose_fuzz::check_noise_model`):
//! never a panic, accepted files within the documented ranges and round-tripping through the
//! writer, every error located.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| ultrapose_fuzz::check_noise_model(data));
