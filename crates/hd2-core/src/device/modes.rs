//! Every assembly mode for given motors: multi-start Newton on the loop closure with the motors
//! held, de-duplicated by handle pose, in a stable order.

use std::f64::consts::PI;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use super::analysis::Classification;
use super::model::DeviceModel;
use super::position::{AssemblyOptions, DeviceState};
use super::update::DeviceData;
use crate::arm::JointKind;
use crate::arm::ik::scaled_norm;
use crate::error::{Error, Result};
use crate::lie::Se3;

/// Settings of [`DeviceModel::assemble_all`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeSearch {
    /// Starting configurations tried (default 3000: on Dietmaier's Gough–Stewart platform
    /// (`examples/gough_stewart.toml`, spherical joints), seed 0, 1744 starts close the loop
    /// and each of the 40 postures is hit 6 to 96 times; 1000 starts find all 40 for seeds 0,
    /// 1 and 2, some only once). The first is the home configuration (zeros without a home);
    /// every other one draws each passive joint uniformly: a revolute over a full turn, a
    /// prismatic within one length scale of its home value, a spherical joint's rotation
    /// vector in [−2, 2]³ (a ball of every rotation).
    pub starts: usize,
    /// Seed of the starts (`rand_pcg::Pcg64Mcg`, stable across versions and machines).
    pub seed: u64,
    /// Two closed configurations are one assembly mode when their handle poses differ by less
    /// than this (rad, and m divided by the length scale; default 1e-7).
    pub distinct: f64,
    /// A start counts as closed when its closure residual ends below this (default 1e-11).
    pub closure: f64,
}

impl Default for ModeSearch {
    fn default() -> Self {
        Self {
            starts: 3000,
            seed: 0,
            distinct: 1e-7,
            closure: 1e-11,
        }
    }
}

/// One assembly mode: a closed configuration for the given motors.
#[derive(Clone, Debug, PartialEq)]
pub struct AssemblyMode {
    /// The configuration (motors exactly as given; passive revolutes wrapped into (−π, π]).
    pub state: DeviceState,
    /// Its class ([`DeviceModel::analyze`]).
    pub classification: Classification,
    /// How many starts converged to it (a rough size of its basin).
    pub hits: usize,
}

/// The result of [`DeviceModel::assemble_all`].
#[derive(Clone, Debug, PartialEq)]
pub struct AssemblyModes {
    /// The distinct modes, ordered by handle position `x`, then `y`, then `z`.
    pub modes: Vec<AssemblyMode>,
    /// Starts tried.
    pub starts: usize,
    /// Starts that closed the loop.
    pub converged: usize,
}

impl DeviceModel {
    /// Every assembly mode this search finds for the motor values `active` (active order):
    /// Newton on the loop closure with the motors held (least squares over the passives, as
    /// [`AssemblyOptions::float_active`] `= false`), from `search.starts` starting
    /// configurations, keeping each closed configuration whose handle pose differs from every
    /// kept one (so two joint-space solutions with one handle pose — three revolutes' two
    /// Euler charts of one rotation, a parallelogram's mirror branch — are one mode, the one
    /// found first).
    ///
    /// It is a search, not a proof: a mode with a tiny basin can be missed (more `starts` find
    /// more); [`AssemblyMode::hits`] shows how often each was found. Errors: wrong length or
    /// NaN motors, zero starts; an empty list is not an error (these motors close no loop).
    pub fn assemble_all(&self, active: &[f64], search: &ModeSearch) -> Result<AssemblyModes> {
        self.check_active(active)?;
        if search.starts == 0 || search.starts > 100_000_000 {
            return Err(Error::InvalidArgument {
                reason: format!("starts must be in 1..=1e8, got {}", search.starts),
            });
        }
        if !(search.distinct > 0.0 && search.closure > 0.0) {
            return Err(Error::InvalidArgument {
                reason: "the distinctness and closure thresholds must be positive".into(),
            });
        }
        let base: Vec<f64> = match self.home.as_deref() {
            Some(h) => h.to_vec(),
            None => vec![0.0; self.joint_count()],
        };
        let held = AssemblyOptions {
            float_active: false,
            // Far starts need room: 40 steps of up to 1 rad close a third of random starts on a
            // general Gough–Stewart platform (0.3 rad steps: one in a hundred).
            max_iterations: 40,
            max_step: 1.0,
            ..AssemblyOptions::default()
        };
        let l = self.length_scale;
        // Each start draws from its own generator (seed, start index), so the starts — and the
        // modes, de-duplicated in start order below — do not depend on the thread count.
        let closed: Vec<Option<(Vec<f64>, Se3, f64)>> = (0..search.starts)
            .into_par_iter()
            .map_init(
                || (DeviceData::new(self), base.clone()),
                |(data, q), s| {
                    q.copy_from_slice(&base);
                    for (g, &(k, j)) in self.active.iter().enumerate() {
                        q[self.q_offsets[k] + j] = active[g];
                    }
                    if s > 0 {
                        let mut rng = Pcg64Mcg::seed_from_u64(
                            search.seed ^ (s as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                        );
                        for &(k, j) in &self.passive {
                            let i = self.q_offsets[k] + j;
                            q[i] = match self.arms[k].arm.coordinate_joint(j).kind {
                                JointKind::Revolute => rng.random_range(-PI..PI),
                                JointKind::Prismatic => base[i] + l * rng.random_range(-1.0..1.0),
                                // A rotation-vector component: the ball |φ| ≤ π ⊂ [−2, 2]³
                                // covers every rotation.
                                JointKind::Spherical => rng.random_range(-2.0..2.0),
                            };
                        }
                    }
                    self.close_loop(data, q, &held).ok()?;
                    let residual = data.closure_residual();
                    (residual < search.closure).then(|| (q.clone(), data.handles[0], residual))
                },
            )
            .collect();
        let converged = closed.iter().filter(|c| c.is_some()).count();
        let mut found: Vec<(DeviceState, usize)> = Vec::new();
        for (mut qs, pose, residual) in closed.into_iter().flatten() {
            if let Some(hit) = found
                .iter_mut()
                .find(|(st, _)| scaled_norm(&st.handle_pose.difference(&pose), l) < search.distinct)
            {
                hit.1 += 1;
                continue;
            }
            for (g, &(k, j)) in self.active.iter().enumerate() {
                qs[self.q_offsets[k] + j] = active[g];
            }
            for &(k, j) in &self.passive {
                self.normalize_at(&mut qs, k, j);
            }
            found.push((
                DeviceState {
                    q: qs,
                    handle_pose: pose,
                    closure_residual: residual,
                    floated: Vec::new(),
                    iterations: 0,
                },
                1,
            ));
        }
        let mut data = DeviceData::new(self);
        let mut modes = Vec::with_capacity(found.len());
        for (state, hits) in found {
            let classification = self.analyze_with(&mut data, &state.q)?.classification;
            modes.push(AssemblyMode {
                state,
                classification,
                hits,
            });
        }
        modes.sort_by(|a, b| {
            let (p, r) = (
                a.state.handle_pose.translation(),
                b.state.handle_pose.translation(),
            );
            p.x.total_cmp(&r.x)
                .then(p.y.total_cmp(&r.y))
                .then(p.z.total_cmp(&r.z))
        });
        Ok(AssemblyModes {
            modes,
            starts: search.starts,
            converged,
        })
    }
}
