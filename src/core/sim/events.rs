//! Events at sample boundaries and the reconfigurations they cause: the queue of scheduled and
//! injected events, their effects, the Hungarian slot assignment and the Prim tree rebuild, and
//! the performance-function restart of every follower whose error moved (MODEL §4, §6).

use std::collections::BTreeMap;

use super::{LinkReport, LogEntry, Reconfiguration, ReconfigurationCause, SimStatus, Simulation};
use crate::core::error::SimError;
use crate::core::formation::{self, LEADER, SlotAssignment, Tree, formation_error};
use crate::core::math::Vector6;
use crate::core::scenario::{Event, ScheduledEvent, event_sample};
use crate::core::vehicle::actuator::ActuatorFault;

impl Simulation {
    /// Events scheduled but not yet applied, in the order they will apply.
    pub fn pending_events(&self) -> Vec<ScheduledEvent> {
        self.pending
            .iter()
            .map(|((step, _), (e, _))| ScheduledEvent {
                at: *step as f64 * self.ts,
                event: e.clone(),
            })
            .collect()
    }

    /// Schedules an event at `at` (None = the next sample); returns the sample it applies at.
    pub fn schedule(&mut self, at: Option<f64>, event: Event) -> Result<u64, SimError> {
        self.scenario.validate_event("event", &event)?;
        let step = match at {
            None => self.step,
            Some(at) => event_sample("at", at, self.ts, self.step, self.total_steps)?,
        };
        self.pending.insert((step, self.next_seq), (event, true));
        self.next_seq += 1;
        Ok(step)
    }

    pub(super) fn apply_due_events(&mut self, k: u64, t: f64) -> Result<(), SimError> {
        while let Some(entry) = self.pending.first_entry() {
            if entry.key().0 > k {
                break;
            }
            let (event, injected) = entry.remove();
            self.log.push(LogEntry {
                t,
                step: k,
                event: Some(event.clone()),
                reconfiguration: None,
                injected,
            });
            self.apply_event(t, k, event)?;
        }
        Ok(())
    }

    fn apply_event(&mut self, t: f64, k: u64, event: Event) -> Result<(), SimError> {
        match event {
            Event::CommLoss { vehicle } => {
                let i = self.index_of[&vehicle];
                if !self.followers[i].comm {
                    return Ok(());
                }
                if self.followers[i].active() {
                    self.followers[i].stats.left_formation(t);
                }
                self.followers[i].comm = false;
                // Over the acoustic channel the modem goes quiet and the swarm learns of it
                // from the silence (`link_timeout` after stale_s), not from the script.
                if self.comms.is_none() {
                    self.rebuild(ReconfigurationCause::CommLoss, Some(vehicle), None, t, k)?;
                }
            }
            Event::CommRestore { vehicle } => {
                let i = self.index_of[&vehicle];
                if self.followers[i].comm {
                    return Ok(());
                }
                self.followers[i].comm = true;
                self.followers[i].eso_t0 = self.followers[i].eso_t0.min(t);
                // Over the acoustic channel a vehicle the tree has dropped rejoins once its
                // packets cross again (`link_restored`); one still in it rejoins now.
                if self.comms.is_none() || self.tree.parent_of(vehicle).is_some() {
                    self.rebuild(ReconfigurationCause::CommRestore, Some(vehicle), None, t, k)?;
                }
            }
            Event::ActuatorFault {
                vehicle,
                health,
                bias,
                severity,
            } => {
                let i = self.index_of[&vehicle];
                self.followers[i].plant.actuators.fault = Some(ActuatorFault {
                    onset_s: t,
                    severity,
                    health,
                    bias,
                });
            }
            Event::ClearFault { vehicle } => {
                let i = self.index_of[&vehicle];
                self.followers[i].plant.actuators.fault = None;
            }
            Event::FormationChange { slots } => {
                let assignment = self.plan_assignment(&slots)?;
                for f in &mut self.followers {
                    if f.comm {
                        let was_active = f.active();
                        f.slot = assignment.slot_of.get(&f.id).map(|s| slots[*s]);
                        if was_active && !f.active() {
                            f.stats.left_formation(t);
                        }
                    }
                }
                self.rebuild(
                    ReconfigurationCause::FormationChange,
                    None,
                    Some(assignment),
                    t,
                    k,
                )?;
            }
            Event::Current { current } => self.current.set_params(&current),
            Event::RecomputeTopology {} => {
                self.rebuild(ReconfigurationCause::Recompute, None, None, t, k)?
            }
        }
        Ok(())
    }

