//! Fuzz target: `CAL.csv` of `calibrate-mics` on arbitrary bytes (see
//! `ultrapose_fuzz::check_cal`): never a panic, accepted rows within the documented ranges,
//! every error located.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| ultrapose_fuzz::check_cal(data));
