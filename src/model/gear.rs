//! Gear geometry, ISO 6336-1 mean mesh stiffness, contact-line stiffness harmonics, mesh
//! phasing, mesh damping and gear inertias (spec §3, §4.2–§4.5). All values SI.

use crate::params::{Params, StiffnessModel};
use std::f64::consts::PI;

/// Harmonics of the relative stiffness k(ξ)/k̄ − 1 = Σ_j A_j cos 2πjξ + B_j sin 2πjξ (§4.4).
#[derive(Debug, Clone, PartialEq)]
pub struct Harmonics {
    /// Cosine coefficients A_1..A_J.
    pub a: Vec<f64>,
    /// Sine coefficients B_1..B_J.
    pub b: Vec<f64>,
}

/// Everything derived from the gear-set parameters (spec §3–§4), computed once.
#[derive(Debug, Clone, PartialEq)]
pub struct GearSet {
    /// Number of planets N.
    pub n_planets: usize,
    /// Tooth numbers z_s, z_p, z_r.
    pub z_sun: f64,
    /// Planet tooth number.
    pub z_planet: f64,
    /// Ring tooth number.
    pub z_ring: f64,
    /// Transverse module m_t = m_n / cos β [m] (§3).
    pub transverse_module: f64,
    /// Transverse pressure angle α_t [rad] (§3).
    pub transverse_pressure_angle: f64,
    /// Base helix angle β_b [rad] (§3).
    pub base_helix_angle: f64,
    /// Pitch radii r_s, r_p, r_r [m] (§3).
    pub pitch_radius_sun: f64,
    /// Planet pitch radius [m].
    pub pitch_radius_planet: f64,
    /// Ring pitch radius [m].
    pub pitch_radius_ring: f64,
    /// Base radii r_bs, r_bp, r_br [m] (§3; [W21]'s "pitch radii" of Eqs. 1–7).
    pub base_radius_sun: f64,
    /// Planet base radius [m].
    pub base_radius_planet: f64,
    /// Ring base radius [m].
    pub base_radius_ring: f64,
    /// Carrier arm r_c = centre distance [m] (§3).
    pub carrier_radius: f64,
    /// Transverse base pitch p_bt [m] (§3).
    pub base_pitch: f64,
    /// Profile contact ratios ε_α of the sun–planet and ring–planet meshes (§3).
    pub contact_ratio_sp: f64,
    /// Ring–planet profile contact ratio.
    pub contact_ratio_rp: f64,
    /// Overlap ratio ε_β (§3).
    pub overlap_ratio: f64,
    /// Path of contact before / after the pitch point, sun–planet [m] (§4.4): planet-tip side, sun-tip side.
    pub path_sp: (f64, f64),
    /// Path of contact before / after the pitch point, ring–planet [m] (§4.4): ring-tip side, planet-tip side.
    pub path_rp: (f64, f64),
    /// ISO 6336-1 single stiffness c' [N/(mm·µm)], sun–planet and ring–planet (§4.3).
    pub c_prime_sp: f64,
    /// Ring–planet c' [N/(mm·µm)].
    pub c_prime_rp: f64,
    /// ISO mesh stiffness c_γα [N/(mm·µm)] (§4.3).
    pub c_gamma_alpha_sp: f64,
    /// Ring–planet c_γα [N/(mm·µm)].
    pub c_gamma_alpha_rp: f64,
    /// Mean mesh stiffness k̄_sp on the transverse LOA [N/m] (§4.3).
    pub k_mean_sp: f64,
    /// Mean mesh stiffness k̄_rp [N/m] (§4.3).
    pub k_mean_rp: f64,
    /// Contact-line harmonics (unscaled) of the sun–planet mesh (§4.4).
    pub harmonics_sp: Harmonics,
    /// Contact-line harmonics (unscaled) of the ring–planet mesh (§4.4).
    pub harmonics_rp: Harmonics,
    /// Planet angles ψ_n [rad] (§4.4).
    pub planet_angles: Vec<f64>,
    /// Sun-mesh phases γ_sn [cycles] (§4.4, Parker & Lin 2004).
    pub phase_sun: Vec<f64>,
    /// Ring-mesh phases γ_rn [cycles] (§4.4).
    pub phase_ring: Vec<f64>,
    /// Ring-to-sun phase γ_rs [cycles] (§4.4).
    pub phase_ring_sun: f64,
    /// Half backlash Δb of the sun meshes on the transverse LOA [m] (§4.2).
    pub half_backlash_sun: f64,
    /// Half backlash Δb of the ring meshes on the transverse LOA [m] (§4.2).
    pub half_backlash_ring: f64,
    /// Sun gear inertia (without rotor) [kg·m²].
    pub sun_gear_inertia: f64,
    /// Planet mass m_p [kg].
    pub planet_mass: f64,
    /// Planet inertia J_p [kg·m²].
    pub planet_inertia: f64,
    /// Ring inertia J_r [kg·m²].
    pub ring_inertia: f64,
    /// Warnings (e.g. planet angles that cannot be assembled, §4.4).
    pub warnings: Vec<String>,
}

