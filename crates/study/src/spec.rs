//! The sweep file (`SWEEP.toml`): a base scenario, fixed changes to it, the axes to vary,
//! the seeds per point and the metrics to report; and its expansion into the grid of points.
//!
//! Every point's scenario is the base scenario's TOML with the axis values set at their
//! field paths, read by the scenario reader itself ([`Scenario::from_toml_str`]): a value
//! gets exactly the validation it would get in a scenario file, and an error is located at
//! the value in the sweep file.
//!
//! ```toml
//! name = "turbulence"
//! preset = "tc1-kp1-nc1"          # or scenario = "my-scenario.toml" (relative to this file)
//! seeds = 20                      # runs per point, seeds run_seed(base_seed, 0..seeds)
//! metrics = ["tracking_error_after_settle_mm.rms.y"]
//!
//! [set]                           # changes applied to every point
//! duration_s = 20.0
//!
//! [[axis]]                        # the first axis is the x axis of the plots
//! field = "sensor.turbulence_std_at_1m_s"
//! range = { start = 1e-7, stop = 4e-7, count = 4 }
//!
//! [[axis]]
//! field = "sensor.compensated"
//! values = [false, true]
//! labels = ["regular", "compensated"]
//! ```

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;
use ultrapose_input::{TomlText, did_you_mean};
use ultrapose_sim::open_loop::{OpenLoopConfig, open_loop_preset, open_loop_preset_names};
use ultrapose_sim::{PRESETS, Scenario, SimError};

use crate::error::{Result, StudyError};
use crate::hash::Fnv1a;
use crate::metrics::{CLOSED_LOOP_GROUPS, OPEN_LOOP_GROUPS, metric_names};
use crate::open_loop::read_open_loop;

/// The format of the sweep's content hash (part of it).
pub const SWEEP_FORMAT: &str = "ultrapose-sweep/1";
/// Most runs per point.
pub const MAX_SEEDS: u64 = 1_000_000;
/// Most points of a grid.
pub const MAX_POINTS: usize = 100_000;
/// Most values of one axis.
pub const MAX_AXIS_VALUES: usize = 10_000;
/// The metrics reported when the sweep file names none.
pub const DEFAULT_METRICS: [&str; 3] = [
    "tracking_error_after_settle_mm.rms.x",
    "tracking_error_after_settle_mm.rms.y",
    "tracking_error_after_settle_mm.rms.z",
];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: Option<String>,
    description: Option<String>,
    scenario: Option<Spanned<String>>,
    preset: Option<Spanned<String>>,
    seeds: Spanned<i64>,
    base_seed: Option<Spanned<i64>>,
    metrics: Option<Spanned<Vec<Spanned<String>>>>,
    set: Option<Spanned<toml::Table>>,
    axis: Spanned<Vec<RawAxis>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    name: Option<String>,
    field: Option<Spanned<String>>,
    fields: Option<Spanned<Vec<Spanned<String>>>>,
    values: Option<Spanned<Vec<Spanned<toml::Value>>>>,
    range: Option<Spanned<RawRange>>,
    labels: Option<Spanned<Vec<String>>>,
    plot_scale: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRange {
    start: Spanned<f64>,
    stop: Spanned<f64>,
    step: Option<Spanned<f64>>,
    count: Option<Spanned<i64>>,
}

/// One axis of the grid: one scenario field (or several zipped ones) and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Display name: the sweep file's `name`, else the field path(s).
    pub name: String,
    /// Scenario field paths set together (one, or the zipped fields of `fields = [...]`).
    pub fields: Vec<String>,
    /// The values: one tuple per position, one value per field.
    pub values: Vec<Vec<toml::Value>>,
    /// What the table and the plots show for each value.
    pub labels: Vec<String>,
    /// The number on the x axis of the plots for each value (the value times the axis's
    /// `plot_scale`, e.g. 1e6 for a time in s shown in us), when the axis has a single
    /// numeric field; `None` for a categorical axis (plotted at 1, 2, ...).
    pub numbers: Option<Vec<f64>>,
    /// Where each value is in the sweep file (bytes).
    spans: Vec<Range<usize>>,
}

