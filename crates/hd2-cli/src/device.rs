//! Loading the device: a file or the built-in preset.

use std::path::Path;

use anyhow::Context;
use hd2_core::device::DeviceModel;

/// The device from `path`, or the HD² preset.
pub fn load(path: Option<&Path>) -> anyhow::Result<DeviceModel> {
    match path {
        Some(p) => Ok(hd2_io::device::device_from_toml_file(p)?),
        None => DeviceModel::hd2().context("building the HD² preset"),
    }
}
