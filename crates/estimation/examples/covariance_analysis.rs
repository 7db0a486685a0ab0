//! The covariance analysis of thesis Sec. 8.3.2 for TC1, TC2, TC4 over a range of `q_a`
//! scales, the optimal filter, and the fusion margins of Sec. 8.3.3 (Fig. 8.12).
//!
//! `cargo run --release -p ultrapose-estimation --example covariance_analysis`
use ultrapose_estimation::covariance::*;
fn main() -> Result<(), Box<dyn std::error::Error>> {
    for tr in ["tc1", "tc2", "tc4"] {
        for qs in [1.0, 0.1, 0.01, 10.0, 100.0] {
            let mut c = CovarianceAnalysisConfig::for_trajectory(tr)?;
            c.qa_scale = qs;
            let s = suboptimal(&c)?;
            println!(
                "{tr} qa_scale {qs:>6}: std {:.4} mm (filter believes {:.4}) qa {:.3e}",
                s.std_m * 1e3,
                s.filter_reported_std_m * 1e3,
                s.qa_m2_per_s3
            );
        }
        let c = CovarianceAnalysisConfig::for_trajectory(tr)?;
        let o = optimal(&c)?;
        println!("{tr} optimal {:.4} mm", o.std_m * 1e3);
        for k in [FixKind::Position, FixKind::PositionAndVelocity] {
            let f = fusion_curve(&c, k, FUSION_MARGIN_STD_M, 200.0)?;
            println!("{tr} {k:?}: margin {:?}", f.margin_s);
        }
    }
    let mut c = CovarianceAnalysisConfig::for_trajectory("tc1")?;
    c.noise_std_m = 0.2e-3;
    println!("tc1 noise 0.2: {:.4}", suboptimal(&c)?.std_m * 1e3);
    Ok(())
}
