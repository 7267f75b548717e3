//! placeholder while the physics is written
