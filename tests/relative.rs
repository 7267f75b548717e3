//! Two GPS receivers, which disagree by metres: the offset between the UAV's and the
//! UGV's position sources, measured before the flight and from the landing
//! target, judged by the simulated world's truth.

mod common;

use tandem::mission::{Mission, OffsetEstimation};
use tandem::run::lockstep::{self, SimOptions, SimRun};
use tandem::supervisor::events::EventKind;

fn fly(m: &Mission, o: &SimOptions) -> SimRun {
    lockstep::run_lockstep(m, o, &mut |_| {}).unwrap_or_else(|e| panic!("{e:#}"))
}

/// The UAV's receiver 1.5 m off horizontally and 1 m vertically (the
/// constant part of what two standalone receivers disagree by).
fn biased() -> SimOptions {
    SimOptions {
        adjust: Some(|c| c.sim.uav.position_bias_m = [1.2, -0.9, 1.0]),
        ..SimOptions::default()
    }
}

/// GIVEN 4.1.2 (land on the moving UGV, ride, take off, land on the stopped
/// one) and a UAV whose source is 1.5 m / 1 m off the UGV's, WHEN tandem
/// takes the reports as they are, THEN the pre-flight check refuses the
/// start (the UAV seems off the platform), and with the check widened the
/// first landing never touches down on the platform: it times out aligning
/// over where the biased source puts it; WHEN it measures the offset on the
/// platform first (the default), THEN both landings are on it, within 5 cm.
#[test]
fn a_constant_offset_is_measured_before_the_flight() {
    let m = common::mission("thesis_4_1_2.toml");
    assert_eq!(m.relative.estimate, OffsetEstimation::Preflight);

    let mut blind = m.clone();
    blind.relative.estimate = OffsetEstimation::None;
    blind.relative.max_preflight_offset_m = 0.75;
    match lockstep::run_lockstep(&blind, &biased(), &mut |_| {}) {
        Err(lockstep::SimError::Start(tandem::supervisor::StartError::PreFlight(msg))) => {
            assert!(msg.contains("relative.estimate"), "{msg}")
        }
        Err(e) => panic!("expected a pre-flight refusal, got {e}"),
        Ok(run) => panic!("it flew: {}", run.summary.human()),
    }
    blind.relative.max_preflight_offset_m = 3.0;
    let run = fly(&blind, &biased());
    let s = &run.summary;
    eprintln!("reports as they are: {}", s.human());
    common::assert_landing_timed_out(s);

    let run = fly(&m, &biased());
    let s = &run.summary;
    eprintln!("pre-flight estimate: {}", s.human());
    assert!(s.completed, "{}", s.human());
    common::assert_judged_by_world(s);
    common::assert_lands_every_time(&m, s, 0.05);
    let estimated = s
        .events
        .iter()
        .find_map(|e| match e.kind {
            EventKind::OffsetEstimated {
                east_m,
                north_m,
                up_m,
                ..
            } => Some([east_m, north_m, up_m]),
            _ => None,
        })
        .expect("the estimate is an event");
    for (got, want) in estimated.iter().zip([1.2, -0.9, 1.0]) {
        assert!((got - want).abs() < 0.02, "{estimated:?}");
    }
}
