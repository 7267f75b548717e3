//! Prints tandem-sitl's copter figures for the steps and the figure eight
//! that `sitl/tools/measure_arducopter.py` measures on the real firmware,
//! so the two can be set side by side (`sitl/FIRMWARE.md`).
//!
//! Run: `cargo run -p tandem-sitl --example copter_response [bebop]`
//! (default: the ArduCopter-like copter; `bebop`: thesis Table 1). The
//! physics figures come first, then the MAVLink stand-in's (timeouts,
//! landings) flown through [`Sim`] as the measurement flies the firmware.

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use nalgebra::Vector3;
use tandem_sitl::config::{SimConfig, VehicleId};
use tandem_sitl::physics::copter::TABLE_1_K;
use tandem_sitl::physics::response::{
    step_figures, step_response, track_figure_eight, EightTargets,
};
use tandem_sitl::physics::{
    Contact, Copter, CopterCommand, CopterParams, CopterStart, CopterState, GuidedTarget,
    LandedState, YawTarget,
};
use tandem_sitl::vehicle::Sim;

fn main() -> anyhow::Result<()> {
    let params = match std::env::args().nth(1).as_deref() {
        Some("bebop") => CopterParams::bebop(TABLE_1_K),
        _ => CopterParams::default(),
    };
    let hover = || Copter::flying(params, Vector3::new(0.0, 0.0, 20.0), Vector3::zeros(), 0.0);
    let vel = |x: f64, y: f64, z: f64, r: f64| CopterCommand::Velocity {
        vel_mps: Vector3::new(x, y, z),
        yaw_rate_radps: r,
    };
    let print = |name: &str, samples: &[(f64, f64)], from: f64, to: f64, unit: &str| {
        match step_figures(samples, from, to) {
        Some(f) => println!(
            "step {name}: rise63 {:.3} s, peak {:.3} {unit}/s, overshoot {:.1} %, settle5 {:.2} s, final {:.3} {unit}",
            f.rise63_s, f.peak_rate, f.overshoot_pct, f.settle5_s.unwrap_or(f64::NAN), f.final_value
        ),
        None => println!("step {name}: never reaches 63 %"),
    }
    };
    type Measure = fn(&CopterState) -> f64;
    let axes: [(&str, usize, f64, Measure); 7] = [
        ("vx 0.5", 0, 0.5, |s| s.vel_mps.x),
        ("vx 1.0", 0, 1.0, |s| s.vel_mps.x),
        ("vx 2.0", 0, 2.0, |s| s.vel_mps.x),
        ("vy 1.0", 1, 1.0, |s| s.vel_mps.y),
        ("vz 0.5 down", 2, -0.5, |s| s.vel_mps.z),
        ("vz 0.5 up", 2, 0.5, |s| s.vel_mps.z),
        ("vz 1.0 up", 2, 1.0, |s| s.vel_mps.z),
    ];
    for (name, axis, v, measure) in axes {
        let mut c = hover()?;
        let mut cmd = [0.0; 3];
        cmd[axis] = v;
        let up = step_response(&mut c, vel(cmd[0], cmd[1], cmd[2], 0.0), 8.0, measure);
        print(name, &up, 0.0, v, "m/s");
        let down = step_response(&mut c, vel(0.0, 0.0, 0.0, 0.0), 8.0, measure);
        print(&format!("{name} -> 0"), &down, v, 0.0, "m/s");
    }
    for rate in [1.0, 2.0] {
        let mut c = hover()?;
        let s = step_response(&mut c, vel(0.0, 0.0, 0.0, -rate), 4.0, |s| {
            -s.yaw_rate_radps
        });
        print(
            &format!("yaw rate {rate} rad/s (clockwise)"),
            &s,
            0.0,
            rate,
            "rad/s",
        );
    }
    let mut c = hover()?;
    let turn = CopterCommand::Guided(GuidedTarget {
        yaw: YawTarget::Angle {
            yaw_rad: -std::f64::consts::FRAC_PI_2,
            rate_radps: 0.0,
        },
        ..GuidedTarget::hold()
    });
    let s = step_response(&mut c, turn, 6.0, |s| -s.yaw_rad);
    print(
        "heading +90 deg (clockwise)",
        &s,
        0.0,
        std::f64::consts::FRAC_PI_2,
        "rad",
    );
    for (name, targets) in [
        ("vel 1479", EightTargets::Velocity),
        ("pos+vel 0x0DC0", EightTargets::PositionVelocity),
        ("pos+vel+acc 0x0C00", EightTargets::PositionVelocityAccel),
    ] {
        let f = track_figure_eight(params, targets, 50.0)?;
        println!(
            "track {name}: rms {:.3} m, max {:.3} m, |dz| max {:.3} m",
            f.rms_m, f.max_m, f.height_change_max_m
        );
    }
    for alt_m in [10.0, 5.0] {
        let mut c = Copter::landed(params, Vector3::zeros(), 0.0, Contact::Ground)?;
        c.arm()?;
        c.step(CopterCommand::Takeoff { altitude_m: alt_m }, 0.0);
        let (mut t, mut t_takeoff, mut t_in_air, mut climb) = (0.0, None, None, 0.0f64);
        let mut t_lift = None;
        while t < 30.0 && t_in_air.is_none() {
            c.step(CopterCommand::Idle, 0.01);
            t += 0.01;
            climb = climb.max(c.state.vel_mps.z);
            if t_lift.is_none() && c.state.pos_m.z >= 0.05 {
                t_lift = Some(t);
            }
            match c.state.landed_state {
                LandedState::Takeoff if t_takeoff.is_none() => t_takeoff = Some(t),
                LandedState::InAir => t_in_air = Some(t),
                _ => {}
            }
        }
        println!(
            "take-off to {alt_m} m: TAKEOFF at {:.2} s, 5 cm up at {:.2} s, IN_AIR at {:.2} s (z {:.2} m), max climb {climb:.2} m/s",
            t_takeoff.unwrap_or(f64::NAN),
            t_lift.unwrap_or(f64::NAN),
            t_in_air.unwrap_or(f64::NAN),
            c.state.pos_m.z
        );
    }
    let mut c = Copter::flying(params, Vector3::new(0.0, 0.0, 2.0), Vector3::zeros(), 0.0)?;
    let (mut t, mut touchdown, mut on_ground) = (0.0, None, None);
    while t < 15.0 && on_ground.is_none() {
        c.step(vel(0.0, 0.0, -0.5, 0.0), 0.01);
        t += 0.01;
        if touchdown.is_none() && c.state.contact == Contact::Ground {
            touchdown = Some(t);
        }
        if c.state.landed_state == LandedState::OnGround {
            on_ground = Some(t);
        }
    }
    if let (Some(a), Some(b)) = (touchdown, on_ground) {
        println!("velocity landing: touchdown -> ON_GROUND {:.2} s", b - a);
    }
    stand_in(params)
}

