//! All MAVLink I/O (being written).
pub mod codec;
pub mod connection;
pub mod frame;
pub mod vehicle;
