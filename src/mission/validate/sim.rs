//! `[sim]`: the simulation's seed and radio (latency, loss).
//!
//! In: the raw table. Out: [`SimConfig`].

use super::*;

impl Ctx<'_> {
    pub(super) fn sim(&self, raw: &Option<S<RawSim>>) -> Result<SimConfig> {
        let line = self.table_line(raw);
        let s = raw.as_ref().map(|t| t.get_ref());
        let seed = match s.and_then(|s| s.seed.as_ref()) {
            Some(v) => u64::try_from(*v.get_ref()).map_err(|_| {
                self.invalid(
                    "sim.seed",
                    self.line(v),
                    format!("{} is negative: give a seed ≥ 0", v.get_ref()),
                )
            })?,
            None => DEFAULT_SEED,
        };
        if let Some(v) = s.and_then(|s| s.max_duration_s.as_ref()) {
            return Err(self.invalid(
                "sim.max_duration_s",
                self.line(v),
                "has moved to failsafe.max_mission_s (the mission's time limit holds on real vehicles too): write `max_mission_s = ...` under [failsafe] instead",
            ));
        }
        let none = None;
        let latency_ms = self.num(
            "sim",
            "latency_ms",
            s.map(|s| &s.latency_ms).unwrap_or(&none),
            Rule::NonNegative,
            Some(0.0),
            "ms",
            line,
        )?;
        let loss = self.num(
            "sim",
            "loss",
            s.map(|s| &s.loss).unwrap_or(&none),
            Rule::NonNegative,
            Some(0.0),
            "fraction",
            line,
        )?;
        Ok(SimConfig {
            seed,
            latency_ms,
            loss,
        })
    }
}
