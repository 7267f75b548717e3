//! `[perception]`: where obstacle reports come from (a connection and a
//! system id of their own), the radius given to what a range ring sees, and
//! whether the mission needs a live source.
//!
//! In: the raw table and the avoidance settings (a source is required when
//! avoidance is on, unless the table says otherwise). Out: [`PerceptionConfig`].

use super::*;

impl Ctx<'_> {
    pub(super) fn perception(
        &self,
        raw: &Option<S<RawPerception>>,
        avoidance: &AvoidanceConfig,
    ) -> Result<PerceptionConfig> {
        Ok(match raw {
            None => PerceptionConfig {
                connection: None,
                system_id: None,
                obstacle_radius_m: DEFAULT_SECTOR_OBSTACLE_RADIUS_M,
                required: avoidance.enabled,
            },
            Some(t) => {
                let line = self.line(t);
                let p = t.get_ref();
                PerceptionConfig {
                    connection: self.connection("perception.connection", &p.connection)?,
                    system_id: match &p.system_id {
                        None => None,
                        Some(_) => Some(self.system_id("perception.system_id", &p.system_id, 0)?),
                    },
                    obstacle_radius_m: self.num(
                        "perception",
                        "obstacle_radius_m",
                        &p.obstacle_radius_m,
                        Rule::Positive,
                        Some(DEFAULT_SECTOR_OBSTACLE_RADIUS_M),
                        "m",
                        line,
                    )?,
                    required: self.flag(&p.required, avoidance.enabled),
                }
            }
        })
    }
}
