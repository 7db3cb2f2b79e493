//! Per-sample bookkeeping and the run summary: one telemetry row per follower and sample (every
//! `telemetry.every`), the statistics the summary needs (settling per formation phase, overshoot,
//! saturation, triggers, observer errors), and [`Simulation::summary`].

use super::stepping::each_follower;
use super::{
    Failure, Follower, FollowerSummary, ObserverRms, Outcome, PhaseSummary, Sampled, SimStatus,
    Simulation, Summary, UnsettledReason, VehicleState, arr6,
};
use crate::core::control::ControlDiagnostics;
use crate::core::math::{Vector3, Vector6};
use crate::core::vehicle::kinematics::block_diag;
use crate::core::vehicle::lumped_disturbance_pose;
use crate::core::wide;

/// What the summary accumulates for one follower.
#[derive(Debug, Clone, Default)]
pub(super) struct Stats {
    pub(super) active_until_s: Option<f64>,
    /// Active samples with the error outside the bound it was checked against.
    pub(super) samples_outside: u64,
    /// Samples outside the bound after one inside it.
    pub(super) exits: u64,
    /// The error is outside the bound in force after the last sample (a restart puts it inside).
    pub(super) outside: bool,
    pub(super) active_samples: u64,
    pub(super) final_max: Option<[f64; 6]>,
    pub(super) max_abs_tau: [f64; 6],
    pub(super) saturated: [u64; 6],
    pub(super) triggers: [u64; 6],
    pub(super) last_trigger_t: [Option<f64>; 6],
    pub(super) min_gap: Option<f64>,
    pub(super) max_gap: Option<f64>,
    pub(super) obs_n: u64,
    pub(super) vel_sq: [f64; 6],
    pub(super) dist_sq: [f64; 6],
    pub(super) dl_sq: [f64; 6],
    pub(super) phases: Vec<Phase>,
}

/// One formation phase of one follower: from a (re)start of its performance function until the
/// next one or until it leaves the formation.
#[derive(Debug, Clone)]
pub(super) struct Phase {
    pub(super) start_s: f64,
    /// When and how it ended; None while it runs.
    pub(super) end: Option<(f64, PhaseEnd)>,
    pub(super) z0: [f64; 6],
    /// Active samples recorded in the phase.
    pub(super) samples: u64,
    pub(super) last_outside_s: Option<f64>,
    pub(super) max_overshoot: f64,
}

/// How a phase ended before the run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PhaseEnd {
    /// The follower left the formation (comm loss, or no slot after a formation change).
    LeftFormation,
    /// A reconfiguration restarted the follower's performance function.
    Reconfigured,
}

impl Phase {
    /// A phase starting at `t` from the error `z0`.
    pub(super) fn new(t: f64, z0: &Vector6) -> Self {
        Phase {
            start_s: t,
            end: None,
            z0: arr6(z0),
            samples: 0,
            last_outside_s: None,
            max_overshoot: 0.0,
        }
    }
}

impl Stats {
    /// Ends the running phase, if one runs, at `t`.
    pub(super) fn end_phase(&mut self, t: f64, how: PhaseEnd) {
        if let Some(ph) = self.phases.last_mut()
            && ph.end.is_none()
        {
            ph.end = Some((t, how));
        }
    }

    /// A new phase at `t` from the error `z0`: the running one ends as reconfigured, and the
    /// restarted bound contains the error.
    pub(super) fn restart_phase(&mut self, t: f64, z0: &Vector6) {
        self.end_phase(t, PhaseEnd::Reconfigured);
        self.phases.push(Phase::new(t, z0));
        self.outside = false;
    }

    /// The follower left the formation at `t`.
    pub(super) fn left_formation(&mut self, t: f64) {
        self.active_until_s.get_or_insert(t);
        self.end_phase(t, PhaseEnd::LeftFormation);
    }
}

/// What one follower's bookkeeping of a sample needs to know of the run.
struct SampleWindow {
    t: f64,
    settle: f64,
    final_from: f64,
    vc: Vector3,
}

