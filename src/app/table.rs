//! One table writer: columns and rows of cells, rendered as Markdown, as CSV and as aligned plain
//! text from the same source. The comparison tables of [`super::compare`], the optimiser's Pareto
//! front and the CLI's metric print-out ([`metrics_table`]) all go through it.
//!
//! A [`Column`] may appear in one rendering only (the Markdown tables merge a value and its
//! change in one cell, the CSV files keep both as numbers), and a row may be Markdown-only (the
//! paper's reference numbers beside ours).

use crate::metrics::Metrics;
use serde::de::{Deserializer, MapAccess, Visitor};
use std::fmt;

/// One cell: its Markdown (and plain-text) form and its CSV field.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Markdown / plain text.
    pub md: String,
    /// CSV field, written as is (quote it with [`Cell::quoted`]).
    pub csv: String,
    /// Right-aligned in the plain-text rendering (numbers).
    pub right: bool,
}

impl Cell {
    /// Text, the same in every rendering (unquoted in CSV).
    pub fn text(s: impl Into<String>) -> Cell {
        let s = s.into();
        Cell {
            csv: s.clone(),
            md: s,
            right: false,
        }
    }
    /// Text, double-quoted in CSV (profile names with commas and spaces).
    pub fn quoted(s: impl Into<String>) -> Cell {
        let s = s.into();
        Cell {
            csv: format!("\"{s}\""),
            md: s,
            right: false,
        }
    }
    /// A number: `md` is its Markdown form, the CSV field is `x` at full precision (`{}`, the
    /// shortest text that reads back to the same bits).
    pub fn num(x: f64, md: impl Into<String>) -> Cell {
        Cell {
            md: md.into(),
            csv: format!("{x}"),
            right: true,
        }
    }
    /// A number shown with the same text in every rendering.
    pub fn fixed(s: impl Into<String>) -> Cell {
        Cell {
            right: true,
            ..Cell::text(s)
        }
    }
    /// An empty cell.
    pub fn empty() -> Cell {
        Cell::text("")
    }
}

/// A column: its Markdown header and its CSV header; `None` leaves it out of that rendering.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Markdown header.
    pub md: Option<String>,
    /// CSV header.
    pub csv: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
struct Row {
    cells: Vec<Cell>,
    csv: bool,
}

/// A table of cells with Markdown, CSV and plain-text renderings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    columns: Vec<Column>,
    rows: Vec<Row>,
}

impl Table {
    /// A table with columns `(markdown header, CSV header)`; `None` = not in that rendering.
    pub fn new(columns: &[(Option<&str>, Option<&str>)]) -> Table {
        Table {
            columns: columns
                .iter()
                .map(|(m, c)| Column {
                    md: m.map(String::from),
                    csv: c.map(String::from),
                })
                .collect(),
            rows: Vec::new(),
        }
    }
    /// A table whose columns have the same header in both renderings.
    pub fn with_headers(names: &[&str]) -> Table {
        Table {
            columns: names
                .iter()
                .map(|n| Column {
                    md: Some(n.to_string()),
                    csv: Some(n.to_string()),
                })
                .collect(),
            rows: Vec::new(),
        }
    }
    /// Appends a row (one cell per column).
    pub fn row(&mut self, cells: Vec<Cell>) {
        self.push(cells, true);
    }
    /// Appends a row that only the Markdown and plain-text renderings show.
    pub fn md_row(&mut self, cells: Vec<Cell>) {
        self.push(cells, false);
    }
    fn push(&mut self, cells: Vec<Cell>, csv: bool) {
        assert_eq!(
            cells.len(),
            self.columns.len(),
            "a table row needs one cell per column"
        );
        self.rows.push(Row { cells, csv });
    }
    /// Number of rows (Markdown-only rows included).
    pub fn len(&self) -> usize {
        self.rows.len()
    }
    /// Whether the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Markdown: header, `|---|` rule, one line per row; an empty cell is written `| |`.
    pub fn markdown(&self) -> String {
        let keep: Vec<usize> = (0..self.columns.len())
            .filter(|&k| self.columns[k].md.is_some())
            .collect();
        let line = |cells: Vec<&str>| {
            let mut s = String::from("|");
            for c in cells {
                if c.is_empty() {
                    s.push_str(" |");
                } else {
                    s.push(' ');
                    s.push_str(c);
                    s.push_str(" |");
                }
            }
            s.push('\n');
            s
        };
        let mut s = line(
            keep.iter()
                .map(|&k| self.columns[k].md.as_deref().unwrap_or(""))
                .collect(),
        );
        s.push('|');
        for _ in &keep {
            s.push_str("---|");
        }
        s.push('\n');
        for r in &self.rows {
            s.push_str(&line(
                keep.iter().map(|&k| r.cells[k].md.as_str()).collect(),
            ));
        }
        s
    }

