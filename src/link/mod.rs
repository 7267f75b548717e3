//! All MAVLink I/O (being written).
pub mod codec;
pub mod frame;
