//! The studies of the comparison besides Table 3: [W21] Table 2 sensitivity, the braking
//! distributions, the backlash sweep and the robustness of an optimum. Each returns its
//! Markdown and its data files as a [`Section`]; [`super::run_report`] writes them.

use super::{pct, table, Section};
use crate::app::optimum_report::changes;
use crate::app::table::{Cell, Table};
use crate::app::trajectory::{series, series_csv};
use crate::app::AppError;
use crate::optimize::par_map;
use crate::optimize::shaper_problem::{full_run, METRIC_DT};
use crate::params::{CubicForm, Distribution, Params, ShaperKind};
use std::fmt::Write as _;

/// [W21] Table 2 on our model: four smooth TS-RBM cubics (Δt = 0.03, 0.06, 0.09, 0.12 s; the
/// paper's Fig. 22 shapes are not given), change rates (reductions, positive = better) of the
/// peak jerk and of RMS a_rp against Conventional, their sums, and the inverse-sensitivity
/// weights κ1 = S_arp/(S_jerk + S_arp), κ2 = S_jerk/(S_jerk + S_arp).
pub fn sensitivity(set: &str, base: &Params, rtol: f64, jobs: usize) -> Result<Section, AppError> {
    let mut profiles = vec![("Conventional".to_string(), {
        let mut q = base.clone();
        q.shaper = ShaperKind::Conventional;
        q
    })];
    for (l, dt) in [("A", 0.03), ("B", 0.06), ("C", 0.09), ("D", 0.12)] {
        let mut q = base.clone();
        q.shaper = ShaperKind::Tsrbm;
        q.ts_form = CubicForm::Smooth;
        q.ts_delta_t_s = dt;
        profiles.push((format!("f_Tm_{l}: smooth cubic dt = {dt} s"), q));
    }
    let rows = table(&profiles, rtol, jobs)?;
    let mut s = Section::default();
    let md = &mut s.md;
    let _ = writeln!(md, "### Table 2 sensitivity ({set} set)\n");
    let _ = writeln!(
        md,
        "Four TS-RBM curves (the paper's Fig. 22 shapes are not published: here smooth cubics of §7 with Δt = 0.03/0.06/0.09/0.12 s). Change rate = reduction against Conventional (positive = better), as in [W21] Table 2.\n"
    );
    let mut t = Table::new(&[
        (Some("curve"), Some("curve")),
        (Some("jerk raw"), Some("jerk_raw")),
        (Some("rate"), Some("rate_jerk_raw")),
        (Some("jerk LP10"), Some("jerk_lp10")),
        (Some("rate"), Some("rate_jerk_lp10")),
        (Some("a_rp paper window"), Some("arp_paper")),
        (Some("rate"), Some("rate_arp_paper")),
        (Some("a_rp long"), Some("arp_long")),
        (Some("rate"), Some("rate_arp_long")),
    ]);
    let v3 = |x: f64| Cell::num(x, format!("{x:.3}"));
    let r0 = &rows[0].m;
    t.md_row(vec![
        Cell::text("Conventional"),
        v3(r0.jerk_peak_raw),
        Cell::empty(),
        v3(r0.jerk_peak_filt),
        Cell::empty(),
        v3(r0.arp_rms_paper),
        Cell::empty(),
        v3(r0.arp_rms_long),
        Cell::empty(),
    ]);
    let mut sums = [0.0; 4];
    for r in &rows[1..] {
        let rates = [
            -r.c.jerk_raw_pct,
            -r.c.jerk_lp10_pct,
            -r.c.arp_paper_pct,
            -r.c.arp_long_pct,
        ];
        for (s, x) in sums.iter_mut().zip(rates) {
            *s += x / 100.0;
        }
        let rate = |x: f64| Cell::num(x, format!("{x:.1} %"));
        t.row(vec![
            Cell::quoted(r.name.clone()),
            v3(r.m.jerk_peak_raw),
            rate(rates[0]),
            v3(r.m.jerk_peak_filt),
            rate(rates[1]),
            v3(r.m.arp_rms_paper),
            rate(rates[2]),
            v3(r.m.arp_rms_long),
            rate(rates[3]),
        ]);
    }
    let sum = |x: f64| Cell::num(x, format!("{x:.2}"));
    t.md_row(vec![
        Cell::text("sum of change rates"),
        Cell::empty(),
        sum(sums[0]),
        Cell::empty(),
        sum(sums[1]),
        Cell::empty(),
        sum(sums[2]),
        Cell::empty(),
        sum(sums[3]),
    ]);
    md.push_str(&t.markdown());
    md.push('\n');
    let kappa = |sj: f64, sa: f64| {
        if sj > 0.0 && sa > 0.0 {
            format!("κ1 = {:.2}, κ2 = {:.2}", sa / (sj + sa), sj / (sj + sa))
        } else {
            format!("undefined (sums {sj:.2} and {sa:.2}: a sum ≤ 0 means the curves make that metric worse on average)")
        }
    };
    let _ = writeln!(md, "[W21]: sums 1.42 (jerk) and 0.75 (a_rp) → κ1 = 0.35, κ2 = 0.65. Ours, with the same inverse-sensitivity normalisation:\n");
    let _ = writeln!(
        md,
        "* raw jerk and the paper's a_rp window [0.20, 0.22] s: {}",
        kappa(sums[0], sums[2])
    );
    let _ = writeln!(
        md,
        "* raw jerk and the long a_rp window: {}",
        kappa(sums[0], sums[3])
    );
    let _ = writeln!(
        md,
        "* 10 Hz jerk and the long a_rp window: {}\n",
        kappa(sums[1], sums[3])
    );
    s.file(format!("table2_{set}.csv"), t.csv());
    Ok(s)
}