/// inv(α) = tan α − α.
fn involute(a: f64) -> f64 {
    a.tan() - a
}

/// Inverse involute by Newton iteration.
fn inv_involute(y: f64) -> f64 {
    let mut a = (3.0 * y).cbrt().max(1e-6);
    for _ in 0..50 {
        let f = involute(a) - y;
        let d = a.tan().powi(2);
        let step = f / d.max(1e-300);
        a -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    a
}

/// ISO 6336-1 method B: 1/q'_min [N/(mm·µm)] for virtual tooth numbers z_n1 (pinion) and z_n2
/// (`f64::INFINITY` for an internal gear), profile shifts x1, x2 (§4.3).
pub fn iso_c_th(zn1: f64, zn2: f64, x1: f64, x2: f64) -> f64 {
    let inv2 = if zn2.is_finite() { 1.0 / zn2 } else { 0.0 };
    let q = 0.04723 + 0.15551 / zn1 + 0.25791 * inv2
        - 0.00635 * x1
        - 0.11654 * x1 / zn1
        - 0.00193 * x2
        - 0.24188 * x2 * inv2
        + 0.00529 * x1 * x1
        + 0.00182 * x2 * x2;
    1.0 / q
}

/// Contact-line harmonics of a helical mesh (§4.4, §16.6): k ∝ total contact-line length
/// L(ξ) of lines s = (ξ + k) p_bt − z tan β_b, s ∈ [−g_before, g_after], z ∈ [0, b].
/// Returns the first `j_max` Fourier coefficients of L/L̄ − 1 and L̄ [m].
pub fn contact_line_harmonics(
    base_pitch: f64,
    g_before: f64,
    g_after: f64,
    face_width: f64,
    base_helix: f64,
    j_max: usize,
) -> (Harmonics, f64) {
    const M: usize = 8192;
    let t = base_helix.tan();
    let cos_b = base_helix.cos();
    let mean = (g_before + g_after) * face_width / (base_pitch * cos_b);
    let length = |xi: f64| -> f64 {
        let mut total = 0.0;
        let k_lo = (-g_before / base_pitch - xi).floor() as i64 - 1;
        let k_hi = ((g_after + face_width * t) / base_pitch - xi).ceil() as i64 + 1;
        for k in k_lo..=k_hi {
            let s0 = (xi + k as f64) * base_pitch;
            let dz = if t > 0.0 {
                // -g_before <= s0 - z t <= g_after  <=>  (s0 - g_after)/t <= z <= (s0 + g_before)/t
                let z0 = ((s0 - g_after) / t).max(0.0);
                let z1 = ((s0 + g_before) / t).min(face_width);
                (z1 - z0).max(0.0)
            } else if s0 >= -g_before && s0 <= g_after {
                face_width
            } else {
                0.0
            };
            total += dz / cos_b;
        }
        total
    };
    let mut a = vec![0.0; j_max];
    let mut b = vec![0.0; j_max];
    for m in 0..M {
        let xi = m as f64 / M as f64;
        let l = length(xi) / mean;
        let (s1, c1) = (2.0 * PI * xi).sin_cos();
        let (mut c, mut s) = (c1, s1);
        for j in 0..j_max {
            a[j] += 2.0 * l * c / M as f64;
            b[j] += 2.0 * l * s / M as f64;
            let cn = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = cn;
        }
    }
    (Harmonics { a, b }, mean)
}

/// Taylor coefficients of sin r / r in r², innermost (highest degree) first: the Horner order
/// of [`sin_cos_cycles2`].
const SIN_SERIES: [f64; 9] = [
    1.0 / 355687428096000.0,
    -1.0 / 1307674368000.0,
    1.0 / 6227020800.0,
    -1.0 / 39916800.0,
    1.0 / 362880.0,
    -1.0 / 5040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
    1.0,
];

/// Taylor coefficients of cos r in r², innermost (highest degree) first.
const COS_SERIES: [f64; 9] = [
    1.0 / 20922789888000.0,
    -1.0 / 87178291200.0,
    1.0 / 479001600.0,
    -1.0 / 3628800.0,
    1.0 / 40320.0,
    -1.0 / 720.0,
    1.0 / 24.0,
    -0.5,
    1.0,
];

/// sin and cos of 2π·x for x in cycles, to ~1 ulp, without a libm call: the argument is
/// reduced exactly in cycles (x − round(4x)/4 ∈ [−1/8, 1/8]) and the Taylor series of degree
/// 17/16 is summed (truncation < 1e-17 on |2πr| ≤ π/4). Deterministic and branch-light.
#[inline(always)]
pub fn sin_cos_cycles(x: f64) -> (f64, f64) {
    sin_cos_cycles2([x, 0.0])[0]
}

/// [`sin_cos_cycles`] of two arguments at once (the sun and ring mesh phases of §4.4, on the
/// integrator's hot path): lane by lane the same operations, so each lane has the bits of the
/// scalar function, written so that the compiler evaluates both series of both arguments in
/// vector registers (the Horner chains are latency-bound; two lanes halve their instructions).
#[inline(always)]
pub fn sin_cos_cycles2(x: [f64; 2]) -> [(f64, f64); 2] {
    // round to nearest quarter cycle without libm: |x| is bounded (mesh cycles of one run)
    let qi = x.map(|x| {
        let q4 = 4.0 * x;
        if q4 >= 0.0 {
            (q4 + 0.5) as i64
        } else {
            (q4 - 0.5) as i64
        }
    });
    let r = [
        2.0 * PI * (x[0] - qi[0] as f64 * 0.25),
        2.0 * PI * (x[1] - qi[1] as f64 * 0.25),
    ];
    let r2 = [r[0] * r[0], r[1] * r[1]];
    // Horner in r², lane-wise: acc = c_k + r² acc
    let horner = |coef: &[f64; 9]| -> [f64; 2] {
        let mut acc = [coef[0]; 2];
        for &c in &coef[1..] {
            acc = [c + r2[0] * acc[0], c + r2[1] * acc[1]];
        }
        acc
    };
    let ps = horner(&SIN_SERIES);
    let pc = horner(&COS_SERIES);
    let quadrant = |qi: i64, s: f64, c: f64| match qi.rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    [
        quadrant(qi[0], r[0] * ps[0], pc[0]),
        quadrant(qi[1], r[1] * ps[1], pc[1]),
    ]
}

/// Fractional part in [0, 1).
pub fn frac(x: f64) -> f64 {
    let f = x - x.floor();
    if f >= 1.0 {
        0.0
    } else {
        f
    }
}

impl GearSet {
    /// Computes every derived gear quantity from the primary parameters.
    pub fn new(p: &Params) -> Self {
        let mm = 1e-3;
        let n = p.n_planets as usize;
        let (zs, zp, zr) = (p.z_sun as f64, p.z_planet as f64, p.z_ring as f64);
        let mn = p.normal_module_mm * mm;
        let beta = p.helix_angle_deg.to_radians();
        let an = p.normal_pressure_angle_deg.to_radians();
        let b = p.face_width_mm * mm;
        let mt = mn / beta.cos();
        let at = (an.tan() / beta.cos()).atan();
        let bb = (beta.tan() * at.cos()).atan();
        let (rs, rp, rr) = (mt * zs / 2.0, mt * zp / 2.0, mt * zr / 2.0);
        let (rbs, rbp, rbr) = (rs * at.cos(), rp * at.cos(), rr * at.cos());
        let pbt = PI * mt * at.cos();
        let (xs, xp, xr) = (
            p.profile_shift_sun,
            p.profile_shift_planet,
            p.profile_shift_ring,
        );
        // working transverse pressure angles (equal to α_t without profile shift)
        let awt_sp = inv_involute(involute(at) + 2.0 * an.tan() * (xs + xp) / (zs + zp));
        let awt_rp = inv_involute(involute(at) + 2.0 * an.tan() * (xr - xp) / (zr - zp));
        let a_sp = (rs + rp) * at.cos() / awt_sp.cos();
        let _a_rp = (rr - rp) * at.cos() / awt_rp.cos();
        // tip radii
        let ras = rs + (p.addendum_coeff + xs) * mn;
        let rap = rp + (p.addendum_coeff + xp) * mn;
        let rar = rr - (p.addendum_coeff - xr) * mn;
        // path of contact from the pitch point: planet-tip side and sun/ring-tip side
        let pitch_s = rbs * awt_sp.tan();
        let pitch_p_sp = rbp * awt_sp.tan();
        let g_planet_tip_sp = (rap * rap - rbp * rbp).sqrt() - pitch_p_sp;
        let g_sun_tip = (ras * ras - rbs * rbs).sqrt() - pitch_s;
        let pitch_p_rp = rbp * awt_rp.tan();
        let pitch_r = rbr * awt_rp.tan();
        let g_planet_tip_rp = (rap * rap - rbp * rbp).sqrt() - pitch_p_rp;
        let g_ring_tip = pitch_r - (rar * rar - rbr * rbr).sqrt();
        let eps_sp = (g_planet_tip_sp + g_sun_tip) / pbt;
        let eps_rp = (g_planet_tip_rp + g_ring_tip) / pbt;
        let eps_b = b * beta.sin() / (PI * mn);

        // ISO 6336-1 (§4.3); pinion = planet; internal ring: z_n2 -> infinity
        let zn = |z: f64| z / (bb.cos().powi(2) * beta.cos());
        let c_fac = p.iso_C_M * p.iso_C_R * p.iso_C_B * beta.cos();
        let (c_sp, c_rp) = if zp <= zs {
            (
                iso_c_th(zn(zp), zn(zs), xp, xs) * c_fac,
                iso_c_th(zn(zp), f64::INFINITY, xp, xr) * c_fac,
            )
        } else {
            (
                iso_c_th(zn(zs), zn(zp), xs, xp) * c_fac,
                iso_c_th(zn(zp), f64::INFINITY, xp, xr) * c_fac,
            )
        };
        let cga_sp = c_sp * (0.75 * eps_sp + 0.25);
        let cga_rp = c_rp * (0.75 * eps_rp + 0.25);
        // N/(mm·µm) · mm = N/µm = 1e6 N/m
        let k_sp = cga_sp * p.face_width_mm * 1e6;
        let k_rp = cga_rp * p.face_width_mm * 1e6;

        let j = match p.mesh_stiffness_model {
            StiffnessModel::ContactLine => p.mesh_harmonics as usize,
            StiffnessModel::None => 0,
        };
        let (h_sp, _) = contact_line_harmonics(pbt, g_planet_tip_sp, g_sun_tip, b, bb, j);
        // the path before the pitch point is the driven member's tip side: planet on the sun mesh,
        // ring on the ring mesh (MD power flow sun -> planet -> ring); this reproduces §4.4's table
        let (h_rp, _) = contact_line_harmonics(pbt, g_ring_tip, g_planet_tip_rp, b, bb, j);

        // planet positions and phasing (§4.4)
        let mut warnings = Vec::new();
        let angles: Vec<f64> = match &p.planet_angles_deg {
            Some(a) => a.iter().map(|d| d.to_radians()).collect(),
            None => (0..n).map(|i| 2.0 * PI * i as f64 / n as f64).collect(),
        };
        for (i, &psi) in angles.iter().enumerate() {
            let m = (zs + zr) * psi / (2.0 * PI);
            if (m - m.round()).abs() > 1e-3 {
                warnings.push(format!(
                    "planet {} at {:.4} deg cannot be assembled: (z_s + z_r) psi / 2pi = {:.4} is not an integer \
                     (nearest assemblable angle {:.4} deg); running it anyway",
                    i + 1,
                    psi.to_degrees(),
                    m,
                    (m.round() * 360.0 / (zs + zr))
                ));
            }
        }
        let phase_sun: Vec<f64> = angles
            .iter()
            .map(|&psi| frac(zs * psi / (2.0 * PI)))
            .collect();
        let phase_ring: Vec<f64> = angles
            .iter()
            .map(|&psi| frac(-zr * psi / (2.0 * PI)))
            .collect();

        // backlash (§4.2): half backlash along the transverse LOA
        let db = p.backlash_normal_total_mm * mm / (2.0 * bb.cos());
        let half_backlash_sun = p.backlash_sun_half_loa_m.unwrap_or(db);
        let half_backlash_ring = p.backlash_ring_half_loa_m.unwrap_or(db);

        // inertias: solid annuli of face b, pitch radius as effective outer radius
        let rho = p.steel_density_kg_per_m3;
        let annulus_j = |ro: f64, ri: f64| 0.5 * rho * PI * b * (ro.powi(4) - ri.powi(4));
        let sun_gear_inertia = annulus_j(rs, p.sun_bore_radius_mm * mm);
        let rpb = p.planet_bore_radius_mm * mm;
        let planet_mass = rho * PI * b * (rp * rp - rpb * rpb);
        let planet_inertia = annulus_j(rp, rpb);
        let ring_inertia = annulus_j(p.ring_outer_radius_mm * mm, rr);

        GearSet {
            n_planets: n,
            z_sun: zs,
            z_planet: zp,
            z_ring: zr,
            transverse_module: mt,
            transverse_pressure_angle: at,
            base_helix_angle: bb,
            pitch_radius_sun: rs,
            pitch_radius_planet: rp,
            pitch_radius_ring: rr,
            base_radius_sun: rbs,
            base_radius_planet: rbp,
            base_radius_ring: rbr,
            carrier_radius: a_sp,
            base_pitch: pbt,
            contact_ratio_sp: eps_sp,
            contact_ratio_rp: eps_rp,
            overlap_ratio: eps_b,
            path_sp: (g_planet_tip_sp, g_sun_tip),
            path_rp: (g_ring_tip, g_planet_tip_rp),
            c_prime_sp: c_sp,
            c_prime_rp: c_rp,
            c_gamma_alpha_sp: cga_sp,
            c_gamma_alpha_rp: cga_rp,
            k_mean_sp: k_sp,
            k_mean_rp: k_rp,
            harmonics_sp: h_sp,
            harmonics_rp: h_rp,
            planet_angles: angles,
            phase_sun,
            phase_ring,
            phase_ring_sun: p.ring_sun_phase_cycles,
            half_backlash_sun,
            half_backlash_ring,
            sun_gear_inertia,
            planet_mass,
            planet_inertia,
            ring_inertia,
            warnings,
        }
    }

    /// Sun → carrier ratio with the ring held, 1 + z_r/z_s (§3).
    pub fn ratio_sun_to_carrier(&self) -> f64 {
        1.0 + self.z_ring / self.z_sun
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamFile;

    fn close(name: &str, got: f64, want: f64, rel: f64) {
        assert!(
            ((got - want) / want).abs() <= rel,
            "{name}: got {got}, want {want} (rel {:.2e})",
            ((got - want) / want).abs()
        );
    }

    /// Every `derived_*` key of the reference TOML, recomputed (1e-3 relative).
    #[test]
    fn derived_geometry_and_stiffness_match_toml() {
        let f = ParamFile::parse(crate::params::REFERENCE_TOML).unwrap();
        let g = GearSet::new(&f.params);
        let d = |k: &str| f.derived[k];
        let r = 1e-3;
        close(
            "m_t",
            g.transverse_module * 1e3,
            d("derived_transverse_module_mm"),
            r,
        );
        close(
            "alpha_t",
            g.transverse_pressure_angle.to_degrees(),
            d("derived_transverse_pressure_angle_deg"),
            r,
        );
        close(
            "beta_b",
            g.base_helix_angle.to_degrees(),
            d("derived_base_helix_angle_deg"),
            r,
        );
        close(
            "r_s",
            g.pitch_radius_sun * 1e3,
            d("derived_pitch_radius_sun_mm"),
            r,
        );
        close(
            "r_p",
            g.pitch_radius_planet * 1e3,
            d("derived_pitch_radius_planet_mm"),
            r,
        );
        close(
            "r_r",
            g.pitch_radius_ring * 1e3,
            d("derived_pitch_radius_ring_mm"),
            r,
        );
        close(
            "r_bs",
            g.base_radius_sun * 1e3,
            d("derived_base_radius_sun_mm"),
            r,
        );
        close(
            "r_bp",
            g.base_radius_planet * 1e3,
            d("derived_base_radius_planet_mm"),
            r,
        );
        close(
            "r_br",
            g.base_radius_ring * 1e3,
            d("derived_base_radius_ring_mm"),
            r,
        );
        close(
            "r_c",
            g.carrier_radius * 1e3,
            d("derived_center_distance_mm"),
            r,
        );
        close(
            "p_bt",
            g.base_pitch * 1e3,
            d("derived_transverse_base_pitch_mm"),
            r,
        );
        close(
            "eps_sp",
            g.contact_ratio_sp,
            d("derived_contact_ratio_profile_sp"),
            r,
        );
        close(
            "eps_rp",
            g.contact_ratio_rp,
            d("derived_contact_ratio_profile_rp"),
            r,
        );
        close(
            "eps_b",
            g.overlap_ratio,
            d("derived_contact_ratio_overlap"),
            r,
        );
        close(
            "ratio",
            g.ratio_sun_to_carrier(),
            d("derived_ratio_sun_to_carrier"),
            r,
        );
        close(
            "c_ga_sp",
            g.c_gamma_alpha_sp,
            d("derived_c_gamma_alpha_sp_N_per_mm_um"),
            r,
        );
        close(
            "c_ga_rp",
            g.c_gamma_alpha_rp,
            d("derived_c_gamma_alpha_rp_N_per_mm_um"),
            r,
        );
        close("k_sp", g.k_mean_sp, d("derived_k_mean_sp_N_per_m"), r);
        close("k_rp", g.k_mean_rp, d("derived_k_mean_rp_N_per_m"), r);
        close(
            "db",
            g.half_backlash_sun * 1e3,
            d("derived_half_backlash_transverse_loa_mm"),
            r,
        );
        close(
            "J_sun",
            g.sun_gear_inertia,
            d("derived_sun_gear_inertia_kg_m2"),
            r,
        );
        close(
            "J_s",
            g.sun_gear_inertia + f.params.motor_rotor_inertia_kg_m2,
            d("derived_sun_total_inertia_kg_m2"),
            r,
        );
        close("m_p", g.planet_mass, d("derived_planet_mass_kg"), r);
        close(
            "J_p",
            g.planet_inertia,
            d("derived_planet_inertia_kg_m2"),
            r,
        );
        close("J_r", g.ring_inertia, d("derived_ring_inertia_kg_m2"), r);
        // ISO c' of the spec table (§4.3)
        close("c'_sp", g.c_prime_sp, 13.27, 2e-3);
        close("c'_rp", g.c_prime_rp, 14.22, 2e-3);
    }

    /// The normative harmonic table of §4.4 (to its printed 5 decimals).
    #[test]
    fn contact_line_harmonics_match_spec_table() {
        let g = GearSet::new(&crate::params::Params::reference());
        let a_sp = [0.01643, 0.00549, -0.00256];
        let b_sp = [-0.00044, -0.00029, 0.00021];
        let a_rp = [0.00608, -0.00294, -0.00370];
        let b_rp = [-0.00908, -0.00713, -0.00074];
        for j in 0..3 {
            assert!(
                (g.harmonics_sp.a[j] - a_sp[j]).abs() < 6e-6,
                "A_sp{}: {:?}",
                j + 1,
                g.harmonics_sp
            );
            assert!(
                (g.harmonics_sp.b[j] - b_sp[j]).abs() < 6e-6,
                "B_sp{}: {:?}",
                j + 1,
                g.harmonics_sp
            );
            assert!(
                (g.harmonics_rp.a[j] - a_rp[j]).abs() < 6e-6,
                "A_rp{}: {:?}",
                j + 1,
                g.harmonics_rp
            );
            assert!(
                (g.harmonics_rp.b[j] - b_rp[j]).abs() < 6e-6,
                "B_rp{}: {:?}",
                j + 1,
                g.harmonics_rp
            );
        }
    }

    /// The scalar series as first written (nested Horner, one argument): the two-lane form
    /// must keep its bits (the trajectories' bits, issue 12).
    fn sin_cos_nested(x: f64) -> (f64, f64) {
        let q4 = 4.0 * x;
        let qi = if q4 >= 0.0 {
            (q4 + 0.5) as i64
        } else {
            (q4 - 0.5) as i64
        };
        let r = 2.0 * PI * (x - qi as f64 * 0.25);
        let r2 = r * r;
        let s = r
            * (1.0
                + r2 * (-1.0 / 6.0
                    + r2 * (1.0 / 120.0
                        + r2 * (-1.0 / 5040.0
                            + r2 * (1.0 / 362880.0
                                + r2 * (-1.0 / 39916800.0
                                    + r2 * (1.0 / 6227020800.0
                                        + r2 * (-1.0 / 1307674368000.0
                                            + r2 * (1.0 / 355687428096000.0)))))))));
        let c = 1.0
            + r2 * (-0.5
                + r2 * (1.0 / 24.0
                    + r2 * (-1.0 / 720.0
                        + r2 * (1.0 / 40320.0
                            + r2 * (-1.0 / 3628800.0
                                + r2 * (1.0 / 479001600.0
                                    + r2 * (-1.0 / 87178291200.0
                                        + r2 * (1.0 / 20922789888000.0))))))));
        match qi.rem_euclid(4) {
            0 => (s, c),
            1 => (c, -s),
            2 => (-s, -c),
            _ => (-c, s),
        }
    }

    #[test]
    fn two_lane_sin_cos_has_the_bits_of_the_nested_series() {
        let mut x = -1234.5678f64;
        while x < 1234.5678 {
            let y = 0.37 - 0.61 * x;
            let [a, b] = sin_cos_cycles2([x, y]);
            for (got, want) in [(a, sin_cos_nested(x)), (b, sin_cos_nested(y))] {
                assert_eq!(got.0.to_bits(), want.0.to_bits(), "sin at {x}, {y}");
                assert_eq!(got.1.to_bits(), want.1.to_bits(), "cos at {x}, {y}");
            }
            assert_eq!(sin_cos_cycles(x), sin_cos_nested(x));
            x += 0.0123457;
        }
    }

    #[test]
    fn fast_sin_cos_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in -20000..20000 {
            let x = i as f64 * 0.0123456789 + 1e-3;
            let (s, c) = sin_cos_cycles(x);
            let (s0, c0) = (2.0 * PI * x).sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        // libm itself carries the rounding of 2πx (|2πx| up to 1.6e3): compare to 1e-12
        assert!(worst < 1e-12, "{worst:e}");
        for x in [0.0, 0.125, 0.25, 0.5, -0.25, 0.75, 1.0] {
            let (s, c) = sin_cos_cycles(x);
            assert!((s * s + c * c - 1.0).abs() < 4e-16);
        }
    }

    #[test]
    fn contact_line_mean_is_eps_alpha_b_over_cos() {
        // mean of L over a cycle equals eps_alpha * b / cos(beta_b)
        let (h, mean) = contact_line_harmonics(6.1e-3, 4.0e-3, 5.8e-3, 45e-3, 0.25, 0);
        assert!(h.a.is_empty());
        let want = (4.0e-3 + 5.8e-3) / 6.1e-3 * 45e-3 / 0.25f64.cos();
        assert!((mean - want).abs() < 1e-15);
    }

    #[test]
    fn sequential_phasing_and_assembly_warning() {
        let g = GearSet::new(&crate::params::Params::reference());
        for (n, want) in [0.0, 0.25, 0.5, 0.75].iter().enumerate() {
            assert!((g.phase_sun[n] - want).abs() < 1e-12);
            assert!((g.phase_ring[n] - want).abs() < 1e-12);
        }
        assert!(g.warnings.is_empty());
        let mut p = crate::params::Params::reference();
        p.n_planets = 3;
        let g3 = GearSet::new(&p);
        assert_eq!(g3.warnings.len(), 2, "{:?}", g3.warnings);
        p.planet_angles_deg = Some(vec![0.0, 360.0 * 57.0 / 172.0, 360.0 * 115.0 / 172.0]);
        let g3 = GearSet::new(&p);
        assert!(g3.warnings.is_empty(), "{:?}", g3.warnings);
    }
}
