//! The sample's two stages: control of every follower in tree order, parents first (MODEL §5),
//! then plant and observer integrated together over the sample with n_sub RK4 sub-steps under
//! the held command (MODEL §7), shared among threads for large swarms (the followers do not
//! interact within a sample, so the result does not depend on it).

use std::ops::Range;

use rayon::prelude::*;

use super::{Failure, Follower, Simulation, TriggerFiring, follower_error};
use crate::core::control::FollowerSignals;
use crate::core::error::SimError;
use crate::core::formation::{LEADER, formation_error};
use crate::core::integrate::rk4_step;
use crate::core::math::{Vector3, Vector6};
use crate::core::observer::{EsoParams, EsoPowers, EsoState, LANE_OBSERVERS};
use crate::core::scenario::LostBehaviour;
use crate::core::vehicle::PlantState;
use crate::core::vehicle::kinematics::Pose;

/// Plant and observer of one follower, integrated as one state so they share each stage's pose.
#[derive(Clone, Copy)]
struct OdeState {
    plant: PlantState,
    eso: EsoState,
}

impl std::ops::Add for OdeState {
    type Output = OdeState;
    #[inline]
    fn add(self, o: OdeState) -> OdeState {
        OdeState {
            plant: self.plant + o.plant,
            eso: self.eso + o.eso,
        }
    }
}

impl std::ops::Mul<f64> for OdeState {
    type Output = OdeState;
    #[inline]
    fn mul(self, k: f64) -> OdeState {
        OdeState {
            plant: self.plant * k,
            eso: self.eso * k,
        }
    }
}

