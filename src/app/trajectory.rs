//! The one trajectory writer: a fine-grid record decimated every `stride` samples, with the
//! 10 Hz / 2 Hz low-pass jerk filtered on the fine grid first and the a_rp bin statistics over
//! the fine samples of each output bin. It writes the reference-format CSV of `pgep simulate`
//! (columns of `shared/reference/README.md`) and the per-case series of `pgep compare`.

use crate::metrics;
use crate::params::Params;
use crate::sim::Outputs;
use std::io::Write;

/// A record on the fine grid `dt`, read every `stride` samples.
pub struct Decimated<'a> {
    rec: &'a [Outputs],
    stride: usize,
    lp10: Vec<f64>,
    lp2: Vec<f64>,
}

impl<'a> Decimated<'a> {
    /// The record `rec` (sampled every `dt`), output every `stride` samples; the jerk filters
    /// (`jerk_lowpass_Hz` of `p`, and 2 Hz) run on the fine grid.
    pub fn new(rec: &'a [Outputs], dt: f64, stride: usize, p: &Params) -> Self {
        let a: Vec<f64> = rec.iter().map(|o| o.a).collect();
        Decimated {
            rec,
            stride: stride.max(1),
            lp10: metrics::lowpass_jerk(&a, dt, p.jerk_lowpass_Hz),
            lp2: metrics::lowpass_jerk(&a, dt, 2.0),
        }
    }
    /// The output samples: (fine index, sample).
    pub fn samples(&self) -> impl Iterator<Item = (usize, &'a Outputs)> + '_ {
        self.rec.iter().enumerate().step_by(self.stride)
    }
    /// Low-pass jerk (`jerk_lowpass_Hz`, 10 Hz by default) at fine index `i` [m/s³].
    pub fn jerk_lp10(&self, i: usize) -> f64 {
        self.lp10[i]
    }
    /// 2 Hz low-pass jerk at fine index `i` [m/s³].
    pub fn jerk_lp2(&self, i: usize) -> f64 {
        self.lp2[i]
    }
    /// The fine samples of the bin of output index `i`: [i − stride/2, i + stride − stride/2).
    pub fn bin(&self, i: usize) -> &'a [Outputs] {
        let half = self.stride / 2;
        let lo = i.saturating_sub(half);
        let hi = (i + self.stride - half).min(self.rec.len());
        &self.rec[lo..hi]
    }
    /// RMS of `g` over the bin of `i`.
    pub fn bin_rms(&self, i: usize, g: impl Fn(&Outputs) -> f64) -> f64 {
        let b = self.bin(i);
        let s: f64 = b.iter().map(|x| g(x).powi(2)).sum();
        (s / b.len().max(1) as f64).sqrt()
    }
    /// Peak |g| over the bin of `i` (the envelope).
    pub fn bin_peak(&self, i: usize, g: impl Fn(&Outputs) -> f64) -> f64 {
        self.bin(i).iter().map(|x| g(x).abs()).fold(0.0, f64::max)
    }
}

/// Writes the reference-format CSV (columns of `shared/reference/README.md`) of the record `rec`
/// (sampled every `dt`) every `stride` samples; with a compliant driveline also `jerk_lp2`, the
/// driveline speeds and forces and the a_rp bin-RMS columns. Numbers as `{:.7e}`.
pub fn write_reference_csv(
    w: &mut impl Write,
    rec: &[Outputs],
    dt: f64,
    stride: usize,
    p: &Params,
) -> std::io::Result<()> {
    let n = rec[0].n;
    let d = Decimated::new(rec, dt, stride, p);
    let compliant = p.driveline_compliance;
    let mut head: Vec<String> = [
        "time",
        "v",
        "a",
        "jerk",
        "jerk_lp10",
        "a_rp",
        "T_m",
        "T_hyd",
        "w_sun",
        "w_carrier",
        "w_ring",
    ]
    .map(String::from)
    .to_vec();
    for pre in ["delta_s", "delta_r", "F_s", "F_r"] {
        for i in 1..=n {
            head.push(format!("{pre}{i}"));
        }
    }
    head.push("v_ref".into());
    head.push("a_rp_planet_rms".into());
    if compliant {
        for c in [
            "jerk_lp2",
            "v_fd",
            "v_hub",
            "T_hs",
            "F_x",
            "a_rp_binrms",
            "a_rp_planet_binrms",
        ] {
            head.push(c.into());
        }
    }
    writeln!(w, "{}", head.join(","))?;
    for (i, o) in d.samples() {
        let mut row = vec![
            o.t,
            o.v,
            o.a,
            o.jerk,
            d.jerk_lp10(i),
            o.a_rp,
            o.t_m,
            o.t_hyd,
            o.w_sun,
            o.w_carrier,
            o.w_ring,
        ];
        row.extend_from_slice(&o.delta_s[..n]);
        row.extend_from_slice(&o.delta_r[..n]);
        row.extend_from_slice(&o.f_s[..n]);
        row.extend_from_slice(&o.f_r[..n]);
        row.push(o.v_ref);
        row.push(o.a_rp_planet_rms);
        if compliant {
            row.extend_from_slice(&[
                d.jerk_lp2(i),
                o.v_fd,
                o.v_hub,
                o.t_hs,
                o.f_x,
                d.bin_rms(i, |x| x.a_rp),
                d.bin_rms(i, |x| x.a_rp_planet_rms),
            ]);
        }
        let s: Vec<String> = row.iter().map(|x| format!("{x:.7e}")).collect();
        writeln!(w, "{}", s.join(","))?;
    }
    w.flush()
}

