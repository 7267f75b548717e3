//! Mission texts for tests: one navigate phase along a path, flown in the
//! thesis' cruise formation (4.9: the UAV 1.5 m straight above the UGV's
//! control point) at Vmax 0.4 m/s, with the keys each test changes and the
//! tables it adds.
//!
//! In: the path and the changes. Out: TOML text (a `String`), for
//! `Mission::from_toml_str`. Text only, no crate types, so that the
//! library's own unit tests can include this file as well as the
//! integration tests.

#![allow(dead_code)]

/// A mission's text, built key by key.
#[derive(Debug, Clone)]
pub struct MissionText {
    name: String,
    ugv: Vec<String>,
    uav: Vec<String>,
    path: String,
    until: String,
    avoidance: Vec<String>,
    tables: Vec<String>,
}

impl MissionText {
    /// `name`, following `path` (the body of its `[path]` table) to its
    /// end.
    pub fn navigate(name: &str, path: &str) -> MissionText {
        MissionText {
            name: name.to_string(),
            ugv: Vec::new(),
            uav: Vec::new(),
            path: path.to_string(),
            until: r#"until = "path_end""#.to_string(),
            avoidance: Vec::new(),
            tables: Vec::new(),
        }
    }

    /// Along `waypoints` (TOML, e.g. `[[0, 0], [12, 0]]`) to their end.
    pub fn waypoints(name: &str, waypoints: &str) -> MissionText {
        MissionText::navigate(name, &format!("waypoints = {waypoints}"))
    }

    /// A key of `[ugv]`, e.g. `sensor_range_m = 2.0`.
    pub fn ugv(mut self, key: &str) -> MissionText {
        self.ugv.push(key.to_string());
        self
    }

    /// A key of `[uav]`.
    pub fn uav(mut self, key: &str) -> MissionText {
        self.uav.push(key.to_string());
        self
    }

    /// The UGV's axle at (x, y), heading `yaw_rad`.
    pub fn ugv_start(self, x_m: f64, y_m: f64, yaw_rad: f64) -> MissionText {
        self.ugv(&format!(
            "start = {{ x_m = {x_m}, y_m = {y_m}, yaw_rad = {yaw_rad} }}"
        ))
    }

    /// The UAV flying at (x, y, z) from the start.
    pub fn uav_start(self, x_m: f64, y_m: f64, z_m: f64) -> MissionText {
        self.uav(&format!(
            "start = {{ x_m = {x_m}, y_m = {y_m}, z_m = {z_m} }}"
        ))
    }

    /// When the navigate phase ends, e.g. `laps = 1`.
    pub fn until(mut self, line: &str) -> MissionText {
        self.until = line.to_string();
        self
    }

    /// Avoidance on, with the detection and avoidance radii (thesis 4.3.1:
    /// 1.2 and 0.8 m).
    pub fn avoidance(mut self, r_det_m: f64, r_avd_m: f64) -> MissionText {
        self.avoidance.extend([
            format!("r_det_m = {r_det_m}"),
            format!("r_avd_m = {r_avd_m}"),
        ]);
        self
    }

    /// A key of `[avoidance]`, e.g. `cluster = "ellipse"`.
    pub fn avoidance_key(mut self, key: &str) -> MissionText {
        self.avoidance.push(key.to_string());
        self
    }

    /// The mission's time limit (`failsafe.max_mission_s`).
    pub fn max_mission_s(self, s: f64) -> MissionText {
        self.table(&format!("[failsafe]\nmax_mission_s = {s}"))
    }

    /// A standing world obstacle.
    pub fn obstacle(self, x_m: f64, y_m: f64, radius_m: f64) -> MissionText {
        self.obstacle_in("world.obstacles", x_m, y_m, radius_m, "")
    }

    /// An obstacle in the array of tables `table` (`world.obstacles`,
    /// `avoidance.known_obstacles`) with more `keys` (lines).
    pub fn obstacle_in(
        self,
        table: &str,
        x_m: f64,
        y_m: f64,
        radius_m: f64,
        keys: &str,
    ) -> MissionText {
        self.table(&format!(
            "[[{table}]]\nx_m = {x_m}\ny_m = {y_m}\nradius_m = {radius_m}\n{keys}"
        ))
    }

    /// Standing world obstacles, (x, y, body radius) each.
    pub fn obstacles(self, field: &[(f64, f64, f64)]) -> MissionText {
        field.iter().fold(self, |m, &(x, y, r)| m.obstacle(x, y, r))
    }

    /// Any table, appended as it is.
    pub fn table(mut self, text: &str) -> MissionText {
        self.tables.push(text.trim_end().to_string());
        self
    }

    /// The TOML.
    pub fn text(&self) -> String {
        let table = |name: &str, keys: &[String]| {
            if keys.is_empty() {
                String::new()
            } else {
                format!("[{name}]\n{}\n", keys.join("\n"))
            }
        };
        let mut text = format!(
            "name = \"{}\"\n{}{}[path]\n{}\n[controller]\nvmax_mps = 0.4\n\
             [formations.cruise]\nrho_m = 1.5\nalpha_rad = 0\nbeta_rad = \"pi/2\"\n\
             [[phases]]\nkind = \"navigate\"\nformation = \"cruise\"\n{}\n{}",
            self.name,
            table("ugv", &self.ugv),
            table("uav", &self.uav),
            self.path,
            self.until,
            table("avoidance", &self.avoidance),
        );
        for t in &self.tables {
            text.push_str(t);
            text.push('\n');
        }
        text
    }
}
