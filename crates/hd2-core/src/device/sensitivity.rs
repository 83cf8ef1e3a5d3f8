//! Design sensitivities of a device at a configuration: how the handle moves when a geometric
//! parameter changes and the motors hold their angles (the passives and the most loop-coupled
//! active adjust so the loop stays closed, exactly as in assembly).

use nalgebra::{DMatrix, Vector3, Vector6};

use super::model::DeviceModel;
use super::update::{DeviceData, RANK_TOL, loop_sign, update};
use crate::arm::parameter_jacobian;
use crate::error::{Error, Result};
use crate::linalg::{apply_qt, qr_col_piv, solve_r};

/// Handle-twist sensitivities: `matrix` is 6 × parameters, column `j` the twist `[ω; v]` of the
/// handle (world axes, `v` of the handle point) per unit change of parameter `names[j]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensitivity {
    /// `"<arm>.row<i>.<alpha|a|d|theta>"` and `"<arm>.base.<x|y|z|rx|ry|rz>"` (a base translation
    /// along, or a small rotation about, a world axis through the base origin).
    pub names: Vec<String>,
    /// The twists, one column per parameter.
    pub matrix: DMatrix<f64>,
    /// The active (index in active order) that floats to keep the loop closed, as in assembly
    /// (the largest `|c_k|`; at a symmetric configuration two can tie).
    pub floated: Option<usize>,
}

impl Sensitivity {
    /// First-order worst-case bound of the handle point error (m) and orientation error (rad)
    /// for parameter tolerances `±tolerances[j]`: `Σ |v_j| tol_j`, `Σ |ω_j| tol_j`.
    pub fn tolerance_bound(&self, tolerances: &[f64]) -> Result<(f64, f64)> {
        if tolerances.len() != self.names.len() {
            return Err(Error::WrongLength {
                what: "tolerances (one per parameter)",
                expected: self.names.len(),
                got: tolerances.len(),
            });
        }
        if tolerances.iter().any(|t| !t.is_finite() || *t < 0.0) {
            return Err(Error::NotFinite {
                what: "tolerances (finite, non-negative)",
            });
        }
        let (mut pos, mut rot) = (0.0, 0.0);
        for (j, t) in tolerances.iter().enumerate() {
            let c = self.matrix.column(j);
            rot += Vector3::new(c[0], c[1], c[2]).norm() * t;
            pos += Vector3::new(c[3], c[4], c[5]).norm() * t;
        }
        Ok((pos, rot))
    }
}

impl DeviceModel {
    /// Sensitivities of the handle pose at the (closed) configuration `q` to every DH parameter
    /// of every DH-built arm and to each arm's base pose. The loop equations with a parameter
    /// twist `g_k` on arm `k` read `J_p δθ_p − J_a[:, f] δθ_f = g_0 − g_k`, solved by QR with the
    /// floated active `f` of assembly; the handle twist is arm 0's `J^0 δθ^0 + g_0`.
    pub fn sensitivity(&self, q: &[f64]) -> Result<Sensitivity> {
        let mut data = DeviceData::new(self);
        update(self, &mut data, q)?;
        let p_w = *data.handles[0].translation();
        let nk = self.arms.len();
        // Parameter twists g (6 × params) per arm, in {W}.
        let mut names = Vec::new();
        let mut cols: Vec<(usize, Vector6<f64>)> = Vec::new();
        for (k, a) in self.arms.iter().enumerate() {
            let r = a.base.rotation();
            if a.arm.dh().is_some() {
                let (pn, pj) = parameter_jacobian(&a.arm, &q[self.arm_range(k)])?;
                let tip = a.base * *data.arms[k].tip();
                for (c, n) in pn.iter().enumerate() {
                    let w = r.rotate(&Vector3::new(pj[(0, c)], pj[(1, c)], pj[(2, c)]));
                    let v = r.rotate(&Vector3::new(pj[(3, c)], pj[(4, c)], pj[(5, c)]))
                        + w.cross(&(p_w - tip.translation()));
                    names.push(format!("{}.{n}", a.arm.name()));
                    cols.push((k, Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)));
                }
            }
            let o = a.base.translation();
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                let e = Vector3::ith(i, 1.0);
                names.push(format!("{}.base.{axis}", a.arm.name()));
                cols.push((k, Vector6::new(0.0, 0.0, 0.0, e.x, e.y, e.z)));
                let v = e.cross(&(p_w - o));
                names.push(format!("{}.base.r{axis}", a.arm.name()));
                cols.push((k, Vector6::new(e.x, e.y, e.z, v.x, v.y, v.z)));
            }
        }
        // Reorder so each arm's base columns read x, y, z, rx, ry, rz.
        let mut order: Vec<usize> = (0..names.len()).collect();
        order.sort_by_key(|&i| {
            let n = &names[i];
            let (k, _) = cols[i];
            let rank = if let Some(b) = n.split(".base.").nth(1) {
                1000 + ["x", "y", "z", "rx", "ry", "rz"]
                    .iter()
                    .position(|s| *s == b)
                    .unwrap_or(0)
            } else {
                i
            };
            (k, rank)
        });
        let names: Vec<String> = order.iter().map(|&i| names[i].clone()).collect();
        let cols: Vec<(usize, Vector6<f64>)> = order.iter().map(|&i| cols[i]).collect();
        // The floated active, as in assembly: the largest |c_g|.
        let floated = if data.internal_wrench_count() > 0 {
            super::position::most_coupled(&data, data.rank_p, |_| false)
                .filter(|&g| data.qt_ja[(data.rank_p, g)].abs() > RANK_TOL * data.ja.amax())
        } else {
            None
        };
        let np = self.passive.len();
        let nu = np + usize::from(floated.is_some());
        let m = self.loop_equations();
        let mut a = DMatrix::zeros(m, nu);
        a.columns_mut(0, np).copy_from(&data.jp);
        if let Some(f) = floated {
            a.column_mut(np).copy_from(&(-data.ja.column(f)));
        }
        let mut b = DMatrix::zeros(m, cols.len());
        for (c, (k, g)) in cols.iter().enumerate() {
            for blk in 0..nk - 1 {
                // g_0 − g_k in block (k − 1): + for arm 0, − for arm blk + 1.
                let sign = -loop_sign(*k, blk);
                for r in 0..6 {
                    b[(6 * blk + r, c)] += sign * g[r];
                }
            }
        }
        let mut qr = a.clone();
        let mut beta = vec![0.0; m.min(nu).max(1)];
        let mut perm = vec![0; nu.max(1)];
        let rank = qr_col_piv(&mut qr, m, nu, &mut beta, &mut perm, RANK_TOL);
        let mut qtb = b.clone();
        apply_qt(&qr, m, nu, &beta, &mut qtb, cols.len());
        let mut x = DMatrix::zeros(nu.max(1), cols.len());
        solve_r(&qr, nu, &perm, rank, &qtb, &mut x, cols.len());
        // Handle twist through arm 0.
        let mut out = DMatrix::zeros(6, cols.len());
        for (c, (k, g)) in cols.iter().enumerate() {
            let mut t = if *k == 0 { *g } else { Vector6::zeros() };
            for (row, &(pk, j)) in self.passive.iter().enumerate() {
                if pk == 0 {
                    t += data.jw[0].column(j) * x[(row, c)];
                }
            }
            if let Some(f) = floated {
                let (fk, fj) = self.active[f];
                if fk == 0 {
                    t += data.jw[0].column(fj) * x[(np, c)];
                }
            }
            out.column_mut(c).copy_from(&t);
        }
        Ok(Sensitivity {
            names,
            matrix: out,
            floated,
        })
    }
}
