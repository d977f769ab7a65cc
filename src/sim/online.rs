//! The online metrics of a [`Simulation`] (spec §19): their accumulator, its transition
//! starts and the samples it is fed.

use super::*;

impl Simulation {
    /// A fresh online-metric accumulator for `model` (§19), `None` if switched off. The
    /// internal scenario's transition starts at t0 (drive → regen unless T_md < 0); with
    /// shaper `external` a transition starts at every sign change of the command T_m_cmd.
    pub(super) fn fresh_online(model: &Model) -> Option<Box<OnlineMetrics>> {
        let p = &model.params;
        if !p.online_metrics {
            return None;
        }
        let external = p.shaper == ShaperKind::External;
        // the driver mode starts its transitions at its reversals (§18.2, driver_transitions)
        if model.driver.is_some() {
            return Some(Box::new(OnlineMetrics::new(
                p.jerk_lowpass_Hz,
                p.a_rp_window_sliding_s,
                Triggers {
                    at_time: None,
                    on_command_reversal: false,
                },
            )));
        }
        let kind = if model.t_md < 0.0 {
            TransitionKind::RegenToDrive
        } else {
            TransitionKind::DriveToRegen
        };
        let triggers = Triggers {
            at_time: (!external).then_some((kind, model.t0)),
            on_command_reversal: external,
        };
        Some(Box::new(OnlineMetrics::new(
            p.jerk_lowpass_Hz,
            p.a_rp_window_sliding_s,
            triggers,
        )))
    }

    /// Feeds the online metrics the outputs at (t, y): the sample of the next grid point.
    pub(super) fn online_push(
        om: &mut OnlineMetrics,
        model: &Model,
        run: &RunState,
        t: f64,
        y: &[f64],
    ) {
        let o = model.outputs_at(run, t, y);
        om.push(&Sample::from_outputs(
            &o,
            model.db_s,
            model.vehicle.wheel_radius,
        ));
    }

    /// A simulation of `params` without the online metrics (§19; `online_metrics = false`), for
    /// callers that take their own samples or none (the CLI, the optimiser, the studies): the
    /// same trajectory bits (tests/core_online.rs), without the cost of the 1e-5 s grid
    /// samples that nobody would read.
    pub fn offline(params: &Params, settings: SolverSettings) -> Result<Self, SimError> {
        let mut p = params.clone();
        p.online_metrics = false;
        Self::with_settings(&p, settings)
    }

    /// The online metrics (§19) through the last grid sample at or before the current time;
    /// `None` with `online_metrics = false`.
    pub fn online_metrics(&self) -> Option<&OnlineMetrics> {
        self.online.as_deref()
    }

    /// Replaces the automatic transition starts of the online metrics (§19.7; by default the
    /// internal scenario's at t0, or the command reversals of shaper `external`). No effect
    /// with `online_metrics = false`.
    pub fn set_transition_triggers(&mut self, triggers: Triggers) {
        if let Some(om) = self.online.as_deref_mut() {
            om.set_triggers(triggers);
        }
    }

    /// Starts a new most recent transition of `kind` at time `t` [s] in the online metrics
    /// (§19): its metrics take the grid samples at or after `t` (`t` should not lie before the
    /// current time, whose samples are taken). No effect with `online_metrics = false`.
    pub fn start_transition(&mut self, kind: TransitionKind, t: f64) {
        if let Some(om) = self.online.as_deref_mut() {
            om.start_transition(kind, t);
        }
    }
}