impl SampleWindow {
    /// [`SampleWindow::record`] compiled for AVX2 (`core::wide`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn record_avx2(&self, f: &mut Follower) {
        self.record(f)
    }

    /// Follower `f`'s sampled state, true lumped disturbance and statistics at this sample
    /// (followers do not share any of it: the swarm's are done on threads).
    #[inline(always)]
    fn record(&self, f: &mut Follower) {
        let (t, settle, final_from, vc) = (self.t, self.settle, self.final_from, &self.vc);
        f.tau_act = f.plant.actuator_output(&f.tau_sat, t);
        let d = f.plant.external_force(t);
        let dl_true = lumped_disturbance_pose(
            &f.plant.model,
            &f.nominal,
            &f.pose,
            &f.state,
            &f.tau_sat,
            &f.tau_act,
            vc,
            &d,
        );
        f.sampled = Sampled {
            eta: arr6(&f.state.eta),
            v: arr6(&f.state.v),
            x2_hat: arr6(&f.eso.x2_hat),
            dl_hat: arr6(&f.eso.dl_hat),
            dl_true: arr6(&dl_true),
            saturated: f.plant.actuators.saturated(&f.tau_cmd),
        };
        let active = f.active();
        if active {
            let st = &mut f.stats;
            st.active_samples += 1;
            if let Some(d) = &f.diag {
                if d.bound_violation {
                    st.samples_outside += 1;
                    if !st.outside {
                        st.exits += 1;
                    }
                }
                st.outside = d.bound_violation && !d.bound_restarted;
            }
            for (count, on) in st.saturated.iter_mut().zip(f.sampled.saturated) {
                *count += u64::from(on);
            }
            for c in 0..6 {
                st.max_abs_tau[c] = st.max_abs_tau[c].max(f.tau_sat[c].abs());
                if f.triggered[c] {
                    st.triggers[c] += 1;
                    if let Some(prev) = st.last_trigger_t[c] {
                        let gap = t - prev;
                        st.min_gap = Some(st.min_gap.map_or(gap, |g| g.min(gap)));
                        st.max_gap = Some(st.max_gap.map_or(gap, |g| g.max(gap)));
                    }
                    st.last_trigger_t[c] = Some(t);
                }
            }
            if let Some(z1) = f.z1 {
                if t >= final_from {
                    let m = st.final_max.get_or_insert([0.0; 6]);
                    for c in 0..6 {
                        m[c] = m[c].max(z1[c].abs());
                    }
                }
                if let Some(ph) = st.phases.last_mut() {
                    ph.samples += 1;
                    let outside = (0..6).any(|c| z1[c].abs() > f.band[c]);
                    if outside {
                        ph.last_outside_s = Some(t);
                    }
                    for c in 0..6 {
                        if ph.z0[c].abs() > f.band[c] {
                            let over = -ph.z0[c].signum() * z1[c] / ph.z0[c].abs();
                            ph.max_overshoot = ph.max_overshoot.max(over);
                        }
                    }
                }
            }
        }
        let x2_true = block_diag(&f.pose.r, &f.pose.t) * f.state.v;
        if t >= settle {
            let st = &mut f.stats;
            st.obs_n += 1;
            for c in 0..6 {
                st.vel_sq[c] += (f.eso.x2_hat[c] - x2_true[c]).powi(2);
                st.dist_sq[c] += (f.eso.dl_hat[c] - dl_true[c]).powi(2);
                st.dl_sq[c] += dl_true[c].powi(2);
            }
        }
    }
}

