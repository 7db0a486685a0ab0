//! The discrete controller of thesis Sec. 3.2.3 and its robustness margins.
//!
//! `cargo run -p ultrapose-control --release --example thesis_design [sample_rate_hz]`

use ultrapose_control::robustness::{U1Model, analyze, log_grid};
use ultrapose_control::{DiscreteDesignParams, design};

fn main() -> ultrapose_control::Result<()> {
    let mut params = DiscreteDesignParams::default();
    if let Some(fs) = std::env::args().nth(1).and_then(|s| s.parse().ok()) {
        params.sample_rate_hz = fs;
    }
    let d = design(&params)?;
    println!("R1b = {:.5}", d.r1b());
    println!("R1f = {:.5}", d.r1f());
    println!("R2b = {:.5}", d.r2b());
    println!("R2f = {:.5}", d.r2f());
    println!("(thesis scale of R2b/R2f: t0 = {:.5})", d.inner_t0());
    let rep = analyze(
        &d,
        &U1Model::default(),
        0.06,
        &log_grid(0.01, params.sample_rate_hz, 400),
    )?;
    let w = rep.worst_stability().expect("non-empty grid");
    println!(
        "robustly stable: {}, worst (3.13) margin {:.2} dB at {:.2} Hz",
        rep.robustly_stable(),
        w.stability_margin_db,
        w.freq_hz
    );
    Ok(())
}