/// [W21] Figs. 13–17: Hd-BD, Eq-BD and Ec-BD, Conventional and the reference cubic; a metric
/// table and the time series of every case.
pub fn distributions(
    set: &str,
    base: &Params,
    rtol: f64,
    jobs: usize,
) -> Result<Section, AppError> {
    let mut profiles = Vec::new();
    for d in [Distribution::HdBd, Distribution::EqBd, Distribution::EcBd] {
        for k in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
            let mut q = base.clone();
            q.distribution_case = d;
            q.shaper = k;
            q.ts_form = CubicForm::Smooth;
            q.ts_delta_t_s = 0.09;
            profiles.push((format!("{}_{}", d.name(), k.name()), q));
        }
    }
    let res = par_map(&profiles, jobs, |(_, p)| {
        full_run(p, rtol).map(|(rec, m)| (series(&rec, METRIC_DT, p), m))
    });
    let mut s = Section::default();
    let _ = writeln!(
        s.md,
        "### Braking distributions (Figs. 13–17 data: `distributions_{set}.csv`)\n"
    );
    let mut t = Table::with_headers(&[
        "case",
        "jerk raw",
        "jerk LP10",
        "a_rp paper window",
        "a_rp long",
        "dv body [km/h]",
        "E_regen [kJ]",
    ]);
    let mut cases = Vec::new();
    for (r, (n, _)) in res.into_iter().zip(&profiles) {
        let (ser, m) = r.map_err(|source| AppError::Run {
            name: n.clone(),
            source,
        })?;
        let v = |x: f64, d: usize| Cell::num(x, format!("{x:.d$}"));
        t.row(vec![
            Cell::text(n.clone()),
            v(m.jerk_peak_raw, 3),
            v(m.jerk_peak_filt, 3),
            v(m.arp_rms_paper, 3),
            v(m.arp_rms_long, 3),
            v(m.speed_fluct_kmh, 4),
            v(m.e_regen_kj, 3),
        ]);
        cases.push((n.clone(), ser));
    }
    s.md.push_str(&t.markdown());
    s.md.push('\n');
    s.file(format!("distributions_{set}.csv"), series_csv(&cases));
    Ok(s)
}