    /// Prim's points: the leader and every active follower under the scenario's metric; for
    /// `new_slots` (a formation change) where the slots put the followers.
    fn metric_positions(&self, new_slots: bool) -> ([f64; 3], Vec<(u32, [f64; 3])>) {
        let t = self.time();
        let (eta_d, _, _) = self.leader.evaluate(t);
        let metric = self.scenario.reconfiguration.metric;
        let members = self
            .followers
            .iter()
            .filter(|f| f.active())
            .map(|f| {
                let slot = f.slot.unwrap_or([0.0; 3]);
                let p = if new_slots {
                    formation::prim_target_point(metric, &eta_d, &slot)
                } else {
                    formation::prim_point(metric, &f.state.eta, &slot)
                };
                (f.id, p)
            })
            .collect();
        (formation::prim_leader_point(metric, &eta_d), members)
    }

    /// Hungarian over the followers in communication and `slots`, under the scenario's metric (nothing applied).
    pub fn plan_assignment(&self, slots: &[[f64; 3]]) -> Result<SlotAssignment, SimError> {
        let t = self.time();
        let (eta_d, _, _) = self.leader.evaluate(t);
        let metric = self.scenario.reconfiguration.metric;
        let members: Vec<(u32, [f64; 3])> = self
            .followers
            .iter()
            .filter(|f| f.comm)
            .map(|f| {
                let p = formation::assignment_point(metric, &f.state.eta, &eta_d, f.slot);
                (f.id, p)
            })
            .collect();
        formation::assign_slots(&members, slots)
    }

    /// Prim over the current geometry (for `new_slots`, the geometry the slots set) without
    /// applying it.
    fn plan_topology(&self, new_slots: bool) -> Result<Tree, SimError> {
        let (leader, members) = self.metric_positions(new_slots);
        formation::prim_tree(leader, &members)
    }

    /// Applies an injected event at the current sample boundary, after any event already due
    /// there, and returns the log entries it produced. A replay that schedules the event at
    /// this sample applies it in the same order, so the run repeats bit for bit.
    pub fn apply_now(&mut self, event: Event) -> Result<Vec<LogEntry>, SimError> {
        if self.is_done() {
            return Err(SimError::invalid("event", "the run has ended"));
        }
        self.scenario.validate_event("event", &event)?;
        let k = self.step;
        let t = self.time();
        let before = self.log.len();
        let applied = self.apply_due_events(k, t).and_then(|_| {
            self.log.push(LogEntry {
                t,
                step: k,
                event: Some(event.clone()),
                reconfiguration: None,
                injected: true,
            });
            self.apply_event(t, k, event)
        });
        if let Err(e) = applied {
            self.status = SimStatus::Failed {
                reason: format!("t = {t:.3} s: {e}"),
            };
            return Err(e);
        }
        Ok(self.log[before..].to_vec())
    }

    fn rebuild(
        &mut self,
        cause: ReconfigurationCause,
        vehicle: Option<u32>,
        assignment: Option<SlotAssignment>,
        t: f64,
        k: u64,
    ) -> Result<(), SimError> {
        self.reconfigure(cause, vehicle, assignment, Vec::new(), t, k)
    }

    /// A rebuild the channel caused, with the links that caused it.
    pub(super) fn rebuild_with_links(
        &mut self,
        cause: ReconfigurationCause,
        vehicle: Option<u32>,
        links: Vec<LinkReport>,
        t: f64,
        k: u64,
    ) -> Result<(), SimError> {
        self.reconfigure(cause, vehicle, None, links, t, k)
    }

