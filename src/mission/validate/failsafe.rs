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
        let none = (None, None, None);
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
        let (battery_return, battery_land, home_follows) = match raw {
            Some(t) => {
                let f = t.get_ref();
                (
                    &f.uav_battery_return_pct,
                    &f.uav_battery_land_pct,
                    &f.uav_home_follows_ugv,
                )
            }
            None => (&none.0, &none.1, &none.2),
        };
        let uav_battery_return_pct = self.num(
            "failsafe",
            "uav_battery_return_pct",
            battery_return,
            Rule::NonNegative,
            Some(DEFAULT_UAV_BATTERY_RETURN_PCT),
            "%",
            line,
        )?;
        let uav_battery_land_pct = self.num(
            "failsafe",
            "uav_battery_land_pct",
            battery_land,
            Rule::NonNegative,
            Some(DEFAULT_UAV_BATTERY_LAND_PCT),
            "%",
            line,
        )?;
        if uav_battery_land_pct > uav_battery_return_pct {
            let at = battery_land
                .as_ref()
                .or(battery_return.as_ref())
                .map(|v| self.line(v))
                .unwrap_or(line);
            return Err(self.invalid(
                "failsafe.uav_battery_land_pct",
                at,
                format!("{uav_battery_land_pct} % is above uav_battery_return_pct = {uav_battery_return_pct} %: the UAV would land before it was recalled; make it lower"),
            ));
        }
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
            uav_battery_return_pct,
            uav_battery_land_pct,
            uav_home_follows_ugv: self.flag(home_follows, true),
        })
    }
}
