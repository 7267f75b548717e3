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
        let operator = match s.and_then(|s| s.operator.as_ref()) {
            None => Vec::new(),
            Some(list) => self.operator(list)?,
        };
        Ok(SimConfig {
            seed,
            latency_ms,
            loss,
            operator,
        })
    }

    /// `[[sim.operator]]`: each action's time and what it does, in time order.
    fn operator(&self, list: &S<Vec<S<RawOperatorAction>>>) -> Result<Vec<OperatorAction>> {
        let mut actions = Vec::new();
        for (i, entry) in list.get_ref().iter().enumerate() {
            let prefix = format!("sim.operator[{i}]");
            let a = entry.get_ref();
            let line = self.line(entry);
            let at_s = self.num(&prefix, "at_s", &a.at_s, Rule::NonNegative, None, "s", line)?;
            let Some(what) = &a.action else {
                return Err(self.invalid(
                    format!("{prefix}.do"),
                    line,
                    format!("missing: add `do = \"{}\"`", spellings()),
                ));
            };
            let Some((_, what)) = OPERATOR_ACTIONS
                .iter()
                .find(|(name, _)| *name == what.get_ref().as_str())
            else {
                return Err(self.invalid(
                    format!("{prefix}.do"),
                    self.line(what),
                    format!(
                        "'{}' is not an operator's action: use one of {}",
                        what.get_ref(),
                        spellings()
                    ),
                ));
            };
            actions.push(OperatorAction { at_s, what: *what });
        }
        actions.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Ok(actions)
    }
}

fn spellings() -> String {
    OPERATOR_ACTIONS
        .iter()
        .map(|(name, _)| *name)
        .collect::<Vec<_>>()
        .join(", ")
}