/// The metrics reported by default when the base is an open-loop preset: the STD of the
/// regular and of the compensated estimation error per axis, as Table 8.4 gives them (mm).
pub const DEFAULT_OPEN_LOOP_METRICS: [&str; 6] = [
    "estimation_error_mm.std.x",
    "estimation_error_mm.std.y",
    "estimation_error_mm.std.z",
    "compensated_estimation_error_mm.std.x",
    "compensated_estimation_error_mm.std.y",
    "compensated_estimation_error_mm.std.z",
];

/// What a point runs.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    /// A closed-loop scenario (a scenario file or a closed-loop preset).
    ClosedLoop(Box<Scenario>),
    /// An open-loop experiment (an `ekf-...` preset, Sec. 8.3.1): each run realizes the noise
    /// once and runs the regular and the compensated filter on it.
    OpenLoop(Box<OpenLoopConfig>),
}

impl Model {
    /// The base seed the model's file or preset gives.
    fn seed(&self) -> u64 {
        match self {
            Self::ClosedLoop(s) => s.seed,
            Self::OpenLoop(c) => c.seed,
        }
    }
}

/// One point of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Index in the grid (the last axis varies fastest).
    pub index: usize,
    /// The position on each axis.
    pub coords: Vec<usize>,
    /// The point's scenario, as TOML (the base with the axis values set; for an open-loop
    /// preset only the fields set on it).
    pub scenario_toml: String,
    /// The validated scenario or open-loop experiment.
    pub model: Model,
}

impl Point {
    /// The closed-loop scenario (`None` for a point of an open-loop preset).
    pub fn scenario(&self) -> Option<&Scenario> {
        match &self.model {
            Model::ClosedLoop(s) => Some(s),
            Model::OpenLoop(_) => None,
        }
    }

    /// The open-loop experiment (`None` for a closed-loop point).
    pub fn open_loop(&self) -> Option<&OpenLoopConfig> {
        match &self.model {
            Model::OpenLoop(c) => Some(c),
            Model::ClosedLoop(_) => None,
        }
    }
}

/// A validated sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Name (the file's `name`, else its file name without the extension).
    pub name: String,
    /// Description.
    pub description: String,
    /// What the base scenario is: `preset NAME` or the file name.
    pub base: String,
    /// Runs per point.
    pub seeds: u64,
    /// Base seed: run `s` of every point uses the scenario seed `run_seed(base_seed, s)`
    /// (the same seeds at every point: differences between points are not seed luck).
    pub base_seed: u64,
    /// Reported metric names, e.g. `tracking_error_after_settle_mm.rms.y` (mm).
    pub metrics: Vec<String>,
    /// The metric groups the base records: [`CLOSED_LOOP_GROUPS`], or [`OPEN_LOOP_GROUPS`]
    /// for an open-loop preset.
    pub metric_groups: &'static [&'static str],
    /// The axes; the first is the plots' x axis.
    pub axes: Vec<Axis>,
    /// The points, in grid order.
    pub points: Vec<Point>,
    /// The content hash ([`Sweep::content_hash`]).
    hash: String,
}

/// Sets `value` at the dotted `path` of `table`, creating missing tables on the way.
///
/// # Errors
/// A part of the path that holds a value other than a table.
pub fn set_path(
    table: &mut toml::Table,
    path: &str,
    value: toml::Value,
) -> std::result::Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.trim().is_empty()) {
        return Err(format!(
            "{path:?} is not a field path (names joined by dots, e.g. sensor.compensated)"
        ));
    }
    let mut here = table;
    for (k, part) in parts.iter().enumerate() {
        if k + 1 == parts.len() {
            here.insert((*part).to_string(), value);
            return Ok(());
        }
        let next = here
            .entry((*part).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        here = match next {
            toml::Value::Table(t) => t,
            other => {
                return Err(format!(
                    "{} holds a {}, not a table of fields",
                    parts[..=k].join("."),
                    other.type_str()
                ));
            }
        };
    }
    Ok(())
}

