//! `[formations.<name>]`: each formation's ρ, α, β (angles fixed or of the
//! UGV heading), the UAV above the UGV, and above the platform's top.
//!
//! In: the raw tables (and the platform, checked once the world is known).
//! Out: the [`Formation`]s in name order.

use super::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// Tolerance on β = π/2 (expressions such as `pi/2` round).
const BETA_TOLERANCE_RAD: f64 = 1e-9;
/// Every formation keeps the UAV at least this far above the platform's top
/// (m): the landing formation is where the descent starts, not contact.
const MIN_FORMATION_CLEARANCE_M: f64 = 0.2;

impl Ctx<'_> {
    pub(super) fn formations(
        &self,
        raw: &Option<S<BTreeMap<String, S<RawFormation>>>>,
    ) -> Result<Vec<Formation>> {
        let mut out = Vec::new();
        let Some(map) = raw else { return Ok(out) };
        for (name, f) in map.get_ref() {
            let prefix = format!("formations.{name}");
            let line = self.line(f);
            let r = f.get_ref();
            let rho_m = self.num(&prefix, "rho_m", &r.rho_m, Rule::Positive, None, "m", line)?;
            let alpha = match &r.alpha_rad {
                Some(a) => self.angle(&format!("{prefix}.alpha_rad"), a, true)?,
                None => {
                    return Err(self.invalid(
                        format!("{prefix}.alpha_rad"),
                        line,
                        "missing: add `alpha_rad = <rad or \"expression\">`",
                    ))
                }
            };
            let beta_key = format!("{prefix}.beta_rad");
            let beta = match &r.beta_rad {
                Some(b) => {
                    let beta = self.angle(&beta_key, b, true)?;
                    self.check_elevation(&beta_key, self.line(b), &beta)?;
                    beta
                }
                None => {
                    return Err(self.invalid(
                        beta_key,
                        line,
                        "missing: add `beta_rad = <rad or \"expression\">`",
                    ))
                }
            };
            out.push(Formation {
                name: name.clone(),
                spec: FormationSpec { rho_m, alpha, beta },
            });
        }
        Ok(out)
    }

    /// Every formation keeps the UAV `MIN_FORMATION_CLEARANCE_M` above the
    /// platform's top (ρ sin β is the UAV's height above the ground, 2.16):
    /// a cruise or landing formation under it would fly the UAV into the UGV.
    pub(super) fn formations_above_platform(
        &self,
        raw: &Option<S<BTreeMap<String, S<RawFormation>>>>,
        formations: &[Formation],
        platform: &PlatformConfig,
    ) -> Result<()> {
        let Some(map) = raw else { return Ok(()) };
        let least = platform.height_m + MIN_FORMATION_CLEARANCE_M;
        for Formation { name, spec: f } in formations {
            let lowest_m = match &f.beta {
                Angle::Fixed(b) => f.rho_m * b.sin(),
                beta @ Angle::OfUgvHeading(_) => (0..HEADING_CHECK_SAMPLES)
                    .map(|i| {
                        f.rho_m
                            * beta
                                .at(-PI + (i + 1) as f64 * 2.0 * PI / HEADING_CHECK_SAMPLES as f64)
                                .sin()
                    })
                    .fold(f64::INFINITY, f64::min),
            };
            if lowest_m < least {
                let line = map
                    .get_ref()
                    .get(name)
                    .map(|r| {
                        r.get_ref()
                            .rho_m
                            .as_ref()
                            .map_or_else(|| self.line(r), |v| self.line(v))
                    })
                    .unwrap_or(1);
                return Err(self.invalid(
                    format!("formations.{name}"),
                    line,
                    format!(
                        "puts the UAV {lowest_m:.2} m above the ground (rho_m · sin(beta_rad)), under the platform's top ({:.2} m) plus {MIN_FORMATION_CLEARANCE_M} m: raise rho_m or beta_rad",
                        platform.height_m
                    ),
                ));
            }
        }
        Ok(())
    }

    /// β must put the UAV above the UGV's control point: (0, π/2].
    fn check_elevation(&self, key: &str, line: usize, beta: &Angle) -> Result<()> {
        let bad = |v: f64| !(v > 0.0 && v <= FRAC_PI_2 + BETA_TOLERANCE_RAD);
        let offending = match beta {
            Angle::Fixed(v) => bad(*v).then_some(*v),
            Angle::OfUgvHeading(_) => (0..HEADING_CHECK_SAMPLES)
                .map(|i| beta.at(-PI + (i + 1) as f64 * 2.0 * PI / HEADING_CHECK_SAMPLES as f64))
                .find(|v| bad(*v)),
        };
        match offending {
            Some(v) => Err(self.invalid(
                key,
                line,
                format!("elevation {v} rad would put the UAV at or below the UGV: use a value in (0, pi/2]"),
            )),
            None => Ok(()),
        }
    }
}
