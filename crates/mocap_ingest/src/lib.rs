//! # mocap_ingest
//!
//! Reads sensor links (serial ports, Bluetooth rfcomm devices, pseudo-terminals) on one
//! thread each, decodes them with [`mocap_core::protocol`], stamps every sample with a
//! monotonic host receive time and hands it to the application over a bounded channel.
#![warn(missing_docs)]

pub mod discovery;
