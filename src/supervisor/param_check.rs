//! Would the vehicles' own GCS failsafe catch tandem's death? Their
//! parameters say, read during the start-up: beside it, never in its way.
//!
//! In: ticks of the start-up, and each vehicle's view, where intake keeps
//! the PARAM_VALUEs of the parameters read here ([`reads`]). Out:
//! PARAM_REQUEST_READ frames by name (the ArduPilot 4.7 name and the older
//! one together: a firmware answers for the one it has, and ignores the
//! other), one [`EventKind::ParameterAdvice`] (a warning) per setting that
//! lets tandem die unnoticed, saying what to set, and one
//! [`EventKind::ParametersUnread`] (information) per vehicle for what did
//! not answer within [`PARAM_READ_TIMEOUT_S`] of the first request, or
//! before the flight began. Nothing here can fail or hold up the start-up,
//! and nothing is ever written to a vehicle (no PARAM_SET).
//!
//! What is read, and when it is advice (measured on ArduCopter and
//! ArduRover 4.7 SITL, `/work/figs/gcs-fw.md`; README "Flying with a
//! ground station"):
//! - `MAV_GCS_SYSID` (`SYSID_MYGCS` before 4.7) other than tandem's system
//!   id: only that id's HEARTBEATs reset the vehicle's GCS-failsafe timer,
//!   so with another GCS at that id the vehicle never notices tandem die;
//! - `FS_GCS_ENABLE` = 0: no GCS failsafe at all;
//! - `MAV_OPTIONS` (`SYSID_ENFORCE`) bit 0 while ground stations are
//!   attached: the vehicle takes MAVLink from its MAV_GCS_SYSID alone and
//!   drops the operator's commands unanswered;
//! - the rover's `FS_ACTION` = 0: its GCS failsafe does nothing;
//! - `FS_GCS_TIMEOUT` is read into the view only.
//!
//! Known limitations: each setting is judged once, on its first answer; an
//! answer that comes after the flight began is kept in the view but not
//! judged; a ground station that changes a parameter later is not seen.

use super::context::Context;
use super::events::EventKind;
use crate::executor::outcome::Vehicle;
use crate::link::codec::{self, ParamNumber};

/// How long a vehicle has to answer, from the first request (vehicle s):
/// ArduPilot answers within milliseconds; a link that drops PARAM_* (or a
/// stand-in that does not speak it) is not waited for longer.
pub const PARAM_READ_TIMEOUT_S: f64 = 5.0;
/// Unanswered parameters are asked for again this often (vehicle s): a
/// request or its answer lost on a lossy radio.
pub const PARAM_REQUEST_PERIOD_S: f64 = 1.0;

/// One setting of a vehicle's GCS failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Setting {
    GcsSysid,
    Options,
    FsGcsEnable,
    FsGcsTimeout,
    FsAction,
}

const SETTINGS: [Setting; 5] = [
    Setting::GcsSysid,
    Setting::Options,
    Setting::FsGcsEnable,
    Setting::FsGcsTimeout,
    Setting::FsAction,
];

impl Setting {
    /// Its parameter names, the ArduPilot 4.7 one first.
    fn names(self) -> &'static [&'static str] {
        match self {
            Setting::GcsSysid => &["MAV_GCS_SYSID", "SYSID_MYGCS"],
            Setting::Options => &["MAV_OPTIONS", "SYSID_ENFORCE"],
            Setting::FsGcsEnable => &["FS_GCS_ENABLE"],
            Setting::FsGcsTimeout => &["FS_GCS_TIMEOUT"],
            Setting::FsAction => &["FS_ACTION"],
        }
    }

    /// Whether vehicle `v` has it (ArduCopter has no FS_ACTION).
    fn applies(self, v: Vehicle) -> bool {
        self != Setting::FsAction || v == Vehicle::Ugv
    }

    fn index(self) -> usize {
        SETTINGS.iter().position(|s| *s == self).unwrap_or(0)
    }

    /// Its names for people: `MAV_GCS_SYSID (SYSID_MYGCS)`.
    fn label(self) -> String {
        match self.names() {
            [new, old] => format!("{new} ({old})"),
            names => names.join(", "),
        }
    }

    /// What it should be, for someone who checks it by hand.
    fn should_be(self, v: Vehicle, our_system_id: u8) -> String {
        match (self, v) {
            (Setting::GcsSysid, _) => {
                format!("MAV_GCS_SYSID (SYSID_MYGCS) = {our_system_id} (tandem's --sysid)")
            }
            (Setting::Options, _) => {
                "MAV_OPTIONS bit 0 (SYSID_ENFORCE) off when a ground station flies beside tandem"
                    .into()
            }
            (Setting::FsGcsEnable, Vehicle::Uav) => "FS_GCS_ENABLE = 1 (RTL) or 5 (LAND)".into(),
            (Setting::FsGcsEnable, Vehicle::Ugv) => "FS_GCS_ENABLE = 1".into(),
            (Setting::FsGcsTimeout, _) => "FS_GCS_TIMEOUT = 5 (s)".into(),
            (Setting::FsAction, _) => "FS_ACTION = 2 (HOLD)".into(),
        }
    }
}