/// Copies every value of `changes` into `table`, descending into tables both have.
fn apply(table: &mut toml::Table, changes: &toml::Table) {
    for (k, v) in changes {
        match (table.get_mut(k), v) {
            (Some(toml::Value::Table(dst)), toml::Value::Table(src)) => apply(dst, src),
            _ => {
                table.insert(k.clone(), v.clone());
            }
        }
    }
}

/// A value as the table shows it: numbers in their shortest exact form, the rest as TOML.
fn show(v: &toml::Value) -> String {
    match v {
        // 1.45e-7 rather than 0.000000145.
        toml::Value::Float(f) if *f != 0.0 && !(1e-3..1e6).contains(&f.abs()) => format!("{f:e}"),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

impl Sweep {
    /// Reads a sweep file named `source_name`; `load(name)` reads a file it or its base
    /// scenario names (relative to the sweep file's directory).
    ///
    /// # Errors
    /// [`StudyError::InvalidFile`] naming the file, line, column and field for every syntax
    /// error, unknown field, missing field, out-of-range value and for every axis value
    /// the scenario reader refuses (with the reader's message).
    pub fn from_toml_str(
        text: &str,
        source_name: &str,
        load: &dyn Fn(&str) -> std::result::Result<String, String>,
    ) -> Result<Self> {
        let src = TomlText::new(text, source_name);
        let raw: RawSweep = src.parse()?;
        let err = |span: Option<Range<usize>>, field: &str, message: String| -> StudyError {
            src.error(span, field, message).into()
        };
        let (base, base_text, base_span) = match (&raw.scenario, &raw.preset) {
            (Some(_), Some(p)) => {
                return Err(err(
                    Some(p.span()),
                    "preset",
                    "give scenario = FILE or preset = NAME, not both".into(),
                ));
            }
            (None, None) => {
                return Err(err(
                    None,
                    "scenario",
                    "missing: give scenario = FILE (a scenario file) or preset = NAME".into(),
                ));
            }
            (Some(file), None) => {
                let text = load(file.get_ref()).map_err(|e| {
                    err(
                        Some(file.span()),
                        "scenario",
                        format!("cannot read {:?}: {e}", file.get_ref()),
                    )
                })?;
                (file.get_ref().clone(), text, file.span())
            }
            (None, Some(name)) if name.get_ref().starts_with("ekf-") => {
                // An open-loop preset: the fields are set on an empty table.
                (
                    format!("preset {}", name.get_ref()),
                    String::new(),
                    name.span(),
                )
            }
            (None, Some(name)) => {
                let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name.get_ref()) else {
                    let names = PRESETS
                        .iter()
                        .map(|(n, _)| *n)
                        .chain(open_loop_preset_names());
                    let hint = did_you_mean(name.get_ref(), names);
                    return Err(err(
                        Some(name.span()),
                        "preset",
                        format!(
                            "unknown preset {:?} (see `ultrapose_sim::preset_list`){hint}",
                            name.get_ref()
                        ),
                    ));
                };
                (
                    format!("preset {}", name.get_ref()),
                    (*text).to_string(),
                    name.span(),
                )
            }
        };
        let base_is_preset = raw.preset.is_some();
        // The files the scenarios refer to (robot.file, trajectory.file), each read once: every
        // point sees the same bytes, and the bytes enter the content hash.
        let referenced: RefCell<BTreeMap<String, String>> = RefCell::new(BTreeMap::new());
        let load_referenced = |f: &str| -> std::result::Result<String, String> {
            if base_is_preset {
                return Err(format!("presets do not refer to files ({f})"));
            }
            if let Some(text) = referenced.borrow().get(f) {
                return Ok(text.clone());
            }
            let text = load(f)?;
            referenced.borrow_mut().insert(f.to_string(), text.clone());
            Ok(text)
        };
        let open_loop: Option<OpenLoopConfig> = match &raw.preset {
            Some(name) if name.get_ref().starts_with("ekf-") => {
                Some(open_loop_preset(name.get_ref()).map_err(|e| {
                    let names = open_loop_preset_names();
                    let hint = did_you_mean(name.get_ref(), names.iter().copied());
                    err(Some(name.span()), "preset", format!("{e}{hint}"))
                })?)
            }
            _ => None,
        };
        let read_base = |text: &str, name: &str| -> std::result::Result<Model, SimError> {
            match &open_loop {
                Some(base) => Ok(Model::OpenLoop(Box::new(read_open_loop(text, name, base)?))),
                None => Ok(Model::ClosedLoop(Box::new(Scenario::from_toml_str(
                    text,
                    name,
                    &load_referenced,
                )?))),
            }
        };
        let base_scenario = read_base(&base_text, &base).map_err(|e| {
            err(
                Some(base_span.clone()),
                if base_is_preset { "preset" } else { "scenario" },
                format!("the base scenario is invalid: {e}"),
            )
        })?;
        let mut table: toml::Table = toml::from_str(&base_text).map_err(|e| {
            err(
                Some(base_span.clone()),
                "scenario",
                format!("not a TOML table: {e}"),
            )
        })?;
        if let Some(set) = &raw.set {
            apply(&mut table, set.get_ref());
            let text = toml::to_string(&table).unwrap_or_default();
            read_base(&text, &base).map_err(|e| {
                err(
                    Some(set.span()),
                    "set",
                    format!(
                        "the changed base scenario is refused: {}",
                        scenario_message(&e)
                    ),
                )
            })?;
        }
        let seeds = *raw.seeds.get_ref();
        if !(1..=MAX_SEEDS as i64).contains(&seeds) {
            return Err(err(
                Some(raw.seeds.span()),
                "seeds",
                format!("{seeds} is outside the accepted range [1, {MAX_SEEDS}]"),
            ));
        }
        let base_seed = match &raw.base_seed {
            None => base_scenario.seed(),
            Some(v) => u64::try_from(*v.get_ref()).map_err(|_| {
                err(
                    Some(v.span()),
                    "base_seed",
                    format!(
                        "{} is outside the accepted range [0, {}]",
                        v.get_ref(),
                        i64::MAX
                    ),
                )
            })?,
        };
        let (groups, other_groups): (&'static [&'static str], &'static [&'static str]) =
            if open_loop.is_some() {
                (&OPEN_LOOP_GROUPS, &CLOSED_LOOP_GROUPS)
            } else {
                (&CLOSED_LOOP_GROUPS, &OPEN_LOOP_GROUPS)
            };
        let known = metric_names(groups);
        let others = metric_names(other_groups);
        let metrics = match &raw.metrics {
            None if open_loop.is_some() => DEFAULT_OPEN_LOOP_METRICS
                .iter()
                .map(|m| m.to_string())
                .collect(),
            None => DEFAULT_METRICS.iter().map(|m| m.to_string()).collect(),
            Some(list) => {
                if list.get_ref().is_empty() {
                    return Err(err(
                        Some(list.span()),
                        "metrics",
                        "empty: name at least one metric".into(),
                    ));
                }
                let mut out: Vec<String> = Vec::new();
                for (k, m) in list.get_ref().iter().enumerate() {
                    let field = format!("metrics[{k}]");
                    if others.contains(m.get_ref()) {
                        let (this, that) = if open_loop.is_some() {
                            (
                                "an open-loop preset (the EKF outside the loop, Sec. 8.3.1)",
                                "a closed-loop",
                            )
                        } else {
                            ("a closed-loop scenario", "an open-loop (ekf-...)")
                        };
                        return Err(err(
                            Some(m.span()),
                            &field,
                            format!(
                                "{:?} is a metric of {that} run; the base {base} is {this}, \
                                 whose metrics are GROUP.STAT.AXIS with GROUP one of {}, STAT \
                                 max, std or rms, AXIS x, y or z",
                                m.get_ref(),
                                groups.join(", ")
                            ),
                        ));
                    }
                    if !known.contains(m.get_ref()) {
                        let hint = did_you_mean(m.get_ref(), known.iter().map(String::as_str));
                        return Err(err(
                            Some(m.span()),
                            &field,
                            format!(
                                "unknown metric {:?}; accepted: GROUP.STAT.AXIS with GROUP one of \
                                 {}, STAT max, std or rms, AXIS x, y or z{hint}",
                                m.get_ref(),
                                groups.join(", ")
                            ),
                        ));
                    }
                    if out.contains(m.get_ref()) {
                        return Err(err(Some(m.span()), &field, "named twice".into()));
                    }
                    out.push(m.get_ref().clone());
                }
                out
            }
        };
        if raw.axis.get_ref().is_empty() {
            return Err(err(
                Some(raw.axis.span()),
                "axis",
                "no axis: give at least one [[axis]]".into(),
            ));
        }
        let mut axes = Vec::new();
        for (a, raw_axis) in raw.axis.get_ref().iter().enumerate() {
            let axis = parse_axis(&src, a, raw_axis)?;
            // The field names: set the first value (all zipped fields of it) and let the
            // scenario reader judge it.
            let mut t = table.clone();
            for (f, field) in axis.fields.iter().enumerate() {
                set_path(&mut t, field, axis.values[0][f].clone())
                    .map_err(|m| err(field_span(raw_axis, f), &axis_field(a, raw_axis, f), m))?;
            }
            let text = toml::to_string(&t).unwrap_or_default();
            if let Err(e) = read_base(&text, &base)
                && let Some(f) = axis.fields.iter().position(|field| refers_to(&e, field))
            {
                return Err(err(
                    field_span(raw_axis, f),
                    &axis_field(a, raw_axis, f),
                    format!("{}: {}", axis.fields[f], scenario_message(&e)),
                ));
            }
            for field in &axis.fields {
                if let Some((b, _)) = axes
                    .iter()
                    .enumerate()
                    .find(|(_, x): &(usize, &Axis)| x.fields.contains(field))
                {
                    return Err(err(
                        field_span(raw_axis, 0),
                        &format!("axis[{a}]"),
                        format!("{field} is already varied by axis[{b}]"),
                    ));
                }
            }
            axes.push(axis);
        }
        let count = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .filter(|n| *n <= MAX_POINTS)
            .ok_or_else(|| {
                err(
                    Some(raw.axis.span()),
                    "axis",
                    format!(
                        "the grid has {} points; accepted: at most {MAX_POINTS}",
                        axes.iter()
                            .map(|a| a.values.len().to_string())
                            .collect::<Vec<_>>()
                            .join(" x ")
                    ),
                )
            })?;
        let mut points = Vec::with_capacity(count);
        for index in 0..count {
            let mut coords = vec![0; axes.len()];
            let mut rest = index;
            for (k, axis) in axes.iter().enumerate().rev() {
                coords[k] = rest % axis.values.len();
                rest /= axis.values.len();
            }
            let mut t = table.clone();
            for (axis, &c) in axes.iter().zip(&coords) {
                for (field, value) in axis.fields.iter().zip(&axis.values[c]) {
                    // The paths were checked above.
                    let _ = set_path(&mut t, field, value.clone());
                }
            }
            let scenario_toml = toml::to_string(&t).unwrap_or_default();
            let scenario = read_base(&scenario_toml, &format!("{source_name} point {index}"))
                .map_err(|e| {
                    // The axis to blame: one the error names, else one whose value alone
                    // (on the base) is refused.
                    let alone = |a: usize| {
                        let mut t = table.clone();
                        for (field, value) in axes[a].fields.iter().zip(&axes[a].values[coords[a]])
                        {
                            let _ = set_path(&mut t, field, value.clone());
                        }
                        read_base(&toml::to_string(&t).unwrap_or_default(), &base).is_err()
                    };
                    locate_point_error(&src, &axes, &coords, &e, &base_span, index, &alone)
                })?;
            points.push(Point {
                index,
                coords,
                scenario_toml,
                model: scenario,
            });
        }
        let mut h = Fnv1a::new();
        h.str(SWEEP_FORMAT);
        h.u64(seeds as u64);
        h.u64(base_seed);
        h.u64(metrics.len() as u64);
        for m in &metrics {
            h.str(m);
        }
        h.u64(points.len() as u64);
        for p in &points {
            h.str(&p.scenario_toml);
        }
        // An open-loop preset's points hold only the fields set on it: its name identifies
        // the rest (closed-loop points hold their whole scenario, and their hash is as before).
        if open_loop.is_some() {
            h.str("open-loop preset");
            h.str(&base);
        }
        // Referenced files by name and content (absent from sweeps without any, whose hash
        // stays what it was before files entered it).
        let referenced = referenced.into_inner();
        if !referenced.is_empty() {
            h.str("referenced files");
            h.u64(referenced.len() as u64);
            for (name, text) in &referenced {
                h.str(name);
                h.str(text);
            }
        }
        Ok(Self {
            name: raw.name.unwrap_or_else(|| {
                std::path::Path::new(source_name).file_stem().map_or_else(
                    || source_name.to_string(),
                    |s| s.to_string_lossy().into_owned(),
                )
            }),
            description: raw.description.unwrap_or_default(),
            base,
            seeds: seeds as u64,
            base_seed,
            metrics,
            metric_groups: groups,
            axes,
            points,
            hash: h.finish(),
        })
    }

    /// The sweep's content hash, `fnv1a64:` and 16 hex digits: of the points' scenarios (as
    /// TOML), the seeds, the base seed and the metrics, so that two sweeps computing the same
    /// runs have the same hash (names, descriptions and labels are not part of it). Files the
    /// scenarios refer to (`robot.file`, a waypoint trajectory's `file`) enter by name and
    /// content: editing one makes the pieces computed before foreign.
    pub fn content_hash(&self) -> &str {
        &self.hash
    }

    /// The grid's size: the number of values of each axis.
    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.values.len()).collect()
    }

    /// Runs of the whole sweep (points x seeds).
    pub fn total_runs(&self) -> u64 {
        self.points.len() as u64 * self.seeds
    }

    /// The labels of point `p` on each axis, `name = label`.
    pub fn point_label(&self, p: &Point) -> String {
        self.axes
            .iter()
            .zip(&p.coords)
            .map(|(a, &c)| format!("{} = {}", a.name, a.labels[c]))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn axis_field(a: usize, raw: &RawAxis, f: usize) -> String {
    if raw.fields.is_some() {
        format!("axis[{a}].fields[{f}]")
    } else {
        format!("axis[{a}].field")
    }
}

fn field_span(raw: &RawAxis, f: usize) -> Option<Range<usize>> {
    match (&raw.field, &raw.fields) {
        (Some(field), _) => Some(field.span()),
        (None, Some(fields)) => fields
            .get_ref()
            .get(f)
            .map(|x| x.span())
            .or(Some(fields.span())),
        (None, None) => None,
    }
}

/// The scenario reader's message without its location in the generated text.
fn scenario_message(e: &SimError) -> String {
    match e {
        SimError::InvalidFile { field, message, .. } => format!("{field}: {message}"),
        other => other.to_string(),
    }
}

/// Whether the scenario reader's error `e` is about the field `path` (or a part of it).
fn refers_to(e: &SimError, path: &str) -> bool {
    let SimError::InvalidFile { field, .. } = e else {
        return false;
    };
    let segments: Vec<&str> = path.split('.').collect();
    field == path
        || path.ends_with(&format!(".{field}"))
        || field.starts_with(&format!("{path}."))
        || path.starts_with(&format!("{field}."))
        || segments.contains(&field.as_str())
}

/// An error of a point's scenario, located at the axis value it comes from (else at the base).
fn locate_point_error(
    src: &TomlText<'_>,
    axes: &[Axis],
    coords: &[usize],
    e: &SimError,
    base_span: &Range<usize>,
    index: usize,
    fails_alone: &dyn Fn(usize) -> bool,
) -> StudyError {
    let blamed = (0..axes.len())
        .find(|&a| axes[a].fields.iter().any(|f| refers_to(e, f)))
        .or_else(|| (0..axes.len()).find(|&a| fails_alone(a)));
    for (a, (axis, &c)) in axes.iter().zip(coords).enumerate() {
        if blamed == Some(a) {
            let shown = axis
                .fields
                .iter()
                .zip(&axis.values[c])
                .map(|(f, v)| format!("{f} = {v}"))
                .collect::<Vec<_>>()
                .join(", ");
            return src
                .error(
                    Some(axis.spans[c].clone()),
                    format!("axis[{a}].values[{c}]"),
                    format!("{shown}: {}", scenario_message(e)),
                )
                .into();
        }
    }
    src.error(
        Some(base_span.clone()),
        format!("point {index}"),
        format!(
            "the scenario of point {index} ({}) is refused: {}",
            axes.iter()
                .zip(coords)
                .map(|(a, &c)| format!("{} = {}", a.name, a.labels[c]))
                .collect::<Vec<_>>()
                .join(", "),
            scenario_message(e)
        ),
    )
    .into()
}

fn parse_axis(src: &TomlText<'_>, a: usize, raw: &RawAxis) -> Result<Axis> {
    let err = |span: Option<Range<usize>>, field: String, message: String| -> StudyError {
        src.error(span, field, message).into()
    };
    let fields: Vec<String> = match (&raw.field, &raw.fields) {
        (Some(f), None) => vec![f.get_ref().clone()],
        (None, Some(list)) if !list.get_ref().is_empty() => {
            list.get_ref().iter().map(|f| f.get_ref().clone()).collect()
        }
        (None, Some(list)) => {
            return Err(err(
                Some(list.span()),
                format!("axis[{a}].fields"),
                "empty: name at least one field".into(),
            ));
        }
        (Some(f), Some(_)) => {
            return Err(err(
                Some(f.span()),
                format!("axis[{a}].field"),
                "give field = PATH or fields = [PATH, ...] (zipped), not both".into(),
            ));
        }
        (None, None) => {
            return Err(err(
                None,
                format!("axis[{a}]"),
                "missing field: give field = \"PATH\" (e.g. \"sensor.compensated\") or fields = \
                 [...]"
                    .into(),
            ));
        }
    };
    let zipped = raw.fields.is_some();
    let (values, spans): (Vec<Vec<toml::Value>>, Vec<Range<usize>>) =
        match (&raw.values, &raw.range) {
            (Some(_), Some(r)) => {
                return Err(err(
                    Some(r.span()),
                    format!("axis[{a}].range"),
                    "give values = [...] or range = {...}, not both".into(),
                ));
            }
            (None, None) => {
                return Err(err(
                    None,
                    format!("axis[{a}]"),
                    "missing values: give values = [...] or range = { start, stop, step or count }"
                        .into(),
                ));
            }
            (Some(list), None) => {
                let mut values = Vec::new();
                let mut spans = Vec::new();
                for (k, v) in list.get_ref().iter().enumerate() {
                    let tuple = if zipped {
                        match v.get_ref() {
                            toml::Value::Array(items) if items.len() == fields.len() => {
                                items.clone()
                            }
                            _ => {
                                return Err(err(
                                    Some(v.span()),
                                    format!("axis[{a}].values[{k}]"),
                                    format!(
                                        "zipped fields take one array of {} values per position \
                                     (one per field)",
                                        fields.len()
                                    ),
                                ));
                            }
                        }
                    } else {
                        vec![v.get_ref().clone()]
                    };
                    values.push(tuple);
                    spans.push(v.span());
                }
                (values, spans)
            }
            (None, Some(r)) => {
                if zipped {
                    return Err(err(
                        Some(r.span()),
                        format!("axis[{a}].range"),
                        "a range sets one field: give field = PATH".into(),
                    ));
                }
                let numbers = range_values(src, a, r)?;
                let spans = vec![r.span(); numbers.len()];
                (
                    numbers
                        .into_iter()
                        .map(|v| vec![toml::Value::Float(v)])
                        .collect(),
                    spans,
                )
            }
        };
    let whole = raw
        .values
        .as_ref()
        .map(|v| v.span())
        .or(raw.range.as_ref().map(|r| r.span()));
    if values.is_empty() || values.len() > MAX_AXIS_VALUES {
        return Err(err(
            whole,
            format!("axis[{a}].values"),
            format!("{} values; accepted: 1 to {MAX_AXIS_VALUES}", values.len()),
        ));
    }
    for k in 1..values.len() {
        if values[..k].contains(&values[k]) {
            return Err(err(
                Some(spans[k].clone()),
                format!("axis[{a}].values[{k}]"),
                "the same value twice".into(),
            ));
        }
    }
    let labels = match &raw.labels {
        Some(l) if l.get_ref().len() != values.len() => {
            return Err(err(
                Some(l.span()),
                format!("axis[{a}].labels"),
                format!(
                    "{} labels for {} values; give one per value",
                    l.get_ref().len(),
                    values.len()
                ),
            ));
        }
        Some(l) => l.get_ref().clone(),
        None => values
            .iter()
            .map(|t| {
                let parts: Vec<String> = t.iter().map(show).collect();
                if parts.len() == 1 {
                    parts[0].clone()
                } else {
                    format!("({})", parts.join(", "))
                }
            })
            .collect(),
    };
    let scale = match &raw.plot_scale {
        None => 1.0,
        Some(v) if v.get_ref().is_finite() && *v.get_ref() > 0.0 => *v.get_ref(),
        Some(v) => {
            return Err(err(
                Some(v.span()),
                format!("axis[{a}].plot_scale"),
                format!("{} is not a positive finite number", v.get_ref()),
            ));
        }
    };
    let numbers = (fields.len() == 1)
        .then(|| {
            values
                .iter()
                .map(|t| number(&t[0]).map(|x| x * scale))
                .collect::<Option<Vec<f64>>>()
        })
        .flatten();
    Ok(Axis {
        name: raw.name.clone().unwrap_or_else(|| fields.join(" + ")),
        fields,
        values,
        labels,
        numbers,
        spans,
    })
}

/// The values of `range = { start, stop, step }` (stop included when a step lands on it,
/// within 1e-9 of a step) or `{ start, stop, count }` (count values, both ends included).
fn range_values(src: &TomlText<'_>, a: usize, r: &Spanned<RawRange>) -> Result<Vec<f64>> {
    let err = |span: Range<usize>, field: &str, message: String| -> StudyError {
        src.error(Some(span), format!("axis[{a}].range.{field}"), message)
            .into()
    };
    let r_ref = r.get_ref();
    let (start, stop) = (*r_ref.start.get_ref(), *r_ref.stop.get_ref());
    for (v, name, s) in [
        (start, "start", r_ref.start.span()),
        (stop, "stop", r_ref.stop.span()),
    ] {
        if !v.is_finite() {
            return Err(err(s, name, format!("{v} is not a finite number")));
        }
    }
    match (&r_ref.step, &r_ref.count) {
        (Some(step), None) => {
            let d = *step.get_ref();
            let n = (stop - start) / d;
            if !d.is_finite() || d == 0.0 || n < -1e-9 || !n.is_finite() {
                return Err(err(
                    step.span(),
                    "step",
                    format!(
                        "{d} does not lead from {start} to {stop}; accepted: a non-zero step \
                         of the sign of stop - start"
                    ),
                ));
            }
            let n = (n + 1e-9).floor() as usize + 1;
            if n > MAX_AXIS_VALUES {
                return Err(err(
                    step.span(),
                    "step",
                    format!("gives {n} values; accepted: at most {MAX_AXIS_VALUES}"),
                ));
            }
            Ok((0..n).map(|k| start + k as f64 * d).collect())
        }
        (None, Some(count)) => {
            let n = *count.get_ref();
            if !(1..=MAX_AXIS_VALUES as i64).contains(&n) {
                return Err(err(
                    count.span(),
                    "count",
                    format!("{n} is outside the accepted range [1, {MAX_AXIS_VALUES}]"),
                ));
            }
            if n == 1 {
                return Ok(vec![start]);
            }
            let n = n as usize;
            Ok((0..n)
                .map(|k| {
                    if k + 1 == n {
                        stop
                    } else {
                        start + (stop - start) * k as f64 / (n - 1) as f64
                    }
                })
                .collect())
        }
        _ => Err(err(
            r.span(),
            "step",
            "give exactly one of step and count".into(),
        )),
    }
}
