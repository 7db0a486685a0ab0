//! The project's readings of the thesis (`docs/reproduction.md`, compiled in): each bullet of
//! that page is one [`Reading`] (a misprint, an ambiguous sentence, an interval the project
//! sets), with the check ids it names. The page shows every reading once, in its own section,
//! and each check row links to the readings that name it.
//!
//! The ids a reading names are its back-quoted words made of lowercase letters, digits, `-`,
//! `*` and `.`: a full id (`refraction-tof`, or `doppler` when a check has that id), a glob (`design-r2*`, `table-8-4-*-in-spread`, where
//! `*` matches anything), or a fragment starting with `-` that completes an id named before it
//! in the same bullet (`` `reverberation-26db`, `-6db` `` names `reverberation-6db`).

use std::fmt::Write as _;

use crate::escape::esc;

/// `docs/reproduction.md`, as the report was compiled.
pub(crate) const DOC: &str = include_str!("../../../docs/reproduction.md");

/// One reading: a bullet of `docs/reproduction.md`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Reading {
    /// The heading (`##`) the bullet is under, e.g. `"Turbulence (Ch. 6, Sec. 8.1.3)"`.
    pub heading: String,
    /// A short name: its bold lead (`**Units of the time model.**`), else the words before
    /// its first colon when short, else the heading.
    pub title: String,
    /// The bullet's markdown, its lines joined by spaces.
    pub text: String,
    /// The id patterns it names, in order (fragments kept as written).
    pub patterns: Vec<String>,
}

/// Whether a back-quoted word may name check ids (the rule of the module docs; a word
/// without `-`, as `doppler`, names a check only when one has that id).
fn is_id_pattern(quoted: &str) -> bool {
    !quoted.is_empty()
        && !quoted.starts_with("--")
        && quoted
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || matches!(c, '-' | '*' | '.'))
}

/// Whether `id` matches `pattern`, where `*` matches any (possibly empty) run of characters.
pub(crate) fn glob_matches(pattern: &str, id: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return id == pattern;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !id.starts_with(first) || !id.ends_with(last) || id.len() < first.len() + last.len() {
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
}

/// The bullets of `doc`, with the heading each is under.
pub(crate) fn parse(doc: &str) -> Vec<Reading> {
    let mut out = Vec::new();
    let mut heading = String::new();
    let mut current: Option<String> = None;
    let finish = |current: &mut Option<String>, heading: &str, out: &mut Vec<Reading>| {
        if let Some(text) = current.take() {
            out.push(reading(heading, text));
        }
    };
    for line in doc.lines() {
        if let Some(h) = line.strip_prefix("## ") {
            finish(&mut current, &heading, &mut out);
            heading = h.trim().to_string();
        } else if let Some(b) = line.strip_prefix("- ") {
            finish(&mut current, &heading, &mut out);
            current = Some(b.trim().to_string());
        } else if line.starts_with("  ") && !line.trim().is_empty() {
            if let Some(text) = current.as_mut() {
                text.push(' ');
                text.push_str(line.trim());
            }
        } else {
            finish(&mut current, &heading, &mut out);
        }
    }
    finish(&mut current, &heading, &mut out);
    out
}

fn reading(heading: &str, text: String) -> Reading {
    let patterns = text
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|q| is_id_pattern(q))
        .map(str::to_string)
        .collect();
    let bold = text
        .strip_prefix("**")
        .and_then(|t| t.split_once("**"))
        .map(|(b, _)| b.trim_end_matches('.').to_string());
    let before_colon = text
        .split_once(':')
        .map(|(t, _)| t.replace('`', ""))
        .filter(|t| t.chars().count() <= 60);
    let title = bold.or(before_colon).unwrap_or_else(|| heading.to_string());
    Reading {
        heading: heading.to_string(),
        title,
        text,
        patterns,
    }
}

impl Reading {
    /// Each pattern with what it resolves to: a full id or glob itself; a fragment `-x` as
    /// `prefix-x` for each id or glob named before it in the bullet, `prefix` its longest cut
    /// (at a `-`) for which some id of `ids` matches (none when no cut does).
    fn resolve(&self, ids: &[&str]) -> Vec<(String, Vec<String>)> {
        let mut out: Vec<(String, Vec<String>)> = Vec::new();
        for p in &self.patterns {
            if !p.starts_with('-') {
                out.push((p.clone(), vec![p.clone()]));
                continue;
            }
            let mut found: Vec<String> = Vec::new();
            for base in out.iter().flat_map(|(_, r)| r) {
                let cut = std::iter::once(base.len())
                    .chain(base.match_indices('-').map(|(i, _)| i).rev())
                    .map(|end| format!("{}{p}", &base[..end]))
                    .find(|c| ids.iter().any(|id| glob_matches(c, id)));
                if let Some(c) = cut
                    && !found.contains(&c)
                {
                    found.push(c);
                }
            }
            out.push((p.clone(), found));
        }
        out
    }

    /// The ids of `ids` this reading names, in the order of `ids`.
    pub(crate) fn names<'a>(&self, ids: &[&'a str]) -> Vec<&'a str> {
        let resolved = self.resolve(ids);
        ids.iter()
            .copied()
            .filter(|id| {
                resolved
                    .iter()
                    .flat_map(|(_, r)| r)
                    .any(|p| glob_matches(p, id))
            })
            .collect()
    }

    /// The patterns with a `-`, as written, that name none of `ids` (a renamed check, a
    /// typo); a plain word that is no id is just a word.
    pub(crate) fn dangling(&self, ids: &[&str]) -> Vec<String> {
        self.resolve(ids)
            .into_iter()
            .filter(|(p, _)| p.contains('-'))
            .filter(|(_, r)| !r.iter().any(|p| ids.iter().any(|id| glob_matches(p, id))))
            .map(|(p, _)| p)
            .collect()
    }
}

