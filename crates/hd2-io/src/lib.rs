//! `hd2-io`: the external formats of hd2, one module each, so that `hd2-core` knows none.
//!
//! - [`urdf`]: read a serial arm from URDF (urdf-rs) and write any arm back as URDF text.
//! - [`device`]: the device file (TOML), the public description of an in-parallel device.
//! - [`mcap_log`]: the tracking log as MCAP that Foxglove displays.
//! - [`trajectory`]: trajectories from CSV files.
//! - [`table`]: tables as CSV and NPY.
//! - [`visual`]: simple link visuals shared by the URDF writer and the MCAP scene.
//! - [`files`]: reads that never block on special files and writes that never follow a link.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod device;
pub mod export;
pub mod files;
pub mod mcap_log;
pub mod memory;
pub mod table;
pub mod trajectory;
pub mod urdf;
pub mod visual;
