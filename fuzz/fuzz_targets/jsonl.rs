//! Fuzz target: the jsonl reader on arbitrary bytes (see `ultrapose_fuzz::check_reader`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use ultrapose_ingest::Format;

fuzz_target!(|data: &[u8]| ultrapose_fuzz::check_reader(Format::JsonLines, data));
