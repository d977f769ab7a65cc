//! Linear modal analysis (spec §10, §15.5) with nalgebra: undamped natural frequencies and
//! mode shapes of the torsional model (mean mesh stiffness, backlash closed, absolute
//! coordinates [s, r, c, p1..pN, w]), and damped modes from the eigenvalues of the full
//! right-hand side's Jacobian at the loaded MD state (needed for the compliant driveline).

use super::{Layout, Model, Outputs, RunState};
use crate::params::{ParamError, Params, ShaperKind, StiffnessModel};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::Serialize;
use std::f64::consts::PI;

/// One undamped natural frequency with its multiplicity and a representative mode shape.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// Frequency [Hz].
    pub f_hz: f64,
    /// Number of (numerically) coincident eigenvalues.
    pub multiplicity: usize,
    /// Type: "rigid", "planet" (sun, ring, carrier, wheel at rest) or "rotational".
    pub kind: String,
    /// Mode shape (absolute angles [s, r, c, p1..pN, w], mass-normalised) of the first of the group.
    pub shape: Vec<f64>,
}

/// A damped mode from the Jacobian eigenvalues.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampedMode {
    /// Frequency |λ|/2π [Hz].
    pub f_hz: f64,
    /// Damping ratio −Re λ/|λ|.
    pub zeta: f64,
    /// Multiplicity (coincident pairs).
    pub multiplicity: usize,
}

/// Mass and stiffness matrices in absolute coordinates [s, r, c, p1..pN, w] (§5, §10).
pub fn mass_stiffness(m: &Model) -> (DVector<f64>, DMatrix<f64>) {
    let n = m.layout.n;
    let dof = 4 + n;
    let (s, r, c, w) = (0, 1, 2, 3 + n);
    let mut mass = DVector::zeros(dof);
    mass[s] = m.j_sun;
    mass[r] = m.j_ring;
    mass[c] = m.j_carrier;
    for i in 0..n {
        mass[3 + i] = m.j_planet;
    }
    mass[w] = m.j_wheel;
    let mut k = DMatrix::zeros(dof, dof);
    let mut add = |g: &[(usize, f64)], kk: f64| {
        for &(i, gi) in g {
            for &(j, gj) in g {
                k[(i, j)] += kk * gi * gj;
            }
        }
    };
    for i in 0..n {
        let p = 3 + i;
        // δ_sn = r_bs φ_s + r_bp φ_pn − (r_bs + r_bp) φ_c
        add(&[(s, m.r_bs), (p, m.r_bp), (c, -(m.r_bs + m.r_bp))], m.k_sp);
        // δ_rn = r_br φ_r − r_bp φ_pn − (r_br − r_bp) φ_c
        add(
            &[(r, m.r_br), (p, -m.r_bp), (c, -(m.r_br - m.r_bp))],
            m.k_rp,
        );
    }
    add(&[(r, 1.0)], m.k_b1);
    add(&[(c, 1.0), (w, -m.i0)], m.k_w);
    (mass, k)
}

/// Groups sorted frequencies that agree to `rel` into multiplicities.
fn group(freqs: &[(f64, Vec<f64>)], rel: f64, n: usize) -> Vec<Mode> {
    let mut out: Vec<Mode> = Vec::new();
    for (f, shape) in freqs {
        if let Some(last) = out.last_mut() {
            let tol = rel * last.f_hz.max(1.0);
            if (f - last.f_hz).abs() <= tol {
                last.multiplicity += 1;
                continue;
            }
        }
        // planet mode: sun, ring, carrier, wheel at rest
        let central = [0, 1, 2, 3 + n]
            .iter()
            .map(|&i| shape[i].abs())
            .fold(0.0, f64::max);
        let planets = (0..n).map(|i| shape[3 + i].abs()).fold(0.0, f64::max);
        let kind = if *f < 1e-3 {
            "rigid"
        } else if planets > 0.0 && central < 1e-6 * planets {
            "planet"
        } else {
            "rotational"
        };
        out.push(Mode {
            f_hz: *f,
            multiplicity: 1,
            kind: kind.to_string(),
            shape: shape.clone(),
        });
    }
    out
}

/// Undamped natural frequencies (mean stiffness, backlash closed, no damping), with
/// multiplicities (§10). The model's stiffness fluctuation and backlash do not enter.
pub fn natural_modes(m: &Model) -> Vec<Mode> {
    let (mass, k) = mass_stiffness(m);
    let dof = mass.len();
    let inv_sqrt = mass.map(|x| 1.0 / x.sqrt());
    let mut a = k.clone();
    for i in 0..dof {
        for j in 0..dof {
            a[(i, j)] *= inv_sqrt[i] * inv_sqrt[j];
        }
    }
    let eig = SymmetricEigen::new(a);
    let mut pairs: Vec<(f64, Vec<f64>)> = (0..dof)
        .map(|i| {
            let lam = eig.eigenvalues[i].max(0.0);
            let shape: Vec<f64> = (0..dof)
                .map(|j| eig.eigenvectors[(j, i)] * inv_sqrt[j])
                .collect();
            (lam.sqrt() / (2.0 * PI), shape)
        })
        .collect();
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    group(&pairs, 1e-7, m.layout.n)
}