impl Simulation {
    /// Control at sample time `t`: the held command of every follower.
    pub(super) fn control(&mut self, t: f64) -> Result<(), Failure> {
        let (eta_d, eta_d_dot, eta_d_ddot) = self.leader.evaluate(t);
        // Control in tree order, parents first (MODEL §5), then the vehicles out of formation.
        let leader = (eta_d, eta_d_dot, eta_d_ddot);
        // What each follower's control needs of its own state alone, on threads for a swarm:
        // its pose and, in formation, the nominal model's F and G there.
        let wide = crate::core::wide::available();
        each_follower(&mut self.followers, |f| {
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: the CPU has AVX2 (`core::wide::available`).
                unsafe { f.prepare_control_avx2() };
                return Ok(());
            }
            f.prepare_control();
            Ok(())
        })?;
        // Tree order is breadth first, so each level of the tree is a run of `order` whose
        // followers need only the levels above: a wide level is shared among threads, every
        // follower computing exactly what it would in the serial loop.
        let parallel = self.followers.len() >= PARALLEL_FOLLOWERS && !serial_control_forced();
        for level in 0..self.levels.len() {
            let members = self.levels[level].members.clone();
            if parallel && members.len() >= PARALLEL_LEVEL {
                let refs: Vec<ParentReference> = members
                    .clone()
                    .map(|oi| self.parent_reference(self.order[oi], t, &leader))
                    .collect();
                let by_index = &self.levels[level].by_index;
                let ts = self.ts;
                let mut outcomes: Vec<(usize, Result<(), Failure>)> =
                    pick_mut(&mut self.followers, by_index.iter().map(|&(i, _)| i))
                        .into_par_iter()
                        .zip(by_index.par_iter())
                        .map(|(f, &(_, pos))| (pos, control_follower(f, t, ts, &refs[pos])))
                        .collect();
                outcomes.sort_unstable_by_key(|&(pos, _)| pos);
                // In tree order, as the serial loop: each age is counted, and the first
                // failure is the one reported.
                for ((_, outcome), (oi, r)) in outcomes.into_iter().zip(members.zip(&refs)) {
                    if let Some(age) = r.age {
                        self.note_message_age(self.order[oi], age);
                    }
                    outcome?;
                }
            } else {
                for oi in members {
                    let i = self.order[oi];
                    let r = self.parent_reference(i, t, &leader);
                    if let Some(age) = r.age {
                        self.note_message_age(i, age);
                    }
                    control_follower(&mut self.followers[i], t, self.ts, &r)?;
                }
            }
        }
        let lost = self.scenario.reconfiguration.lost_behaviour;
        for f in self.followers.iter_mut().filter(|f| !f.active()) {
            if let Some(e) = f.pose_error.take() {
                return Err(follower_error(f.id, e));
            }
            f.triggered = [false; 6];
            f.z1 = None;
            f.diag = None;
            f.message_age = None;
            if lost == LostBehaviour::Drift {
                f.tau_cmd = Vector6::zeros();
            }
            f.tau_sat = f.plant.actuators.saturate(&f.tau_cmd);
        }
        self.fired.extend(
            self.followers
                .iter()
                .filter(|f| f.triggered.contains(&true))
                .map(|f| TriggerFiring {
                    vehicle: f.id,
                    channels: f.triggered,
                }),
        );
        Ok(())
    }

    /// What follower `i` is measured against at `t` (eq. 15-16): its parent's pose, rate,
    /// acceleration estimate and slot, or the virtual leader's `(eta_d, eta_d_dot,
    /// eta_d_ddot)` at the origin of the slot frame. Over the acoustic channel these come from
    /// the newest message received, whose age is the last value; on the ideal channel they
    /// are the parent's own, and the age is `None`.
    pub(super) fn parent_reference(
        &self,
        i: usize,
        t: f64,
        leader: &(Vector6, Vector6, Vector6),
    ) -> ParentReference {
        let parent_index = self.parent_index.get(i).copied().flatten();
        let parent = parent_index.map_or(LEADER, |pi| self.followers[pi].id);
        if let Some((eta, rate, accel, slot, age)) = self.received_parent(i, parent_index, t) {
            return ParentReference {
                parent,
                eta,
                rate,
                accel,
                slot,
                age: Some(age),
            };
        }
        let Some(pi) = parent_index else {
            return ParentReference {
                parent,
                eta: leader.0,
                rate: leader.1,
                accel: leader.2,
                slot: [0.0; 3],
                age: None,
            };
        };
        let p = &self.followers[pi];
        ParentReference {
            parent,
            eta: p.state.eta,
            rate: p.eso.x2_hat,
            accel: p.accel_est,
            slot: p.slot.unwrap_or([0.0; 3]),
            age: None,
        }
    }

    /// Plant and observer of every follower from `t` to `t + Ts` under the held commands and the
    /// current `vc` (m/s, NED) held over the sample.
    pub(super) fn integrate(&mut self, t: f64, vc: &Vector3) -> Result<(), Failure> {
        let vc = *vc;
        let n_sub = self.scenario.n_sub;
        let (h, eso_params, eso_powers) = (self.h, &self.eso_params, &self.eso_powers);
        let wide = crate::core::wide::available();
        match self.multirate.as_ref() {
            Some(grid) => each_group(&mut self.followers, |group, keep_after_failure| {
                grid.integrate_group(wide, group, t, eso_params, &vc, keep_after_failure)
            }),
            None => each_follower(&mut self.followers, |f| {
                integrate_coupled(wide, f, t, h, n_sub, eso_params, eso_powers, &vc)
            }),
        }
    }
}

/// What a follower is controlled against (`Simulation::parent_reference`).
pub(super) struct ParentReference {
    /// The parent's id, `LEADER` for the virtual leader.
    pub parent: u32,
    /// Its pose `x1`, m and rad.
    pub eta: Vector6,
    /// Its earth-frame rate `x2`.
    pub rate: Vector6,
    /// Its acceleration estimate of this sample.
    pub accel: Vector6,
    /// Its slot in the formation frame, m.
    pub slot: [f64; 3],
    /// The age of the message it came in, s; `None` on the ideal channel.
    pub age: Option<f64>,
}

/// One level of the tree, kept with it (`Simulation::set_tree`).
pub(super) struct TreeLevel {
    /// Its positions in the tree order (breadth first: a level is a run of it).
    members: Range<usize>,
    /// `(follower index, position in the level)`, ascending by index: the order in which its
    /// followers are borrowed at once when the level is shared among threads.
    by_index: Vec<(usize, usize)>,
}

