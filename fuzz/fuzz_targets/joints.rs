//! Fuzz target: the joints CSV of `track --joints` on arbitrary bytes (see
//! `ultrapose_fuzz::check_joints`): never a panic, rows finite, every error located.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| ultrapose_fuzz::check_joints(data));
