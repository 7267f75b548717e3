//! When a report was measured, in run time, from the sender's own clock.
//!
//! A perception source stamps its reports with its own `time_boot_ms`. The
//! run time a report is *received* at carries the link's and the
//! scheduler's jitter: two reports measured 0.1 s apart may be read 0.01 s
//! apart after a stall, and a tracker that divides a 2 cm noise step by
//! that reads 0.7 m/s for a box that stands (seen over UDP on a loaded
//! machine: the static obstacles of `avoid_5_three_close` read "moving" and
//! the UGV waited for them). The sender's clock keeps the true spacing; its
//! offset to run time is the smallest `received − stamped` seen, the report
//! that came through with the least delay (NTP's minimum-delay filter, one
//! way), let rise by [`DRIFT_ALLOWED`] so that a sender's slow clock is
//! followed. A clock that jumps back (the sender restarted) starts over; a
//! report the offset would place more than [`MAX_LAG_S`] before its
//! receipt re-syncs it (a report is used only while fresh, so a lagging
//! clock must not age reports); a sender whose stamps do not advance for
//! [`FROZEN_S`] (a source that leaves `time_boot_ms` at 0) is timed by
//! receipt.
//!
//! Pure: numbers in, numbers out.

/// A jump back of the sender's clock by more than this is a restart, s.
const RESTART_BACK_S: f64 = 1.0;
/// The least offset may rise this much per second of run time (a sender's
/// clock 0.1 % slow is followed).
pub const DRIFT_ALLOWED: f64 = 1e-3;
/// A report placed more than this before its receipt re-syncs the clock, s.
pub const MAX_LAG_S: f64 = 0.1;
/// Stamps that do not advance for this long: the sender has no clock, s.
pub const FROZEN_S: f64 = 1.0;

/// The offset from one sender's clock to run time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SourceClock {
    /// Run time minus sender time, least seen (s), and when it was last
    /// updated (run time).
    offset_s: Option<(f64, f64)>,
    /// The sender's last stamp (s), when it advanced (run time), and the
    /// time given to it.
    last: Option<(f64, f64, f64)>,
}

impl SourceClock {
    /// Run time at which a report stamped `stamp_s` (sender's seconds) and
    /// received at `received_s` (run time) was measured: never later than
    /// its receipt.
    pub fn measured_at(&mut self, stamp_s: f64, received_s: f64) -> f64 {
        if !stamp_s.is_finite() || !received_s.is_finite() {
            return received_s;
        }
        if let Some((last_stamp_s, advanced_s, given_s)) = self.last {
            if stamp_s < last_stamp_s - RESTART_BACK_S {
                self.offset_s = None;
            } else if stamp_s <= last_stamp_s {
                // The same instant again, or a sender with no clock.
                return if received_s - advanced_s > FROZEN_S {
                    received_s
                } else {
                    given_s.min(received_s)
                };
            }
        }
        let seen = received_s - stamp_s;
        let offset = match self.offset_s {
            Some((o, at_s)) => {
                let risen = o + DRIFT_ALLOWED * (received_s - at_s).max(0.0);
                let least = risen.min(seen);
                // Lagging by more than a fresh report may: re-sync.
                if seen - least > MAX_LAG_S {
                    seen
                } else {
                    least
                }
            }
            None => seen,
        };
        self.offset_s = Some((offset, received_s));
        let given_s = (stamp_s + offset).min(received_s);
        self.last = Some((stamp_s, received_s, given_s));
        given_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_read_late_keep_the_spacing_they_were_measured_at() {
        // GIVEN a sender 100 s ahead of run time, reporting every 0.1 s,
        // whose reports arrive 5–90 ms late (a stall batches some)
        let mut clock = SourceClock::default();
        let delays = [0.005, 0.090, 0.010, 0.085, 0.006, 0.005];
        let times: Vec<f64> = delays
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let measured = 1.0 + 0.1 * i as f64;
                clock.measured_at(100.0 + measured, measured + d)
            })
            .collect();
        // THEN after the first, each is within the least delay of its
        // measurement, and their spacing is 0.1 s within it
        for (i, t) in times.iter().enumerate().skip(1) {
            let measured = 1.0 + 0.1 * i as f64;
            assert!((t - measured - 0.005).abs() < 0.0011, "{i}: {t}");
        }
        for w in times.windows(2).skip(1) {
            assert!((w[1] - w[0] - 0.1).abs() < 0.0011, "{w:?}");
        }
    }

    #[test]
    fn a_sender_without_a_clock_is_timed_by_receipt_and_a_slow_one_is_followed() {
        // GIVEN a source that leaves time_boot_ms at 0
        let mut frozen = SourceClock::default();
        for k in 0..30 {
            let received = 5.0 + 0.1 * k as f64;
            let t = frozen.measured_at(0.0, received);
            // THEN past FROZEN_S its reports are timed as read (not aged
            // out as the first one's instant)
            if received - 5.0 > FROZEN_S {
                assert_eq!(t, received);
            }
        }
        // GIVEN a sender whose clock runs 0.05 % slow, read with no delay
        let mut slow = SourceClock::default();
        let mut worst_lag = 0.0_f64;
        for k in 0..6000 {
            let received = 0.1 * k as f64;
            let t = slow.measured_at(received * 0.9995, received);
            worst_lag = worst_lag.max(received - t);
        }
        // THEN over 10 minutes its reports stay within a millisecond or so
        assert!(worst_lag < 0.002, "{worst_lag}");
    }

    #[test]
    fn a_restarted_sender_starts_over_and_nothing_is_later_than_received() {
        let mut clock = SourceClock::default();
        assert_eq!(clock.measured_at(500.0, 10.0), 10.0);
        // Its clock back at 2 s: a restart, the old offset no longer holds.
        assert_eq!(clock.measured_at(2.0, 11.0), 11.0);
        assert!((clock.measured_at(2.1, 11.15) - 11.1).abs() < 1e-3);
        // A report 0.2 s later than the clock says: re-synced, at its receipt.
        assert!((clock.measured_at(2.2, 11.4) - 11.4).abs() < 1e-9);
        // Not a number: the receipt time.
        assert_eq!(clock.measured_at(f64::NAN, 12.0), 12.0);
    }
}
