//! Index map of the state vector (spec §1) and the constants of the compliant driveline
//! (spec §15.2).

/// Index map of the state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Number of planets N.
    pub n: usize,
    /// Number of position coordinates (4 + N, + 1 with compliance).
    pub nq: usize,
    /// Index of ω_ref (rigid reference wheel speed).
    pub w_ref: usize,
    /// Index of the external work W.
    pub work: usize,
    /// Index of the lagged motor torque, if any.
    pub lag: Option<usize>,
    /// Index of ω_v (body speed / r_w), with compliance.
    pub body: Option<usize>,
    /// First of the four brake-actuator states [x_F, T_F, x_R, T_R] (§21.1), if any.
    pub brake: Option<usize>,
    /// The regenerative energy deficit E_def of the shaping-aware blending (§21.2, Eq. 21.5)
    /// [J], if any.
    pub deficit: Option<usize>,
    /// Total dimension.
    pub dim: usize,
}

impl Layout {
    /// e_s.
    pub const ES: usize = 0;
    /// φ_r.
    pub const PR: usize = 1;
    /// φ_c.
    pub const PC: usize = 2;
    /// e_p1 (planets follow).
    pub const EP: usize = 3;
    /// e_w (final-drive output / wheel).
    pub fn ew(&self) -> usize {
        3 + self.n
    }
    /// e_h = φ_h − φ_d (compliance only).
    pub fn eh(&self) -> usize {
        4 + self.n
    }
    /// Rate of position coordinate i.
    pub fn rate(&self, i: usize) -> usize {
        self.nq + i
    }

    /// The name of state component `i` in the spec's symbols (§1, §15, §21): `e_s`, `phi_r`,
    /// `phi_c`, `e_p1` … `e_pN`, `e_w`, `e_h`, their rates `d/dt e_s` …, `omega_ref`, `W`,
    /// `T_lag`, `omega_v`, `u` (tyre relaxation), `x_F`, `T_F`, `x_R`, `T_R`, `E_def`.
    pub fn component_name(&self, i: usize) -> String {
        let position = |q: usize| match q {
            Self::ES => "e_s".to_string(),
            Self::PR => "phi_r".to_string(),
            Self::PC => "phi_c".to_string(),
            q if q < Self::EP + self.n => format!("e_p{}", q - Self::EP + 1),
            q if q == self.ew() => "e_w".to_string(),
            _ => "e_h".to_string(),
        };
        let named = [
            (Some(self.w_ref), "omega_ref"),
            (Some(self.work), "W"),
            (self.lag, "T_lag"),
            (self.body, "omega_v"),
            (self.body.map(|b| b + 1), "u"),
            (self.deficit, "E_def"),
        ];
        if i < self.nq {
            return position(i);
        }
        if i < 2 * self.nq {
            return format!("d/dt {}", position(i - self.nq));
        }
        if let Some((_, name)) = named.iter().find(|(k, _)| *k == Some(i)) {
            return name.to_string();
        }
        match self.brake {
            Some(b) if (b..b + 4).contains(&i) => ["x_F", "T_F", "x_R", "T_R"][i - b].to_string(),
            _ => format!("y[{i}]"),
        }
    }
}

/// Constants of the compliant driveline (§15.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    /// Final-drive output inertia J_fd [kg·m²].
    pub j_fd: f64,
    /// Front hub inertia J_h [kg·m²].
    pub j_hub: f64,
    /// Body inertia J_veh = J_v − J_fd − J_h [kg·m²].
    pub j_body: f64,
    /// Half-shaft stiffness, both sides, k_hs [N·m/rad].
    pub k_hs: f64,
    /// Half-shaft damping, both sides, c_hs [N·m·s/rad].
    pub c_hs: f64,
    /// Axle slip stiffness C_κ (two tyres) [N].
    pub c_kappa: f64,
    /// Relaxation length σ [m].
    pub sigma: f64,
    /// C_κ/σ [N/m], the tyre force per unit of the slip state F_x = (C_κ/σ) u (§15.2),
    /// computed once (the same bits as the quotient taken per evaluation).
    pub kappa_over_sigma: f64,
}
