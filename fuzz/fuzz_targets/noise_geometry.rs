//! Fuzz target: the geometry file of `noise fit` on arbitrary bytes (see
//! `ultrapose_fuzz::check_noise_geometry`): never a panic, accepted files within the
//! documented ranges, every error located.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| ultrapose_fuzz::check_noise_geometry(data));
