//! Per-sample latency of tracking real measurements: parsing one record (prototype line, CSV
//! record, JSON line), counts to TOF with slip recovery, one tracker step (reference filter
//! and EKF, Sec. 7.2), and the whole per-sample pipeline of `ultrapose track`.
//!
//! Run (short): `cargo bench -p ultrapose-ingest --bench tracking -- --quick`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point3;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::thesis_estimator_config;
use ultrapose_estimation::tracking::{Tracker, TrackerConfig, TrackerInput};
use ultrapose_ingest::csv::{write_csv_header, write_csv_record};
use ultrapose_ingest::prototype::write_prototype_line;
use ultrapose_ingest::{
    CountConverter, CsvReader, JsonLinesReader, MeasurementSource, PrototypeReader, ReaderOptions,
    SlipRecovery, ValueKind,
};
use ultrapose_turbulence::realize::NoiseSet;

const N: usize = 1000;

fn tofs(k: usize) -> [f64; 3] {
    let t = 0.02 * k as f64;
    [
        2.9e-3 + 1e-5 * t.sin(),
        2.95e-3 + 1e-5 * t.cos(),
        3.0e-3 - 1e-5 * t.sin(),
    ]
}

fn parsing(c: &mut Criterion) {
    let mut proto = Vec::new();
    let conv = CountConverter::prototype(0.0).unwrap();
    for k in 0..N {
        let t = tofs(k);
        let r = [0, 1, 2, 2].map(|i| conv.reading_of((t[i] * 1e7) as i64, 0));
        write_prototype_line(&mut proto, &r).unwrap();
    }
    let mut csv = Vec::new();
    write_csv_header(&mut csv, ValueKind::TofS, &["M1", "M2", "M3"], false).unwrap();
    let mut jsonl = Vec::new();
    ultrapose_ingest::jsonl::write_jsonl_header(&mut jsonl, ValueKind::TofS, &["M1", "M2", "M3"])
        .unwrap();
    for k in 0..N {
        let t = tofs(k).map(Some);
        write_csv_record(&mut csv, 0.02 * k as f64, "S", &t, None).unwrap();
        jsonl.extend_from_slice(
            format!(
                "{{\"time_s\":{:?},\"sender\":\"S\",\"values\":[{:?},{:?},{:?}]}}\n",
                0.02 * k as f64,
                t[0].unwrap(),
                t[1].unwrap(),
                t[2].unwrap()
            )
            .as_bytes(),
        );
    }
    let mut g = c.benchmark_group("parse_1000_records");
    g.bench_function("prototype", |b| {
        b.iter(|| {
            let mut r =
                PrototypeReader::new(&proto[..], "b", "S", 0.0, 0.02, ReaderOptions::default())
                    .unwrap();
            let mut n = 0;
            while let Some(m) = r.next_measurement().unwrap() {
                n += m.values.len();
            }
            black_box(n)
        })
    });
    g.bench_function("csv", |b| {
        b.iter(|| {
            let mut r = CsvReader::new(&csv[..], "b", ReaderOptions::default()).unwrap();
            let mut n = 0;
            while let Some(m) = r.next_measurement().unwrap() {
                n += m.values.len();
            }
            black_box(n)
        })
    });
    g.bench_function("jsonl", |b| {
        b.iter(|| {
            let mut r = JsonLinesReader::new(&jsonl[..], "b", ReaderOptions::default()).unwrap();
            let mut n = 0;
            while let Some(m) = r.next_measurement().unwrap() {
                n += m.values.len();
            }
            black_box(n)
        })
    });
    g.finish();
    let mut rec = SlipRecovery::new(4);
    c.bench_function("counts_to_tof (one reading, slip recovery)", |b| {
        b.iter(|| rec.convert(&conv, 1, black_box(29_410), black_box(Some(2.916e-3))))
    });
}

fn tracker_step(c: &mut Criterion) {
    let centre = Point3::new(0.5, 0.149, 0.0);
    let cfg = thesis_estimator_config(centre, &NoiseSet::NC1, 1e-2, false).unwrap();
    let atm = cfg.references[0].prior;
    let mics = cfg.ekf.microphones.clone();
    let mut tc = TrackerConfig::new(cfg);
    tc.initial_guess_m = Some(centre);
    let mut tracker = Tracker::new(tc).unwrap();
    let reference: Vec<Option<f64>> = mics
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &centre, m)))
        .collect();
    let mut k = 0u64;
    let mut tof = vec![None; 3];
    let mut prior = vec![None; 3];
    // One step per iteration: a sender on a slow circle; a reference reading every sample
    // (consumed on reference ticks, 2 Hz).
    c.bench_function(
        "tracker_step (3 mics, 1 reference, EKF + reference filter)",
        |b| {
            b.iter(|| {
                let t = 0.02 * k as f64;
                let y = Point3::new(
                    0.5 + 0.1 * (0.5 * t).cos(),
                    0.149 + 0.1 * (0.5 * t).sin(),
                    0.0,
                );
                for (o, m) in tof.iter_mut().zip(&mics) {
                    *o = Some(inverse_velocity_tof(&atm, &y, m));
                }
                tracker.predicted_tof_s(t, None, &mut prior);
                let out = tracker
                    .step(&TrackerInput {
                        time_s: t,
                        tof_s: &tof,
                        reference_tof_s: Some(&reference),
                        nominal_m: None,
                    })
                    .unwrap();
                k += 1;
                black_box(out)
            })
        },
    );
}

criterion_group!(benches, parsing, tracker_step);
criterion_main!(benches);