/// [W21] Figs. 18–20: Conventional and the reference cubic for backlashes `factors` × the set's
/// value; a metric table with the a_rp envelope, a summary CSV and the time series.
pub fn backlash_sweep(
    set: &str,
    base: &Params,
    factors: &[f64],
    rtol: f64,
    jobs: usize,
) -> Result<Section, AppError> {
    let mut profiles = Vec::new();
    for &f in factors {
        for k in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
            let mut q = base.clone();
            q.backlash_normal_total_mm = base.backlash_normal_total_mm * f;
            q.shaper = k;
            q.ts_form = CubicForm::Smooth;
            q.ts_delta_t_s = 0.09;
            profiles.push((
                format!("jbn{:.3}mm_{}", q.backlash_normal_total_mm, k.name()),
                q,
            ));
        }
    }
    let res = par_map(&profiles, jobs, |(_, p)| {
        full_run(p, rtol).map(|(rec, m)| (series(&rec, METRIC_DT, p), m))
    });
    let mut s = Section::default();
    let _ = writeln!(
        s.md,
        "### Backlash sweep (Figs. 18–20 data: `backlash_sweep_{set}.csv`)\n"
    );
    let mut t = Table::new(&[
        (Some("j_bn [mm]"), Some("jbn_mm")),
        (Some("profile"), Some("profile")),
        (Some("jerk raw"), Some("jerk_raw")),
        (Some("jerk LP10"), Some("jerk_lp10")),
        (Some("a_rp paper window"), Some("arp_paper")),
        (Some("a_rp long"), Some("arp_long")),
        (Some("max a_rp envelope"), Some("arp_envelope_max")),
        (Some("dv body [km/h]"), Some("speed_fluct_kmh")),
        (Some("t_lash [s]"), Some("t_lash_s")),
    ]);
    let mut cases = Vec::new();
    for (r, (n, q)) in res.into_iter().zip(&profiles) {
        let (ser, m) = r.map_err(|source| AppError::Run {
            name: n.clone(),
            source,
        })?;
        let env = ser
            .iter()
            .filter(|x| x[0] >= q.transition_time_s)
            .map(|x| x[6])
            .fold(0.0, f64::max);
        let v = |x: f64, d: usize| Cell::num(x, format!("{x:.d$}"));
        t.row(vec![
            v(q.backlash_normal_total_mm, 4),
            Cell::text(q.shaper.name()),
            v(m.jerk_peak_raw, 3),
            v(m.jerk_peak_filt, 3),
            v(m.arp_rms_paper, 3),
            v(m.arp_rms_long, 3),
            v(env, 1),
            v(m.speed_fluct_kmh, 4),
            v(m.t_lash, 4),
        ]);
        cases.push((n.clone(), ser));
    }
    s.md.push_str(&t.markdown());
    s.md.push('\n');
    s.file(format!("backlash_sweep_{set}.csv"), series_csv(&cases));
    s.file(format!("backlash_summary_{set}.csv"), t.csv());
    Ok(s)
}

/// Robustness of the optimum `opt` (named `name`): the backlash and the stiffness fluctuation
/// scaled by every pair of `grid`, each point against Conventional at the same parameters.
pub fn robustness(
    set: &str,
    name: &str,
    opt: &Params,
    grid: &[f64],
    rtol: f64,
    jobs: usize,
) -> Result<Section, AppError> {
    let mut profiles = Vec::new();
    for &fb in grid {
        for &fk in grid {
            for conv in [true, false] {
                let mut q = opt.clone();
                q.backlash_normal_total_mm *= fb;
                q.mesh_stiffness_scale *= fk;
                if conv {
                    q.shaper = ShaperKind::Conventional;
                }
                profiles.push(((fb, fk, conv), q));
            }
        }
    }
    let res = par_map(&profiles, jobs, |(_, p)| full_run(p, rtol).map(|(_, m)| m));
    let mut s = Section::default();
    let _ = writeln!(s.md, "### Robustness of the optimum ({set} set)\n");
    let _ = writeln!(
        s.md,
        "Optimum: {name}, unchanged, while the backlash (j_bn) and the stiffness fluctuation (`mesh_stiffness_scale`) vary; each point against Conventional at the same parameters.\n"
    );
    let mut t = Table::new(&[
        (Some("backlash ×"), Some("backlash_factor")),
        (
            Some("stiffness fluctuation ×"),
            Some("stiffness_fluct_factor"),
        ),
        (Some("J"), Some("J")),
        (Some("jerk raw"), Some("jerk_raw_pct")),
        (Some("a_rp long"), Some("arp_long_pct")),
        (Some("E_regen"), Some("e_regen_pct")),
        (Some("t_lash [s]"), Some("t_lash_s")),
        (None, Some("jerk_raw")),
        (None, Some("arp_long")),
        (None, Some("jerk_raw_conv")),
        (None, Some("arp_long_conv")),
    ]);
    let mut it = profiles.iter().zip(res);
    while let (Some((((fb, fk, _), _), rc)), Some(((_, q), ro))) = (it.next(), it.next()) {
        let rc = rc?;
        let ro = ro?;
        let c = changes(&ro, &rc);
        let j = crate::metrics::objective(&ro, &rc, q);
        let raw = |x: f64| Cell::num(x, "");
        t.row(vec![
            Cell::num(*fb, format!("{fb}")),
            Cell::num(*fk, format!("{fk}")),
            Cell::num(j, format!("{j:.3}")),
            Cell::num(c.jerk_raw_pct, pct(c.jerk_raw_pct)),
            Cell::num(c.arp_long_pct, pct(c.arp_long_pct)),
            Cell::num(c.e_regen_pct, pct(c.e_regen_pct)),
            Cell::num(ro.t_lash, format!("{:.4}", ro.t_lash)),
            raw(ro.jerk_peak_raw),
            raw(ro.arp_rms_long),
            raw(rc.jerk_peak_raw),
            raw(rc.arp_rms_long),
        ]);
    }
    s.md.push_str(&t.markdown());
    s.md.push('\n');
    s.file(format!("robustness_{set}.csv"), t.csv());
    Ok(s)
}