/// Whether `name` is one of the parameters read here (intake keeps only those).
pub(super) fn reads(name: &str) -> bool {
    SETTINGS.iter().any(|s| s.names().contains(&name))
}

/// What is read of one vehicle so far.
#[derive(Debug, Clone, Copy, Default)]
struct VehicleRead {
    first_asked_s: Option<f64>,
    last_asked_s: f64,
    /// Per setting (by [`Setting::index`]), whether it was answered and judged.
    judged: [bool; SETTINGS.len()],
    /// Every setting judged, or the rest given up.
    done: bool,
}

/// The parameter check of both vehicles.
#[derive(Debug, Clone, Default)]
pub(super) struct ParamCheck {
    vehicles: [VehicleRead; 2],
}

fn slot(v: Vehicle) -> usize {
    match v {
        Vehicle::Ugv => 0,
        Vehicle::Uav => 1,
    }
}

impl ParamCheck {
    /// Judges what has answered, asks again for what has not, and gives up
    /// on it once [`PARAM_READ_TIMEOUT_S`] has passed. A vehicle is asked
    /// only once it has been heard.
    pub fn tick(&mut self, cx: &mut Context) {
        let now = cx.now_s;
        for v in cx.used() {
            let read = &mut self.vehicles[slot(v)];
            if read.done || cx.view(v).heartbeat.is_none() {
                continue;
            }
            judge_answers(cx, v, read);
            let open = open_settings(v, read);
            if open.is_empty() {
                read.done = true;
                continue;
            }
            match read.first_asked_s {
                Some(first_s) if now - first_s >= PARAM_READ_TIMEOUT_S => {
                    give_up(cx, v, read, &open, now - first_s);
                }
                Some(_) if now - read.last_asked_s < PARAM_REQUEST_PERIOD_S => {}
                _ => {
                    read.first_asked_s.get_or_insert(now);
                    read.last_asked_s = now;
                    ask(cx, v, &open);
                }
            }
        }
    }

    /// The start-up is over: what has answered is judged, the rest is said
    /// to be unread (the flight does not wait for it).
    pub fn conclude(&mut self, cx: &mut Context) {
        let now = cx.now_s;
        for v in cx.used() {
            let read = &mut self.vehicles[slot(v)];
            if read.done {
                continue;
            }
            judge_answers(cx, v, read);
            let open = open_settings(v, read);
            match read.first_asked_s {
                Some(first_s) if !open.is_empty() => give_up(cx, v, read, &open, now - first_s),
                _ => read.done = true,
            }
        }
    }
}

/// The settings of `v` not answered yet.
fn open_settings(v: Vehicle, read: &VehicleRead) -> Vec<Setting> {
    SETTINGS
        .into_iter()
        .filter(|s| s.applies(v) && !read.judged[s.index()])
        .collect()
}

/// Judges each setting that has answered since the last tick.
fn judge_answers(cx: &mut Context, v: Vehicle, read: &mut VehicleRead) {
    for s in SETTINGS {
        if !s.applies(v) || read.judged[s.index()] {
            continue;
        }
        let Some((name, value)) = cx.view(v).param(s.names()) else {
            continue;
        };
        read.judged[s.index()] = true;
        if let Some(advice) = advice(cx, v, s, name, value) {
            tracing::debug!(%v, name, %value, "parameter advice");
            cx.event(EventKind::ParameterAdvice {
                vehicle: v,
                parameter: name.to_string(),
                value,
                advice,
            });
        }
    }
}

