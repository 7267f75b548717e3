//! `[failsafe]`: the mission's time limit (long enough for its timed
//! phases), telemetry and perception timeouts, and what an interrupt does.
//!
//! In: the raw table and the phases. Out: [`FailsafeConfig`].

use super::*;

impl Ctx<'_> {
    pub(super) fn failsafe(
        &self,
        raw: &Option<S<RawFailsafe>>,
        phases: &[Phase],
    ) -> Result<FailsafeConfig> {
        let line = self.table_line(raw);
        let (timeout, hold, interrupt, perception, max_mission) = match raw {
            Some(t) => {
                let f = t.get_ref();
                (
                    &f.telemetry_timeout_s,
                    &f.hold_then_land_s,
                    &f.on_interrupt,
                    &f.perception_timeout_s,
                    &f.max_mission_s,
                )
            }
            None => (&None, &None, &None, &None, &None),
        };
        let max_mission_s = self.num(
            "failsafe",
            "max_mission_s",
            max_mission,
            Rule::Positive,
            Some(DEFAULT_MAX_MISSION_S),
            "s",
            line,
        )?;
        let timed_s: f64 = phases
            .iter()
            .map(|p| match &p.kind {
                PhaseKind::Navigate {
                    until: Until::Duration { s },
                    ..
                }
                | PhaseKind::Ride {
                    until: Until::Duration { s },
                }
                | PhaseKind::Hold {
                    until: Until::Duration { s },
                } => *s,
                _ => 0.0,
            })
            .sum();
        if timed_s > max_mission_s {
            return Err(self.invalid(
                "failsafe.max_mission_s",
                max_mission.as_ref().map(|v| self.line(v)).unwrap_or(line),
                format!("{max_mission_s} s is shorter than the {timed_s} s the timed phases need: raise it"),
            ));
        }
        Ok(FailsafeConfig {
            max_mission_s,
            telemetry_timeout_s: self.num(
                "failsafe",
                "telemetry_timeout_s",
                timeout,
                Rule::Positive,
                Some(DEFAULT_TELEMETRY_TIMEOUT_S),
                "s",
                line,
            )?,
            hold_then_land_s: self.num(
                "failsafe",
                "hold_then_land_s",
                hold,
                Rule::NonNegative,
                Some(DEFAULT_HOLD_THEN_LAND_S),
                "s",
                line,
            )?,
            on_interrupt: self.choice(
                "failsafe.on_interrupt",
                interrupt,
                &[
                    ("land", InterruptAction::Land),
                    ("hold", InterruptAction::Hold),
                ],
                InterruptAction::Land,
            )?,
            perception_timeout_s: self.num(
                "failsafe",
                "perception_timeout_s",
                perception,
                Rule::Positive,
                Some(DEFAULT_PERCEPTION_TIMEOUT_S),
                "s",
                line,
            )?,
        })
    }
}
