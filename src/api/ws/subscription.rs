//! Which followers a socket streams, and how often: set from the upgrade's query string,
//! changed later by the protocol's own subscribe messages.

use std::collections::BTreeSet;

use crate::session::{SessionError, check_followers};

/// Which followers are streamed, and how often.
#[derive(Debug, Clone, PartialEq)]
pub struct Subscription {
    /// State frames per second.
    pub rate_hz: f64,
    /// Follower ids, in scenario order.
    pub vehicles: Vec<u32>,
    lookup: BTreeSet<u32>,
}

impl Subscription {
    /// `vehicles` (all when `None`) at `rate_hz`, checked against the session's `fleet`.
    pub fn new(
        fleet: &[u32],
        rate_hz: f64,
        vehicles: Option<&[u32]>,
    ) -> Result<Self, SessionError> {
        let lookup: BTreeSet<u32> = match vehicles {
            None => fleet.iter().copied().collect(),
            Some(ids) => {
                check_followers("vehicles", fleet, ids)?;
                ids.iter().copied().collect()
            }
        };
        Ok(Subscription {
            rate_hz,
            vehicles: fleet
                .iter()
                .copied()
                .filter(|id| lookup.contains(id))
                .collect(),
            lookup,
        })
    }

    /// This subscription with a `subscribe` frame's changes applied.
    pub fn update(
        &self,
        fleet: &[u32],
        rate_hz: Option<f64>,
        vehicles: Option<Option<Vec<u32>>>,
    ) -> Result<Self, SessionError> {
        let rate_hz = rate_hz.unwrap_or(self.rate_hz);
        match vehicles {
            None => Ok(Subscription {
                rate_hz,
                ..self.clone()
            }),
            Some(ids) => Subscription::new(fleet, rate_hz, ids.as_deref()),
        }
    }

    /// Whether `vehicle` is streamed.
    pub fn includes(&self, vehicle: u32) -> bool {
        self.lookup.contains(&vehicle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subscriptions_keep_scenario_order_and_refuse_strangers() {
        let fleet = [1, 2, 3, 4, 5];
        let s = Subscription::new(&fleet, 20.0, Some(&[4, 2, 2])).unwrap();
        assert_eq!(s.vehicles, [2, 4]);
        assert!(s.includes(2) && !s.includes(1));
        let all = s.update(&fleet, Some(5.0), Some(None)).unwrap();
        assert_eq!(all.vehicles, fleet);
        assert_eq!(all.rate_hz, 5.0);
        let same = s.update(&fleet, None, None).unwrap();
        assert_eq!(same, s);
        let e = s.update(&fleet, None, Some(Some(vec![9]))).unwrap_err();
        assert_eq!(
            e.to_string(),
            "vehicles: no follower 9 in this session (followers: 1, 2, 3, 4, 5)"
        );
    }
}
