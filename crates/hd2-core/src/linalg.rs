//! Small dense linear algebra that works in preallocated buffers, for the per-cycle device
//! update: Householder QR with column pivoting (rank-revealing), applying `Qᵀ`, forming
//! selected columns of `Q`, and least-squares back-substitution. nalgebra's decompositions
//! allocate their results; these write into storage owned by the caller, so a haptic loop
//! never touches the heap.
//!
//! Every kernel works on the top-left `m × n` block of a column-major `DMatrix` buffer that
//! may be larger (its leading dimension is the buffer's row count), so one buffer serves
//! every rank the configuration produces.

use nalgebra::DMatrix;

/// Relative tolerance of the rank decisions in the per-cycle QR.
pub(crate) const RANK_TOL: f64 = 1e-10;

/// In-place QR with column pivoting of the top-left `m × n` block, `A P = Q R` (LAPACK
/// `geqp3` without blocking).
///
/// On return the block holds `R` in its upper triangle and the Householder vectors below it
/// (`H_k = I − β_k v_k v_kᵀ`, `v_k[k] = 1` implicit), `beta[k]` holds `β_k`, and `perm[j]` is
/// the original index of column `j`. Returns the numerical rank: the number of `|R_kk|` above
/// `tol · |R_00|`. `beta` and `perm` must hold at least `min(m, n)` and `n` entries. Pivoting
/// makes `|R_kk|` non-increasing, so the rank is a prefix.
pub(crate) fn qr_col_piv(
    a: &mut DMatrix<f64>,
    m: usize,
    n: usize,
    beta: &mut [f64],
    perm: &mut [usize],
    tol: f64,
) -> usize {
    let ld = a.nrows();
    debug_assert!(m <= ld && n <= a.ncols() && beta.len() >= m.min(n) && perm.len() >= n);
    if m == 6 && n <= 8 {
        return qr_col_piv6(a, n, beta, perm, tol);
    }
    qr_col_piv_general(a, m, n, beta, perm, tol)
}

/// [`qr_col_piv`] for any block shape (the reference the six-row kernel must match bit for bit).
fn qr_col_piv_general(
    a: &mut DMatrix<f64>,
    m: usize,
    n: usize,
    beta: &mut [f64],
    perm: &mut [usize],
    tol: f64,
) -> usize {
    let ld = a.nrows();
    let s = a.as_mut_slice();
    let kmax = m.min(n);
    for (j, p) in perm.iter_mut().enumerate().take(n) {
        *p = j;
    }
    for k in 0..kmax {
        // Pivot: the remaining column of largest norm (recomputed: the matrices are tiny).
        let mut best = k;
        let mut best_norm = -1.0;
        for j in k..n {
            let norm: f64 = s[j * ld + k..j * ld + m].iter().map(|x| x * x).sum();
            if norm > best_norm {
                best_norm = norm;
                best = j;
            }
        }
        if best != k {
            for i in 0..m {
                s.swap(k * ld + i, best * ld + i);
            }
            perm.swap(k, best);
        }
        let norm = best_norm.sqrt();
        if norm == 0.0 {
            beta[k] = 0.0;
            continue;
        }
        let (left, right) = s.split_at_mut((k + 1) * ld);
        let col = &mut left[k * ld..k * ld + m];
        let x0 = col[k];
        let alpha = if x0 >= 0.0 { -norm } else { norm };
        let inv_v0 = 1.0 / (x0 - alpha);
        // v = x − alpha e_k, scaled so that v[k] = 1.
        let mut vtv = 1.0;
        for x in &mut col[k + 1..m] {
            *x *= inv_v0;
            vtv += *x * *x;
        }
        let b = 2.0 / vtv;
        beta[k] = b;
        col[k] = alpha;
        for j in k + 1..n {
            let cj = &mut right[(j - k - 1) * ld..(j - k - 1) * ld + m];
            reflect(left, ld, k, m, b, cj);
        }
    }
    let r00 = if kmax > 0 { s[0].abs() } else { 0.0 };
    let threshold = tol * r00.max(f64::MIN_POSITIVE);
    (0..kmax)
        .take_while(|&k| s[k * ld + k].abs() > threshold)
        .count()
}

/// [`qr_col_piv`] of a six-row block of at most eight columns (every two-arm device's `J_p`,
/// `Cᵀ`, idle twists and Newton matrix) on fixed-size stack columns: the same algorithm and
/// the same operation order per entry, with loops the compiler unrolls and no bounds checks.
fn qr_col_piv6(
    a: &mut DMatrix<f64>,
    n: usize,
    beta: &mut [f64],
    perm: &mut [usize],
    tol: f64,
) -> usize {
    // The column counts of the HD² (one idle twist or compatibility row, five passives, six
    // actives) as constants, so each call compiles to a kernel of its own shape.
    match n {
        1 => qr_col_piv6_of(a, 1, beta, perm, tol),
        5 => qr_col_piv6_of(a, 5, beta, perm, tol),
        6 => qr_col_piv6_of(a, 6, beta, perm, tol),
        _ => qr_col_piv6_of(a, n, beta, perm, tol),
    }
}