impl TreeLevel {
    /// The levels of a breadth-first `order` (follower indices), given each follower's parent.
    pub(super) fn of(order: &[usize], parent_index: &[Option<usize>]) -> Vec<TreeLevel> {
        let mut depth = vec![0usize; parent_index.len()];
        for &i in order {
            depth[i] = parent_index[i].map_or(0, |p| depth[p] + 1);
        }
        let mut start = 0;
        order
            .chunk_by(|&a, &b| depth[a] == depth[b])
            .map(|run| {
                let members = start..start + run.len();
                start = members.end;
                let mut by_index: Vec<(usize, usize)> =
                    run.iter().enumerate().map(|(pos, &i)| (i, pos)).collect();
                by_index.sort_unstable();
                TreeLevel { members, by_index }
            })
            .collect()
    }
}

/// Levels of the tree narrower than this are controlled serially even in a large swarm: a
/// fork-join costs about as much as ten followers' control (at 8, the ten-wide levels of a
/// 100-follower grid ran 10 % slower shared than serial).
const PARALLEL_LEVEL: usize = 16;

/// One follower's control at `t` against `r` (the loop body of `Simulation::control`).
#[inline(always)]
fn control_follower(f: &mut Follower, t: f64, ts: f64, r: &ParentReference) -> Result<(), Failure> {
    f.message_age = r.age;
    if let Some(e) = f.pose_error.take() {
        return Err(follower_error(f.id, e));
    }
    let slot = f.slot.unwrap_or([0.0; 3]);
    let z1 = formation_error(&f.state.eta, &slot, &r.eta, &r.slot);
    let z2 = f.eso.x2_hat - r.rate;
    let (f_hat, g) = (f.model_f, f.model_g);
    let signals = FollowerSignals {
        t,
        z1,
        z2,
        f: f_hat,
        g,
        dl_hat: f.eso.dl_hat,
        parent_accel: r.accel,
        a_id: 1.0,
    };
    let out = f
        .controller
        .compute(&signals, ts)
        .map_err(|e| follower_error(f.id, e))?;
    f.tau_cmd = out.tau_cmd;
    f.u = out.u;
    f.triggered = out.triggered;
    f.tau_sat = f.plant.actuators.saturate(&f.tau_cmd);
    f.accel_est = f_hat + g * f.tau_sat + f.eso.dl_hat;
    f.z1 = Some(z1);
    f.diag = Some(out.diag);
    Ok(())
}

/// True in tests that compare the serial control loop with the level-parallel one.
#[inline(always)]
fn serial_control_forced() -> bool {
    #[cfg(test)]
    if tests::SERIAL_CONTROL.load(std::sync::atomic::Ordering::Relaxed) {
        return true;
    }
    false
}

/// `followers[i]` for each of the ascending, distinct `indices`, mutably at once.
fn pick_mut(
    mut followers: &mut [Follower],
    indices: impl ExactSizeIterator<Item = usize>,
) -> Vec<&mut Follower> {
    let mut out = Vec::with_capacity(indices.len());
    let mut offset = 0;
    for i in indices {
        let (f, rest) = std::mem::take(&mut followers)[i - offset..]
            .split_first_mut()
            .expect("a follower index in range");
        out.push(f);
        followers = rest;
        offset = i + 1;
    }
    out
}

