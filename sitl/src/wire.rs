//! The link between a controller and the vehicles, sans-IO: latency, loss
//! and cut-outs per vehicle and direction, in sim time.
//!
//! In: items (datagrams, or decoded frames in an in-process run) pushed at a
//! sim time, per vehicle and direction. Out: the items whose latency has
//! passed, in order, minus the ones lost or cut. The same rules as the UDP
//! server ([`crate::server`]): loss drawn per item from a seeded RNG, a cut
//! drops everything both ways while it lasts.

use std::collections::VecDeque;

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use crate::config::{LinkConfig, VehicleId};

/// Which way an item goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Controller → vehicle.
    Up,
    /// Vehicle → controller.
    Down,
}

/// What the wire did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WireStats {
    pub delivered: u64,
    pub lost: u64,
    pub cut: u64,
}

/// The wire.
#[derive(Debug, Clone)]
pub struct Wire<T> {
    link: LinkConfig,
    rng: SmallRng,
    /// (due sim time, item) per vehicle × direction.
    lanes: [VecDeque<(f64, T)>; 4],
    pub stats: WireStats,
}

fn lane(vehicle: VehicleId, dir: Direction) -> usize {
    match (vehicle, dir) {
        (VehicleId::Ugv, Direction::Up) => 0,
        (VehicleId::Ugv, Direction::Down) => 1,
        (VehicleId::Uav, Direction::Up) => 2,
        (VehicleId::Uav, Direction::Down) => 3,
    }
}

impl<T> Wire<T> {
    pub fn new(link: LinkConfig) -> Wire<T> {
        Wire {
            rng: SmallRng::seed_from_u64(link.seed),
            link,
            lanes: Default::default(),
            stats: WireStats::default(),
        }
    }

    /// Sends `item` at `t_s`; false when it was lost or cut.
    pub fn push(&mut self, vehicle: VehicleId, dir: Direction, t_s: f64, item: T) -> bool {
        if self.link.cuts.iter().any(|c| c.covers(vehicle, t_s)) {
            self.stats.cut += 1;
            return false;
        }
        if self.link.loss > 0.0 && self.rng.random::<f64>() < self.link.loss {
            self.stats.lost += 1;
            return false;
        }
        let latency_ms = match dir {
            Direction::Up => self.link.uplink_latency_ms,
            Direction::Down => self.link.downlink_latency_ms,
        };
        self.lanes[lane(vehicle, dir)].push_back((t_s + latency_ms * 1e-3, item));
        true
    }

    /// The next item due at `t_s`, oldest first.
    pub fn pop_due(&mut self, vehicle: VehicleId, dir: Direction, t_s: f64) -> Option<T> {
        let q = &mut self.lanes[lane(vehicle, dir)];
        if q.front().is_some_and(|(due, _)| *due <= t_s + 1e-12) {
            self.stats.delivered += 1;
            q.pop_front().map(|(_, item)| item)
        } else {
            None
        }
    }

    /// The earliest due time of anything in flight.
    pub fn next_due_s(&self) -> Option<f64> {
        self.lanes
            .iter()
            .filter_map(|q| q.front().map(|(due, _)| *due))
            .reduce(f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LinkCut;

    #[test]
    fn latency_delays_and_cuts_drop() {
        let link = LinkConfig {
            uplink_latency_ms: 50.0,
            downlink_latency_ms: 20.0,
            cuts: vec!["uav:1:1".parse::<LinkCut>().expect("cut")],
            ..LinkConfig::default()
        };
        let mut w: Wire<u32> = Wire::new(link);
        assert!(w.push(VehicleId::Ugv, Direction::Up, 0.0, 1));
        assert_eq!(w.pop_due(VehicleId::Ugv, Direction::Up, 0.049), None);
        assert_eq!(w.pop_due(VehicleId::Ugv, Direction::Up, 0.05), Some(1));
        assert!(w.push(VehicleId::Uav, Direction::Down, 0.5, 2));
        assert!(!w.push(VehicleId::Uav, Direction::Down, 1.5, 3), "cut");
        assert!(
            w.push(VehicleId::Ugv, Direction::Down, 1.5, 4),
            "the other vehicle is not"
        );
        assert_eq!(w.pop_due(VehicleId::Uav, Direction::Down, 0.52), Some(2));
        assert_eq!(w.stats.cut, 1);
    }

    #[test]
    fn loss_is_seeded() {
        let link = LinkConfig {
            loss: 0.3,
            seed: 7,
            ..LinkConfig::default()
        };
        let run = || {
            let mut w: Wire<u32> = Wire::new(link.clone());
            (0..1000)
                .filter(|i| w.push(VehicleId::Ugv, Direction::Down, f64::from(*i), *i))
                .count()
        };
        let a = run();
        assert_eq!(a, run());
        assert!((600..800).contains(&a), "{a}");
    }
}