#[inline(always)]
fn qr_col_piv6_of(
    a: &mut DMatrix<f64>,
    n: usize,
    beta: &mut [f64],
    perm: &mut [usize],
    tol: f64,
) -> usize {
    let ld = a.nrows();
    let s = a.as_mut_slice();
    let mut cols = [[0.0f64; 6]; 8];
    for (j, c) in cols.iter_mut().enumerate().take(n) {
        c.copy_from_slice(&s[j * ld..j * ld + 6]);
    }
    for (j, p) in perm.iter_mut().enumerate().take(n) {
        *p = j;
    }
    let kmax = n.min(6);
    // Every loop runs over all six rows so that it unrolls: rows above k enter with weight 0
    // (or reflector entry 0), and the sums run in row order from 0, so each result is exactly
    // the general kernel's (adding leading zeros, or subtracting `bw · 0`, changes no bit).
    let dot6 = |x: &[f64; 6], y: &[f64; 6]| -> f64 {
        let mut acc = 0.0;
        for i in 0..6 {
            acc += x[i] * y[i];
        }
        acc
    };
    for k in 0..kmax {
        let mut mask = [0.0; 6];
        for (i, m) in mask.iter_mut().enumerate() {
            *m = if i >= k { 1.0 } else { 0.0 };
        }
        let mut best = k;
        let mut best_norm = -1.0;
        for (j, c) in cols.iter().enumerate().take(n).skip(k) {
            let mut sq = [0.0; 6];
            for i in 0..6 {
                sq[i] = mask[i] * c[i];
            }
            let norm = dot6(&sq, &sq);
            if norm > best_norm {
                best_norm = norm;
                best = j;
            }
        }
        if best != k {
            cols.swap(k, best);
            perm.swap(k, best);
        }
        let norm = best_norm.sqrt();
        if norm == 0.0 {
            beta[k] = 0.0;
            continue;
        }
        let x0 = cols[k][k];
        let alpha = if x0 >= 0.0 { -norm } else { norm };
        let inv_v0 = 1.0 / (x0 - alpha);
        // v = (x − alpha e_k) / (x_k − alpha): zero above k, one at k; vᵀv from 1 in row order.
        let mut v = [0.0; 6];
        for i in 0..6 {
            v[i] = if i > k { cols[k][i] * inv_v0 } else { 0.0 };
        }
        v[k] = 1.0;
        let mut vtv = 1.0;
        for (i, vi) in v.iter().enumerate() {
            vtv += if i > k { vi * vi } else { 0.0 };
        }
        let b = 2.0 / vtv;
        beta[k] = b;
        cols[k][k + 1..].copy_from_slice(&v[k + 1..]);
        cols[k][k] = alpha;
        let (_, rest) = cols.split_at_mut(k + 1);
        for c in rest.iter_mut().take(n - k - 1) {
            let bw = b * dot6(&v, c);
            for i in 0..6 {
                c[i] -= bw * v[i];
            }
        }
    }
    for (j, c) in cols.iter().enumerate().take(n) {
        s[j * ld..j * ld + 6].copy_from_slice(c);
    }
    let r00 = if kmax > 0 { cols[0][0].abs() } else { 0.0 };
    let threshold = tol * r00.max(f64::MIN_POSITIVE);
    (0..kmax)
        .take_while(|&k| cols[k][k].abs() > threshold)
        .count()
}

/// Applies reflector `k` of a QR (block `m` rows, leading dimension `ld`) to the column
/// `c[..m]`: `c ← c − b v (vᵀ c)` with `v = [1; qr[k·ld + k + 1 .. k·ld + m]]`. Safe slices,
/// bounds checked once per call; the sums run in the same order as an index loop.
///
/// # Panics
/// When `qr` is shorter than `k·ld + m` or `c` shorter than `m` (callers size both from the
/// same shapes).
#[inline(always)]
fn reflect(qr: &[f64], ld: usize, k: usize, m: usize, b: f64, c: &mut [f64]) {
    let v = &qr[k * ld + k + 1..k * ld + m];
    let Some((head, tail)) = c[k..m].split_first_mut() else {
        return;
    };
    let w = v
        .iter()
        .zip(tail.iter())
        .fold(*head, |w, (vi, ci)| w + vi * ci);
    let bw = b * w;
    *head -= bw;
    for (ci, vi) in tail.iter_mut().zip(v) {
        *ci -= bw * vi;
    }
}

/// [`reflect`] on a six-entry column (`m = 6`): `c ← c − b v (vᵀ c)`, the sum from `c_k`
/// in row order.
#[inline(always)]
fn reflect_in6(qr: &[f64], ld: usize, k: usize, b: f64, c: &mut [f64; 6]) {
    let v: &[f64; 6] = qr[k * ld..k * ld + 6].try_into().expect("six rows");
    let mut w = c[k];
    for i in k + 1..6 {
        w += v[i] * c[i];
    }
    let bw = b * w;
    c[k] -= bw;
    for i in k + 1..6 {
        c[i] -= bw * v[i];
    }
}

