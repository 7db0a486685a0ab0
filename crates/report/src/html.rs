//! The HTML page: inline CSS, no scripts, no external resources; figures are `<img>` of the
//! SVG files written beside it.

use std::fmt::Write;

use crate::check::{Status, fmt_sig};
use crate::{Check, Section, Table};

const CSS: &str = "
body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;margin:0 auto;max-width:1400px;padding:1.5em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{margin-top:2em;border-bottom:2px solid #ddd;padding-bottom:.2em}
table{border-collapse:collapse;width:100%;font-size:.86em;margin:1em 0}
caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #ccc;padding:.3em .45em;text-align:left;vertical-align:top;overflow-wrap:break-word}
th{background:#f2f2f2}tr:nth-child(even) td{background:#fafafa}
td code{word-break:break-all}
td.num{font-family:ui-monospace,Menlo,Consolas,monospace;white-space:nowrap}
td.axes{font-family:ui-monospace,Menlo,Consolas,monospace}td.axes span{white-space:nowrap}
.pass{color:#126b12;font-weight:600}.fail{color:#fff;background:#c0392b!important;font-weight:700}
.deviation{color:#9a5b00;font-weight:600}.reported{color:#555;font-weight:600}
.summary span{display:inline-block;margin-right:1.2em;font-weight:600}
figure{margin:1.5em 0;border:1px solid #e3e3e3;padding:.6em;background:#fff;max-width:980px}
figure img{width:100%;height:auto;display:block}.shared-note{border-left:4px solid #ddd;padding-left:.8em}figcaption{font-size:.88em;color:#444;margin-top:.4em}
.note{color:#555;font-size:.95em}a{color:#1f5fa8}.missing li{margin:.3em 0}code{font-size:.95em}
";

pub(crate) fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

fn status_class(s: Status) -> &'static str {
    match s {
        Status::Pass => "pass",
        Status::Fail => "fail",
        Status::Deviation => "deviation",
        Status::Reported => "reported",
    }
}

fn with_unit(v: &str, unit: &str) -> String {
    if unit.is_empty() {
        v.to_string()
    } else {
        format!("{v} {unit}")
    }
}

fn check_rows(out: &mut String, checks: &[&Check], shared: &[String]) {
    out.push_str(
        "<table class=\"checks\"><colgroup><col style=\"width:6%\"><col style=\"width:13%\">\
         <col style=\"width:9%\"><col style=\"width:21%\"><col style=\"width:11%\">\
         <col style=\"width:9%\"><col style=\"width:13%\"><col style=\"width:18%\"></colgroup><thead><tr><th>status</th><th>id</th><th>thesis source</th>\
         <th>quantity</th><th>thesis</th><th>ours</th><th>tolerance</th><th>note</th></tr>\
         </thead><tbody>\n",
    );
    for c in checks {
        let cls = status_class(c.status);
        let _ = writeln!(
            out,
            "<tr id=\"check-{id}\"><td class=\"{cls}\">{status}</td><td><code>{id}</code></td>\
             <td>{source}</td><td>{quantity}</td><td>{thesis}</td><td class=\"num\">{ours}</td>\
             <td>{tol}<br><span class=\"note\">{reason}</span></td><td class=\"note\">{note}</td></tr>",
            id = esc(&c.id),
            status = c.status.label(),
            source = esc(&c.source),
            quantity = esc(&c.quantity),
            thesis = esc(&c.thesis),
            ours = esc(&with_unit(&fmt_sig(c.ours, 5), &c.unit)),
            tol = esc(&c.tolerance.describe(&c.unit)),
            reason = esc(&c.tolerance_reason),
            note = match c.note.as_deref() {
                Some(n) => match shared.iter().position(|s| s == n) {
                    Some(k) => format!("See <a href=\"#note-{n}\">note {n}</a>.", n = k + 1),
                    None => esc(n),
                },
                None => String::new(),
            },
        );
    }
    out.push_str("</tbody></table>\n");
}

fn table(out: &mut String, t: &Table) {
    let _ = write!(
        out,
        "<table id=\"{}\"><caption>{}</caption><thead><tr>",
        esc(&t.id),
        esc(&t.caption)
    );
    for h in &t.header {
        let _ = write!(out, "<th>{}</th>", esc(h));
    }
    out.push_str("</tr></thead><tbody>\n");
    // Tables whose caption says "x; y; z" hold one value per axis in a cell, separated by
    // "; ": one labelled line per axis keeps the columns narrow.
    let per_axis = t.caption.contains("x; y; z");
    for row in &t.rows {
        out.push_str("<tr>");
        for cell in row {
            let parts: Vec<&str> = cell.split("; ").collect();
            if per_axis && parts.len() == 3 {
                out.push_str("<td class=\"axes\">");
                for (axis, part) in ["x", "y", "z"].iter().zip(&parts) {
                    let _ = write!(out, "<span>{axis}: {}</span><br>", esc(part));
                }
                out.push_str("</td>");
            } else {
                let _ = write!(out, "<td class=\"num\">{}</td>", esc(cell));
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
}

/// Notes of [`SHARED_NOTE_CHARS`] characters or more that several checks carry: said once
/// (numbered, under the first section that has them), referred to by number in the rows.
const SHARED_NOTE_CHARS: usize = 100;

/// The long notes that more than one check carries, in order of first use.
fn shared_notes(sections: &[Section]) -> Vec<String> {
    let notes: Vec<&str> = sections
        .iter()
        .flat_map(|s| &s.checks)
        .filter_map(|c| c.note.as_deref())
        .filter(|n| n.chars().count() >= SHARED_NOTE_CHARS)
        .collect();
    let mut shared: Vec<String> = Vec::new();
    for n in &notes {
        if notes.iter().filter(|m| *m == n).count() > 1 && !shared.iter().any(|s| s == n) {
            shared.push((*n).to_string());
        }
    }
    shared
}

/// The page for `sections`.
pub(crate) fn render(sections: &[Section]) -> String {
    let all: Vec<&Check> = sections.iter().flat_map(|s| &s.checks).collect();
    let count = |s: Status| all.iter().filter(|c| c.status == s).count();
    let mut out = String::with_capacity(64 * 1024);
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>ultrapose: reproduction report</title><style>{CSS}</style></head><body>\n\
         <h1>ultrapose: reproduction report</h1>\
         <p>Thesis: <em>Taskspace control with a 3D ultrasound position sensor</em> (1990). Every \
         number below in the column <b>ours</b> is computed by the ultrapose crates when this \
         page is generated (<code>ultrapose reproduce</code>); the thesis's values are as \
         printed or as the project reads them: <code>docs/reproduction.md</code> in the \
         ultrapose repository gives each reading (misprints, ambiguous wording) with the checks \
         that rely on it.</p>\n"
    );
    let _ = writeln!(
        out,
        "<p class=\"summary\"><span class=\"pass\">{} pass</span><span class=\"{}\">{} fail</span>\
         <span class=\"deviation\">{} documented deviations</span><span class=\"reported\">{} \
         reported</span><span>{} figures</span></p>",
        count(Status::Pass),
        if count(Status::Fail) > 0 {
            "fail"
        } else {
            "pass"
        },
        count(Status::Fail),
        count(Status::Deviation),
        count(Status::Reported),
        sections.iter().map(|s| s.figures.len()).sum::<usize>(),
    );
    out.push_str(
        "<h2>How tolerances are read</h2><ul>\
         <li>A number printed without qualifier that a closed computation should reproduce: \
         half a unit in its last printed digit.</li>\
         <li>\"about\", \"ca.\" with an interval that <code>docs/reproduction.md</code> sets \
         for that number: that interval; otherwise ±20 %.</li>\
         <li>\"of the order of\": within a factor √10. Qualitative statements (\"larger\", \
         \"grows\", \"millimetres\"): one-sided bounds.</li>\
         <li><span class=\"deviation\">deviation</span>: we do not reproduce the number; the \
         note says what we know about why; <span class=\"reported\">reported</span>: shown side by side, \
         not asserted, because the thesis calls the number model-sensitive. Neither fails \
         <code>--check</code>; <span class=\"pass\">pass</span>/<b>FAIL</b> do.</li></ul>\n",
    );
    // Table of contents with per-section counts.
    out.push_str("<h2>Contents</h2><ul>");
    for (i, s) in sections.iter().enumerate() {
        let n = |st: Status| s.checks.iter().filter(|c| c.status == st).count();
        let _ = write!(
            out,
            "<li><a href=\"#section-{i}\">{}</a>: {} checks ({} pass{}{}{}), {} figures</li>",
            esc(&s.title),
            s.checks.len(),
            n(Status::Pass),
            if n(Status::Fail) > 0 {
                format!(", <b class=\"fail\">{} FAIL</b>", n(Status::Fail))
            } else {
                String::new()
            },
            if n(Status::Deviation) > 0 {
                format!(", {} deviation", n(Status::Deviation))
            } else {
                String::new()
            },
            if n(Status::Reported) > 0 {
                format!(", {} reported", n(Status::Reported))
            } else {
                String::new()
            },
            s.figures.len(),
        );
    }
    out.push_str("</ul>\n");
    // What does not pass, first: failures, deviations, reported values.
    let notable: Vec<&Check> = all
        .iter()
        .copied()
        .filter(|c| c.status != Status::Pass)
        .collect();
    if !notable.is_empty() {
        out.push_str(
            "<h2 id=\"not-passing\">Failures, deviations and reported values</h2>\
             <table><thead><tr><th>status</th><th>check</th><th>thesis</th><th>ours</th></tr>\
             </thead><tbody>\n",
        );
        for c in &notable {
            let _ = writeln!(
                out,
                "<tr><td class=\"{cls}\">{status}</td><td><a href=\"#check-{id}\"><code>{id}</code></a>: \
                 {quantity}</td><td>{thesis}</td><td class=\"num\">{ours}</td></tr>",
                cls = status_class(c.status),
                status = c.status.label(),
                id = esc(&c.id),
                quantity = esc(&c.quantity),
                thesis = esc(&c.thesis),
                ours = esc(&with_unit(&fmt_sig(c.ours, 5), &c.unit)),
            );
        }
        out.push_str("</tbody></table>\n");
    }
    let shared = shared_notes(sections);
    let mut said = vec![false; shared.len()];
    for (i, s) in sections.iter().enumerate() {
        let _ = writeln!(out, "<h2 id=\"section-{i}\">{}</h2>", esc(&s.title));
        let checks: Vec<&Check> = s.checks.iter().collect();
        if !checks.is_empty() {
            check_rows(&mut out, &checks, &shared);
        }
        for (k, note) in shared.iter().enumerate() {
            let users: Vec<&str> = sections
                .iter()
                .flat_map(|s| &s.checks)
                .filter(|c| c.note.as_deref() == Some(note.as_str()))
                .map(|c| c.id.as_str())
                .collect();
            if !said[k]
                && s.checks
                    .iter()
                    .any(|c| c.note.as_deref() == Some(note.as_str()))
            {
                said[k] = true;
                let _ = writeln!(
                    out,
                    "<p class=\"shared-note note\" id=\"note-{n}\"><b>Note {n}</b> ({count} \
                     checks: {ids}): {text}</p>",
                    n = k + 1,
                    count = users.len(),
                    ids = esc(&users.join(", ")),
                    text = esc(note),
                );
            }
        }
        for t in &s.tables {
            table(&mut out, t);
        }
        for f in &s.figures {
            let _ = writeln!(
                out,
                "<figure id=\"fig-{num}\"><img src=\"{file}\" alt=\"Fig. {num}: {title}\" \
                 loading=\"lazy\"><figcaption><b>Fig. {num}</b> ({file}): {title}. {caption}\
                 </figcaption></figure>",
                num = esc(&f.number),
                file = esc(&f.file_name),
                title = esc(&f.title),
                caption = esc(&f.caption),
            );
        }
        if !s.missing.is_empty() {
            out.push_str("<p><b>Not reproduced:</b></p><ul class=\"missing\">");
            for m in &s.missing {
                let _ = write!(
                    out,
                    "<li>{} ({}): {}</li>",
                    esc(&m.experiment),
                    esc(&m.source),
                    esc(&m.reason)
                );
            }
            out.push_str("</ul>\n");
        }
    }
    out.push_str("</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::{Table, Tolerance};

    fn section(title: &str, notes: &[Option<&str>]) -> Section {
        Section {
            title: title.into(),
            checks: notes
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let c = Check::new(
                        &format!("{title}-{i}"),
                        "Sec. 1",
                        "q",
                        "1",
                        Some(1.0),
                        3.0,
                        "mm",
                        Tolerance::about(),
                        "r",
                    );
                    match n {
                        Some(n) => c.deviation(n),
                        None => c,
                    }
                })
                .collect(),
            figures: vec![],
            tables: vec![Table {
                id: "t".into(),
                caption: "values (mm, x; y; z)".into(),
                header: vec!["case".into(), "ours".into()],
                rows: vec![vec!["a".into(), "0.1 ± 0.2; 0.3; 0.4".into()]],
            }],
            missing: vec![],
        }
    }

    #[test]
    fn a_long_note_of_several_checks_is_said_once_and_referred_to() {
        let long = "A long explanation of why these numbers deviate, long enough to be worth \
                    saying once: the thesis's single realization against our distribution of \
                    seeds, under the reading of its closed form.";
        assert!(long.len() >= SHARED_NOTE_CHARS);
        let page = render(&[
            section("a", &[Some(long), None, Some("short and once")]),
            section("b", &[Some(long), Some(long)]),
        ]);
        assert_eq!(page.matches(&esc(long)).count(), 1, "said once");
        assert_eq!(
            page.matches("See <a href=\"#note-1\">note 1</a>.").count(),
            3
        );
        assert!(page.contains("id=\"note-1\""));
        assert!(page.contains("(3 checks: a-0, b-0, b-1)"));
        assert!(page.contains("short and once"));
    }

    #[test]
    fn per_axis_cells_get_one_labelled_line_per_axis() {
        let page = render(&[section("a", &[None])]);
        assert!(
            page.contains(
                "<span>x: 0.1 ± 0.2</span><br><span>y: 0.3</span><br><span>z: 0.4</span>"
            ),
            "{page}"
        );
    }

    #[test]
    fn escapes_markup() {
        assert_eq!(esc("a < b & \"c\""), "a &lt; b &amp; &quot;c&quot;");
    }
}