    /// CSV: header line and the CSV rows, comma separated, each line ended by `\n`.
    pub fn csv(&self) -> String {
        let keep: Vec<usize> = (0..self.columns.len())
            .filter(|&k| self.columns[k].csv.is_some())
            .collect();
        let mut s = keep
            .iter()
            .map(|&k| self.columns[k].csv.as_deref().unwrap_or(""))
            .collect::<Vec<_>>()
            .join(",");
        s.push('\n');
        for r in self.rows.iter().filter(|r| r.csv) {
            let f: Vec<&str> = keep.iter().map(|&k| r.cells[k].csv.as_str()).collect();
            s.push_str(&f.join(","));
            s.push('\n');
        }
        s
    }

    /// Plain text without the header: the Markdown cells padded to their column's width (numbers
    /// right-aligned), separated by one space, each line prefixed by `indent`.
    pub fn text(&self, indent: &str) -> String {
        let keep: Vec<usize> = (0..self.columns.len())
            .filter(|&k| self.columns[k].md.is_some())
            .collect();
        let width = |k: usize| {
            self.rows
                .iter()
                .map(|r| r.cells[k].md.chars().count())
                .max()
                .unwrap_or(0)
        };
        let widths: Vec<usize> = keep.iter().map(|&k| width(k)).collect();
        let mut s = String::new();
        for r in &self.rows {
            let mut line = String::from(indent);
            for (j, &k) in keep.iter().enumerate() {
                let c = &r.cells[k];
                let w = widths[j];
                if j > 0 {
                    line.push(' ');
                }
                if c.right {
                    line.push_str(&format!("{:>w$}", c.md));
                } else if j + 1 == keep.len() {
                    line.push_str(&c.md);
                } else {
                    line.push_str(&format!("{:<w$}", c.md));
                }
            }
            s.push_str(line.trim_end());
            s.push('\n');
        }
        s
    }
}

/// Every field of `Metrics` in declaration order, read from its serde serialisation (so a new
/// field cannot be left out); NaN (`null` in JSON) comes back as NaN.
pub fn metric_fields(m: &Metrics) -> Vec<(String, f64)> {
    struct Fields(Vec<(String, f64)>);
    impl<'de> serde::Deserialize<'de> for Fields {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Fields;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str("a map of numbers")
                }
                fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Fields, A::Error> {
                    let mut v = Vec::new();
                    while let Some((k, x)) = a.next_entry::<String, Option<f64>>()? {
                        v.push((k, x.unwrap_or(f64::NAN)));
                    }
                    Ok(Fields(v))
                }
            }
            d.deserialize_map(V)
        }
    }
    // the JSON text keeps the struct's field order (a `serde_json::Map` would sort it)
    let text = serde_json::to_string(m).expect("Metrics serialises to JSON");
    let f: Fields = serde_json::from_str(&text).expect("Metrics JSON is a map of numbers");
    f.0
}

/// The print-out name and unit of a `Metrics` field: the historical CLI names (`jerk_peak_lp10`,
/// `speed_fluct`, `t_Tm_zero`, `E_regen`: the unit suffix dropped), the unit from the quantity.
pub fn metric_label(field: &str) -> (String, &'static str) {
    let name = match field {
        "jerk_peak_filt" => "jerk_peak_lp10".to_string(),
        "t_tm_zero" => "t_Tm_zero".to_string(),
        "e_regen_kj" => "E_regen".to_string(),
        f => f.strip_suffix("_kmh").unwrap_or(f).to_string(),
    };
    let unit = if field.ends_with("_kmh") {
        "km/h"
    } else if field.ends_with("_kj") {
        "kJ"
    } else if field.starts_with("jerk_") {
        "m/s3"
    } else if field.starts_with("arp_") || field.starts_with("acc_") {
        "m/s2"
    } else if field.starts_with("t_") {
        "s"
    } else {
        "?"
    };
    (name, unit)
}

