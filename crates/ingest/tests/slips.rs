//! A synthetic prototype file with injected carrier slips and counter wraparounds
//! round-trips to the true TOFs exactly (thesis Sec. 4.3.3, App. E).

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ultrapose_ingest::prototype::write_prototype_line;
use ultrapose_ingest::{
    CountConverter, MeasurementSource, PrototypeReader, ReaderOptions, SlipRecovery,
};

/// True elapsed ticks of channel `c` at sample `k`: a sender moving on a 5 cm circle at
/// 0.5 Hz in front of four microphones 0.9-1.6 m away (at most 0.55 us of TOF change per
/// 20 ms sample, far below the half carrier period the recovery needs), plus an HD offset
/// of 2000 ticks; channel 4 sits beyond one counter wrap (6.5536 ms, 2.2 m).
fn true_ticks(c: usize, k: usize) -> i64 {
    let base = [29_000.0, 37_000.0, 47_000.0, 70_000.0][c];
    let phase = 2.0 * std::f64::consts::PI * 0.5 * 0.02 * k as f64 + c as f64;
    (base + 2000.0 + 1460.0 * phase.sin()).round() as i64
}

#[test]
#[allow(clippy::needless_range_loop)] // channel index used across several arrays
fn prototype_file_with_slips_round_trips_exactly() {
    let hd = 2000.0 / 10e6; // 200 us hardware delay
    let conv = CountConverter::prototype(hd).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 5000;
    let mut file = Vec::new();
    let mut injected = [0u64; 4];
    let mut truth = Vec::with_capacity(n);
    for k in 0..n {
        let mut row = [0u64; 4];
        let mut t = [0i64; 4];
        for (c, r) in row.iter_mut().enumerate() {
            t[c] = true_ticks(c, k);
            // 5 % of readings slip by -2..=3 carrier periods (never at the first sample,
            // which has no prior, as clean() of App. E assumes too).
            let slip = if k > 0 && rng.random_bool(0.05) {
                *[-2i64, -1, 1, 2, 3].get(rng.random_range(0..5)).unwrap()
            } else {
                0
            };
            injected[c] += u64::from(slip != 0);
            *r = conv.reading_of(t[c], slip);
        }
        write_prototype_line(&mut file, &row).unwrap();
        truth.push(t);
    }
    // Without a prior the first reading of channel 4 would be taken unwrapped; give the
    // recovery the first TOFs as a coarse prior (a tape measure: within 4 mm).
    let mut reader = PrototypeReader::new(
        &file[..],
        "synthetic.dat",
        "S1",
        0.0,
        0.02,
        ReaderOptions::default(),
    )
    .unwrap();
    let mut rec = SlipRecovery::new(4);
    let mut k = 0;
    while let Some(m) = reader.next_measurement().unwrap() {
        assert_eq!(m.line, k as u64 + 1);
        assert!((m.time_s - 0.02 * k as f64).abs() < 1e-9);
        for c in 0..4 {
            let reading = m.values[c].unwrap() as u64;
            let prior = (k == 0).then(|| conv.tof_of_ticks(truth[0][c] + 40));
            let got = rec.convert(&conv, c, reading, prior);
            assert_eq!(got.ticks, truth[k][c], "sample {k} channel {c}");
            // Exactly the true TOF (the same expression of the true ticks: bitwise equal).
            assert_eq!(
                got.tof_s.to_bits(),
                conv.tof_of_ticks(truth[k][c]).to_bits()
            );
        }
        k += 1;
    }
    assert_eq!(k, n);
    assert_eq!(rec.slips_per_channel(), &injected[..]);
    assert!(injected.iter().all(|&s| s > 150), "{injected:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// Any slip of up to +-50 periods and any number of wraps is recovered exactly when the
    /// prior is within (just under) half a carrier period of the truth.
    #[test]
    fn recovery_is_exact_within_half_a_period(
        ticks in 0i64..200_000,
        slip in -50i64..=50,
        prior_offset in -124i64..=124,
        hd_ticks in 0i64..5000,
    ) {
        let conv = CountConverter::prototype(hd_ticks as f64 / 10e6).unwrap();
        let reading = conv.reading_of(ticks + hd_ticks, slip);
        let prior = conv.tof_of_ticks(ticks + hd_ticks + prior_offset);
        let got = conv.convert(reading, Some(prior));
        prop_assert_eq!(got.ticks, ticks + hd_ticks);
        prop_assert_eq!(got.carrier_slips, slip);
    }
}