/// The bullet's markdown as HTML: `code` (a check id links to its row), **bold**, *emphasis*;
/// everything else escaped.
pub(crate) fn markdown_html(text: &str, ids: &[&str]) -> String {
    let mut out = String::with_capacity(text.len() + 64);
    for (k, part) in text.split('`').enumerate() {
        if k % 2 == 1 {
            if ids.contains(&part) {
                let _ = write!(
                    out,
                    "<a href=\"#check-{p}\"><code>{p}</code></a>",
                    p = esc(part)
                );
            } else {
                let _ = write!(out, "<code>{}</code>", esc(part));
            }
            continue;
        }
        let mut s = esc(part);
        for (mark, tag) in [("**", "b"), ("*", "em")] {
            if s.matches(mark).count() % 2 == 0 {
                let mut rebuilt = String::with_capacity(s.len() + 16);
                for (j, piece) in s.split(mark).enumerate() {
                    if j > 0 {
                        let _ = write!(rebuilt, "<{}{tag}>", if j % 2 == 1 { "" } else { "/" });
                    }
                    rebuilt.push_str(piece);
                }
                s = rebuilt;
            }
        }
        out.push_str(&s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC_SAMPLE: &str = "# Title\n\nIntro with `not-a-reading`.\n\n## Atmosphere (Ch. 5)\n\n\
        - **Reverberation bound (5.10).** We read it as a position error: 26 dB gives 67 um\n  \
        (`reverberation-26db`, `-6db`,\n  `-snr-1`). *Read* as a power ratio it fails.\n\
        - TS1: of the order of 10 mm (`ts1-arc`); the designs `design-r2*`; `doppler`, `true`.\n\n\
        ## Closed loop\n\n\
        - The maxima against our seeds (`complete-tc1-max-regular`, `-compensated` and their\n  \
        `-in-range` twins); see `--realization-covariance appendix-a`.\n";

    const IDS: [&str; 10] = [
        "reverberation-26db",
        "reverberation-6db",
        "reverberation-snr-1",
        "ts1-arc",
        "design-r2b-num-z3",
        "doppler",
        "complete-tc1-max-regular",
        "complete-tc1-max-regular-in-range",
        "complete-tc1-max-compensated",
        "complete-tc1-max-compensated-in-range",
    ];

    #[test]
    fn bullets_become_readings_under_their_heading() {
        let r = parse(DOC_SAMPLE);
        assert_eq!(r.len(), 3);
        assert_eq!(r[0].heading, "Atmosphere (Ch. 5)");
        assert_eq!(r[0].title, "Reverberation bound (5.10)");
        assert_eq!(r[1].title, "TS1");
        assert_eq!(r[2].heading, "Closed loop");
        assert_eq!(
            r[2].title, "Closed loop",
            "no bold lead, no short colon prefix"
        );
        assert!(
            r[0].text
                .contains("(`reverberation-26db`, `-6db`, `-snr-1`)")
        );
    }

    #[test]
    fn fragments_complete_an_id_named_before_them() {
        let r = parse(DOC_SAMPLE);
        assert_eq!(
            r[0].names(&IDS),
            [
                "reverberation-26db",
                "reverberation-6db",
                "reverberation-snr-1"
            ]
        );
        assert_eq!(
            r[1].names(&IDS),
            ["ts1-arc", "design-r2b-num-z3", "doppler"]
        );
        assert_eq!(
            r[2].names(&IDS),
            [
                "complete-tc1-max-regular",
                "complete-tc1-max-regular-in-range",
                "complete-tc1-max-compensated",
                "complete-tc1-max-compensated-in-range"
            ]
        );
        for x in &r {
            assert!(x.dangling(&IDS).is_empty(), "{:?}", x.dangling(&IDS));
        }
        // Without the checks it names, a reading's patterns dangle.
        assert_eq!(r[1].dangling(&IDS[..3]), ["ts1-arc", "design-r2*"]);
        assert_eq!(r[0].dangling(&["reverberation-26db"]), ["-6db", "-snr-1"]);
    }

    #[test]
    fn markdown_becomes_escaped_html_with_links_to_rows() {
        let r = parse(DOC_SAMPLE);
        let h = markdown_html(&r[0].text, &IDS);
        assert!(h.starts_with("<b>Reverberation bound (5.10).</b>"), "{h}");
        assert!(
            h.contains("<a href=\"#check-reverberation-26db\"><code>reverberation-26db</code></a>")
        );
        assert!(h.contains("<code>-6db</code>"));
        assert!(h.contains("<em>Read</em>"));
        assert_eq!(
            markdown_html("a < b, `x<y`", &[]),
            "a &lt; b, <code>x&lt;y</code>"
        );
        assert_eq!(markdown_html("2 * 3", &[]), "2 * 3", "a lone star stays");
    }

    #[test]
    fn the_compiled_doc_has_readings_with_ids() {
        let r = parse(DOC);
        assert!(r.len() >= 20, "{} readings", r.len());
        assert!(
            r.iter()
                .all(|x| !x.heading.is_empty() && !x.title.is_empty())
        );
        assert!(r.iter().filter(|x| !x.patterns.is_empty()).count() >= 20);
    }
}
