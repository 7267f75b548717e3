//! Fuzzing, bounded in time, against careless and hostile input: property-based fuzz
//! targets with proptest strategies and shrinking, run for N cases or T
//! seconds, whichever first (`budget`).
//!
//! Targets (one `#[test]` each):
//! - `mission`: the mission parser, on arbitrary text and on mutations of
//!   the shipped missions (`mission`);
//! - `mission_flight`: shipped missions with extreme numbers, loaded and,
//!   when accepted, flown in lockstep to their end: no panic, no hang, every
//!   frame sent finite and within the link limits (`mission`);
//! - `expr`: the expression evaluator and the paths built from it (`expr`);
//! - `link_decode`: tandem's MAVLink decode path, bytes to typed values
//!   (`tandem_link`);
//! - `supervisor`: the same frames into a supervisor flying a mission in
//!   lockstep; what it sends stays finite and within limits (`tandem_link`);
//! - `sitl`: tandem-sitl's datagram decoding and vehicles, physics stepped
//!   (`sitl_link`).
//!
//! Each target's corpus is `tests/fuzz_regressions/<target>/`: the inputs
//! that failed once and hostile ones picked by hand, replayed by the
//! target's `saved_*` test, which fails without a corpus (a replay of
//! nothing checks nothing); the hostile missions and what the fuzzing
//! found have tests of their own (`regressions`).
//!
//! Short (default, ~5 s per target): `cargo test --test fuzz`.
//! Longer: `TANDEM_FUZZ_SECONDS=600 cargo test --release --test fuzz -- --nocapture`;
//! one target: `cargo test --release --test fuzz fuzz_supervisor -- --nocapture`;
//! elsewhere in the input space: `TANDEM_FUZZ_SEED=$RANDOM`. See `budget`.

#[path = "../common/mod.rs"]
mod common;

mod budget;
mod expr;
mod flight;
mod frames;
mod mission;
mod regressions;
mod sitl_link;
mod tandem_link;
