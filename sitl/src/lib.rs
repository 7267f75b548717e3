//! tandem-sitl: vehicle physics (sans-IO) and, later, the MAVLink stand-in.
pub mod physics;
