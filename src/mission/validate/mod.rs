//! Stage two: raw file structs → a validated [`Mission`]. Each check names
//! the dotted key and the line of the value (or of its table when the key is
//! missing) and says what to change.
//!
//! In: the TOML text. Out: a [`Mission`], or the first [`MissionError`].
//!
//! # Layout
//! A file per section of the mission file, each an `impl Ctx` that reads
//! its raw table into the validated type; the shared readers (numbers and
//! their plausible ranges, choices, angles, the error with key and line)
//! are in `ctx`:
//! `path`, `vehicles` (`[ugv]`, `[uav]`), `controller`, `formations`,
//! `phases`, `avoidance`, `obstacles` (known and world obstacles, their
//! windows and motions), `world`, `sim`, `failsafe`, `perception`,
//! `signing`, `relative`, `gcs`.

mod avoidance;
mod controller;
mod ctx;
mod failsafe;
mod formations;
mod gcs;
mod obstacles;
mod path;
mod perception;
mod phases;
mod relative;
mod signing;
mod sim;
mod vehicles;
mod world;

use super::error::LineIndex;
use super::limits::{limit_for, Limit, MAX_EXTENT_M};
use super::raw::*;
use super::*;
use ctx::{fmt_list, join, Rule, HEADING_CHECK_SAMPLES};
use std::collections::BTreeMap;

type Result<T> = std::result::Result<T, MissionError>;

pub(crate) fn mission_from_str(text: &str) -> Result<Mission> {
    let lines = LineIndex::new(text);
    let raw: RawMission = toml::from_str(text).map_err(|e| lines.toml_error(&e))?;
    let ctx = Ctx { lines: &lines };
    ctx.mission(raw, text)
}

/// The file's line index: every error names the line of its value.
struct Ctx<'a> {
    lines: &'a LineIndex<'a>,
}

impl Ctx<'_> {
    /// The whole mission, section by section (the order matters where one
    /// section's check needs another's values).
    fn mission(&self, raw: RawMission, text: &str) -> Result<Mission> {
        let name = match &raw.name {
            Some(n) if !n.get_ref().trim().is_empty() => n.get_ref().trim().to_string(),
            Some(n) => {
                return Err(self.invalid("name", self.line(n), "is empty: give the mission a name"))
            }
            None => {
                return Err(self.invalid(
                    "name",
                    1,
                    "missing: add `name = \"...\"` at the top of the file",
                ))
            }
        };
        let description = raw
            .description
            .as_ref()
            .map(|d| d.get_ref().clone())
            .unwrap_or_default();
        // Both reach the terminal: an escape sequence in them could rewrite
        // what the operator sees.
        if let Some(n) = &raw.name {
            self.printable_text("name", self.line(n), &name, false)?;
        }
        if let Some(d) = &raw.description {
            self.printable_text("description", self.line(d), &description, true)?;
        }

        let (path_spec, path) = self.path(&raw.path)?;
        let ugv = self.ugv(&raw.ugv, &path)?;
        let uav = self.uav(&raw.uav)?;
        self.vehicle_ids(&raw, &ugv, &uav)?;
        let controller = self.controller(&raw.controller, &ugv)?;
        let formations = self.formations(&raw.formations)?;
        let phases = self.phases(&raw.phases, &formations, &path, &uav)?;
        let avoidance = self.avoidance(&raw.avoidance, &ugv)?;
        let world = self.world(&raw.world, &avoidance, &ugv)?;
        self.formations_above_platform(&raw.formations, &formations, &world.platform)?;
        let sim = self.sim(&raw.sim)?;
        let failsafe = self.failsafe(&raw.failsafe, &phases)?;
        let perception = self.perception(&raw.perception, &avoidance)?;
        let signing = self.signing(&raw.signing)?;
        let relative = self.relative(&raw.relative, &world.platform)?;
        let gcs = self.gcs(&raw.gcs)?;
        Ok(Mission {
            name,
            description,
            ugv,
            uav,
            path_spec,
            path,
            controller,
            formations,
            phases,
            avoidance,
            world,
            sim,
            failsafe,
            perception,
            signing,
            relative,
            gcs,
            source: text.to_string(),
        })
    }
}

#[cfg(test)]
mod tests;
