//! The pure method: numbers in, numbers out. Nothing here knows a mission
//! file, a socket or a clock (thesis chapter 2).
//!
//! - [`frames`]: ENU / NED / FRD newtypes and every conversion between them.
//! - [`expr`]: mission-file expressions (`0.8*sin(2*pi*s/100)`, `psi1 + pi`).
//! - [`ellipse`]: ellipses enclosing clusters of avoidance circles.
//! - [`path`]: sampled mission paths, windowed closest point, tangent, curvature.
//! - [`formation`]: formation transforms and Jacobians (2.16–2.19, 2.26–2.27, 2.41).
//! - [`relative`]: the offset between the two vehicles' position sources,
//!   the position smoother, landing-target sightings.
//! - [`control`]: the control layers (2.20–2.43) and the controller that joins them.
pub mod control;
pub mod ellipse;
pub mod expr;
pub mod formation;
pub mod frames;
pub mod path;
pub mod relative;
