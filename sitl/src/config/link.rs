//! What the MAVLink link between the vehicles and their ground station is
//! configured with ([`LinkConfig`]): latency, loss and cut-outs
//! ([`LinkCut`]), applied per datagram by [`crate::wire`].

use std::str::FromStr;

use super::{ConfigError, VehicleId};

/// A window of sim time during which nothing reaches or leaves a vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkCut {
    pub vehicle: VehicleId,
    pub start_s: f64,
    pub duration_s: f64,
}

impl LinkCut {
    /// Whether the link is cut at sim time `t_s`.
    pub fn covers(&self, vehicle: VehicleId, t_s: f64) -> bool {
        vehicle == self.vehicle && t_s >= self.start_s && t_s < self.start_s + self.duration_s
    }
}

impl FromStr for LinkCut {
    type Err = ConfigError;
    /// `VEHICLE:START_S:DURATION_S`, e.g. `uav:10:2.5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ConfigError::Cut {
            value: s.to_string(),
        };
        let mut parts = s.split(':');
        let (Some(v), Some(start), Some(duration), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(bad());
        };
        let vehicle = v.parse()?;
        let start_s: f64 = start.trim().parse().map_err(|_| bad())?;
        let duration_s: f64 = duration.trim().parse().map_err(|_| bad())?;
        if !(start_s.is_finite() && start_s >= 0.0 && duration_s.is_finite() && duration_s >= 0.0) {
            return Err(bad());
        }
        Ok(Self {
            vehicle,
            start_s,
            duration_s,
        })
    }
}

/// Link impairments, applied per datagram in both directions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkConfig {
    /// Delay of datagrams towards the vehicles, ms of sim time (≥ 0).
    pub uplink_latency_ms: f64,
    /// Delay of datagrams from the vehicles, ms of sim time (≥ 0).
    pub downlink_latency_ms: f64,
    /// Fraction of datagrams dropped in each direction, [0, 1].
    pub loss: f64,
    /// Seed of the loss draws.
    pub seed: u64,
    pub cuts: Vec<LinkCut>,
}

impl LinkConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (key, v) in [
            ("uplink_latency_ms", self.uplink_latency_ms),
            ("downlink_latency_ms", self.downlink_latency_ms),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::OutOfRange {
                    key,
                    value: v,
                    expected: "give 0 ms or more",
                });
            }
        }
        if !(self.loss.is_finite() && (0.0..=1.0).contains(&self.loss)) {
            return Err(ConfigError::OutOfRange {
                key: "loss",
                value: self.loss,
                expected: "give a fraction between 0 and 1",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cut_parses_and_refuses_by_example() {
        let cut: LinkCut = "uav:10:2.5".parse().expect("valid cut");
        assert_eq!(cut.vehicle, VehicleId::Uav);
        assert!(cut.covers(VehicleId::Uav, 11.0));
        assert!(!cut.covers(VehicleId::Ugv, 11.0));
        assert!(!cut.covers(VehicleId::Uav, 12.5));
        let err = "boat:1:2".parse::<LinkCut>().unwrap_err();
        assert!(err.to_string().contains("boat"), "{err}");
        assert!("uav:1".parse::<LinkCut>().is_err());
        assert!("uav:-1:2".parse::<LinkCut>().is_err());
    }
}
