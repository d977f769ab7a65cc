//! The Table 3 layout ([W21] Table 3, spec §13/§15.8) with the paper's numbers, read from
//! `src/data/paper-table3.toml`, and the goal check of issue 4 against them.

use super::{f3, pct, Row};
use crate::app::table::{rattle_mark, Cell, Table};
use crate::params::Params;
use serde::Deserialize;
use std::fmt::Write as _;

/// The paper's Table-3 numbers (`src/data/paper-table3.toml`, the one copy, also read by the
/// Python demo report).
pub const PAPER_TABLE3_TOML: &str = include_str!("../../data/paper-table3.toml");

/// One metric as the paper reports it, Conventional RBM against TS-RBM.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PaperValue {
    /// What the paper calls it.
    pub label: String,
    /// The key of our [`crate::metrics::Metrics`] it is compared with.
    pub metric: String,
    /// Unit as written in the file.
    pub unit: String,
    /// Conventional RBM.
    pub conventional: f64,
    /// TS-RBM.
    pub tsrbm: f64,
    /// Change of TS-RBM against Conventional [%] (negative = better).
    pub change_pct: f64,
    /// Where in [W21] it is given.
    pub source: String,
}

/// The paper's Table-3 numbers ([W21] Table 3 and the text beside Fig. 24).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PaperTable3 {
    /// Peak vehicle jerk (simulation) [m/s³].
    pub jerk: PaperValue,
    /// RMS a_rp over 0.20–0.22 s (simulation) [m/s²].
    pub arp_rms: PaperValue,
    /// RMS a_rp, AVL rig experiment [m/s²].
    pub arp_rms_experiment: PaperValue,
    /// EV speed fluctuation amplitude [km/h].
    pub speed_fluct: PaperValue,
}

impl PaperTable3 {
    /// Parses [`PAPER_TABLE3_TOML`].
    pub fn load() -> PaperTable3 {
        toml::from_str(PAPER_TABLE3_TOML).expect("src/data/paper-table3.toml parses")
    }
}

/// A number with three significant digits, as the paper prints its Table 3 (10.1, 4.50).
fn sig3(x: f64) -> String {
    let d = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.d$}")
}

/// `s` with a typographic minus.
fn minus(s: String) -> String {
    s.replace('-', "−")
}

/// A signed percentage with a typographic minus, as in "−55.4 %".
fn paper_pct(x: f64) -> String {
    minus(format!("{x:.1} %"))
}

/// The mark of the rattle-sensitive columns on the paper set (raw jerk, long-window a_rp): after
/// the first backlash impact the gear rattle is reproducible between implementations only
/// statistically (tests/data/README.md), as the README's and the demo's tables mark it; which
/// columns: [`crate::app::table::RATTLE_SENSITIVE`].
pub const RATTLE_NOTE: &str = "† = ±15 %, post-impact rattle: after the first backlash impact \
     the gear rattle is reproducible between implementations only statistically (raw jerk, \
     long-window a_rp). Changes: change vs Conventional in %, negative = better.";