/// One follower over the sample under the coupled scheme, by the AVX2 copy of the integration
/// when `wide` (the CPU has it), else by the SSE2 copy.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn integrate_coupled(
    wide: bool,
    f: &mut Follower,
    t: f64,
    h: f64,
    n_sub: u32,
    eso_params: &EsoParams,
    powers: &EsoPowers,
    vc: &Vector3,
) -> Result<(), Failure> {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` is only true when the CPU has AVX2 (`core::wide::available`).
        return unsafe { integrate_follower_avx2(f, t, h, n_sub, eso_params, powers, vc) };
    }
    let _ = wide;
    integrate_follower(f, t, h, n_sub, eso_params, powers, vc)
}

/// [`integrate_follower`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn integrate_follower_avx2(
    f: &mut Follower,
    t: f64,
    h: f64,
    n_sub: u32,
    eso_params: &EsoParams,
    powers: &EsoPowers,
    vc: &Vector3,
) -> Result<(), Failure> {
    integrate_follower(f, t, h, n_sub, eso_params, powers, vc)
}

/// `step` on every follower over one sample, shared among threads from [`PARALLEL_FOLLOWERS`]
/// on: followers do not interact over [t, t + Ts), so each integrates alone, bit for bit as in
/// the serial loop, and the first failure in scenario order is the one reported.
#[inline(always)]
pub(super) fn each_follower<F>(followers: &mut [Follower], step: F) -> Result<(), Failure>
where
    F: Fn(&mut Follower) -> Result<(), Failure> + Sync,
{
    if followers.len() < PARALLEL_FOLLOWERS {
        return followers.iter_mut().try_for_each(step);
    }
    let first_failure = followers
        .par_iter_mut()
        .enumerate()
        .filter_map(|(i, f)| step(f).err().map(|e| (i, e)))
        .min_by_key(|(i, _)| *i);
    match first_failure {
        Some((_, e)) => Err(e),
        None => Ok(()),
    }
}

/// `step` on the followers in groups of up to [`LANE_OBSERVERS`] in scenario order, the groups
/// shared among threads from [`PARALLEL_FOLLOWERS`] on, as [`each_follower`] does one by one:
/// `step` returns its group's first failure, and is told whether the followers after a failure
/// keep their new states (they do on threads, where every group runs; serially the loop stops).
#[inline(always)]
pub(super) fn each_group<F>(followers: &mut [Follower], step: F) -> Result<(), Failure>
where
    F: Fn(&mut [Follower], bool) -> Result<(), Failure> + Sync,
{
    if followers.len() < PARALLEL_FOLLOWERS {
        return (followers.chunks_mut(LANE_OBSERVERS)).try_for_each(|group| step(group, false));
    }
    let first_failure = followers
        .par_chunks_mut(LANE_OBSERVERS)
        .enumerate()
        .filter_map(|(i, group)| step(group, true).err().map(|e| (i, e)))
        .min_by_key(|(i, _)| *i);
    match first_failure {
        Some((_, e)) => Err(e),
        None => Ok(()),
    }
}

/// `Err(Diverged)` naming the follower unless its new plant and observer states are finite.
#[inline]
pub(super) fn check_finite(id: u32, plant: &PlantState, eso: &EsoState) -> Result<(), Failure> {
    if !plant.is_finite() {
        return Err(follower_error(
            id,
            SimError::Diverged("non-finite vehicle state".into()),
        ));
    }
    if !eso.is_finite() {
        return Err(follower_error(
            id,
            SimError::Diverged("non-finite observer state".into()),
        ));
    }
    Ok(())
}

/// From this many followers the plant and observer integration of a sample is shared among
/// threads (below it, the work of a sample is too small to pay for the hand-off).
pub const PARALLEL_FOLLOWERS: usize = 32;

/// One follower's plant and observer over [t, t + Ts): `n_sub` RK4 steps of `h`.
// Inlined into both loops: as a call the paper scenario ran 13 % slower (0.54 s against 0.47 s).
#[inline(always)]
fn integrate_follower(
    f: &mut Follower,
    t: f64,
    h: f64,
    n_sub: u32,
    eso_params: &EsoParams,
    powers: &EsoPowers,
    vc: &Vector3,
) -> Result<(), Failure> {
    let vc = *vc;
    let mut y = OdeState {
        plant: f.state,
        eso: f.eso,
    };
    let (plant, nominal, tau_sat, eso_t0) = (&f.plant, &f.nominal, f.tau_sat, f.eso_t0);
    let m_inv_tau = nominal.mass_inv() * tau_sat;
    for j in 0..n_sub {
        let tj = t + j as f64 * h;
        rk4_step(
            |ts, y: &OdeState| {
                // The observer measures x1 = η, so plant and observer share the pose.
                let x1 = y.plant.eta;
                let pose = Pose::new(&x1)?;
                let plant = plant.derivative_at(ts, &pose, &y.plant, &tau_sat, &vc);
                let (f_hat, g_tau) = nominal.earth_f_and_g_tau(&pose, &y.eso.x2_hat, &m_inv_tau);
                let model = f_hat + g_tau;
                // The fractional powers by `FixedPow`, as in the multirate scheme: a quarter of
                // this scheme's time went to libm's `pow` (docs/integration.md).
                let eso = eso_params.derivative_fixed(powers, ts - eso_t0, &x1, &y.eso, &model);
                Ok(OdeState { plant, eso })
            },
            tj,
            h,
            &mut y,
        )
        .map_err(|e| follower_error(f.id, e))?;
    }
    check_finite(f.id, &y.plant, &y.eso)?;
    f.state = y.plant;
    f.eso = y.eso;
    Ok(())
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::core::scenario::{self, IntegrationParams, IntegrationScheme, ObserverMethod};
    use std::sync::atomic::{AtomicBool, Ordering};

    /// Set, control runs its serial loop whatever the swarm (tests only: both ways give the
    /// same bits, so other tests running meanwhile are not affected).
    pub(super) static SERIAL_CONTROL: AtomicBool = AtomicBool::new(false);

    /// Control shared among threads level by level gives the serial loop's bits, for a swarm
    /// whose tree has levels wide enough to be shared, over the acoustic channel too.
    #[test]
    fn level_parallel_control_gives_the_serial_bits() {
        let run = |s: &scenario::Scenario, serial: bool| {
            SERIAL_CONTROL.store(serial, Ordering::Relaxed);
            let mut sim = Simulation::new(s.clone(), None).expect("the swarm validates");
            let widest = (sim.levels.iter())
                .map(|l| l.members.len())
                .max()
                .unwrap_or(0);
            assert!(widest >= PARALLEL_LEVEL, "widest level {widest}");
            sim.run_to_end();
            SERIAL_CONTROL.store(false, Ordering::Relaxed);
            assert_ne!(sim.summary().outcome.verdict(), "failed");
            (
                serde_json::to_string(sim.telemetry()).unwrap(),
                serde_json::to_string(&sim.summary().followers).unwrap(),
            )
        };
        let swarm = |n| {
            let mut s = scenario::swarm(n);
            s.duration_s = 0.5;
            s.integration.scheme = IntegrationScheme::Multirate;
            s.integration.observer_method = ObserverMethod::Rk3;
            s
        };
        // A 16 by 16 grid: Prim's tree has levels up to 16 wide.
        let s = swarm(256);
        assert_eq!(run(&s, true), run(&s, false));
        // The acoustic channel takes up to 100 followers; all of them children of the leader
        // make one level of 100.
        let mut s = swarm(100);
        let acoustic: scenario::Scenario =
            serde_json::from_str(include_str!("../../../api/scenarios/paper-acoustic.json"))
                .expect("the acoustic scenario parses");
        s.comms = acoustic.comms;
        let parents: serde_json::Map<String, serde_json::Value> =
            (1..=100).map(|id| (id.to_string(), 0.into())).collect();
        s.tree =
            serde_json::from_value(serde_json::json!({"kind": "explicit", "parents": parents}))
                .expect("an explicit tree");
        assert_eq!(run(&s, true), run(&s, false));
    }

    /// `on_pool_thread` runs its work on a pool thread, and a swarm stepped there gives the
    /// bits of one stepped on the caller's thread.
    #[test]
    fn a_swarm_stepped_on_a_pool_thread_gives_the_same_bits() {
        assert!(rayon::current_thread_index().is_none());
        assert!(super::super::on_pool_thread(|| {
            rayon::current_thread_index().is_some()
        }));
        let mut s = scenario::swarm(PARALLEL_FOLLOWERS);
        s.duration_s = 0.3;
        let mut here = Simulation::new(s.clone(), None).expect("the swarm validates");
        assert!(here.shares_samples());
        here.run_to_end();
        let mut pooled = Simulation::new(s, None).expect("the swarm validates");
        super::super::on_pool_thread(|| pooled.run_to_end().clone());
        assert_eq!(state_bits(&here), state_bits(&pooled));
        let rows = |sim: &Simulation| serde_json::to_string(sim.telemetry()).unwrap();
        assert_eq!(rows(&here), rows(&pooled));
    }

    /// A follower that fails in a group is the failure reported; the followers before it take
    /// their new states, those after it keep their old ones as when the loop stops at the
    /// failure, or take them too as when each follower runs on its own thread.
    #[test]
    fn a_failure_in_a_group_is_reported_and_the_others_move_on_as_one_by_one() {
        let mut s = scenario::paper();
        s.duration_s = 1.0;
        s.integration = multirate(ObserverMethod::Rk3);
        let mut sim = Simulation::new(s, None).expect("the paper scenario validates");
        sim.step();
        let t = sim.time();
        sim.followers[2].state.v[0] = f64::NAN;
        let failing = sim.followers[2].id;
        let before: Vec<_> = sim.followers.iter().map(|f| (f.state, f.eso)).collect();
        let (grid, eso) = (
            sim.multirate.take().expect("multirate"),
            sim.eso_params.clone(),
        );
        let vc = Vector3::zeros();
        for keep_after_failure in [false, true] {
            for (f, (x, e)) in sim.followers.iter_mut().zip(&before) {
                (f.state, f.eso) = (*x, *e);
            }
            let wide = crate::core::wide::available();
            let group = &mut sim.followers[..];
            let failure = grid
                .integrate_group(wide, group, t, &eso, &vc, keep_after_failure)
                .expect_err("a non-finite velocity fails");
            assert_eq!(failure.follower, Some(failing));
            for (i, (f, (x, _))) in sim.followers.iter().zip(&before).enumerate() {
                let moved = f.state.eta != x.eta;
                let want = i < 2 || (i > 2 && keep_after_failure);
                assert_eq!(
                    moved, want,
                    "follower {i}, keep_after_failure {keep_after_failure}"
                );
            }
        }
    }

    /// The plant and observer states of every follower, as bits.
    fn state_bits(sim: &Simulation) -> Vec<[u64; 6]> {
        let bits = |v: &Vector6| v.map(f64::to_bits).into();
        (sim.followers.iter())
            .flat_map(|f| {
                [
                    f.state.eta,
                    f.state.v,
                    f.eso.x1_hat,
                    f.eso.x2_hat,
                    f.eso.dl_hat,
                ]
                .map(|v| bits(&v))
            })
            .collect()
    }

    /// One sample's integration of every follower by `integrate` from the same states, twice,
    /// compared bit for bit, from a run of the paper scenario under `integration` forming up
    /// and across the observer's switching time; `stagger` restarts follower i's observer at
    /// i · 0.1 s, so that the followers pass their switching times at different samples.
    fn compare_integrations(
        integration: IntegrationParams,
        observer: EsoParams,
        stagger: bool,
        integrate: impl Fn(&mut Simulation, f64, bool),
    ) {
        let mut s = scenario::paper();
        s.duration_s = 2.5;
        s.integration = integration;
        s.observer = observer;
        compare_on(s, stagger, integrate);
    }

    /// [`compare_integrations`] on any scenario.
    fn compare_on(
        s: scenario::Scenario,
        stagger: bool,
        integrate: impl Fn(&mut Simulation, f64, bool),
    ) {
        let mut sim = Simulation::new(s, None).expect("the scenario validates");
        let samples = sim.total_steps();
        if stagger {
            for (i, f) in sim.followers.iter_mut().enumerate() {
                f.eso_t0 = 0.1 * (i % 10) as f64;
            }
        }
        let mut compared = 0;
        while !sim.is_done() {
            let t = sim.time();
            let before: Vec<_> = sim.followers.iter().map(|f| (f.state, f.eso)).collect();
            integrate(&mut sim, t, false);
            let first = state_bits(&sim);
            for (f, (x, e)) in sim.followers.iter_mut().zip(&before) {
                (f.state, f.eso) = (*x, *e);
            }
            integrate(&mut sim, t, true);
            assert_eq!(first, state_bits(&sim), "t = {t}");
            for (f, (x, e)) in sim.followers.iter_mut().zip(&before) {
                (f.state, f.eso) = (*x, *e);
            }
            compared += 1;
            sim.step();
        }
        assert_eq!(compared, samples);
    }

    fn multirate(observer_method: ObserverMethod) -> IntegrationParams {
        IntegrationParams {
            scheme: IntegrationScheme::Multirate,
            observer_method,
            ..IntegrationParams::default()
        }
    }

    /// Both copies of the integration give the same bits, under every scheme.
    #[test]
    fn the_avx2_copy_gives_the_sse2_bits() {
        if !crate::core::wide::available() {
            return;
        }
        let vc = Vector3::new(0.3, -0.2, 0.05);
        compare_integrations(
            IntegrationParams::default(),
            EsoParams::default(),
            false,
            |sim, t, wide| {
                let (h, n_sub, eso) = (sim.h, sim.scenario.n_sub, sim.eso_params.clone());
                let powers = sim.eso_powers;
                for f in sim.followers.iter_mut() {
                    assert!(integrate_coupled(wide, f, t, h, n_sub, &eso, &powers, &vc).is_ok());
                }
            },
        );
        for method in [ObserverMethod::Rk4, ObserverMethod::Rk3] {
            compare_integrations(
                multirate(method),
                EsoParams::default(),
                true,
                |sim, t, wide| {
                    let (grid, eso) = (
                        sim.multirate.take().expect("multirate"),
                        sim.eso_params.clone(),
                    );
                    let group = &mut sim.followers[..];
                    assert!(
                        grid.integrate_group(wide, group, t, &eso, &vc, false)
                            .is_ok()
                    );
                    sim.multirate = Some(grid);
                },
            );
        }
    }

    /// The multirate integration of followers side by side in a group gives each the bits of
    /// its integration alone, with the followers' observers on both sides of their switching
    /// times in one group too, and under the printed gains, whose negative exponent takes the
    /// guarded path on small errors.
    #[test]
    fn a_group_gives_each_follower_its_bits_alone() {
        let vc = Vector3::new(0.3, -0.2, 0.05);
        let wide = crate::core::wide::available();
        // `grouped` false: each follower alone; true: in groups of eight, on threads from 32.
        let integrate = |sim: &mut Simulation, t: f64, grouped: bool| {
            let (grid, eso) = (
                sim.multirate.take().expect("multirate"),
                sim.eso_params.clone(),
            );
            let step = |group: &mut [Follower], keep: bool| {
                grid.integrate_group(wide, group, t, &eso, &vc, keep)
            };
            if grouped {
                assert!(each_group(&mut sim.followers, step).is_ok());
            } else {
                for f in sim.followers.chunks_mut(1) {
                    assert!(step(f, false).is_ok());
                }
            }
            sim.multirate = Some(grid);
        };
        let two_plant_steps = IntegrationParams {
            plant_steps: 2,
            ..multirate(ObserverMethod::Rk3)
        };
        let cases = [
            (multirate(ObserverMethod::Rk4), EsoParams::default()),
            (multirate(ObserverMethod::Rk3), EsoParams::default()),
            (multirate(ObserverMethod::Rk3), EsoParams::paper_literal()),
            (multirate(ObserverMethod::Rk4), EsoParams::paper_literal()),
            (two_plant_steps, EsoParams::default()),
        ];
        for (integration, observer) in cases {
            compare_integrations(integration, observer, true, integrate);
        }
        // Several groups, the last one short, shared among threads.
        let mut s = scenario::swarm(PARALLEL_FOLLOWERS + 8 + 3);
        s.duration_s = 1.5;
        s.integration = multirate(ObserverMethod::Rk3);
        compare_on(s, true, integrate);
    }
}