/// Reflector `k` of a QR of six-row blocks as a full vector (zeros above `k`, one at `k`), so
/// that applying it is two fixed six-term loops the compiler unrolls.
#[inline(always)]
fn reflector6(qr: &[f64], ld: usize, k: usize) -> [f64; 6] {
    let mut v = [0.0; 6];
    v[k] = 1.0;
    v[k + 1..6].copy_from_slice(&qr[k * ld + k + 1..k * ld + 6]);
    v
}

/// `c ← (I − b v vᵀ) c` for a full six-entry reflector `v`.
#[inline(always)]
fn reflect6(v: &[f64; 6], b: f64, c: &mut [f64]) {
    let c: &mut [f64; 6] = (&mut c[..6]).try_into().expect("six rows");
    let w = (v[0] * c[0] + v[1] * c[1]) + (v[2] * c[2] + v[3] * c[3]) + (v[4] * c[4] + v[5] * c[5]);
    let bw = b * w;
    for i in 0..6 {
        c[i] -= bw * v[i];
    }
}

/// `B ← Qᵀ B` on the first `ncols` columns of `b` (rows `0..m`), with `Q` from
/// [`qr_col_piv`] of an `m × n` block.
pub(crate) fn apply_qt(
    qr: &DMatrix<f64>,
    m: usize,
    n: usize,
    beta: &[f64],
    b: &mut DMatrix<f64>,
    ncols: usize,
) {
    let (ld, ldb) = (qr.nrows(), b.nrows());
    let kmax = m.min(n);
    assert!(m <= ld && n <= qr.ncols() && m <= ldb && ncols <= b.ncols() && beta.len() >= kmax);
    let q = qr.as_slice();
    let bs = b.as_mut_slice();
    if m == 6 && ncols >= 3 {
        // Six-row blocks (every two-arm device) and several columns: each reflector expanded
        // once, then applied column by column (for one column the expansion costs more). The
        // HD²'s shape (five reflectors, six actives) as constants gets a kernel of its own.
        if kmax == 5 && ncols == 6 {
            apply_qt6(q, ld, beta, 5, bs, ldb, 6);
        } else {
            apply_qt6(q, ld, beta, kmax, bs, ldb, ncols);
        }
        return;
    }
    if m == 6 && kmax == 6 {
        // A six-joint arm's Newton step (one column, six reflectors): `reflect` on a stack
        // column with every loop's length a constant; the same sums in the same order.
        for c in 0..ncols {
            let col: &mut [f64; 6] = (&mut bs[c * ldb..c * ldb + 6])
                .try_into()
                .expect("six rows");
            let mut x = *col;
            // Six literal calls: each reflector's loops get constant lengths.
            let mut step = |k: usize| {
                if beta[k] != 0.0 {
                    reflect_in6(q, ld, k, beta[k], &mut x);
                }
            };
            step(0);
            step(1);
            step(2);
            step(3);
            step(4);
            step(5);
            *col = x;
        }
        return;
    }
    for c in 0..ncols {
        let col = &mut bs[c * ldb..c * ldb + m];
        for (k, &bk) in beta.iter().enumerate().take(kmax) {
            if bk != 0.0 {
                reflect(q, ld, k, m, bk, col);
            }
        }
    }
}

/// The six-row branch of [`apply_qt`].
#[inline(always)]
fn apply_qt6(
    q: &[f64],
    ld: usize,
    beta: &[f64],
    kmax: usize,
    bs: &mut [f64],
    ldb: usize,
    ncols: usize,
) {
    for (k, &bk) in beta.iter().enumerate().take(kmax) {
        if bk != 0.0 {
            let v = reflector6(q, ld, k);
            for c in 0..ncols {
                reflect6(&v, bk, &mut bs[c * ldb..c * ldb + 6]);
            }
        }
    }
}

/// Writes columns `from..m` of the orthogonal `Q` (m × m) of [`qr_col_piv`] into the same
/// columns of `q` (other columns are left untouched).
pub(crate) fn form_q_columns(
    qr: &DMatrix<f64>,
    m: usize,
    n: usize,
    beta: &[f64],
    q: &mut DMatrix<f64>,
    from: usize,
) {
    let (ld, ldq) = (qr.nrows(), q.nrows());
    let kmax = m.min(n);
    assert!(m <= ld && n <= qr.ncols() && m <= ldq && m <= q.ncols() && beta.len() >= kmax);
    let r = qr.as_slice();
    let qs = q.as_mut_slice();
    if kmax == 1 {
        // One reflector (a QR of one column): Q e_c = e_c − β v v_c, no inner products.
        if m == 6 {
            form_q_one(r, beta[0], qs, ldq, 6, from);
        } else {
            form_q_one(r, beta[0], qs, ldq, m, from);
        }
        return;
    }
    if m == 6 {
        // The HD²'s passive QR (five reflectors) as a constant gets a kernel of its own.
        if kmax == 5 {
            form_q6(r, ld, beta, 5, qs, ldq, from);
        } else {
            form_q6(r, ld, beta, kmax, qs, ldq, from);
        }
        return;
    }
    for c in from..m {
        let col = &mut qs[c * ldq..c * ldq + m];
        col.fill(0.0);
        col[c] = 1.0;
        for k in (0..kmax).rev() {
            if beta[k] != 0.0 {
                reflect(r, ld, k, m, beta[k], col);
            }
        }
    }
}