/// The metrics as a table (name, value, unit): every field of [`Metrics`].
pub fn metrics_table(m: &Metrics) -> Table {
    let mut t = Table::with_headers(&["metric", "value", "unit"]);
    for (field, v) in metric_fields(m) {
        let (name, unit) = metric_label(&field);
        t.row(vec![
            Cell::text(name),
            Cell::num(v, format!("{v:.6}")),
            Cell::text(unit),
        ]);
    }
    t
}

// ---- The rattle-sensitive metrics and the change table of the studies ----
// The one "metric × configuration, change against a reference" table of the studies
// (`pgep integrators`, `pgep tolerance`), and the one definition of the rattle-sensitive
// metrics that every table of the project marks with † (the studies', `pgep compare`'s, and,
// mirrored and checked by `tests/python/test_demo_module.py`, the demo's and README's).
//
// Which metrics are rattle-sensitive is decided from evidence: the reference implementation's
// own tolerance study (`tests/data/metrics.json → tolerance_study`, `tests/data/README.md`)
// moves the raw jerk peak and the long-window a_rp RMS (planet mean and per planet) by up to
// 10 % between rtol 1e-8 and 1e-10 on the paper set, while the paper-window a_rp, acc_min, the
// filtered jerk and the speed metrics move by less than 0.2 %; this project's tolerance study
// (`scripts/results/tolerance.md`) finds the same split (long-window a_rp ±3 %, the others
// 0.00 %). On the compliant set (§15) every metric agrees to 2 % between implementations and is
// converged at every tolerance of the ladder, so nothing is marked there.

/// The rattle-sensitive metrics ([`Metrics`] field names) of the paper set: after the first
/// backlash impact the gear rattle is reproducible between implementations only statistically
/// (tests/data/README.md), so these vary by about ±15 %.
pub const RATTLE_SENSITIVE: [&str; 3] = ["jerk_peak_raw", "arp_rms_long", "arp_planet_rms_long"];

/// The mark's meaning, printed beside † wherever a table marks a row or column.
pub const RATTLE_NOTE: &str = "±15 %, post-impact rattle";

/// Whether `field` (a [`Metrics`] field name) is rattle-sensitive on its parameter set: only
/// on the paper set (`compliant` false), see the module documentation.
pub fn rattle_sensitive(field: &str, compliant: bool) -> bool {
    !compliant && RATTLE_SENSITIVE.contains(&field)
}

/// " †" when `field` is rattle-sensitive on its set, else "".
pub fn rattle_mark(field: &str, compliant: bool) -> &'static str {
    if rattle_sensitive(field, compliant) {
        " †"
    } else {
        ""
    }
}

/// Relative change of `x` against `x0` [%] (`None` if `x0` = 0).
pub fn change_pct(x: f64, x0: f64) -> Option<f64> {
    (x0.abs() > 0.0).then(|| 100.0 * (x - x0) / x0.abs())
}

