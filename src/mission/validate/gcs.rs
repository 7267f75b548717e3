//! `[gcs]`: the operator's ground stations, each a connection string.
//!
//! In: the raw table. Out: [`GcsConfig`].

use super::*;

impl Ctx<'_> {
    /// `[gcs]`: each endpoint a connection string.
    pub(super) fn gcs(&self, raw: &Option<S<RawGcs>>) -> Result<GcsConfig> {
        let Some(t) = raw else {
            return Ok(GcsConfig::default());
        };
        let mut endpoints = Vec::new();
        if let Some(list) = &t.get_ref().endpoints {
            for (i, e) in list.get_ref().iter().enumerate() {
                let key = format!("gcs.endpoints[{i}]");
                let value = Some(e.clone());
                if let Some(c) = self.connection(&key, &value)? {
                    endpoints.push(c);
                }
            }
        }
        Ok(GcsConfig { endpoints })
    }
}
