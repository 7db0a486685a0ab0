//! Builds the whole reproduction report: every check passes (or is a documented deviation /
//! reported value), every figure is a non-trivial SVG, the page refers to every figure.
//! Run: `cargo test -p ultrapose-report --release`.

use ultrapose_report::{Status, build};

#[test]
fn the_report_builds_and_every_check_passes() {
    let report = build().unwrap();
    for c in report.checks() {
        eprintln!(
            "{:<9} {:<42} ours {:>12.6} {:<7} thesis {}",
            c.status.label(),
            c.id,
            c.ours,
            c.unit,
            c.thesis
        );
        if let Some(n) = &c.note {
            eprintln!("          note: {n}");
        }
    }
    let failures: Vec<String> = report
        .failures()
        .iter()
        .map(|c| {
            format!(
                "{}: ours {} {} vs thesis {}",
                c.id, c.ours, c.unit, c.thesis
            )
        })
        .collect();
    assert!(failures.is_empty(), "failing checks: {failures:#?}");

    // Every check is complete: id unique, source, reason; deviations and reported values
    // say why.
    let mut ids: Vec<&str> = report.checks().map(|c| c.id.as_str()).collect();
    let n = ids.len();
    assert!(n >= 50, "only {n} checks");
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), n, "duplicate check ids");
    for c in report.checks() {
        assert!(
            !c.source.is_empty() && !c.tolerance_reason.is_empty(),
            "{}",
            c.id
        );
        if matches!(c.status, Status::Deviation | Status::Reported) {
            assert!(c.note.is_some(), "{} needs a note", c.id);
        }
    }
    // The checks each part of the thesis must have are there.
    for id in [
        "tc1-kp1-kinematic-error-norm-max",
        "tc3-singularity-distance",
        "design-r1b-num-z2",
        "design-r2f-num-z2",
        "ts1-arc",
        "ts1-no-overshoot",
        "tc1-kp1-max-y-error",
        "tc3-kp2-peak-time",
        "tc4-nominal-error-grows",
        "tc1-uncompensated-lag",
        "table-7-1-5-mics",
        "refraction-tof",
        "fig-5-8-bad-case",
        "quantization-time",
        "reverberation-26db",
        "doppler",
        "misalignment-7mm",
        "eq-6-14-covariance",
        "time-model-pole-0",
        "covariance-tc1",
        "fusion-margin-tc2-pv",
        "table-8-4-tc1-kp1-regular-std-y",
        "table-8-4-tc1-kp1-compensation-ratio",
        "complete-tc1-max-regular",
        "complete-tc1-max-compensated",
        "tc4-ekf-acceleration-phase-error",
    ] {
        assert!(report.checks().any(|c| c.id == id), "missing check {id}");
    }

    // Figures: valid SVG of non-trivial size with labelled axes, each referenced by the page.
    let figures: Vec<_> = report.figures().collect();
    for number in [
        "8.1", "8.2", "8.3", "8.4", "8.5", "6.7", "6.8", "6.9", "6.10", "6.12", "6.13", "8.12",
    ] {
        assert!(
            figures.iter().any(|f| f.number == number),
            "missing Fig. {number}"
        );
    }
    for f in &figures {
        assert!(f.svg.starts_with("<svg"), "{}", f.file_name);
        assert!(f.svg.trim_end().ends_with("</svg>"), "{}", f.file_name);
        assert!(
            f.svg.len() > 5_000,
            "{}: {} bytes",
            f.file_name,
            f.svg.len()
        );
        assert!(f.svg.contains("<polyline"), "{}: no curve", f.file_name);
        assert!(f.file_name.ends_with(".svg"));
        assert!(
            report.html.contains(&format!("src=\"{}\"", f.file_name)),
            "{} not in the page",
            f.file_name
        );
    }
    let html = &report.html;
    assert!(html.starts_with("<!DOCTYPE html>") && html.contains("</html>"));
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "external resource"
    );
    for c in report.checks() {
        assert!(html.contains(&format!("id=\"check-{}\"", c.id)));
    }
    // The readings are cited from the repository's docs/reproduction.md, never from a file
    // outside it or from the project's issue tracker.
    assert!(html.contains("docs/reproduction.md"));
    let cites_issue = |t: &str| {
        t.match_indices("issue ")
            .any(|(i, m)| t[i + m.len()..].starts_with(|c: char| c.is_ascii_digit()))
    };
    assert!(
        !html.contains("REPRODUCTION.md"),
        "cites a file outside the repository"
    );
    assert!(!cites_issue(html), "the page cites an issue number");
    for c in report.checks() {
        for text in [
            &c.source,
            &c.thesis,
            &c.tolerance_reason,
            c.note.as_ref().unwrap_or(&String::new()),
        ] {
            assert!(
                !cites_issue(text) && !text.contains("REPRODUCTION.md"),
                "{}: {text}",
                c.id
            );
        }
    }
    // docs/reproduction.md names every check id it says relies on a reading; the ids it
    // names exist (a renamed check would leave the doc pointing nowhere).
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/reproduction.md"
    ))
    .expect("docs/reproduction.md");
    for quoted in doc.split('`').skip(1).step_by(2) {
        let is_check_id = quoted.contains('-')
            && quoted.chars().all(|c| {
                c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '*' || c == '.'
            })
            && !quoted.starts_with("--");
        if !is_check_id {
            continue;
        }
        // A glob: `*` matches anything; a fragment starting with '-' is a suffix or
        // infix of ids ("`-norm-max`" after "`tc1-kp1-kinematic-error-norm-min`").
        let pattern = if quoted.starts_with('-') {
            format!("*{quoted}*")
        } else {
            quoted.to_string()
        };
        let matches = |id: &str| {
            let parts: Vec<&str> = pattern.split('*').collect();
            if parts.len() == 1 {
                return id == pattern;
            }
            let (first, last) = (parts[0], parts[parts.len() - 1]);
            if !id.starts_with(first) || !id.ends_with(last) || id.len() < first.len() + last.len()
            {
                return false;
            }
            let mut rest = &id[first.len()..id.len() - last.len()];
            for p in &parts[1..parts.len() - 1] {
                match rest.find(p) {
                    Some(at) => rest = &rest[at + p.len()..],
                    None => return false,
                }
            }
            true
        };
        assert!(
            report.checks().any(|c| matches(&c.id)),
            "docs/reproduction.md names `{quoted}`, which is no check id"
        );
    }
    // What a reader navigates by: the contents name every section and every in-page link
    // has its target; each reading of docs/reproduction.md names checks of this report, and
    // each check whose reason or note cites docs/reproduction.md links to a reading; the page
    // never mentions the project's issue tracker.
    for (i, s) in report.sections.iter().enumerate() {
        assert!(
            html.contains(&format!("<a href=\"#section-{i}\">")),
            "no contents entry for {}",
            s.title
        );
    }
    let dangling: Vec<&str> = html
        .split("href=\"#")
        .skip(1)
        .filter_map(|r| r.split('"').next())
        .filter(|t| !html.contains(&format!("id=\"{t}\"")))
        .collect();
    assert!(dangling.is_empty(), "links without a target: {dangling:?}");
    assert!(
        !html.contains("names no check of this report"),
        "a reading names a check that is gone"
    );
    for c in report.checks() {
        let cites = c.tolerance_reason.contains("docs/reproduction.md")
            || c.note
                .as_deref()
                .is_some_and(|n| n.contains("docs/reproduction.md"));
        let row = html
            .split(&format!("<tr id=\"check-{}\">", c.id))
            .nth(1)
            .and_then(|r| r.split("</tr>").next())
            .unwrap_or_default();
        assert!(
            !cites || row.contains("Reading: <a href=\"#reading-"),
            "{} cites docs/reproduction.md but links to no reading",
            c.id
        );
    }
    assert!(
        !html.to_lowercase().contains("issue"),
        "the page mentions an issue"
    );
    // Missing experiments are listed, not faked.
    for m in report.missing() {
        assert!(html.contains(&m.reason.replace('"', "&quot;")));
    }
}
