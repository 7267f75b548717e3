//! `[[phases]]`: each phase's kind, the keys its kind takes, its formation
//! (resolved to a [`FormationId`]) and end condition, and an order the UAV
//! can fly (take-off needs it landed, navigate and land need it flying,
//! ride needs it on the platform).
//!
//! In: the raw tables, the formations, the path, the UAV's start. Out: the
//! [`Phase`]s.

use super::*;

impl Ctx<'_> {
    pub(super) fn phases(
        &self,
        raw: &Option<S<Vec<S<RawPhase>>>>,
        formations: &[Formation],
        path: &Path,
        uav: &UavConfig,
    ) -> Result<Vec<Phase>> {
        let list = match raw {
            Some(l) if !l.get_ref().is_empty() => l.get_ref(),
            _ => {
                return Err(self.invalid(
                    "phases",
                    self.table_line(raw),
                    "the mission has no phases: add at least one [[phases]] table with a kind (takeoff, navigate, land, ride, hold)",
                ))
            }
        };
        let mut state = if uav.start.is_flying() {
            UavWhere::Flying
        } else if uav.start == UavStart::Platform {
            UavWhere::OnPlatform
        } else {
            UavWhere::OnGround
        };
        let mut cause = "uav.start".to_string();
        let mut out = Vec::with_capacity(list.len());
        for (i, p) in list.iter().enumerate() {
            let prefix = format!("phases[{i}]");
            let line = self.line(p);
            let kind = self.phase_kind(&prefix, line, p.get_ref(), formations, path)?;
            state = self.next_state(&prefix, line, &kind, state, &cause)?;
            cause = format!("{prefix} ({})", kind.name());
            out.push(Phase { kind, line });
        }
        Ok(out)
    }

    fn phase_kind(
        &self,
        prefix: &str,
        line: usize,
        p: &RawPhase,
        formations: &[Formation],
        path: &Path,
    ) -> Result<PhaseKind> {
        let kind_key = format!("{prefix}.kind");
        let Some(kind_value) = &p.kind else {
            return Err(self.invalid(
                kind_key,
                line,
                "missing: add `kind = \"takeoff\" | \"navigate\" | \"land\" | \"ride\" | \"hold\"`",
            ));
        };
        let kind = kind_value.get_ref().as_str();
        let accepts: &[&str] = match kind {
            "takeoff" | "land" => &["ugv", "formation"],
            "navigate" => &["formation", "duration_s", "distance_m", "laps", "until"],
            "ride" => &["duration_s", "distance_m", "laps", "until"],
            "hold" => &["duration_s"],
            other => {
                return Err(self.invalid(
                    kind_key,
                    self.line(kind_value),
                    format!(
                        "'{other}' is not a phase kind: use takeoff, navigate, land, ride or hold"
                    ),
                ))
            }
        };
        let present: [(&str, Option<usize>); 6] = [
            ("ugv", p.ugv.as_ref().map(|v| self.line(v))),
            ("formation", p.formation.as_ref().map(|v| self.line(v))),
            ("duration_s", p.duration_s.as_ref().map(|v| self.line(v))),
            ("distance_m", p.distance_m.as_ref().map(|v| self.line(v))),
            ("laps", p.laps.as_ref().map(|v| self.line(v))),
            ("until", p.until.as_ref().map(|v| self.line(v))),
        ];
        for (field, at) in present {
            if let (Some(l), false) = (at, accepts.contains(&field)) {
                return Err(self.invalid(
                    join(prefix, field),
                    l,
                    format!(
                        "`{field}` does not apply to a {kind} phase (it takes: {}): remove it",
                        accepts.join(", ")
                    ),
                ));
            }
        }
        let ugv = || {
            self.choice(
                &join(prefix, "ugv"),
                &p.ugv,
                &[
                    ("stopped", UgvMotion::Stopped),
                    ("moving", UgvMotion::Moving),
                ],
                UgvMotion::Stopped,
            )
        };
        let formation = || self.formation_ref(prefix, line, &p.formation, formations);
        Ok(match kind {
            "takeoff" => PhaseKind::TakeOff {
                ugv: ugv()?,
                formation: formation()?,
            },
            "land" => PhaseKind::Land {
                ugv: ugv()?,
                formation: formation()?,
            },
            "navigate" => {
                let formation = formation()?;
                PhaseKind::Navigate {
                    formation,
                    until: self.until(prefix, line, kind, p, path)?,
                }
            }
            "ride" => PhaseKind::Ride {
                until: self.until(prefix, line, kind, p, path)?,
            },
            _ => PhaseKind::Hold {
                until: Until::Duration {
                    s: self.num(
                        prefix,
                        "duration_s",
                        &p.duration_s,
                        Rule::Positive,
                        None,
                        "s",
                        line,
                    )?,
                },
            },
        })
    }

    fn formation_ref(
        &self,
        prefix: &str,
        line: usize,
        value: &Option<S<String>>,
        formations: &[Formation],
    ) -> Result<FormationId> {
        let key = join(prefix, "formation");
        let defined = if formations.is_empty() {
            "none: add a [formations.<name>] table".to_string()
        } else {
            let names: Vec<&str> = formations.iter().map(|f| f.name.as_str()).collect();
            names.join(", ")
        };
        let Some(v) = value else {
            return Err(self.invalid(
                key,
                line,
                format!("missing: name the formation to fly (defined: {defined})"),
            ));
        };
        let name = v.get_ref();
        formation_id(formations, name).ok_or_else(|| {
            self.invalid(
                key,
                self.line(v),
                format!("unknown formation '{name}' (defined: {defined})"),
            )
        })
    }

    /// Exactly one end condition among duration_s, distance_m, laps, until.
    fn until(
        &self,
        prefix: &str,
        line: usize,
        kind: &str,
        p: &RawPhase,
        path: &Path,
    ) -> Result<Until> {
        let given: Vec<&str> = [
            ("duration_s", p.duration_s.is_some()),
            ("distance_m", p.distance_m.is_some()),
            ("laps", p.laps.is_some()),
            ("until", p.until.is_some()),
        ]
        .iter()
        .filter(|(_, on)| *on)
        .map(|(n, _)| *n)
        .collect();
        match given.as_slice() {
            [] => Err(self.invalid(
                prefix,
                line,
                format!("{kind} needs one end condition: add duration_s, distance_m, laps or until = \"path_end\""),
            )),
            [_] => {
                if p.duration_s.is_some() {
                    let s = self.num(prefix, "duration_s", &p.duration_s, Rule::Positive, None, "s", line)?;
                    Ok(Until::Duration { s })
                } else if p.distance_m.is_some() {
                    let m = self.num(prefix, "distance_m", &p.distance_m, Rule::Positive, None, "m", line)?;
                    Ok(Until::Distance { m })
                } else if let Some(l) = &p.laps {
                    let n = self.num(prefix, "laps", &p.laps, Rule::Positive, None, "laps", line)?;
                    if !path.is_closed() {
                        return Err(self.invalid(
                            join(prefix, "laps"),
                            self.line(l),
                            "laps need a closed path: set path.closed = true or use distance_m or until = \"path_end\"",
                        ));
                    }
                    Ok(Until::Laps { n })
                } else if let Some(u) = &p.until {
                    let key = join(prefix, "until");
                    if u.get_ref() != "path_end" {
                        return Err(self.invalid(
                            key,
                            self.line(u),
                            format!("'{}' is not an end condition: the only one by name is \"path_end\"", u.get_ref()),
                        ));
                    }
                    if path.is_closed() {
                        return Err(self.invalid(
                            key,
                            self.line(u),
                            "a closed path has no end: use laps, distance_m or duration_s",
                        ));
                    }
                    Ok(Until::PathEnd)
                } else {
                    Err(self.invalid(prefix, line, format!("{kind} needs one end condition")))
                }
            }
            several => Err(self.invalid(
                prefix,
                line,
                format!("{kind} has several end conditions ({}): keep one", several.join(", ")),
            )),
        }
    }

    /// The UAV's state after `kind`, or why `kind` is impossible now.
    fn next_state(
        &self,
        prefix: &str,
        line: usize,
        kind: &PhaseKind,
        state: UavWhere,
        cause: &str,
    ) -> Result<UavWhere> {
        let key = join(prefix, "kind");
        let refuse = |needs: &str, fix: &str| {
            Err(self.invalid(
                &key,
                line,
                format!(
                    "{} needs the UAV {needs}, but it is {} after {cause}: {fix}",
                    kind.name(),
                    state.describe()
                ),
            ))
        };
        match (kind, state) {
            (PhaseKind::TakeOff { .. }, UavWhere::Flying) => {
                refuse("landed", "land it first or remove this take-off")
            }
            (PhaseKind::TakeOff { .. }, _) => Ok(UavWhere::Flying),
            (PhaseKind::Navigate { .. }, UavWhere::Flying) => Ok(UavWhere::Flying),
            (PhaseKind::Navigate { .. }, _) => {
                refuse("flying", "add a takeoff before it, or use a ride phase")
            }
            (PhaseKind::Land { .. }, UavWhere::Flying) => Ok(UavWhere::OnPlatform),
            (PhaseKind::Land { .. }, _) => {
                refuse("flying", "add a takeoff before it or remove this landing")
            }
            (PhaseKind::Ride { .. }, UavWhere::OnPlatform) => Ok(UavWhere::OnPlatform),
            (PhaseKind::Ride { .. }, _) => refuse(
                "on the UGV's platform",
                "add a land phase before it, or use navigate",
            ),
            (PhaseKind::Hold { .. }, s) => Ok(s),
        }
    }
}

/// Where the UAV is while the phase order is checked.
#[derive(Debug, Clone, Copy, PartialEq)]
enum UavWhere {
    OnPlatform,
    OnGround,
    Flying,
}

impl UavWhere {
    fn describe(self) -> &'static str {
        match self {
            UavWhere::OnPlatform => "landed on the UGV",
            UavWhere::OnGround => "on the ground",
            UavWhere::Flying => "flying",
        }
    }
}
