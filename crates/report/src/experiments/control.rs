//! The discrete double-loop design of thesis Sec. 3.2.3 against the printed digits.

use ultrapose_control::{DiscreteDesignParams, design};
use ultrapose_lti::Poly;

use crate::check::{Check, Tolerance};
use crate::error::{ReportError, Result};
use crate::{Section, Table};

fn desc(p: &Poly, n: usize) -> Vec<f64> {
    let mut d = p.descending();
    d.resize(n.max(d.len()), 0.0);
    d
}

pub(crate) fn section() -> Result<Section> {
    let d = design(&DiscreteDesignParams::default()).map_err(|source| ReportError::Control {
        experiment: "discrete design of Sec. 3.2.3",
        source: Box::new(source),
    })?;
    // The thesis prints R2b and R2f with numerator and denominator multiplied by the inner
    // feed-forward gain t0 = 123.47 and R2b's numerator as 1000 (...); R2 is monic here.
    let k = d.inner_t0();
    let r1 = desc(&d.inner.r, 3);
    let s1 = desc(&d.inner.s, 3);
    let t1 = desc(&d.inner.t, 3);
    let r2: Vec<f64> = desc(&d.outer.r, 4).iter().map(|c| c * k).collect();
    let s2: Vec<f64> = desc(&d.outer.s, 4).iter().map(|c| c * k / 1000.0).collect();
    let t2: Vec<f64> = desc(&d.outer.t, 4).iter().map(|c| c * k).collect();
    // (id, what, printed, ours)
    let rows: Vec<(&str, &str, &str, f64)> = vec![
        ("r1b-num-z2", "R1b numerator, z^2", "296.89", s1[0]),
        ("r1b-num-z1", "R1b numerator, z^1", "-278.63", s1[1]),
        ("r1-den-z1", "R1b, R1f denominator, z^1", "-0.4077", r1[1]),
        ("r1-den-z0", "R1b, R1f denominator, z^0", "0.0557", r1[2]),
        ("r1f-num-z2", "R1f numerator, z^2 (t0)", "123.47", t1[0]),
        ("r1f-num-z1", "R1f numerator, z^1", "-105.21", t1[1]),
        ("r2b-num-z3", "R2b numerator / 1000, z^3", "0.8242", s2[0]),
        ("r2b-num-z2", "R2b numerator / 1000, z^2", "-1.2821", s2[1]),
        ("r2b-num-z1", "R2b numerator / 1000, z^1", "0.4986", s2[2]),
        ("r2-den-z3", "R2b, R2f denominator, z^3", "123.47", r2[0]),
        ("r2-den-z2", "R2b, R2f denominator, z^2", "-82.763", r2[1]),
        ("r2-den-z1", "R2b, R2f denominator, z^1", "-20.352", r2[2]),
        ("r2-den-z0", "R2b, R2f denominator, z^0", "-20.352", r2[3]),
        ("r2f-num-z3", "R2f numerator, z^3", "123.47", t2[0]),
        ("r2f-num-z2", "R2f numerator, z^2", "-82.763", t2[1]),
    ];
    let checks = rows
        .iter()
        .map(|&(id, what, printed, ours)| {
            let c = Check::new(
                &format!("design-{id}"),
                "Sec. 3.2.3",
                &format!("discrete RST design (Ts = 20 ms, 2 Hz): {what}"),
                printed,
                printed.parse().ok(),
                ours,
                "",
                Tolerance::printed_digits(printed),
                "to the printed digits: half a unit in the last digit",
            );
            if id.starts_with("r2") {
                c.with_note(
                    "R2 scaled as the thesis prints it: numerator and denominator times the \
                     inner feed-forward gain t0 (123.47), R2b's numerator over 1000.",
                )
            } else {
                c
            }
        })
        .collect();
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|c| format!("{c:.5}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let table = Table {
        id: "design".into(),
        caption: "Discrete design of Sec. 3.2.3: our polynomials (descending powers of z; R2 \
                  in the thesis's scaling)"
            .into(),
        header: vec!["polynomial".into(), "coefficients".into()],
        rows: vec![
            vec!["R1 (denominator of R1b, R1f)".into(), fmt(&r1)],
            vec!["S1 (numerator of R1b)".into(), fmt(&s1)],
            vec!["T1 (numerator of R1f)".into(), fmt(&t1)],
            vec!["t0 R2 (denominator of R2b, R2f)".into(), fmt(&r2)],
            vec!["t0 S2 / 1000 (numerator of R2b / 1000)".into(), fmt(&s2)],
            vec!["t0 T2 (numerator of R2f)".into(), fmt(&t2)],
        ],
    };
    Ok(Section {
        title: "Controller design (Sec. 3.2.3)".into(),
        checks,
        figures: Vec::new(),
        tables: vec![table],
        missing: Vec::new(),
    })
}