/// The table of every [`Metrics`] field (rows) against configurations (columns): the first
/// column the metric with its unit and rattle mark, the second its value in `runs[0]` (the
/// reference, headed `reference_header`), then per further run (headed by `labels`, one per
/// run after the first) its change against the reference in % (the value itself where the
/// reference is 0). Callers append their own rows (cost, J, verdicts).
pub fn change_table(
    reference_header: &str,
    labels: &[String],
    runs: &[&Metrics],
    compliant: bool,
) -> Table {
    assert_eq!(labels.len() + 1, runs.len(), "one label per compared run");
    let mut headers: Vec<&str> = vec!["metric", reference_header];
    headers.extend(labels.iter().map(|s| s.as_str()));
    let mut t = Table::with_headers(&headers);
    let columns: Vec<Vec<(String, f64)>> = runs.iter().map(|m| metric_fields(m)).collect();
    for (i, (field, x0)) in columns[0].iter().enumerate() {
        let (label, unit) = metric_label(field);
        let mut row = vec![
            Cell::text(format!("{label} [{unit}]{}", rattle_mark(field, compliant))),
            Cell::num(*x0, format!("{x0:.5}")),
        ];
        for c in &columns[1..] {
            let x = c[i].1;
            row.push(match change_pct(x, *x0) {
                Some(d) => Cell::num(d, format!("{d:+.2}")),
                None => Cell::num(x, format!("{x:.5}")),
            });
        }
        t.row(row);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Table {
        let mut t = Table::new(&[
            (Some("name"), Some("name")),
            (Some("x [m]"), Some("x_m")),
            (None, Some("x_pct")),
            (Some("note"), None),
        ]);
        t.row(vec![
            Cell::quoted("a, b"),
            Cell::num(0.1 + 0.2, "0.300"),
            Cell::num(-12.5, ""),
            Cell::text("ok"),
        ]);
        t.md_row(vec![
            Cell::text("paper"),
            Cell::text("1 → 2"),
            Cell::empty(),
            Cell::empty(),
        ]);
        t
    }

    #[test]
    fn one_source_two_renderings() {
        let t = sample();
        assert_eq!(
            t.markdown(),
            "| name | x [m] | note |\n|---|---|---|\n| a, b | 0.300 | ok |\n| paper | 1 → 2 | |\n"
        );
        assert_eq!(
            t.csv(),
            "name,x_m,x_pct\n\"a, b\",0.30000000000000004,-12.5\n"
        );
        assert_eq!(t.text("  "), "  a, b  0.300 ok\n  paper 1 → 2\n");
    }

    #[test]
    #[should_panic(expected = "one cell per column")]
    fn short_rows_are_refused() {
        Table::with_headers(&["a", "b"]).row(vec![Cell::empty()]);
    }

    /// Every `Metrics` field (counted from its JSON object) is printed, once, with a known unit.
    #[test]
    fn every_metrics_field_is_printed() {
        let m = Metrics {
            t_lash: f64::NAN,
            speed_fluct_motor_slipcorr_kmh: 1.25,
            ..Default::default()
        };
        let json = serde_json::to_value(m).unwrap();
        let n = json.as_object().unwrap().len();
        assert_eq!(n, 20, "Metrics has {n} fields: update this count");
        let t = metrics_table(&m);
        assert_eq!(t.len(), n);
        let text = t.text("  ");
        for field in json.as_object().unwrap().keys() {
            let (name, unit) = metric_label(field);
            assert_ne!(unit, "?", "{field} has no unit");
            let line = text
                .lines()
                .find(|l| l.split_whitespace().next() == Some(name.as_str()))
                .unwrap_or_else(|| panic!("{field} ({name}) not printed:\n{text}"));
            assert!(line.ends_with(unit), "{line}");
        }
        assert!(text.contains("speed_fluct_motor_slipcorr") && text.contains("1.250000"));
        assert!(text
            .lines()
            .any(|l| l.starts_with("  t_lash") && l.contains("NaN")));
    }

    /// The paper set marks exactly the three rattle-sensitive metrics, the compliant set none;
    /// the change column is (x − x0)/|x0| in %.
    #[test]
    fn marks_and_changes() {
        let a = Metrics {
            jerk_peak_raw: 100.0,
            arp_rms_paper: 2.0,
            arp_rms_long: 4.0,
            ..Default::default()
        };
        let b = Metrics {
            jerk_peak_raw: 90.0,
            arp_rms_paper: 2.0,
            arp_rms_long: 5.0,
            ..Default::default()
        };
        let md = change_table("ref", &["b".to_string()], &[&a, &b], false).markdown();
        let line = |name: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {name} [")))
                .unwrap_or_else(|| panic!("{name} missing:\n{md}"))
                .to_string()
        };
        assert_eq!(
            line("jerk_peak_raw"),
            "| jerk_peak_raw [m/s3] † | 100.00000 | -10.00 |"
        );
        assert_eq!(
            line("arp_rms_long"),
            "| arp_rms_long [m/s2] † | 4.00000 | +25.00 |"
        );
        assert_eq!(
            line("arp_rms_paper"),
            "| arp_rms_paper [m/s2] | 2.00000 | +0.00 |"
        );
        assert!(!line("acc_min").contains('†'));
        assert_eq!(md.matches('†').count(), RATTLE_SENSITIVE.len());
        let compliant = change_table("ref", &["b".to_string()], &[&a, &b], true).markdown();
        assert!(!compliant.contains('†'));
    }
}