/// PARAM_REQUEST_READ for every name of `open`.
fn ask(cx: &mut Context, v: Vehicle, open: &[Setting]) {
    let target = cx.vehicles[v].target;
    for name in open.iter().flat_map(|s| s.names()) {
        match codec::encode_param_request_read(target, name) {
            Ok(msg) => cx.send(v, msg),
            Err(e) => tracing::debug!(error = %e, "parameter not asked for"),
        }
    }
}

fn give_up(cx: &mut Context, v: Vehicle, read: &mut VehicleRead, open: &[Setting], waited_s: f64) {
    read.done = true;
    let our = cx.config.our_system_id;
    let check = open
        .iter()
        .map(|s| s.should_be(v, our))
        .collect::<Vec<_>>()
        .join(", ");
    cx.event(EventKind::ParametersUnread {
        vehicle: v,
        parameters: open.iter().map(|s| s.label()).collect(),
        waited_s,
        check,
    });
}

/// What to set when setting `s` (answered as `name` = `value`) lets tandem
/// die unnoticed; `None` when it is fine.
fn advice(cx: &Context, v: Vehicle, s: Setting, name: &str, value: ParamNumber) -> Option<String> {
    let our = cx.config.our_system_id;
    match s {
        Setting::GcsSysid if value.as_f64() != f64::from(our) => Some(format!(
            "set {name} = {our} (tandem's --sysid) on the {v}, or its GCS failsafe will not see tandem die: only HEARTBEATs from system {value} reset it"
        )),
        Setting::FsGcsEnable if value.integer() == Some(0) => Some(match v {
            Vehicle::Uav => format!(
                "set {name} = 1 (RTL) or 5 (LAND) on the uav, or it will not act when tandem dies: it has no GCS failsafe"
            ),
            Vehicle::Ugv => format!(
                "set {name} = 1 (with FS_ACTION = 2: HOLD) on the ugv, or it will not stop by itself when tandem dies: it has no GCS failsafe"
            ),
        }),
        Setting::Options
            if cx.config.ground_stations && value.integer().is_some_and(|o| o & 1 != 0) =>
        {
            let set = if name == "SYSID_ENFORCE" {
                "SYSID_ENFORCE = 0".to_string()
            } else {
                format!("{name} bit 0 off ({name} = {})", value.integer().unwrap_or(1) & !1)
            };
            Some(format!(
                "set {set} on the {v}, or it drops the ground stations' commands unanswered: it takes MAVLink only from its MAV_GCS_SYSID"
            ))
        }
        Setting::FsAction if v == Vehicle::Ugv && value.integer() == Some(0) => Some(format!(
            "set {name} = 2 (HOLD) on the ugv, or its GCS failsafe does nothing when tandem dies"
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::Mission;
    use crate::supervisor::events::Event;
    use crate::supervisor::{Action, Input, LinkId, Supervisor, SupervisorConfig};
    use mavlink::dialects::ardupilotmega as apm;
    use mavlink::MavHeader;

    fn mission() -> Mission {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("missions")
            .join("thesis_4_1_2.toml");
        Mission::load(&path).unwrap_or_else(|e| panic!("{e}"))
    }

    fn heartbeat(v: Vehicle) -> apm::MavMessage {
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: match v {
                Vehicle::Ugv => apm::MavType::MAV_TYPE_GROUND_ROVER,
                Vehicle::Uav => apm::MavType::MAV_TYPE_QUADROTOR,
            },
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: apm::MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    /// ArduPilot's PARAM_VALUE: the value as a float32, whatever its type.
    fn value(name: &str, v: f32) -> apm::MavMessage {
        let param_type = if name == "FS_GCS_TIMEOUT" {
            apm::MavParamType::MAV_PARAM_TYPE_REAL32
        } else {
            apm::MavParamType::MAV_PARAM_TYPE_INT16
        };
        apm::MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
            param_value: v,
            param_count: 1354,
            param_index: 0,
            param_id: name.into(),
            param_type,
        })
    }

    /// A supervisor fed by hand: both vehicles' HEARTBEATs once a second,
    /// ticks at its deadlines and every 0.1 s; what it sends and says is kept.
    struct Bench {
        sup: Supervisor,
        t_s: f64,
        events: Vec<Event>,
        sent: Vec<(f64, LinkId, apm::MavMessage)>,
    }

    impl Bench {
        fn new(ground_stations: bool) -> Bench {
            let config = SupervisorConfig {
                ground_stations,
                ..SupervisorConfig::default()
            };
            Bench {
                sup: Supervisor::new(mission(), config),
                t_s: 0.0,
                events: Vec::new(),
                sent: Vec::new(),
            }
        }

        fn from(&mut self, v: Vehicle, msg: &apm::MavMessage) {
            let header = MavHeader {
                system_id: u32::from(self.sup.cx.vehicles[v].target.system_id),
                component_id: 1,
                sequence: 0,
            };
            let link = v.into();
            self.sup.handle(
                self.t_s,
                Input::Frame {
                    link,
                    header: &header,
                    msg,
                },
            );
            self.drain();
        }

        fn drain(&mut self) {
            while let Some(a) = self.sup.poll_action() {
                match a {
                    Action::Event(e) => self.events.push(e),
                    Action::Send { link, msg } => self.sent.push((self.t_s, link, msg)),
                    _ => {}
                }
            }
        }

        /// Runs to `until_s`, ticking at each deadline the supervisor asks for.
        fn run_until(&mut self, until_s: f64) {
            while self.t_s < until_s {
                let tenth = (self.t_s * 10.0 + 1e-9).floor() as u64 + 1;
                let grid_s = tenth as f64 / 10.0;
                let deadline_s = self.sup.next_deadline_s();
                if deadline_s < grid_s && deadline_s > self.t_s {
                    self.t_s = deadline_s;
                } else {
                    self.t_s = grid_s;
                    if tenth % 10 == 1 {
                        for v in Vehicle::BOTH {
                            self.from(v, &heartbeat(v));
                        }
                    }
                }
                self.sup.handle(self.t_s, Input::Tick);
                self.drain();
            }
        }

        /// The parameter names asked of `v` (each asked by name).
        fn asked(&self, v: Vehicle) -> Vec<String> {
            self.sent
                .iter()
                .filter(|(_, link, _)| *link == LinkId::from(v))
                .filter_map(|(_, _, m)| match m {
                    apm::MavMessage::PARAM_REQUEST_READ(r) => {
                        assert_eq!(r.param_index, -1, "by name");
                        Some(r.param_id.to_str().unwrap_or("?").to_string())
                    }
                    _ => None,
                })
                .collect()
        }

        fn advice(&self) -> Vec<(Vehicle, String, ParamNumber, String)> {
            self.events
                .iter()
                .filter_map(|e| match &e.kind {
                    EventKind::ParameterAdvice {
                        vehicle,
                        parameter,
                        value,
                        advice,
                    } => Some((*vehicle, parameter.clone(), *value, advice.clone())),
                    _ => None,
                })
                .collect()
        }

        fn unread(&self) -> Vec<(Vehicle, Vec<String>, f64)> {
            self.events
                .iter()
                .filter_map(|e| match &e.kind {
                    EventKind::ParametersUnread {
                        vehicle,
                        parameters,
                        waited_s,
                        ..
                    } => Some((*vehicle, parameters.clone(), *waited_s)),
                    _ => None,
                })
                .collect()
        }

        /// `v` answers like ArduPilot 4.7 with these values.
        fn answer(&mut self, v: Vehicle, answers: &[(&str, f32)]) {
            for (name, x) in answers {
                self.from(v, &value(name, *x));
            }
        }
    }

    /// GIVEN a copter whose MAV_GCS_SYSID is 1 (tandem is 255) WHEN it
    /// answers the start-up's reads THEN one warning says to set 255, and
    /// nothing else about it; the rover, silent, ends in one notice.
    #[test]
    fn a_gcs_sysid_other_than_ours_is_advised_against() {
        let mut b = Bench::new(false);
        b.run_until(0.5);
        let asked = b.asked(Vehicle::Uav);
        for name in [
            "MAV_GCS_SYSID",
            "SYSID_MYGCS",
            "MAV_OPTIONS",
            "SYSID_ENFORCE",
            "FS_GCS_ENABLE",
            "FS_GCS_TIMEOUT",
        ] {
            assert!(asked.iter().any(|a| a == name), "{name} not in {asked:?}");
        }
        assert!(!asked.iter().any(|a| a == "FS_ACTION"), "{asked:?}");
        assert!(b.asked(Vehicle::Ugv).iter().any(|a| a == "FS_ACTION"));
        b.answer(
            Vehicle::Uav,
            &[
                ("MAV_GCS_SYSID", 1.0),
                ("MAV_OPTIONS", 0.0),
                ("FS_GCS_ENABLE", 1.0),
                ("FS_GCS_TIMEOUT", 5.0),
            ],
        );
        b.run_until(8.0);
        let advice = b.advice();
        assert_eq!(advice.len(), 1, "{advice:?}");
        let (vehicle, parameter, value, text) = &advice[0];
        assert_eq!(
            (*vehicle, parameter.as_str(), *value),
            (Vehicle::Uav, "MAV_GCS_SYSID", ParamNumber::Integer(1))
        );
        assert!(
            text.starts_with("set MAV_GCS_SYSID = 255 (tandem's --sysid) on the uav"),
            "{text}"
        );
        assert_eq!(
            b.sup.view(Vehicle::Uav).param(&["MAV_GCS_SYSID"]),
            Some(("MAV_GCS_SYSID", ParamNumber::Integer(1)))
        );
        // The silent rover: one notice after PARAM_READ_TIMEOUT_S, naming
        // all it did not answer; then no more requests.
        let unread = b.unread();
        assert_eq!(unread.len(), 1, "{unread:?}");
        assert_eq!(unread[0].0, Vehicle::Ugv);
        assert_eq!(unread[0].1.len(), 5, "{unread:?}");
        assert!(
            within_a_tick_after(unread[0].2, PARAM_READ_TIMEOUT_S),
            "{unread:?}"
        );
        let last_ugv_request_s = b
            .sent
            .iter()
            .filter(|(_, l, m)| {
                *l == LinkId::Ugv && matches!(m, apm::MavMessage::PARAM_REQUEST_READ(_))
            })
            .map(|(t, _, _)| *t)
            .fold(0.0, f64::max);
        assert!(last_ugv_request_s < PARAM_READ_TIMEOUT_S + 0.5);
    }

    /// GIVEN both vehicles set as the README says (MAV_GCS_SYSID 255,
    /// FS_GCS_ENABLE 1, MAV_OPTIONS 0, the rover's FS_ACTION 2) WHEN they
    /// answer THEN nothing is said about them, and nothing is asked again.
    #[test]
    fn vehicles_set_as_advised_get_no_advice() {
        let mut b = Bench::new(true);
        b.run_until(0.5);
        let set = [
            ("MAV_GCS_SYSID", 255.0),
            ("MAV_OPTIONS", 0.0),
            ("FS_GCS_ENABLE", 1.0),
            ("FS_GCS_TIMEOUT", 5.0),
        ];
        b.answer(Vehicle::Uav, &set);
        b.answer(Vehicle::Ugv, &set);
        b.answer(Vehicle::Ugv, &[("FS_ACTION", 2.0)]);
        let asked = b.sent.len();
        b.run_until(10.0);
        assert_eq!(b.advice(), vec![]);
        assert_eq!(b.unread(), vec![]);
        let again = b.sent[asked..]
            .iter()
            .filter(|(_, _, m)| matches!(m, apm::MavMessage::PARAM_REQUEST_READ(_)))
            .count();
        assert_eq!(again, 0);
    }

    /// Older firmware answers to the old names. SYSID_ENFORCE = 1 locks out
    /// the operator only when ground stations are attached; FS_GCS_ENABLE
    /// 0 and the rover's FS_ACTION 0 are advice either way.
    #[test]
    fn old_names_and_the_other_findings() {
        for ground_stations in [false, true] {
            let mut b = Bench::new(ground_stations);
            b.run_until(0.5);
            b.answer(
                Vehicle::Ugv,
                &[
                    ("SYSID_MYGCS", 255.0),
                    ("SYSID_ENFORCE", 1.0),
                    ("FS_GCS_ENABLE", 0.0),
                    ("FS_GCS_TIMEOUT", 5.0),
                    ("FS_ACTION", 0.0),
                ],
            );
            b.answer(
                Vehicle::Uav,
                &[
                    ("MAV_GCS_SYSID", 255.0),
                    ("MAV_OPTIONS", 3.0),
                    ("FS_GCS_ENABLE", 5.0),
                    ("FS_GCS_TIMEOUT", 5.0),
                ],
            );
            b.run_until(8.0);
            let mut found: Vec<(Vehicle, String)> =
                b.advice().into_iter().map(|a| (a.0, a.1)).collect();
            found.sort_by_key(|(v, p)| (*v == Vehicle::Uav, p.clone()));
            let mut expected = vec![
                (Vehicle::Ugv, "FS_ACTION".to_string()),
                (Vehicle::Ugv, "FS_GCS_ENABLE".to_string()),
            ];
            if ground_stations {
                expected.push((Vehicle::Ugv, "SYSID_ENFORCE".to_string()));
                expected.push((Vehicle::Uav, "MAV_OPTIONS".to_string()));
            }
            assert_eq!(found, expected, "ground stations: {ground_stations}");
            assert_eq!(b.unread(), vec![]);
        }
    }

    /// The start-up against tandem-sitl, its PARAM_VALUEs dropped on the way
    /// back when `drop_params` (a link or firmware that does not answer).
    /// Returns when the mission started (vehicle s), the events, and how
    /// many PARAM_REQUEST_READ were sent.
    fn start_on_sitl(
        adjust: impl Fn(&mut tandem_sitl::config::SimConfig),
        drop_params: bool,
    ) -> (f64, Vec<Event>, usize) {
        use tandem_sitl::config::{VehicleId, PHYSICS_STEP_S};
        use tandem_sitl::vehicle::companion::COMPANION_COMPONENT_ID;
        use tandem_sitl::vehicle::{Sim, COMPONENT_ID};
        let m = mission();
        let mut config = crate::mission::world::sim_config(&m, m.sim.seed);
        adjust(&mut config);
        let mut sim = Sim::new(&config).expect("the mission's world");
        let mut sup = Supervisor::new(m, SupervisorConfig::default());
        let ours = MavHeader {
            system_id: u32::from(SupervisorConfig::default().our_system_id),
            component_id: SupervisorConfig::default().our_component_id,
            sequence: 0,
        };
        let id = |v| match v {
            Vehicle::Ugv => VehicleId::Ugv,
            Vehicle::Uav => VehicleId::Uav,
        };
        let (mut events, mut requests) = (Vec::new(), 0);
        sup.handle(0.0, Input::Tick);
        while sim.t_s() < 120.0 {
            while let Some(a) = sup.poll_action() {
                match a {
                    Action::Send { link, msg } => {
                        requests +=
                            usize::from(matches!(msg, apm::MavMessage::PARAM_REQUEST_READ(_)));
                        if let Some(v) = link.vehicle() {
                            sim.receive(id(v), &ours, &msg);
                        }
                    }
                    Action::Event(e) => {
                        if let EventKind::Ready { after_s } = e.kind {
                            return (after_s, events, requests);
                        }
                        events.push(e);
                    }
                    Action::Finished(end) => panic!("the start-up ended: {end:?}"),
                    Action::Step(_) => {}
                }
            }
            sim.step(PHYSICS_STEP_S);
            let t = sim.t_s();
            for v in Vehicle::BOTH {
                let companion = match v {
                    Vehicle::Ugv => sim.drain_companion(),
                    Vehicle::Uav => Vec::new(),
                };
                let frames = sim.drain(id(v)).into_iter().map(|m| (COMPONENT_ID, m));
                let companion = companion.into_iter().map(|m| (COMPANION_COMPONENT_ID, m));
                for (component_id, msg) in frames.chain(companion) {
                    if drop_params && matches!(msg, apm::MavMessage::PARAM_VALUE(_)) {
                        continue;
                    }
                    let header = MavHeader {
                        system_id: u32::from(sim.system_id(id(v))),
                        component_id,
                        sequence: 0,
                    };
                    let (link, msg) = (v.into(), &msg);
                    sup.handle(
                        t,
                        Input::Frame {
                            link,
                            header: &header,
                            msg,
                        },
                    );
                }
            }
            if t >= sup.next_deadline_s() {
                sup.handle(t, Input::Tick);
            }
        }
        panic!("not ready in 120 s: {events:?}");
    }

    /// `t_s` is `at_s` or at most one start-up tick (0.2 s) after it.
    fn within_a_tick_after(t_s: f64, at_s: f64) -> bool {
        (at_s - 1e-6..=at_s + 0.2 + 1e-6).contains(&t_s)
    }

    fn kinds(events: &[Event], pred: impl Fn(&EventKind) -> bool) -> Vec<&EventKind> {
        events.iter().map(|e| &e.kind).filter(|k| pred(k)).collect()
    }

    /// GIVEN tandem-sitl with a GCS failsafe and an EKF that takes 12 s
    /// WHEN its PARAM_VALUEs never reach tandem THEN the mission starts at
    /// the same instant as when they do, each vehicle ends in one notice
    /// after PARAM_READ_TIMEOUT_S, and the requests stop; when they do
    /// reach it, they are judged fine.
    #[test]
    fn a_vehicle_that_never_answers_does_not_delay_the_start() {
        let adjust = |c: &mut tandem_sitl::config::SimConfig| {
            c.ekf_delay_s = 12.0;
            c.fs_gcs_timeout_s = Some(5.0);
        };
        let (answered_s, answered, _) = start_on_sitl(adjust, false);
        let (silent_s, silent, requests) = start_on_sitl(adjust, true);
        assert_eq!(silent_s, answered_s, "the start-up took longer");
        assert!(answered_s > PARAM_READ_TIMEOUT_S + 2.0, "{answered_s}");
        let about_params = |k: &EventKind| {
            matches!(
                k,
                EventKind::ParameterAdvice { .. } | EventKind::ParametersUnread { .. }
            )
        };
        assert_eq!(kinds(&answered, about_params), Vec::<&EventKind>::new());
        let unread = kinds(&silent, about_params);
        assert_eq!(unread.len(), 2, "{unread:?}");
        for k in unread {
            let EventKind::ParametersUnread { waited_s, .. } = k else {
                panic!("{k:?}");
            };
            assert!(
                within_a_tick_after(*waited_s, PARAM_READ_TIMEOUT_S),
                "{k:?}"
            );
        }
        // At most one request per name per PARAM_REQUEST_PERIOD_S, then none.
        let names: usize = Vehicle::BOTH
            .iter()
            .map(|v| {
                SETTINGS
                    .iter()
                    .filter(|s| s.applies(*v))
                    .map(|s| s.names().len())
                    .sum::<usize>()
            })
            .sum();
        let rounds = (PARAM_READ_TIMEOUT_S / PARAM_REQUEST_PERIOD_S).ceil() as usize;
        assert!(requests <= names * rounds, "{requests} requests");
    }

    /// tandem-sitl's defaults have no GCS failsafe (FS_GCS_ENABLE 0): each
    /// vehicle is advised; a start-up quicker than PARAM_READ_TIMEOUT_S
    /// still ends the check (the old names never answer, and need not).
    #[test]
    fn tandem_sitl_without_a_gcs_failsafe_is_advised() {
        let (ready_s, events, _) = start_on_sitl(|_| {}, false);
        let advice: Vec<(Vehicle, &str)> = events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::ParameterAdvice {
                    vehicle, parameter, ..
                } => Some((*vehicle, parameter.as_str())),
                _ => None,
            })
            .collect();
        assert_eq!(
            advice,
            vec![
                (Vehicle::Ugv, "FS_GCS_ENABLE"),
                (Vehicle::Uav, "FS_GCS_ENABLE")
            ],
            "ready after {ready_s} s"
        );
    }
}
