//! The vehicles' clock, seen from the local one.
//!
//! Every timer of a run (control period, failsafe timeouts, command
//! time-outs, phase durations) runs in vehicle time, so that a SITL running
//! N× faster than the wall clock is flown exactly as a real vehicle (DESIGN
//! §3). The vehicles stamp their messages with `time_boot_ms`; this clock
//! follows those stamps and the rate at which they advance against the
//! local monotonic clock, and extrapolates between them (and through a link
//! cut) at that rate.
//!
//! In: (local seconds, the vehicle's `time_boot_ms`) of received messages.
//! Out: the run time now (vehicle seconds since the first stamp), and the
//! local time at which a given run time will be reached. Pure: the caller
//! reads the local clock.
//!
//! Known limitations: one vehicle's stamps drive it (the first to speak);
//! both firmwares of a pair share the SITL speed-up, so one is enough. A
//! vehicle reboot (its clock going back) re-anchors it.

use std::collections::VecDeque;

/// The rate is fitted over this much local time (s).
const RATE_WINDOW_S: f64 = 2.0;
/// Shorter spans than this give no rate estimate (s).
const MIN_RATE_SPAN_S: f64 = 0.2;
/// Rates outside this band are not a SITL speed-up (vehicle s per local s).
const MIN_RATE: f64 = 0.05;
const MAX_RATE: f64 = 200.0;
/// A stamp this far behind the clock is a reboot, not jitter (vehicle s).
const REBOOT_BACKSTEP_S: f64 = 5.0;

/// The vehicles' clock.
#[derive(Debug, Clone)]
pub struct VehicleClock {
    /// Local seconds of the first call, when no stamp has come yet.
    start_local_s: Option<f64>,
    /// Vehicle seconds (boot clock) that run time 0 corresponds to.
    boot_at_zero_s: Option<f64>,
    /// Recent (local s, vehicle boot s).
    samples: VecDeque<(f64, f64)>,
    rate: f64,
    /// Run time given out last: the clock never runs backwards.
    last_now_s: f64,
}

impl Default for VehicleClock {
    fn default() -> Self {
        Self::new()
    }
}

impl VehicleClock {
    pub fn new() -> VehicleClock {
        VehicleClock {
            start_local_s: None,
            boot_at_zero_s: None,
            samples: VecDeque::new(),
            rate: 1.0,
            last_now_s: 0.0,
        }
    }

    /// Vehicle seconds per local second (1 until stamps say otherwise).
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// A message stamped `time_boot_ms` arrived at `local_s`.
    pub fn observe(&mut self, local_s: f64, time_boot_ms: u32) {
        let boot_s = f64::from(time_boot_ms) / 1000.0;
        self.start_local_s.get_or_insert(local_s);
        let Some(zero) = self.boot_at_zero_s else {
            // The first stamp: run time continues from what it was.
            let now = self.now_s(local_s);
            self.boot_at_zero_s = Some(boot_s - now);
            self.samples.push_back((local_s, boot_s));
            return;
        };
        if let Some(&(_, last_boot)) = self.samples.back() {
            if boot_s + REBOOT_BACKSTEP_S < last_boot {
                // The vehicle rebooted: keep the run time continuous.
                let now = self.now_s(local_s);
                self.boot_at_zero_s = Some(boot_s - now);
                self.samples.clear();
                self.samples.push_back((local_s, boot_s));
                return;
            }
            if boot_s < last_boot {
                // Older than the newest stamp (reordered): nothing to learn.
                return;
            }
        }
        let _ = zero;
        self.samples.push_back((local_s, boot_s));
        while self
            .samples
            .front()
            .is_some_and(|&(l, _)| local_s - l > RATE_WINDOW_S && self.samples.len() > 2)
        {
            self.samples.pop_front();
        }
        if let (Some(&(l0, b0)), Some(&(l1, b1))) = (self.samples.front(), self.samples.back()) {
            if l1 - l0 >= MIN_RATE_SPAN_S {
                self.rate = ((b1 - b0) / (l1 - l0)).clamp(MIN_RATE, MAX_RATE);
            }
        }
    }

    /// Run time at `local_s` (vehicle seconds since the start).
    pub fn now_s(&mut self, local_s: f64) -> f64 {
        let start = *self.start_local_s.get_or_insert(local_s);
        let raw = match (self.boot_at_zero_s, self.samples.back()) {
            (Some(zero), Some(&(l, b))) => b - zero + self.rate * (local_s - l).max(0.0),
            _ => (local_s - start) * self.rate,
        };
        self.last_now_s = self.last_now_s.max(raw);
        self.last_now_s
    }

    /// How many local seconds after `local_s` run time `at_s` comes (≥ 0).
    pub fn local_delay_s(&mut self, local_s: f64, at_s: f64) -> f64 {
        let now = self.now_s(local_s);
        ((at_s - now) / self.rate).max(0.0)
    }

    /// Vehicle boot seconds (of the clock's source) at run time `t_s`.
    pub fn boot_s_at(&self, t_s: f64) -> Option<f64> {
        self.boot_at_zero_s.map(|z| z + t_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_a_vehicle_running_ten_times_faster() {
        // GIVEN stamps every 10 ms of local time advancing 100 ms each
        let mut c = VehicleClock::new();
        for i in 0..300 {
            let local = 1.0 + i as f64 * 0.01;
            c.observe(local, 40_000 + i * 100);
        }
        // THEN the rate is 10 and run time is 10× the local time since the first stamp
        assert!((c.rate() - 10.0).abs() < 1e-6, "{}", c.rate());
        let now = c.now_s(1.0 + 2.99);
        assert!((now - 29.9).abs() < 1e-6, "{now}");
        // AND through a silence it extrapolates at that rate
        assert!((c.now_s(1.0 + 3.99) - 39.9).abs() < 1e-6);
        // AND a deadline 1 s of vehicle time away is 0.1 s of local time away
        let d = c.local_delay_s(1.0 + 3.99, 40.9);
        assert!((d - 0.1).abs() < 1e-6, "{d}");
    }

    #[test]
    fn never_runs_backwards_and_survives_a_reboot() {
        let mut c = VehicleClock::new();
        c.observe(0.0, 10_000);
        c.observe(1.0, 11_000);
        let t = c.now_s(1.0);
        // A late, older stamp does not move the clock back.
        c.observe(1.1, 10_500);
        assert!(c.now_s(1.1) >= t);
        // A reboot (the clock restarting near 0) keeps run time continuous.
        let before = c.now_s(2.0);
        c.observe(2.0, 100);
        let after = c.now_s(2.0);
        assert!((after - before).abs() < 1e-9, "{before} {after}");
        c.observe(3.0, 1_100);
        assert!((c.now_s(3.0) - (before + 1.0)).abs() < 1e-6);
    }

    #[test]
    fn without_stamps_it_runs_at_the_local_rate() {
        let mut c = VehicleClock::new();
        assert_eq!(c.now_s(5.0), 0.0);
        assert!((c.now_s(7.5) - 2.5).abs() < 1e-12);
    }
}
