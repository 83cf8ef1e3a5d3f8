//! Small dense linear algebra that works in preallocated buffers, for the per-cycle device
//! update: Householder QR with column pivoting (rank-revealing), applying and forming `Q`,
//! and least-squares solves. nalgebra's decompositions allocate their results; these write
//! into storage owned by the caller, so a haptic loop never touches the heap.

use nalgebra::DMatrix;

/// In-place QR with column pivoting, `A P = Q R` (LAPACK `geqp3` without blocking).
///
/// On return `a` holds `R` in its upper triangle and the Householder vectors below it
/// (`H_k = I − β_k v_k v_kᵀ`, `v_k[k] = 1` implicit), `beta[k]` holds `β_k`, and `perm[j]` is
/// the original index of column `j`. Returns the numerical rank: the number of `|R_kk|` above
/// `tol · max(|R_00|, tiny)`. `beta` and `perm` must hold at least `min(m, n)` and `n`
/// entries. Pivoting makes `|R_kk|` non-increasing, so the rank is a prefix.
pub(crate) fn qr_col_piv(
    a: &mut DMatrix<f64>,
    beta: &mut [f64],
    perm: &mut [usize],
    tol: f64,
) -> usize {
    let (m, n) = a.shape();
    let kmax = m.min(n);
    for (j, p) in perm.iter_mut().enumerate().take(n) {
        *p = j;
    }
    for k in 0..kmax {
        // Pivot: the remaining column of largest norm (norms recomputed: matrices are tiny).
        let mut best = k;
        let mut best_norm = -1.0;
        for j in k..n {
            let s: f64 = (k..m).map(|i| a[(i, j)] * a[(i, j)]).sum();
            if s > best_norm {
                best_norm = s;
                best = j;
            }
        }
        if best != k {
            a.swap_columns(k, best);
            perm.swap(k, best);
        }
        let norm = best_norm.sqrt();
        if norm == 0.0 {
            beta[k] = 0.0;
            continue;
        }
        let x0 = a[(k, k)];
        let alpha = if x0 >= 0.0 { -norm } else { norm };
        let v0 = x0 - alpha;
        // v = x − alpha e1, scaled so that v[0] = 1.
        for i in k + 1..m {
            a[(i, k)] /= v0;
        }
        let vtv: f64 = 1.0 + (k + 1..m).map(|i| a[(i, k)] * a[(i, k)]).sum::<f64>();
        let b = 2.0 / vtv;
        beta[k] = b;
        a[(k, k)] = alpha;
        for j in k + 1..n {
            let w = a[(k, j)] + (k + 1..m).map(|i| a[(i, k)] * a[(i, j)]).sum::<f64>();
            let bw = b * w;
            a[(k, j)] -= bw;
            for i in k + 1..m {
                let vi = a[(i, k)];
                a[(i, j)] -= bw * vi;
            }
        }
    }
    let r00 = if kmax > 0 { a[(0, 0)].abs() } else { 0.0 };
    let threshold = tol * r00.max(f64::MIN_POSITIVE);
    (0..kmax)
        .take_while(|&k| a[(k, k)].abs() > threshold)
        .count()
}

/// `b ← Qᵀ b` with `Q` from [`qr_col_piv`] (its first `min(m, n)` reflectors).
pub(crate) fn apply_qt(qr: &DMatrix<f64>, beta: &[f64], b: &mut DMatrix<f64>) {
    let (m, n) = qr.shape();
    for k in 0..m.min(n) {
        let bk = beta[k];
        if bk == 0.0 {
            continue;
        }
        for c in 0..b.ncols() {
            let w = b[(k, c)] + (k + 1..m).map(|i| qr[(i, k)] * b[(i, c)]).sum::<f64>();
            let bw = bk * w;
            b[(k, c)] -= bw;
            for i in k + 1..m {
                b[(i, c)] -= bw * qr[(i, k)];
            }
        }
    }
}