/// The Table 3 layout: one row per profile, the paper's numbers in a Markdown-only row when
/// `paper` is given. The Markdown merges each value with its change against the first row; the
/// CSV keeps the values and the changes [%] as separate numbers.
pub fn table3(rows: &[Row], compliant: bool, paper: Option<&PaperTable3>) -> Table {
    let dv2 = if compliant {
        "dv FD-out slip-corr. [km/h]"
    } else {
        "dv wheel [km/h]"
    };
    // the rattle-sensitive columns of the paper set carry their mark (the table module's one list)
    let mark = |label: &str, field: &str| format!("{label}{}", rattle_mark(field, compliant));
    let (jerk_raw, arp_long, arp_planet) = (
        mark("jerk raw [m/s³]", "jerk_peak_raw"),
        mark("a_rp RMS long", "arp_rms_long"),
        mark("a_rp per-planet long", "arp_planet_rms_long"),
    );
    let mut t = Table::new(&[
        (Some("profile"), Some("profile")),
        (Some(jerk_raw.as_str()), Some("jerk_raw")),
        (Some("jerk LP10"), Some("jerk_lp10")),
        (Some("jerk LP2"), Some("jerk_lp2")),
        (Some("a_rp RMS paper window [m/s²]"), Some("arp_rms_paper")),
        (Some(arp_long.as_str()), Some("arp_rms_long")),
        (Some(arp_planet.as_str()), Some("arp_planet_rms_long")),
        (Some("dv body [km/h]"), Some("speed_fluct_body_kmh")),
        (Some(dv2), None),
        (None, Some("speed_fluct_fd_kmh")),
        (None, Some("speed_fluct_fd_slipcorr_kmh")),
        (Some("t_track [s]"), Some("t_track_s")),
        (Some("t_lash [s]"), Some("t_lash_s")),
        (Some("E_regen [kJ]"), Some("e_regen_kJ")),
        (Some("J"), Some("J")),
        (None, Some("jerk_raw_pct")),
        (None, Some("jerk_lp10_pct")),
        (None, Some("jerk_lp2_pct")),
        (None, Some("arp_paper_pct")),
        (None, Some("arp_long_pct")),
        (None, Some("speed_pct")),
        (None, Some("e_regen_pct")),
    ]);
    for (i, r) in rows.iter().enumerate() {
        let (m, c) = (&r.m, &r.c);
        let cell = |v: f64, d: f64| {
            let md = if i == 0 {
                f3(v)
            } else {
                format!("{} ({})", f3(v), pct(d))
            };
            Cell::num(v, md)
        };
        let plain = |v: f64| Cell::num(v, f3(v));
        let dv2 = if compliant {
            m.speed_fluct_fd_slipcorr_kmh
        } else {
            m.speed_fluct_fd_kmh
        };
        let t_lash = if m.t_lash.is_finite() {
            format!("{:.4}", m.t_lash)
        } else {
            "never".into()
        };
        t.row(vec![
            Cell::quoted(r.name.clone()),
            cell(m.jerk_peak_raw, c.jerk_raw_pct),
            cell(m.jerk_peak_filt, c.jerk_lp10_pct),
            cell(m.jerk_peak_lp2, c.jerk_lp2_pct),
            cell(m.arp_rms_paper, c.arp_paper_pct),
            cell(m.arp_rms_long, c.arp_long_pct),
            plain(m.arp_planet_rms_long),
            cell(m.speed_fluct_kmh, c.speed_pct),
            plain(dv2),
            plain(m.speed_fluct_fd_kmh),
            plain(m.speed_fluct_fd_slipcorr_kmh),
            Cell::num(m.t_track, format!("{:.3}", m.t_track)),
            Cell::num(m.t_lash, t_lash),
            cell(m.e_regen_kj, c.e_regen_pct),
            Cell::num(r.j, format!("{:.3}", r.j)),
            Cell::num(c.jerk_raw_pct, ""),
            Cell::num(c.jerk_lp10_pct, ""),
            Cell::num(c.jerk_lp2_pct, ""),
            Cell::num(c.arp_paper_pct, ""),
            Cell::num(c.arp_long_pct, ""),
            Cell::num(c.speed_pct, ""),
            Cell::num(c.e_regen_pct, ""),
        ]);
    }
    if let Some(p) = paper {
        let pair = |v: &PaperValue| {
            format!(
                "{} → {} ({})",
                sig3(v.conventional),
                sig3(v.tsrbm),
                paper_pct(v.change_pct)
            )
        };
        let mut cells = vec![Cell::empty(); 22];
        cells[0] = Cell::text("[W21] Table 3 (simulation): Conventional → TS-RBM");
        cells[1] = Cell::text(pair(&p.jerk));
        cells[4] = Cell::text(pair(&p.arp_rms));
        cells[7] = Cell::text(format!(
            "{:.1} → {:.1} {} (text, Fig. 24)",
            p.speed_fluct.conventional, p.speed_fluct.tsrbm, p.speed_fluct.unit
        ));
        t.md_row(cells);
    }
    t
}

/// Markdown of the Table 3 layout (without the paper's row).
pub fn table_markdown(rows: &[Row], compliant: bool) -> String {
    table3(rows, compliant, None).markdown()
}

