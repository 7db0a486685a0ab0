//! Fuzz target: counts to TOF with arbitrary readings and priors. Never panics; with a
//! prior within half a carrier period of the reading's slip-free value the slip is removed.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ultrapose_ingest::CountConverter;

fuzz_target!(|input: (u32, i32, i16, f64)| {
    let (ticks, slip, offset, prior) = input;
    let conv = CountConverter::prototype(1e-4).unwrap();
    let ticks = i64::from(ticks % 1_000_000);
    let slip = i64::from(slip % 100);
    let reading = conv.reading_of(ticks, slip);
    let _ = conv.convert(reading, Some(prior));
    let _ = conv.convert(reading, None);
    let offset = i64::from(offset) % 125;
    let c = conv.convert(reading, Some(conv.tof_of_ticks(ticks + offset)));
    assert_eq!(c.ticks, ticks);
});
