//! `REF.toml`: the reference senders of `ultrapose track --reference`
//! (`docs/formats-measurements.md`).

use nalgebra::Point3;
use ultrapose_input::FieldError;

use super::doc::{Accept, Doc, Table, join};
use super::position::POSITION;

// Up to 10x the thesis's 0.5 s: a longer period breaks the discretization of the turbulence
// model in the reference filter (from about 9 s at the thesis's time model).
const PERIOD: Accept = Accept::open_closed(0.0, 5.0, "s");
// Up to 1e6 x the default (which drifts by about 0.06 K of air per sqrt(s)): 60 K per sqrt(s),
// far beyond any room; from about 1e-6 the reference filter's steady-state gain is no longer
// computable.
const PSEUDO_NOISE: Accept = Accept::open_closed(0.0, 1e-7, "(s/m)^2/s");

/// The default reference filter period, s (2 Hz, Sec. 7.2.2).
pub const DEFAULT_REFERENCE_PERIOD_S: f64 = 0.5;

/// The default random-walk density of `n_r`, (s/m)^2/s.
///
/// A room rather than the thesis's climate-controlled lab: 1e-13 (s/m)^2/s follows a 0.2 K
/// step within seconds (`crates/sim/tests/faults.rs`), where the thesis's 1e-16 takes
/// minutes, and costs the compensated error nothing (TC1-KP1-NC1, 20 seeds: RMS 0.059 vs
/// 0.057 mm); uncompensated it even helps (0.116 vs 0.177 mm), as `n_r` then absorbs part
/// of the slow common turbulence the main filter also sees.
pub const DEFAULT_N_R_PSEUDO_NOISE: f64 = 1e-13;

/// The most `[[reference]]` entries accepted.
pub const MAX_REFERENCES: usize = 16;

/// A validated `REF.toml`.
#[derive(Debug, Clone)]
pub struct References {
    /// Sender names as in the input (trimmed, unique, non-empty), in file order.
    pub names: Vec<String>,
    /// Their fixed positions, m (each coordinate in [-50, 50]).
    pub positions: Vec<Point3<f64>>,
    /// Reference filter period, s, in (0, 5].
    pub period_s: f64,
    /// Random-walk density of `n_r`, (s/m)^2/s, in (0, 1e-7].
    pub n_r_pseudo_noise: f64,
}

/// Parses and validates `REF.toml` (`source_name` names it in errors).
///
/// Accepted: `period_s` in (0, 5] s (default 0.5), `n_r_pseudo_noise` in (0, 1e-7]
/// (s/m)^2/s (default 1e-13), 1 to 16 `[[reference]]` entries with a non-empty unique
/// `sender` and a `position_m` in metres, each coordinate in [-[`super::MAX_POSITION_M`],
/// [`super::MAX_POSITION_M`]] (a larger one is reported as looking like millimetres).
/// Unknown keys are rejected.
///
/// # Errors
/// [`crate::IngestError::Toml`], located at the offending value, naming the field and the
/// accepted range. Never panics.
///
/// ```
/// let text = "period_s = 0\n[[reference]]\nsender = \"R\"\nposition_m = [0.5, 0.149, 0.3]\n";
/// let e = ultrapose_ingest::setup::parse_references(text.as_bytes(), "ref.toml").unwrap_err();
/// assert_eq!(e.to_string(), "ref.toml:1:12: period_s: 0 is outside the accepted range (0, 5] s");
/// ```
pub fn parse_references(data: &[u8], source_name: &str) -> crate::Result<References> {
    Doc::with(data, source_name, |doc, root| references(doc, root))
}

fn references(doc: &Doc<'_>, root: &Table<'_, '_>) -> Result<References, FieldError> {
    doc.known_keys(root, &["period_s", "n_r_pseudo_noise", "reference"])?;
    let period_s = doc
        .opt_number(root, "period_s", PERIOD)?
        .unwrap_or(DEFAULT_REFERENCE_PERIOD_S);
    let n_r_pseudo_noise = doc
        .opt_number(root, "n_r_pseudo_noise", PSEUDO_NOISE)?
        .unwrap_or(DEFAULT_N_R_PSEUDO_NOISE);
    let entry = "a [[reference]] entry with sender and position_m";
    let (entries, list_span) = match root.map.get("reference") {
        Some(v) => (doc.tables(v, "reference", entry)?, v.span()),
        None => (Vec::new(), 0..0),
    };
    if entries.is_empty() || entries.len() > MAX_REFERENCES {
        // At the first entry beyond the limit, or where the (empty) list is.
        let span = entries
            .get(MAX_REFERENCES)
            .map_or(list_span, |(_, s)| s.clone());
        return Err(doc.err(
            span,
            "reference",
            format!(
                "{} [[reference]] entries; accepted: 1 to {MAX_REFERENCES}",
                entries.len()
            ),
        ));
    }
    let mut r = References {
        names: Vec::with_capacity(entries.len()),
        positions: Vec::with_capacity(entries.len()),
        period_s,
        n_r_pseudo_noise,
    };
    let mut name_lines = Vec::with_capacity(entries.len());
    for (i, (map, span)) in entries.iter().enumerate() {
        let path = format!("reference[{i}]");
        let t = Table {
            map,
            span: span.clone(),
            path: &path,
        };
        doc.known_keys(&t, &["sender", "position_m"])?;
        let what = "the sender's name in the input, non-empty and unique among the references";
        let value = doc.required(&t, "sender", what)?;
        let field = join(&path, "sender");
        let name = doc.string(value, &field, what)?.trim();
        if name.is_empty() {
            return Err(doc.err(value.span(), field, format!("empty name; accepted: {what}")));
        }
        if let Some(j) = r.names.iter().position(|n| n == name) {
            return Err(doc.err(
                value.span(),
                field,
                format!(
                    "duplicate sender {name:?} (also reference[{j}] at line {}); accepted: {what}",
                    name_lines[j]
                ),
            ));
        }
        let position = doc.vec3(
            doc.required(&t, "position_m", "[x, y, z], each in [-50, 50] m")?,
            &join(&path, "position_m"),
            POSITION,
        )?;
        name_lines.push(doc.line_of(&value.span()));
        r.names.push(name.to_string());
        r.positions.push(Point3::from(position));
    }
    Ok(r)
}