/// Writes the full orthogonal `Q` (m × m) of [`qr_col_piv`] into `q`.
pub(crate) fn form_q(qr: &DMatrix<f64>, beta: &[f64], q: &mut DMatrix<f64>) {
    let (m, n) = qr.shape();
    q.fill(0.0);
    q.fill_diagonal(1.0);
    for k in (0..m.min(n)).rev() {
        let bk = beta[k];
        if bk == 0.0 {
            continue;
        }
        for c in 0..m {
            let w = q[(k, c)] + (k + 1..m).map(|i| qr[(i, k)] * q[(i, c)]).sum::<f64>();
            let bw = bk * w;
            q[(k, c)] -= bw;
            for i in k + 1..m {
                q[(i, c)] -= bw * qr[(i, k)];
            }
        }
    }
}

/// Basic least-squares solution `x` of `A x ≈ B` from [`qr_col_piv`] of `A` and
/// `qtb = Qᵀ B`: `x[perm[j]] = (R₁₁⁻¹ (Qᵀ B)₁)[j]` for `j < rank`, zero for the others.
/// Exact (minimum-norm) when `rank = n`. `x` is n × ncols(B).
pub(crate) fn solve_r(
    qr: &DMatrix<f64>,
    perm: &[usize],
    rank: usize,
    qtb: &DMatrix<f64>,
    x: &mut DMatrix<f64>,
) {
    x.fill(0.0);
    for c in 0..qtb.ncols() {
        for j in (0..rank).rev() {
            let mut s = qtb[(j, c)];
            for l in j + 1..rank {
                s -= qr[(j, l)] * x[(perm[l], c)];
            }
            x[(perm[j], c)] = s / qr[(j, j)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(m: usize, n: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed;
        DMatrix::from_fn(m, n, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
    }

    #[test]
    fn reconstructs_a_permuted() {
        for (m, n) in [(6, 5), (5, 6), (6, 6), (12, 10), (3, 1)] {
            let a = sample(m, n, (m * 31 + n) as u64);
            let mut qr = a.clone();
            let mut beta = vec![0.0; m.min(n)];
            let mut perm = vec![0; n];
            let rank = qr_col_piv(&mut qr, &mut beta, &mut perm, 1e-12);
            assert_eq!(rank, m.min(n));
            let mut q = DMatrix::zeros(m, m);
            form_q(&qr, &beta, &mut q);
            assert!((q.transpose() * &q - DMatrix::identity(m, m)).amax() < 1e-14);
            let r = DMatrix::from_fn(m, n, |i, j| if i <= j { qr[(i, j)] } else { 0.0 });
            let qr_prod = &q * r;
            for (j, &pj) in perm.iter().enumerate() {
                assert!((qr_prod.column(j) - a.column(pj)).amax() < 1e-14);
            }
            // Qᵀ applied to A equals R (columns permuted).
            let mut b = a.clone();
            apply_qt(&qr, &beta, &mut b);
            for (j, &pj) in perm.iter().enumerate() {
                for i in j + 1..m {
                    assert!(b[(i, pj)].abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn detects_rank_and_solves_least_squares() {
        // Rank 2 matrix 5×3: third column = first + second.
        let mut a = sample(5, 3, 7);
        let c = a.column(0) + a.column(1);
        a.set_column(2, &c);
        let mut qr = a.clone();
        let (mut beta, mut perm) = (vec![0.0; 3], vec![0; 3]);
        assert_eq!(qr_col_piv(&mut qr, &mut beta, &mut perm, 1e-10), 2);
        // Full-rank least squares matches the normal equations.
        let a = sample(6, 4, 9);
        let b = sample(6, 2, 10);
        let mut qr = a.clone();
        let (mut beta, mut perm) = (vec![0.0; 4], vec![0; 4]);
        let rank = qr_col_piv(&mut qr, &mut beta, &mut perm, 1e-12);
        let mut qtb = b.clone();
        apply_qt(&qr, &beta, &mut qtb);
        let mut x = DMatrix::zeros(4, 2);
        solve_r(&qr, &perm, rank, &qtb, &mut x);
        let normal = (a.transpose() * &a).try_inverse().unwrap() * a.transpose() * &b;
        assert!((x - normal).amax() < 1e-12);
    }
}