impl Simulation {
    /// Telemetry row and summary statistics for sample k (state at t, command over [t, t + Ts)).
    pub(super) fn record(&mut self, k: u64, t: f64, vc: &Vector3) -> Result<(), Failure> {
        let every = self.scenario.telemetry.every as u64;
        let settle = self.scenario.telemetry.observer_settle_s;
        let final_from = self.scenario.duration_s - self.scenario.telemetry.final_window_s;
        let max_rows = self.scenario.telemetry.max_rows;
        let window = SampleWindow {
            t,
            settle,
            final_from,
            vc: *vc,
        };
        let wide = wide::available();
        each_follower(&mut self.followers, |f| {
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: the CPU has AVX2 (`core::wide::available`).
                unsafe { window.record_avx2(f) };
                return Ok(());
            }
            window.record(f);
            Ok(())
        })?;
        self.sample_t = t;
        self.sample_vc = [vc[0], vc[1], vc[2]];
        if k.is_multiple_of(every) {
            for f in &self.followers {
                if max_rows > 0
                    && self.telemetry.len() >= max_rows
                    && let Some(old) = self.telemetry.pop_front()
                {
                    self.telemetry_dropped += 1;
                    if let Some(evicted) = &mut self.evicted {
                        evicted.push(old);
                    }
                }
                let row = self.vehicle_state(f);
                self.telemetry.push_back(row);
            }
        }
        Ok(())
    }

    /// Follower `f` at the last sample run: its telemetry row, and its entry in the snapshot.
    pub(super) fn vehicle_state(&self, f: &Follower) -> VehicleState {
        let t = self.sample_t;
        let diag = f.diag.as_ref();
        let pick = |g: fn(&ControlDiagnostics) -> &Vector6| diag.map(|d| arr6(g(d)));
        let active = f.active();
        let s = &f.sampled;
        VehicleState {
            t,
            vehicle: f.id,
            eta: s.eta,
            v: s.v,
            x2_hat: s.x2_hat,
            dl_true: s.dl_true,
            dl_hat: s.dl_hat,
            z1: f.z1.map(|z| arr6(&z)),
            rho: pick(|d| &d.rho),
            lower: pick(|d| &d.lower),
            upper: pick(|d| &d.upper),
            bound_violation: diag.is_some_and(|d| d.bound_violation),
            s: pick(|d| &d.s),
            u: arr6(&f.u),
            tau_cmd: arr6(&f.tau_cmd),
            tau_act: arr6(&f.tau_act),
            saturated: s.saturated,
            triggered: f.triggered,
            parent: if active {
                self.tree.parent_of(f.id)
            } else {
                None
            },
            comm: f.comm,
            active,
            slot: f.slot,
            faulted: f.plant.actuators.faulted_at(t),
            vc: self.sample_vc,
            message_age_s: f.message_age,
        }
    }

    /// Settling of one phase: the time after its start at which every channel was back inside
    /// the band for good, or why it never was.
    fn phase_summary(&self, f: &Follower, ph: &Phase) -> PhaseSummary {
        let end_s = ph.end.map_or(self.time(), |(t, _)| t);
        let outside_at_end = match ph.last_outside_s {
            // Outside at the last sample of the phase.
            Some(last) => last + self.ts >= end_s - 1e-9,
            // No sample at all: only the starting error is known.
            None => ph.samples == 0 && (0..6).any(|c| ph.z0[c].abs() > f.band[c]),
        };
        let (settling_time_s, unsettled_reason) = if outside_at_end {
            let reason = match (ph.end, &self.status) {
                (Some((_, PhaseEnd::LeftFormation)), _) => UnsettledReason::LeftFormation,
                (Some((_, PhaseEnd::Reconfigured)), _) => UnsettledReason::Reconfigured,
                (None, SimStatus::Finished) => UnsettledReason::RunEnded,
                (None, SimStatus::Failed { .. }) => UnsettledReason::RunFailed,
                (None, SimStatus::Running) => UnsettledReason::InProgress,
            };
            (None, Some(reason))
        } else {
            let settled = ph
                .last_outside_s
                .map_or(0.0, |last| last + self.ts - ph.start_s);
            (Some(settled), None)
        };
        PhaseSummary {
            start_s: ph.start_s,
            end_s,
            settling_time_s,
            unsettled_reason,
            overshoot_percent: 100.0 * ph.max_overshoot,
        }
    }

    /// One follower's verdict: failed (the run failed on it), violated (its error left a bound),
    /// unsettled (some phase ended outside the band), or held.
    fn follower_outcome(&self, f: &Follower, phases: &[PhaseSummary]) -> Outcome {
        match &self.status {
            SimStatus::Failed { reason } if self.failed_follower == Some(f.id) => Outcome::Failed {
                reason: reason.clone(),
            },
            _ if f.stats.exits > 0 => Outcome::Violated,
            _ if phases.iter().any(|p| p.unsettled_reason.is_some()) => Outcome::Unsettled,
            _ => Outcome::Held,
        }
    }

    /// The run's verdict: failed, else the worst of its followers' (violated, unsettled, held).
    fn run_outcome(&self, followers: &[FollowerSummary]) -> Outcome {
        if let SimStatus::Failed { reason } = &self.status {
            return Outcome::Failed {
                reason: reason.clone(),
            };
        }
        let any = |o: Outcome| followers.iter().any(|f| f.outcome == o);
        if any(Outcome::Violated) {
            Outcome::Violated
        } else if any(Outcome::Unsettled) {
            Outcome::Unsettled
        } else {
            Outcome::Held
        }
    }

    /// The run summary so far (complete once the run is done).
    pub fn summary(&self) -> Summary {
        let followers: Vec<FollowerSummary> = self
            .followers
            .iter()
            .map(|f| {
                let st = &f.stats;
                let n = st.active_samples.max(1) as f64;
                let on = st.obs_n.max(1) as f64;
                let phases: Vec<PhaseSummary> = st
                    .phases
                    .iter()
                    .map(|ph| self.phase_summary(f, ph))
                    .collect();
                FollowerSummary {
                    id: f.id,
                    active_until_s: st.active_until_s,
                    bound_exits: st.exits,
                    samples_outside_bound: st.samples_outside,
                    max_abs_error_last_10s: st.final_max,
                    settling_time_s: phases.last().and_then(|p| p.settling_time_s),
                    unsettled_reason: phases.last().and_then(|p| p.unsettled_reason),
                    outcome: self.follower_outcome(f, &phases),
                    phases,
                    max_abs_tau: st.max_abs_tau,
                    saturated_fraction: st.saturated.map(|c| c as f64 / n),
                    triggers: st.triggers,
                    trigger_ratio: st.triggers.map(|c| c as f64 / n),
                    min_inter_event_s: st.min_gap,
                    max_inter_event_s: st.max_gap,
                    observer_rms_error: ObserverRms {
                        velocity: st.vel_sq.map(|s| (s / on).sqrt()),
                        disturbance: st.dist_sq.map(|s| (s / on).sqrt()),
                    },
                    disturbance_rms: st.dl_sq.map(|s| (s / on).sqrt()),
                }
            })
            .collect();
        let outcome = self.run_outcome(&followers);
        Summary {
            outcome,
            scenario: self.scenario.name.clone(),
            controller: self
                .followers
                .first()
                .map_or("none", |f| f.controller.name())
                .to_string(),
            seed: self.scenario.seed,
            duration_s: self.scenario.duration_s,
            samples: self.step,
            wall_time_s: None,
            status: self.status.clone(),
            followers,
            reconfigurations: self.reconfigurations.clone(),
            comms: self.comms_summary(),
        }
    }
}