/// Closed-form planet-mode frequency √(r_bp²(k̄_sp + k̄_rp)/J_p)/2π (Lin & Parker 1999).
pub fn planet_mode_closed_form(m: &Model) -> f64 {
    (m.r_bp * m.r_bp * (m.k_sp + m.k_rp) / m.j_planet).sqrt() / (2.0 * PI)
}

/// Damped modes: eigenvalues of the central-difference Jacobian of the right-hand side at the
/// quasi-static MD state, mean stiffness, bookkeeping states (φ_c, ω_ref, W) removed (§15.5).
pub fn damped_modes(params: &Params) -> Result<Vec<DampedMode>, ParamError> {
    let mut p = params.clone();
    p.mesh_stiffness_model = StiffnessModel::None;
    let m = Model::new(&p)?;
    let l = m.layout;
    let y0 = m.initial_state();
    let keep: Vec<usize> = (0..l.dim)
        .filter(|&i| i != Layout::PC && i != l.w_ref && i != l.work)
        .collect();
    let nk = keep.len();
    let mut jac = DMatrix::zeros(nk, nk);
    let mut fp = vec![0.0; l.dim];
    let mut fm = vec![0.0; l.dim];
    let mut it = Outputs::default();
    let run = RunState::initial(&m);
    let t = 0.5 * p.transition_time_s;
    for (cj, &j) in keep.iter().enumerate() {
        let h = 1e-7 * (1.0 + y0[j].abs()) * if j < l.nq { 1e-3 } else { 1.0 };
        let mut y = y0.clone();
        y[j] += h;
        m.eval::<true>(&run, t, t, &y, &mut fp, &mut it);
        y[j] = y0[j] - h;
        m.eval::<true>(&run, t, t, &y, &mut fm, &mut it);
        for (ci, &i) in keep.iter().enumerate() {
            jac[(ci, cj)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    let ev = jac.complex_eigenvalues();
    let mut modes: Vec<DampedMode> = Vec::new();
    let mut list: Vec<(f64, f64)> = ev
        .iter()
        .filter(|z| z.im > 1e-6)
        .map(|z| (z.norm() / (2.0 * PI), -z.re / z.norm()))
        .collect();
    list.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (f, z) in list {
        if let Some(last) = modes.last_mut() {
            if (f - last.f_hz).abs() <= 1e-5 * last.f_hz {
                last.multiplicity += 1;
                continue;
            }
        }
        modes.push(DampedMode {
            f_hz: f,
            zeta: z,
            multiplicity: 1,
        });
    }
    Ok(modes)
}

/// First oscillatory driveline mode (f_n [Hz], ζ) of the parameters with the conventional step
/// (damped modes of the Jacobian, spec §15.5; the paper set's 174 Hz mode of §10 likewise):
/// the design mode of the input-shaped ramp when `zv_freq_Hz` = 0. An error, not a silent
/// default, when the analysis finds no oscillatory mode.
pub fn first_driveline_mode(params: &Params) -> Result<(f64, f64), ParamError> {
    let mut q = params.clone();
    q.shaper = ShaperKind::Conventional;
    damped_modes(&q)?
        .iter()
        .find(|m| m.f_hz > 0.1)
        .map(|m| (m.f_hz, m.zeta))
        .ok_or_else(|| ParamError::OutOfRange {
            key: "zv_freq_Hz".into(),
            value: format!("{}", params.zv_freq_Hz),
            allowed: "> 0 Hz: the modal analysis found no oscillatory driveline mode to \
                      design the input-shaped ramp at (spec §15.5)"
                .into(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// §10 table for N = 4 and the planet group of multiplicity N − 1 at the closed form.
    #[test]
    fn reference_modes_n4() {
        let m = Model::new(&Params::reference()).unwrap();
        let modes = natural_modes(&m);
        let want = [
            (0.0, 1),
            (174.089, 1),
            (569.18, 1),
            (6646.33, 1),
            (10805.0, 3),
            (11806.7, 1),
        ];
        assert_eq!(modes.len(), want.len(), "{modes:?}");
        for (md, (f, mult)) in modes.iter().zip(want) {
            assert_eq!(md.multiplicity, mult, "{md:?}");
            if f > 0.0 {
                assert!((md.f_hz - f).abs() / f < 1e-3, "{} vs {}", md.f_hz, f);
            } else {
                assert!(md.f_hz < 1e-3);
            }
        }
        assert_eq!(modes[4].kind, "planet");
        assert!((modes[4].f_hz - planet_mode_closed_form(&m)).abs() / modes[4].f_hz < 1e-9);
    }
}