/// The one-reflector branch of [`form_q_columns`].
#[inline(always)]
fn form_q_one(r: &[f64], b: f64, qs: &mut [f64], ldq: usize, m: usize, from: usize) {
    for c in from..m {
        let col = &mut qs[c * ldq..c * ldq + m];
        let vc = if c == 0 { 1.0 } else { r[c] };
        col[0] = -b * vc;
        for i in 1..m {
            col[i] = -b * r[i] * vc;
        }
        col[c] += 1.0;
    }
}

/// The six-row branch of [`form_q_columns`].
#[inline(always)]
fn form_q6(
    r: &[f64],
    ld: usize,
    beta: &[f64],
    kmax: usize,
    qs: &mut [f64],
    ldq: usize,
    from: usize,
) {
    let mut vs = [[0.0; 6]; 6];
    for (k, v) in vs.iter_mut().enumerate().take(kmax) {
        *v = reflector6(r, ld, k);
    }
    for c in from..6 {
        let col = &mut qs[c * ldq..c * ldq + 6];
        col.fill(0.0);
        col[c] = 1.0;
        for k in (0..kmax).rev() {
            if beta[k] != 0.0 {
                reflect6(&vs[k], beta[k], col);
            }
        }
    }
}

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
struct Factor<'a> {
    r: &'a [f64],
    ld: usize,
    perm: &'a [usize],
    rank: usize,
    n: usize,
}

/// Right-hand sides `Qᵀ B`, column-major with leading dimension `ld`.
struct Block<'a> {
    s: &'a [f64],
    ld: usize,
}

/// The general branch of [`solve_r`]: one right-hand side at a time, in place.
fn solve_r_general(f: &Factor<'_>, b: &Block<'_>, xs: &mut [f64], ldx: usize, ncols: usize) {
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

/// Singular values (descending) of the top-left `m × n` block of `a`, by one-sided Jacobi
/// (Hestenes) rotations of its columns, in place: `a`'s block may be overwritten. Accurate to a few
/// ulps relative to `σ_max` and allocation-free; meant for the small device matrices
/// (`n ≤ m`; pass the transpose otherwise). `out` receives `n` values. Blocks of at most six
/// rows run on fixed-size columns (zero rows appended change no singular value).
pub(crate) fn singular_values_jacobi(a: &mut DMatrix<f64>, m: usize, n: usize, out: &mut [f64]) {
    let ld = a.nrows();
    assert!(m <= ld && n <= a.ncols() && n <= m && out.len() >= n);
    if m <= 6 {
        let mut cols = [[[0.0; 6]; 6]];
        for (j, col) in cols[0].iter_mut().enumerate().take(n) {
            col[..m].copy_from_slice(&a.as_slice()[j * ld..j * ld + m]);
        }
        let mut sv = [[0.0; 6]];
        singular_values_jacobi6_batch(&mut cols, [n], &mut sv);
        out[..n].copy_from_slice(&sv[0][..n]);
        return;
    }
    let s = a.as_mut_slice();
    let mut norms = vec![0.0; n];
    for _sweep in 0..60 {
        for (j, nj) in norms.iter_mut().enumerate() {
            *nj = s[j * ld..j * ld + m].iter().map(|x| x * x).sum();
        }
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let gamma: f64 = (0..m).map(|i| s[p * ld + i] * s[q * ld + i]).sum();
                let Some((c, sn, t)) = jacobi_rotation(norms[p], norms[q], gamma) else {
                    continue;
                };
                rotated = true;
                for i in 0..m {
                    let (x, y) = (s[p * ld + i], s[q * ld + i]);
                    s[p * ld + i] = c * x - sn * y;
                    s[q * ld + i] = sn * x + c * y;
                }
                norms[p] -= t * gamma;
                norms[q] += t * gamma;
            }
        }
        if !rotated {
            break;
        }
    }
    for (j, o) in out.iter_mut().enumerate().take(n) {
        *o = s[j * ld..j * ld + m]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
    }
    out[..n].sort_by(|x, y| y.total_cmp(x));
}

/// The rotation `(c, s, t = s/c)` that makes columns with squared norms `alpha`, `beta` and
/// inner product `gamma` orthogonal (`x' = c x − s y`, `y' = s x + c y`; then
/// `‖x'‖² = alpha − t gamma`, `‖y'‖² = beta + t gamma`), or `None` when they already are
/// (to 1e-15 relative).
#[inline(always)]
fn jacobi_rotation(alpha: f64, beta: f64, gamma: f64) -> Option<(f64, f64, f64)> {
    // |γ| ≤ 1e-15 √(αβ), without the square root.
    if gamma == 0.0 || gamma * gamma <= 1e-30 * (alpha * beta) {
        return None;
    }
    let zeta = (beta - alpha) / (2.0 * gamma);
    if zeta.abs() > 1e8 {
        // Small angle (the late sweeps): t = 1/(2ζ) and c = 1 to within 1e-16 relative.
        let t = 0.5 / zeta;
        return Some((1.0, t, t));
    }
    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
    let c = 1.0 / (1.0 + t * t).sqrt();
    Some((c, c * t, t))
}