/// Columns of one case of [`series`] after the time: [`SERIES_COLUMNS`]`[k]` is entry `k + 1`.
pub const SERIES_COLUMNS: [&str; 8] = [
    "dv_kmh",
    "a",
    "jerk",
    "jerk_lp10",
    "a_rp_binrms",
    "a_rp_envelope",
    "T_m",
    "T_hyd",
];

/// Time series of one run on the fine grid `dt`, decimated by 10: t, v − v_ref [km/h], a, jerk,
/// jerk_lp10, a_rp bin-RMS and bin-peak (envelope) over the bin, T_m, T_hyd.
pub fn series(rec: &[Outputs], dt: f64, p: &Params) -> Vec<[f64; 9]> {
    let d = Decimated::new(rec, dt, 10, p);
    d.samples()
        .map(|(i, o)| {
            [
                o.t,
                3.6 * (o.v - o.v_ref),
                o.a,
                o.jerk,
                d.jerk_lp10(i),
                d.bin_rms(i, |x| x.a_rp),
                d.bin_peak(i, |x| x.a_rp),
                o.t_m,
                o.t_hyd,
            ]
        })
        .collect()
}

/// CSV of several [`series`] side by side: `time` (`{:.5}`, of the first case), then the columns
/// of every case as `name:column` (`{:.6e}`), over the shortest case.
pub fn series_csv(cases: &[(String, Vec<[f64; 9]>)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("time");
    for (n, _) in cases {
        for c in SERIES_COLUMNS {
            let _ = write!(s, ",{n}:{c}");
        }
    }
    s.push('\n');
    let len = cases.iter().map(|c| c.1.len()).min().unwrap_or(0);
    for i in 0..len {
        let _ = write!(s, "{:.5}", cases[0].1[i][0]);
        for (_, v) in cases {
            for x in &v[i][1..] {
                let _ = write!(s, ",{x:.6e}");
            }
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(n: usize) -> Vec<Outputs> {
        (0..n)
            .map(|k| Outputs {
                t: k as f64 * 1e-5,
                a_rp: if k % 2 == 0 { 3.0 } else { -4.0 },
                n: 3,
                ..Default::default()
            })
            .collect()
    }

    /// Bins of the decimation: centred on the output sample, cut at the record's ends.
    #[test]
    fn bins_are_centred_and_cut_at_the_ends() {
        let rec = record(22);
        let d = Decimated::new(&rec, 1e-5, 10, &Params::reference());
        let idx: Vec<usize> = d.samples().map(|(i, _)| i).collect();
        assert_eq!(idx, [0, 10, 20]);
        assert_eq!(d.bin(0).len(), 5);
        assert_eq!(d.bin(10).len(), 10);
        assert_eq!(d.bin(10)[0].t, rec[5].t);
        assert_eq!(d.bin(20).len(), 7);
        assert_eq!(d.bin_peak(10, |x| x.a_rp), 4.0);
        assert_eq!(d.bin_rms(10, |x| x.a_rp), 12.5f64.sqrt());
    }

    #[test]
    fn reference_csv_header_and_rows() {
        let rec = record(22);
        let mut p = Params::reference();
        p.driveline_compliance = false;
        let mut buf = Vec::new();
        write_reference_csv(&mut buf, &rec, 1e-5, 10, &p).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(head.len(), 11 + 4 * 3 + 2);
        assert_eq!(head[4], "jerk_lp10");
        assert_eq!(*head.last().unwrap(), "a_rp_planet_rms");
        assert_eq!(lines.count(), 3);
    }
}
