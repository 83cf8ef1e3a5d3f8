//! The home configuration: where the device's generic controlled count, its scale of singular
//! values, its motor-to-handle gain and its task are measured (one update there).

use super::model::{DeviceModel, Task};
use super::update::{DeviceData, update};
use crate::error::Result;

impl DeviceModel {
    /// Sets the home configuration (concatenated joint vector): the default starting guess of
    /// assembly and inverse kinematics.
    ///
    /// It also fixes the device's generic controlled count (the mobility by rank at home, 5 for
    /// the HD²): a configuration with fewer controlled directions has lost one, and
    /// [`analyze`](Self::analyze) reports it with zero singular values and class serial; and the
    /// device's scale of singular values (the largest of the controlled device Jacobian at home),
    /// against which a lost direction is judged, so a uniform collapse of every direction is a
    /// singularity too.
    pub fn with_home(mut self, q: Vec<f64>) -> Result<Self> {
        self.check_q(&q)?;
        let mut data = DeviceData::new(&self);
        update(&self, &mut data, &q)?;
        // What the device controls decides its controlled basis (a point task's is the point's
        // translations), so the scale of its singular values is taken after it is known.
        let controlled = self.mobility_by_rank(&data).controlled;
        self.task = Some(task_at(&data, controlled));
        update(&self, &mut data, &q)?;
        self.generic_controlled = Some(self.mobility_by_rank(&data).controlled);
        self.generic_sigma_max = self.device_singular_values(&data).first().copied();
        self.generic_gain = Some(data.device_gain()).filter(|g| *g > 0.0);
        self.home = Some(q);
        Ok(self)
    }
}

/// The task at an updated configuration: the rank of the velocity rows of the device
/// Jacobian (singular values above 1e-9 of the largest) and, for rank 1 or 2, the normal or
/// direction from their SVD.
fn task_at(data: &DeviceData, controlled: usize) -> Task {
    let d = data.device_jacobian();
    let jv = d.rows(3, 3).clone_owned();
    let mut normal = nalgebra::Vector3::zeros();
    let mut translations = 0;
    if jv.ncols() > 0 {
        let svd = jv.svd(true, false);
        let smax = svd.singular_values.max();
        let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
        idx.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
        translations = idx
            .iter()
            .filter(|&&i| smax > 0.0 && svd.singular_values[i] > 1e-9 * smax)
            .count();
        if let Some(u) = svd.u.as_ref() {
            let col = |i: usize| nalgebra::Vector3::new(u[(0, i)], u[(1, i)], u[(2, i)]);
            normal = match translations {
                // The plane's normal: the cross product of its two directions.
                2 => col(idx[0]).cross(&col(idx[1])).normalize(),
                1 => col(idx[0]),
                _ => normal,
            };
            // One sign for every platform: the largest component positive.
            let imax = normal.iamax();
            if normal[imax] < 0.0 {
                normal = -normal;
            }
        }
    }
    Task {
        controlled,
        translations,
        normal,
        generic: !data.parallel_singular(),
    }
}
