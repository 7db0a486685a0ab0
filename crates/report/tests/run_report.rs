//! The pages of simulation runs: a per-run page and the landing page of the main command, on
//! the headline runs (TC1-KP1-NC1 regular and compensated, 62 s each).
//! Run: `cargo test -p ultrapose-report --release --test run_report`.

use ultrapose_report::run::{HeadlineRun, HeadlineText, headline_report, run_report};
use ultrapose_sim::open_loop::thesis_table_8_4;
use ultrapose_sim::{RunOutput, Scenario, Simulation, preset};

fn run(name: &str) -> (Scenario, RunOutput) {
    let scenario = preset(name).unwrap();
    let seed = scenario.seed;
    let sim = Simulation::new(scenario).unwrap();
    let out = sim.run_seeded(seed).unwrap();
    (sim.scenario().clone(), out)
}

/// `(x, y, width, height)` of every legend box and the points of every data curve.
#[allow(clippy::type_complexity)]
fn legends_and_curves(svg: &str) -> (Vec<[f64; 4]>, Vec<Vec<(f64, f64)>>) {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        Some(tag[start..].split('"').next()?.to_string())
    };
    let mut boxes = Vec::new();
    let mut curves = Vec::new();
    for tag in svg.split('<').skip(1) {
        if tag.starts_with("rect") && tag.contains("class=\"legend\"") {
            let v = |n| attr(tag, n).unwrap().parse::<f64>().unwrap();
            boxes.push([v("x"), v("y"), v("width"), v("height")]);
        } else if tag.starts_with("polyline") && attr(tag, "stroke-width").as_deref() == Some("2") {
            curves.push(
                attr(tag, "points")
                    .unwrap()
                    .split_whitespace()
                    .map(|p| {
                        let (a, b) = p.split_once(',').unwrap();
                        (a.parse().unwrap(), b.parse().unwrap())
                    })
                    .collect(),
            );
        }
    }
    (boxes, curves)
}

#[test]
fn run_pages_show_the_error_the_path_and_no_legend_over_data() {
    let (regular_sc, regular) = run("tc1-kp1-nc1");
    let (comp_sc, comp) = run("tc1-kp1-nc1-compensated");
    let page = run_report(
        &regular_sc,
        &regular.summary,
        &regular.series,
        "the controller rate, 50 Hz",
    )
    .unwrap();
    let names: Vec<&str> = page.figures.iter().map(|f| f.file_name.as_str()).collect();
    assert_eq!(names, ["error.svg", "path.svg", "joints.svg"]);
    // The path: desired and true curves that differ visibly (the error magnified), in the
    // plane of the circle.
    let path = &page.figures[1];
    assert!(path.svg.contains("x (mm)") && path.svg.contains("y (mm)"));
    let k: f64 = path
        .title
        .split("magnified ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    // About 0.25 mm of error on a 400 mm circle: drawn at most 5 % of it, at least 1 %.
    let max_err_mm = regular
        .summary
        .tracking_error_mm
        .max
        .iter()
        .fold(0.0, |a: f64, b| a.max(*b));
    assert!(
        k * max_err_mm <= 0.05 * 400.0 * 1.5 && k * max_err_mm >= 0.01 * 400.0,
        "magnification {k} for {max_err_mm} mm"
    );
    // The summary table labels its axes and units.
    for h in ["<th>x (mm)</th>", "<th>y (mm)</th>", "<th>z (mm)</th>"] {
        assert!(page.html.contains(h), "{h}");
    }
    assert!(page.html.contains("the controller rate, 50 Hz"));

    let runs = [
        HeadlineRun {
            dir: "tc1-kp1-nc1",
            label: "regular",
            scenario: &regular_sc,
            summary: &regular.summary,
            series: &regular.series,
        },
        HeadlineRun {
            dir: "tc1-kp1-nc1-compensated",
            label: "compensated",
            scenario: &comp_sc,
            summary: &comp.summary,
            series: &comp.series,
        },
    ];
    let thesis = thesis_table_8_4("ekf-tc1-kp1-nc1").unwrap();
    let landing = headline_report(
        &HeadlineText {
            title: "t",
            what_ran: "what ran",
            glossary: &[("TC1", "the circle")],
        },
        &runs,
        Some(&thesis),
    )
    .unwrap();
    // The landing page: both runs linked, ours beside the thesis's Table 8.4 values (thesis
    // Sec. 8.3.1, Table 8.4, TC1-KP1-NC1: regular STD 0.10 0.12 0.13 mm, compensated 0.034
    // 0.038 0.052 mm, printed as the thesis prints them), the axes labelled, one error plot.
    for needle in [
        "href=\"tc1-kp1-nc1/index.html\"",
        "href=\"tc1-kp1-nc1-compensated/index.html\"",
        "thesis Table 8.4, regular</td><td></td><td></td><td></td><td></td><td></td><td></td>\
         <td>0.31</td><td>0.30</td><td>0.38</td><td>0.10</td><td>0.12</td><td>0.13</td>",
        "<td>0.034</td><td>0.038</td><td>0.052</td>",
        "<th>x</th><th>y</th><th>z</th>",
        "<dt>TC1</dt><dd>the circle</dd>",
        "<img src=\"error.svg\"",
    ] {
        assert!(landing.html.contains(needle), "{needle} missing");
    }
    // No legend box covers a point or a segment of a curve, in any figure (the per-run error
    // plot's largest x error sits near the end of the run, where the legend used to be).
    for f in page.figures.iter().chain(&landing.figures) {
        let (boxes, curves) = legends_and_curves(&f.svg);
        assert!(!curves.is_empty(), "{}", f.file_name);
        for [x, y, w, h] in boxes {
            for c in &curves {
                let crosses = c.windows(2).any(|s| {
                    (0..=16).any(|k| {
                        let t = k as f64 / 16.0;
                        let (px, py) = (
                            s[0].0 + t * (s[1].0 - s[0].0),
                            s[0].1 + t * (s[1].1 - s[0].1),
                        );
                        px > x && px < x + w && py > y && py < y + h
                    })
                });
                assert!(
                    !crosses,
                    "{}: legend at ({x}, {y}) covers data",
                    f.file_name
                );
            }
        }
    }
}
