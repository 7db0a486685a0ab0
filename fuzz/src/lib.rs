//! What every reader target checks: the reader never panics on arbitrary bytes, under both
//! invalid-record policies, and every record it yields satisfies the documented ranges.

use ultrapose_ingest::{Format, InvalidPolicy, PrototypeTiming, ReaderOptions, ValueKind, open};

/// Reads `data` as `format` to the end, asserting the invariants of each yielded record.
pub fn check_reader(format: Format, data: &[u8]) {
    for policy in [InvalidPolicy::Reject, InvalidPolicy::Skip] {
        let options = ReaderOptions {
            policy,
            max_line_bytes: 256,
            ..ReaderOptions::default()
        };
        let timing = PrototypeTiming {
            sender: "S1".into(),
            start_time_s: 0.0,
            sample_period_s: 0.02,
        };
        let Ok(mut r) = open(format, data, "fuzz", options, &timing) else {
            continue;
        };
        let kind = r.kind();
        let mut last = f64::NEG_INFINITY;
        while let Ok(Some(m)) = r.next_measurement() {
            assert!(m.time_s.is_finite() && m.time_s >= last);
            last = m.time_s;
            for v in m.values.iter().flatten() {
                match kind {
                    ValueKind::TofS => assert!((0.0..0.1).contains(v)),
                    ValueKind::Counts => assert!(*v >= 0.0 && *v < 65536.0 && v.fract() == 0.0),
                }
            }
        }
    }
}