const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};
const UAV: VehicleId = VehicleId::Uav;
const STEP_S: f64 = 0.01;

/// SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED (NED metres, radians).
fn target(mask: u16, pos: [f32; 3], vel: [f32; 3], yaw_rate: f32) -> apm::MavMessage {
    apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: pos[0],
        y: pos[1],
        z: pos[2],
        vx: vel[0],
        vy: vel[1],
        vz: vel[2],
        yaw_rate,
        type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

fn run(sim: &mut Sim, seconds: f64) {
    for _ in 0..(seconds / STEP_S).round() as usize {
        sim.step(STEP_S);
    }
    sim.drain(UAV);
}

/// World ENU position as LOCAL_NED of a copter whose EKF origin is the
/// world origin.
fn ned(sim: &Sim) -> Vector3<f64> {
    let p = sim.world().copter().state.pos_m;
    Vector3::new(p.y, p.x, -p.z)
}

/// The GUID_TIMEOUT cases and the two landings of the measurement, through
/// the MAVLink stand-in.
fn stand_in(params: CopterParams) -> anyhow::Result<()> {
    let mut config = SimConfig {
        ekf_delay_s: 0.0,
        ..SimConfig::default()
    };
    config.world.copter_params = params;
    config.world.copter_start = CopterStart::InAir {
        pos_m: Vector3::new(0.0, 0.0, 10.0),
        vel_mps: Vector3::zeros(),
        yaw_rad: 0.0,
    };
    config.uav.ekf_origin = Some(config.datum);
    let mut sim = Sim::new(&config)?;
    run(&mut sim, 3.0);
    // Velocity 1 m/s north for 3 s, then silence.
    for _ in 0..30 {
        sim.receive(UAV, &GCS, &target(1479, [0.0; 3], [1.0, 0.0, 0.0], 0.0));
        run(&mut sim, 0.1);
    }
    let t_last = sim.t_s() - 0.1;
    let mut slowing = None;
    while sim.t_s() < t_last + 8.0 {
        run(&mut sim, STEP_S);
        if slowing.is_none() && sim.world().copter().state.vel_mps.y < 0.9 {
            slowing = Some(sim.t_s() - t_last);
        }
    }
    println!(
        "timeout, velocity: slowing {:.2} s after the last setpoint",
        slowing.unwrap_or(f64::NAN)
    );
    // Position + velocity at 1 m/s north with yaw rate 0.5 rad/s, 4 s.
    let start = ned(&sim);
    let mut last_north = 0.0;
    for i in 0..40 {
        last_north = start.x as f32 + i as f32 * 0.1;
        let pos = [last_north, start.y as f32, start.z as f32];
        sim.receive(UAV, &GCS, &target(0x05C0, pos, [1.0, 0.0, 0.0], 0.5));
        run(&mut sim, 0.1);
    }
    let t_last = sim.t_s() - 0.1;
    let (mut slowing, mut yaw_stop) = (None, None);
    while sim.t_s() < t_last + 10.0 {
        run(&mut sim, STEP_S);
        let s = sim.world().copter().state;
        if slowing.is_none() && s.vel_mps.y < 0.9 {
            slowing = Some(sim.t_s() - t_last);
        }
        if yaw_stop.is_none() && s.yaw_rate_radps.abs() < 0.1 {
            yaw_stop = Some(sim.t_s() - t_last);
        }
    }
    println!(
        "timeout, pos+vel: slowing {:.2} s, yaw stops {:.2} s after the last target; travel after it {:.2} m",
        slowing.unwrap_or(f64::NAN),
        yaw_stop.unwrap_or(f64::NAN),
        ned(&sim).x - f64::from(last_north)
    );
    // One position target 3 m east, then silence for 15 s.
    let here = ned(&sim);
    let pos = [here.x as f32, here.y as f32 + 3.0, here.z as f32];
    sim.receive(UAV, &GCS, &target(0x0DF8, pos, [0.0; 3], 0.0));
    let mut max_speed: f64 = 0.0;
    for _ in 0..1500 {
        run(&mut sim, STEP_S);
        max_speed = max_speed.max(sim.world().copter().state.vel_mps.norm());
    }
    println!(
        "timeout, position only: east after 15 s {:.2} m, max speed {max_speed:.2} m/s",
        ned(&sim).y - here.y
    );
    // A streamed 0.5 m/s descent onto the ground, kept streaming.
    let (mut touchdown, mut on_ground, mut disarmed) = (None, None, None);
    while disarmed.is_none() && sim.t_s() < 200.0 {
        sim.receive(UAV, &GCS, &target(1479, [0.0; 3], [0.0, 0.0, 0.5], 0.0));
        for _ in 0..10 {
            run(&mut sim, STEP_S);
            let s = sim.world().copter().state;
            let t = sim.t_s();
            if touchdown.is_none() && s.contact != Contact::Airborne {
                touchdown = Some(t);
            }
            if on_ground.is_none() && s.landed_state == LandedState::OnGround {
                on_ground = Some(t);
            }
            if disarmed.is_none() && !s.armed {
                disarmed = Some(t);
            }
        }
    }
    if let (Some(a), Some(b), Some(c)) = (touchdown, on_ground, disarmed) {
        println!(
            "velocity landing through GUIDED: touchdown -> ON_GROUND {:.2} s, -> disarmed {:.2} s",
            b - a,
            c - a
        );
    }
    // LAND mode from 5 m.
    config.world.copter_start = CopterStart::InAir {
        pos_m: Vector3::new(0.0, 0.0, 5.0),
        vel_mps: Vector3::zeros(),
        yaw_rad: 0.0,
    };
    let mut sim = Sim::new(&config)?;
    run(&mut sim, 1.0);
    let land = apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        command: apm::MavCmd::MAV_CMD_NAV_LAND,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    sim.receive(UAV, &GCS, &land);
    let (mut touchdown, mut on_ground, mut disarmed, mut descent) = (None, None, None, 0.0f64);
    while disarmed.is_none() && sim.t_s() < 60.0 {
        run(&mut sim, STEP_S);
        let s = sim.world().copter().state;
        let t = sim.t_s();
        descent = descent.max(-s.vel_mps.z);
        if touchdown.is_none() && s.contact != Contact::Airborne {
            touchdown = Some(t);
        }
        if on_ground.is_none() && s.landed_state == LandedState::OnGround {
            on_ground = Some(t);
        }
        if disarmed.is_none() && !s.armed {
            disarmed = Some(t);
        }
    }
    if let (Some(a), Some(b), Some(c)) = (touchdown, on_ground, disarmed) {
        println!(
            "LAND: fastest descent {descent:.2} m/s, touchdown -> ON_GROUND {:.2} s, ON_GROUND -> disarmed {:.2} s",
            b - a,
            c - b
        );
    }
    Ok(())
}
