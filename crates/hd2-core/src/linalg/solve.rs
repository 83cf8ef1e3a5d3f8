//! Least-squares back-substitution from a pivoted QR factor.

use nalgebra::DMatrix;

/// Basic least-squares solution of `A x ≈ B` from [`qr_col_piv`] of `A` (`m × n`, rank `rank`)
/// and `qtb = Qᵀ B` (first `ncols` columns): `x[perm[j]] = (R₁₁⁻¹ (Qᵀ B)₁)[j]` for `j < rank`,
/// zero otherwise. Exact when `rank = n = ` number of unknowns. `x` needs ≥ n rows.
pub(crate) fn solve_r(
    qr: &DMatrix<f64>,
    n: usize,
    perm: &[usize],
    rank: usize,
    qtb: &DMatrix<f64>,
    x: &mut DMatrix<f64>,
    ncols: usize,
) {
    let (ld, ldb, ldx) = (qr.nrows(), qtb.nrows(), x.nrows());
    assert!(
        rank <= n && n <= qr.ncols() && rank <= ld && rank <= ldb && n <= ldx && perm.len() >= n
    );
    assert!(ncols <= qtb.ncols() && ncols <= x.ncols());
    let f = Factor {
        r: qr.as_slice(),
        ld,
        perm,
        rank,
        n,
    };
    let b = Block {
        s: qtb.as_slice(),
        ld: ldb,
    };
    let xs = x.as_mut_slice();
    if rank <= 8 {
        // Small systems (every device's); the HD²'s shape (five passives, six actives) as
        // constants gets a kernel of its own.
        if rank == 5 && ncols == 6 {
            solve_r_small::<6>(&Factor { rank: 5, ..f }, &b, xs, ldx, 6);
        } else if ncols == 1 {
            // One right-hand side (every Newton step): no lanes to interleave.
            solve_r_small::<1>(&f, &b, xs, ldx, 1);
        } else {
            solve_r_small::<6>(&f, &b, xs, ldx, ncols);
        }
        return;
    }
    solve_r_general(&f, &b, xs, ldx, ncols);
}

/// The triangular factor [`solve_r`] reads: `R` (leading dimension `ld`) from a pivoted QR,
/// its column permutation, rank and column count.
#[derive(Clone, Copy)]
pub(super) struct Factor<'a> {
    pub(super) r: &'a [f64],
    pub(super) ld: usize,
    pub(super) perm: &'a [usize],
    pub(super) rank: usize,
    pub(super) n: usize,
}

/// Right-hand sides `Qᵀ B`, column-major with leading dimension `ld`.
pub(super) struct Block<'a> {
    pub(super) s: &'a [f64],
    pub(super) ld: usize,
}

/// The general branch of [`solve_r`]: one right-hand side at a time, in place.
pub(super) fn solve_r_general(
    f: &Factor<'_>,
    b: &Block<'_>,
    xs: &mut [f64],
    ldx: usize,
    ncols: usize,
) {
    let Factor {
        r,
        ld,
        perm,
        rank,
        n,
    } = *f;
    for c in 0..ncols {
        let xc = &mut xs[c * ldx..c * ldx + n];
        xc.fill(0.0);
        for j in (0..rank).rev() {
            let mut s = b.s[c * b.ld + j];
            for l in j + 1..rank {
                s -= r[l * ld + j] * xc[perm[l]];
            }
            xc[perm[j]] = s / r[j * ld + j];
        }
    }
}

/// The small-rank branch of [`solve_r`].
#[inline(always)]
fn solve_r_small<const W: usize>(
    f: &Factor<'_>,
    b: &Block<'_>,
    xs: &mut [f64],
    ldx: usize,
    ncols: usize,
) {
    let Factor {
        r,
        ld,
        perm,
        rank,
        n,
    } = *f;
    // Back-substitute in pivoted order into a stack buffer, `W` right-hand sides at a time,
    // then scatter. Each entry sees the same operations in the same order as the general loop
    // of `solve_r`; interleaving the columns lets their divisions (the latency of a
    // triangular solve) overlap.
    let mut y = [[0.0f64; W]; 8];
    let mut c0 = 0;
    while c0 < ncols {
        let w = (ncols - c0).min(W);
        for j in (0..rank).rev() {
            let rjj = r[j * ld + j];
            let mut acc = [0.0f64; W];
            for (k, a) in acc.iter_mut().enumerate().take(w) {
                *a = b.s[(c0 + k) * b.ld + j];
            }
            for l in j + 1..rank {
                let rl = r[l * ld + j];
                for k in 0..W {
                    acc[k] -= rl * y[l][k];
                }
            }
            for k in 0..W {
                y[j][k] = acc[k] / rjj;
            }
        }
        for k in 0..w {
            let xc = &mut xs[(c0 + k) * ldx..(c0 + k) * ldx + n];
            xc.fill(0.0);
            for j in 0..rank {
                xc[perm[j]] = y[j][k];
            }
        }
        c0 += w;
    }
}