/// Smallest eigenvalue of a symmetric 3 × 3 matrix in closed form (Smith, CACM 1961: the
/// trigonometric solution of the characteristic cubic), several times faster than an
/// iterative decomposition. Absolute accuracy a few `ε · λ_max` (right for a threshold test
/// on `σ_min² = λ_min`). Where the two smallest eigenvalues nearly coincide (`r → 1`, where
/// `acos` loses half the digits) it falls back to nalgebra's iterative solver.
pub(crate) fn symmetric3_min_eigenvalue(m: &nalgebra::Matrix3<f64>) -> f64 {
    let p1 = m[(0, 1)] * m[(0, 1)] + m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)];
    let q = (m[(0, 0)] + m[(1, 1)] + m[(2, 2)]) / 3.0;
    let (d0, d1, d2) = (m[(0, 0)] - q, m[(1, 1)] - q, m[(2, 2)] - q);
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    if p2 <= f64::MIN_POSITIVE {
        return q; // a multiple of the identity
    }
    let p = (p2 / 6.0).sqrt();
    // det((A − qI)/p) / 2, clamped against round-off.
    let b = (m - nalgebra::Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    if r > 1.0 - 1e-4 {
        return m.symmetric_eigenvalues().min();
    }
    let phi = r.acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

/// `true` when the symmetric positive semidefinite 3 × 3 `m` provably has
/// `√max(symmetric3_min_eigenvalue(m), 0) ≥ √threshold`, without computing the eigenvalue:
/// `λ_min ≥ 4 det m / (tr m)²` (the other two eigenvalues multiply to at most `(tr/2)²`), and
/// the bound must clear `threshold` by `1e-8 tr`, far above the rounding of the determinant and
/// of the closed form (a few `ε tr`). `false` means "not proven", never "below".
pub(crate) fn min_eigenvalue_clearly_above(m: &nalgebra::Matrix3<f64>, threshold: f64) -> bool {
    let tr = m.trace();
    tr > 0.0 && 4.0 * m.determinant() / (tr * tr) >= threshold + 1e-8 * tr
}

/// Round-robin pair orders for `n` columns (padded to an even count; pairs with the pad are
/// skipped): each round's pairs touch disjoint columns, so their rotations are independent
/// and the processor overlaps their (division and square-root bound) latency.
const fn round_robin6() -> [[(usize, usize); 3]; 5] {
    let mut rounds = [[(0, 0); 3]; 5];
    let mut arr = [0, 1, 2, 3, 4, 5];
    let mut r = 0;
    while r < 5 {
        let mut k = 0;
        while k < 3 {
            let (a, b) = (arr[k], arr[5 - k]);
            rounds[r][k] = if a < b { (a, b) } else { (b, a) };
            k += 1;
        }
        // Keep arr[0], rotate the rest right by one.
        let last = arr[5];
        let mut i = 5;
        while i > 1 {
            arr[i] = arr[i - 1];
            i -= 1;
        }
        arr[1] = last;
        r += 1;
    }
    rounds
}

const ROUNDS6: [[(usize, usize); 3]; 5] = round_robin6();

/// One-sided Jacobi singular values of `K` independent matrices of at most six rows, side by
/// side: matrix `k` is the first `ns[k]` columns of `cols[k]` (six entries each; zero rows
/// appended change no singular value), overwritten; `out[k][..ns[k]]` receives its values,
/// descending. Each matrix goes through exactly the operations it would alone (the same pairs in
/// the same round-robin order, the same sweeps, stopping after its own first sweep without a
/// rotation), so the values are bit-identical to one matrix at a time; interleaving `K`
/// matrices lets the processor overlap their rotations' divisions and square roots, which one
/// matrix's dependent chain leaves idle. Squared column norms are recomputed exactly at every
/// sweep and updated in between by the rotation identity, so each pair costs one inner product.
/// Allocation-free.
pub(crate) fn singular_values_jacobi6_batch<const K: usize>(
    cols: &mut [[[f64; 6]; 6]; K],
    ns: [usize; K],
    out: &mut [[f64; 6]; K],
) {
    assert!(ns.iter().all(|&n| n <= 6), "at most six columns");
    let dot = |x: &[f64; 6], y: &[f64; 6]| -> f64 {
        (x[0] * y[0] + x[1] * y[1]) + (x[2] * y[2] + x[3] * y[3]) + (x[4] * y[4] + x[5] * y[5])
    };
    let mut norms = [[0.0; 6]; K];
    let mut done = [false; K];
    for _sweep in 0..60 {
        let mut rotated = [false; K];
        for k in 0..K {
            if !done[k] {
                for j in 0..ns[k] {
                    norms[k][j] = dot(&cols[k][j], &cols[k][j]);
                }
            }
        }
        for round in &ROUNDS6 {
            for &(p, q) in round {
                for k in 0..K {
                    if done[k] || q >= ns[k] {
                        continue;
                    }
                    let (c, nk) = (&mut cols[k], &mut norms[k]);
                    let gamma = dot(&c[p], &c[q]);
                    let Some((cs, sn, t)) = jacobi_rotation(nk[p], nk[q], gamma) else {
                        continue;
                    };
                    rotated[k] = true;
                    let (x, y) = (c[p], c[q]);
                    for i in 0..6 {
                        c[p][i] = cs * x[i] - sn * y[i];
                        c[q][i] = sn * x[i] + cs * y[i];
                    }
                    nk[p] -= t * gamma;
                    nk[q] += t * gamma;
                }
            }
        }
        for k in 0..K {
            done[k] = done[k] || !rotated[k];
        }
        if done.iter().all(|&d| d) {
            break;
        }
    }
    for k in 0..K {
        let n = ns[k];
        for j in 0..n {
            out[k][j] = dot(&cols[k][j], &cols[k][j]).sqrt();
        }
        out[k][..n].sort_by(|x, y| y.total_cmp(x));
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
        // Six-row paths (m = 6), the one-reflector path (n = 1) and the general one.
        for (m, n) in [(6, 5), (5, 6), (6, 6), (12, 10), (3, 1), (6, 1), (6, 2)] {
            let a = sample(m, n, (m * 31 + n) as u64);
            let mut qr = a.clone();
            let mut beta = vec![0.0; m.min(n)];
            let mut perm = vec![0; n];
            let rank = qr_col_piv(&mut qr, m, n, &mut beta, &mut perm, 1e-12);
            assert_eq!(rank, m.min(n));
            let mut q = DMatrix::zeros(m, m);
            form_q_columns(&qr, m, n, &beta, &mut q, 0);
            assert!((q.transpose() * &q - DMatrix::identity(m, m)).amax() < 1e-14);
            let r = DMatrix::from_fn(m, n, |i, j| if i <= j { qr[(i, j)] } else { 0.0 });
            let qr_prod = &q * r;
            for (j, &pj) in perm.iter().enumerate() {
                assert!((qr_prod.column(j) - a.column(pj)).amax() < 1e-14);
            }
            // Columns from 1 on only: column 0 is left as it was, the others agree.
            let mut q1 = DMatrix::from_element(m, m, 7.0);
            form_q_columns(&qr, m, n, &beta, &mut q1, 1);
            assert!(q1.column(0).iter().all(|&x| x == 7.0));
            assert!((q1.columns(1, m - 1) - q.columns(1, m - 1)).amax() < 1e-15);
            // Qᵀ applied to A is upper triangular (columns permuted).
            let mut b = a.clone();
            apply_qt(&qr, m, n, &beta, &mut b, n);
            for (j, &pj) in perm.iter().enumerate() {
                for i in j + 1..m {
                    assert!(b[(i, pj)].abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn six_row_kernel_matches_the_general_one_bit_for_bit() {
        // Full rank, a repeated column, a zero column, and a block of a wider buffer.
        for n in 1..=8 {
            for case in 0..4 {
                let mut a = sample(6, n, (n * 7 + case) as u64);
                if case == 1 && n > 1 {
                    let c = a.column(0) * 3.0;
                    a.set_column(n - 1, &c);
                }
                if case == 2 {
                    a.column_mut(n / 2).fill(0.0);
                }
                let mut big = DMatrix::from_element(6, n + case, 0.25);
                big.view_mut((0, 0), (6, n)).copy_from(&a);
                let (mut g, mut f) = (big.clone(), big.clone());
                let (mut bg, mut bf) = (vec![0.0; 6], vec![0.0; 6]);
                let (mut pg, mut pf) = (vec![0; n], vec![0; n]);
                let rg = qr_col_piv_general(&mut g, 6, n, &mut bg, &mut pg, 1e-10);
                let rf = qr_col_piv(&mut f, 6, n, &mut bf, &mut pf, 1e-10);
                assert_eq!((rg, &pg), (rf, &pf), "n = {n}, case {case}");
                let bits = |m: &DMatrix<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&g), bits(&f), "n = {n}, case {case}");
                let bb = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bb(&bg), bb(&bf), "n = {n}, case {case}");
            }
        }
    }

    #[test]
    fn six_reflector_column_kernel_matches_the_general_one_bit_for_bit() {
        for seed in 0..20 {
            let mut a = sample(6, 6, 100 + seed);
            if seed % 5 == 4 {
                a.column_mut(2).fill(0.0); // a zero reflector (β = 0) on the way
            }
            let (mut beta, mut perm) = (vec![0.0; 6], vec![0; 6]);
            qr_col_piv(&mut a, 6, 6, &mut beta, &mut perm, 1e-10);
            let b = sample(6, 2, 7 + seed);
            let mut fast = b.clone();
            apply_qt(&a, 6, 6, &beta, &mut fast, 2);
            let mut general = b.clone();
            for c in 0..2 {
                let col = &mut general.as_mut_slice()[c * 6..c * 6 + 6];
                for (k, &bk) in beta.iter().enumerate() {
                    if bk != 0.0 {
                        reflect(a.as_slice(), 6, k, 6, bk, col);
                    }
                }
            }
            let bits = |m: &DMatrix<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&general), "seed {seed}");
        }
    }

    #[test]
    fn the_eigenvalue_bound_never_claims_more_than_the_closed_form() {
        // Random Gram matrices Σ c cᵀ of 1–5 columns (rank 1 to 3), scaled over 1e-8 to 1e2,
        // against thresholds around their smallest eigenvalue: wherever the bound claims
        // σ_min ≥ √threshold, the closed form agrees; and it does claim it well inside.
        let mut claimed = 0;
        for seed in 0..4000u64 {
            let cols = 1 + (seed % 5) as usize;
            let a = sample(3, cols, seed);
            let scale = 10f64.powi((seed % 11) as i32 - 8);
            let m = (&a * a.transpose()).fixed_view::<3, 3>(0, 0).into_owned() * scale;
            let sigma = symmetric3_min_eigenvalue(&m).max(0.0).sqrt();
            for f in [0.0, 0.1, 0.5, 0.9, 0.999, 1.0, 1.001, 2.0] {
                let eps = sigma * f;
                if min_eigenvalue_clearly_above(&m, eps * eps) {
                    claimed += 1;
                    assert!(sigma >= eps, "seed {seed}, f {f}: σ {sigma:e} < {eps:e}");
                }
            }
        }
        assert!(claimed > 4000, "the bound proved too little: {claimed}");
    }

    #[test]
    fn small_back_substitution_matches_the_general_one_bit_for_bit() {
        // Every rank the stack kernel takes, right-hand sides in and across its blocks of six.
        for n in 1..=8 {
            let mut a = sample(n + 2, n, 31 + n as u64);
            let (mut beta, mut perm) = (vec![0.0; n], vec![0; n]);
            let rank = qr_col_piv(&mut a, n + 2, n, &mut beta, &mut perm, 1e-10);
            assert_eq!(rank, n);
            for ncols in [1, 5, 6, 7, 13] {
                let b = sample(n + 2, ncols, 5 + ncols as u64);
                let (mut small, mut general) = (
                    DMatrix::from_element(n, ncols, 7.0),
                    DMatrix::from_element(n, ncols, 7.0),
                );
                solve_r(&a, n, &perm, rank, &b, &mut small, ncols);
                let factor = Factor {
                    r: a.as_slice(),
                    ld: a.nrows(),
                    perm: &perm,
                    rank,
                    n,
                };
                let block = Block {
                    s: b.as_slice(),
                    ld: b.nrows(),
                };
                solve_r_general(&factor, &block, general.as_mut_slice(), n, ncols);
                let bits = |m: &DMatrix<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&small), bits(&general), "n = {n}, {ncols} columns");
            }
        }
    }

    #[test]
    fn works_on_a_block_of_a_larger_buffer() {
        let a = sample(5, 3, 3);
        let mut big = DMatrix::from_element(8, 6, f64::NAN);
        big.view_mut((0, 0), (5, 3)).copy_from(&a);
        let mut exact = a.clone();
        let (mut b1, mut p1, mut b2, mut p2) = (vec![0.0; 3], vec![0; 3], vec![0.0; 3], vec![0; 3]);
        let r1 = qr_col_piv(&mut big, 5, 3, &mut b1, &mut p1, 1e-12);
        let r2 = qr_col_piv(&mut exact, 5, 3, &mut b2, &mut p2, 1e-12);
        assert_eq!((r1, &p1), (r2, &p2));
        assert_eq!(big.view((0, 0), (5, 3)).into_owned(), exact);
        assert!(big[(5, 0)].is_nan(), "outside the block is untouched");
    }

    #[test]
    fn closed_form_3x3_min_eigenvalue_matches_nalgebra() {
        let mut seed = 11u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for case in 0..400 {
            // A Aᵀ of a random 3 × 6 with graded rows (condition up to 1e8), as in J_v J_vᵀ.
            let scale = 10f64.powi(-(case % 5) * 2);
            let a = nalgebra::Matrix3x6::from_fn(|r, _| next() * if r == 2 { scale } else { 1.0 });
            let m = a * a.transpose();
            let reference = m.symmetric_eigenvalues().min();
            let top = m.symmetric_eigenvalues().max();
            let x = symmetric3_min_eigenvalue(&m);
            assert!(
                (x - reference).abs() <= 1e-14 * top,
                "{x} vs {reference} (λmax {top})"
            );
        }
        // Repeated and diagonal cases (a double smallest eigenvalue takes the fallback).
        let i3 = nalgebra::Matrix3::identity() * 2.5;
        assert_eq!(symmetric3_min_eigenvalue(&i3), 2.5);
        let d = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(3.0, 1.0, 2.0));
        assert!((symmetric3_min_eigenvalue(&d) - 1.0).abs() < 1e-15);
        let rank2 = nalgebra::Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        let x = symmetric3_min_eigenvalue(&rank2);
        assert!(x.abs() < 1e-14 * 2.0, "{x}");
    }

    #[test]
    fn round_robin_covers_every_pair_once() {
        let mut seen = std::collections::HashSet::new();
        for round in &ROUNDS6 {
            let cols: std::collections::HashSet<usize> =
                round.iter().flat_map(|&(p, q)| [p, q]).collect();
            assert_eq!(cols.len(), 6, "disjoint pairs in a round: {round:?}");
            for &(p, q) in round {
                assert!(p < q && seen.insert((p, q)));
            }
        }
        assert_eq!(seen.len(), 15);
    }

    #[test]
    fn jacobi_singular_values_match_nalgebra() {
        // Both paths: fixed six-row columns (m ≤ 6) and the general one (m > 6); and graded
        // columns (scaled by up to 1e-9), where a small singular value must keep its digits.
        for (m, n, seed, graded) in [
            (5, 5, 1, false),
            (6, 5, 2, false),
            (3, 3, 3, false),
            (6, 1, 4, false),
            (12, 10, 6, false),
            (9, 4, 7, false),
            (6, 6, 8, true),
            (12, 6, 9, true),
        ] {
            let mut a = sample(m, n, seed);
            if graded {
                for j in 0..n {
                    a.column_mut(j)
                        .scale_mut(10f64.powi(-(j as i32) * 9 / (n as i32 - 1)));
                }
            }
            let mut work = a.clone();
            let mut out = vec![0.0; n];
            singular_values_jacobi(&mut work, m, n, &mut out);
            let reference = crate::device::analysis::singular_values(&a);
            for (x, y) in out.iter().zip(&reference) {
                assert!((x - y).abs() < 1e-14, "{out:?} vs {reference:?}");
                if graded {
                    assert!(
                        (x - y).abs() < 1e-6 * y,
                        "relative: {out:?} vs {reference:?}"
                    );
                }
            }
        }
        // Rank-deficient: a zero singular value comes out as (numerically) zero.
        let mut a = sample(5, 3, 5);
        let c = a.column(0) * 2.0;
        a.set_column(1, &c);
        let mut out = vec![0.0; 3];
        singular_values_jacobi(&mut a, 5, 3, &mut out);
        assert!(out[2] < 1e-15);
    }

    #[test]
    fn a_batch_gives_each_matrix_exactly_the_values_it_gets_alone() {
        // Mixed shapes in one batch (as the workspace evaluator's J_p, J_a, Sᵀ and device
        // Jacobian), plus the edge cases: already orthogonal (no rotation), rank-deficient,
        // a NaN entry (60 sweeps, NaN out), and no columns at all.
        let six = |m: &DMatrix<f64>| {
            let mut c = [[0.0; 6]; 6];
            for j in 0..m.ncols() {
                for i in 0..m.nrows() {
                    c[j][i] = m[(i, j)];
                }
            }
            c
        };
        let mut deficient = sample(6, 4, 41);
        let c = deficient.column(0) - deficient.column(2) * 3.0;
        deficient.set_column(3, &c);
        let mut nan = sample(6, 3, 43);
        nan[(2, 1)] = f64::NAN;
        // The orthogonal one first: each matrix must stop on its own, not on its neighbours.
        let cases: Vec<DMatrix<f64>> = vec![
            DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3.0, 1.0, 2.0])),
            sample(6, 5, 31),
            sample(6, 6, 32),
            sample(5, 5, 33),
            deficient,
            nan,
            sample(4, 2, 34),
            DMatrix::zeros(6, 0),
        ];
        for group in cases.chunks(4) {
            let mut cols = [[[0.0; 6]; 6]; 4];
            let mut ns = [0; 4];
            for (k, a) in group.iter().enumerate() {
                cols[k] = six(a);
                ns[k] = a.ncols();
            }
            let mut out = [[0.0; 6]; 4];
            singular_values_jacobi6_batch(&mut cols, ns, &mut out);
            for (k, a) in group.iter().enumerate() {
                let mut alone = [six(a)];
                let mut one = [[0.0; 6]];
                singular_values_jacobi6_batch(&mut alone, [ns[k]], &mut one);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&out[k][..ns[k]]), bits(&one[0][..ns[k]]), "matrix {k}");
                // And they are the singular values (the NaN case aside).
                if a.iter().all(|x| x.is_finite()) && ns[k] > 0 {
                    let reference = crate::device::analysis::singular_values(a);
                    for (x, y) in out[k].iter().zip(&reference) {
                        assert!((x - y).abs() < 1e-14, "{:?} vs {reference:?}", out[k]);
                    }
                } else if ns[k] > 0 {
                    assert!(out[k][..ns[k]].iter().any(|x| x.is_nan()));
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
        assert_eq!(qr_col_piv(&mut qr, 5, 3, &mut beta, &mut perm, 1e-10), 2);
        // Full-rank least squares matches the normal equations.
        let a = sample(6, 4, 9);
        let b = sample(6, 2, 10);
        let mut qr = a.clone();
        let (mut beta, mut perm) = (vec![0.0; 4], vec![0; 4]);
        let rank = qr_col_piv(&mut qr, 6, 4, &mut beta, &mut perm, 1e-12);
        let mut qtb = b.clone();
        apply_qt(&qr, 6, 4, &beta, &mut qtb, 2);
        let mut x = DMatrix::zeros(4, 2);
        solve_r(&qr, 4, &perm, rank, &qtb, &mut x, 2);
        let normal = (a.transpose() * &a).try_inverse().unwrap() * a.transpose() * &b;
        assert!((x - normal).amax() < 1e-12);
    }
}