    fn reconfigure(
        &mut self,
        cause: ReconfigurationCause,
        vehicle: Option<u32>,
        assignment: Option<SlotAssignment>,
        links: Vec<LinkReport>,
        t: f64,
        k: u64,
    ) -> Result<(), SimError> {
        let old = self.tree.clone();
        let tree = if self.comms.is_some() {
            // Over the channel the tree can only use the links up now, whatever
            // `rebuild_tree` says (docs/comms.md).
            let (tree, linked) = self.plan_linked_topology(assignment.is_some())?;
            for (f, linked) in self.followers.iter_mut().zip(linked) {
                if f.active() && !linked {
                    f.stats.left_formation(t);
                }
                f.linked = linked;
            }
            tree
        } else if self.scenario.reconfiguration.rebuild_tree || assignment.is_some() {
            self.plan_topology(assignment.is_some())?
        } else {
            // Keep the tree; a follower whose parent left is reattached to the leader.
            let mut parent = BTreeMap::new();
            for f in self.followers.iter().filter(|f| f.active()) {
                let mut p = old.parent_of(f.id).unwrap_or(LEADER);
                if p != LEADER && !self.followers[self.index_of[&p]].active() {
                    p = LEADER;
                }
                parent.insert(f.id, p);
            }
            let (leader, members) = self.metric_positions(false);
            let pos: BTreeMap<u32, [f64; 3]> = members.into_iter().collect();
            let cost =
                formation::tree_cost(&parent, |id| if id == LEADER { leader } else { pos[&id] });
            Tree { parent, cost }
        };
        let moved: Vec<usize> = (0..self.followers.len())
            .filter(|&i| {
                let f = &self.followers[i];
                f.active()
                    && (old.parent_of(f.id) != tree.parent_of(f.id)
                        || assignment
                            .as_ref()
                            .is_some_and(|a| a.slot_of.contains_key(&f.id)))
            })
            .collect();
        self.set_tree(tree);
        // MODEL §4 [choice]: restart the performance function of every follower whose error moved.
        let (eta_d, _, _) = self.leader.evaluate(t);
        for i in moved {
            let z1 = self.current_error(i, &eta_d);
            let f = &mut self.followers[i];
            f.controller.restart(t, &z1);
            f.z1 = Some(z1);
            f.stats.restart_phase(t, &z1);
        }
        let (assign, assign_cost, unassigned) = match assignment {
            Some(a) => (Some(a.slot_of), Some(a.cost), a.unassigned),
            None => (None, None, Vec::new()),
        };
        let r = Reconfiguration {
            t,
            cause,
            vehicle,
            parent: self.tree.parent.clone(),
            tree_cost: self.tree.cost,
            assignment: assign,
            assignment_cost: assign_cost,
            unassigned,
            links,
        };
        self.reconfigurations.push(r.clone());
        self.log.push(LogEntry {
            t,
            step: k,
            event: None,
            reconfiguration: Some(r),
            injected: false,
        });
        Ok(())
    }

    fn current_error(&self, i: usize, eta_d: &Vector6) -> Vector6 {
        let f = &self.followers[i];
        let parent = self.tree.parent_of(f.id).unwrap_or(LEADER);
        let slot = f.slot.unwrap_or([0.0; 3]);
        if parent == LEADER {
            formation_error(&f.state.eta, &slot, eta_d, &[0.0; 3])
        } else {
            let p = &self.followers[self.index_of[&parent]];
            formation_error(
                &f.state.eta,
                &slot,
                &p.state.eta,
                &p.slot.unwrap_or([0.0; 3]),
            )
        }
    }

    pub(super) fn set_tree(&mut self, tree: Tree) {
        self.order = tree.order().iter().map(|id| self.index_of[id]).collect();
        self.parent_index = self
            .followers
            .iter()
            .map(|f| match tree.parent_of(f.id) {
                Some(p) if p != LEADER => Some(self.index_of[&p]),
                _ => None,
            })
            .collect();
        self.levels = super::stepping::TreeLevel::of(&self.order, &self.parent_index);
        self.tree = tree;
    }
}