/// The goal of issue 4 on the compliant set, checked for the optima (the last rows of `rows`):
/// beat the paper's Table-3 changes and the reference DE, within 5 % of the conventional energy.
pub fn goal_summary(rows: &[Row], optima: &[(String, Params)], paper: &PaperTable3) -> String {
    let (paper_jerk, paper_arp) = (paper.jerk.change_pct, paper.arp_rms.change_pct);
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Goal (issue 4) on the compliant set: raw jerk below {} % (paper) and −42 % (reference DE), long-window a_rp below {} % (paper) and −51 % (reference DE); with hydraulic fill at most 5 % less E_regen than Conventional.\n",
        minus(format!("{paper_jerk:.0}")),
        minus(format!("{paper_arp:.0}"))
    );
    let k = rows.len() - optima.len();
    for (r, (_, q)) in rows[k..].iter().zip(optima) {
        let beats_paper = r.c.jerk_raw_pct < paper_jerk && r.c.arp_long_pct < paper_arp;
        let beats_de = r.c.jerk_raw_pct < -42.0 && r.c.arp_long_pct < -51.0;
        let energy_ok = r.c.e_regen_pct >= -5.0;
        let yes = |b: bool| if b { "yes" } else { "no" };
        let _ = writeln!(
            md,
            "* {}: jerk {:+.1} %, a_rp {:+.1} %, E_regen {:+.1} %{} → beats the paper's claim: {}; beats the reference DE: {}; energy within 5 %: {}",
            r.name,
            r.c.jerk_raw_pct,
            r.c.arp_long_pct,
            r.c.e_regen_pct,
            if q.hydraulic_fill { " (with fill)" } else { "" },
            yes(beats_paper),
            yes(beats_de),
            yes(energy_ok)
        );
    }
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's row and the goal's thresholds come from `src/data/paper-table3.toml`.
    #[test]
    fn paper_numbers_come_from_the_data_file() {
        let p = PaperTable3::load();
        assert_eq!((p.jerk.conventional, p.jerk.tsrbm), (10.1, 4.50));
        assert_eq!(p.jerk.metric, "jerk_peak_raw");
        let fields: Vec<String> =
            crate::app::table::metric_fields(&crate::metrics::Metrics::default())
                .into_iter()
                .map(|f| f.0)
                .collect();
        for v in [&p.jerk, &p.arp_rms, &p.arp_rms_experiment, &p.speed_fluct] {
            assert!(
                fields.contains(&v.metric),
                "{} is not a Metrics field",
                v.metric
            );
        }
        let md = table3(&[], true, Some(&p)).markdown();
        assert!(
            md.ends_with("| [W21] Table 3 (simulation): Conventional → TS-RBM | 10.1 → 4.50 (−55.4 %) | | | 5.60 → 3.60 (−35.7 %) | | | 2.0 → 0.8 km/h (text, Fig. 24) | | | | | |\n"),
            "{md}"
        );
        let mut q = p.clone();
        q.jerk.tsrbm = 5.0;
        q.jerk.change_pct = -50.5;
        let md = table3(&[], true, Some(&q)).markdown();
        assert!(md.contains("| 10.1 → 5.00 (−50.5 %) |"), "{md}");
        let goal = goal_summary(&[], &[], &q);
        assert!(goal.contains("raw jerk below −50 % (paper)"), "{goal}");
        assert!(goal.contains("a_rp below −36 % (paper)"), "{goal}");
    }

    /// The paper set's rattle-sensitive columns carry the mark, the compliant set's do not.
    #[test]
    fn rattle_sensitive_columns_are_marked_on_the_paper_set() {
        let paper = table3(&[], false, None).markdown();
        let head = paper.lines().next().unwrap();
        assert!(head.contains("jerk raw [m/s³] †"), "{head}");
        assert!(head.contains("a_rp RMS long †"), "{head}");
        assert!(!head.contains("jerk LP10 †"), "{head}");
        let compliant = table3(&[], true, None).markdown();
        assert!(!compliant.lines().next().unwrap().contains('†'));
        assert!(RATTLE_NOTE.contains("±15 %, post-impact rattle"));
        assert!(RATTLE_NOTE.contains(crate::app::table::RATTLE_NOTE));
    }
}
