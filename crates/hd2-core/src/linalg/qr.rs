//! Householder QR with column pivoting (LAPACK `geqp3` without blocking), applying `Qᵀ` and
//! forming selected columns of `Q`, with unrolled kernels for six rows.

use nalgebra::DMatrix;

/// A preallocated pivoted Householder QR (the storage of [`qr_col_piv`]): the factored block
/// (`R` above the diagonal, the reflectors below), the reflectors' `β`, the column
/// permutation and the numerical rank of the last factorisation. Made once with the data it
/// belongs to; factoring into it does not allocate.
#[derive(Clone, Debug)]
pub(crate) struct PivotedQr {
    /// The factored block (`R` and the Householder vectors), or the matrix to factor.
    pub(crate) a: DMatrix<f64>,
    /// `β_k` of each reflector.
    pub(crate) beta: Vec<f64>,
    /// `perm[j]`: the original index of column `j`.
    pub(crate) perm: Vec<usize>,
    /// Numerical rank of the last factorisation (or what its user set from it).
    pub(crate) rank: usize,
}

impl PivotedQr {
    /// Room for the QR of a `rows × cols` matrix (at least one reflector and one column).
    pub(crate) fn new(rows: usize, cols: usize) -> Self {
        Self::with_room(rows, cols, rows.min(cols).max(1), cols.max(1))
    }

    /// Room for a `rows × cols` block with `reflectors` β entries and `columns` permutation
    /// entries (for blocks that change shape between uses).
    pub(crate) fn with_room(rows: usize, cols: usize, reflectors: usize, columns: usize) -> Self {
        Self {
            a: DMatrix::zeros(rows, cols),
            beta: vec![0.0; reflectors],
            perm: vec![0; columns],
            rank: 0,
        }
    }

    /// Factors the top-left `m × n` block of [`a`](Self::a) in place ([`qr_col_piv`]) and
    /// returns (and keeps) its numerical rank at `tol`.
    pub(crate) fn factor(&mut self, m: usize, n: usize, tol: f64) -> usize {
        self.rank = qr_col_piv(&mut self.a, m, n, &mut self.beta, &mut self.perm, tol);
        self.rank
    }
}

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
pub(super) fn qr_col_piv_general(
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
pub(super) fn reflect(qr: &[f64], ld: usize, k: usize, m: usize, b: f64, c: &mut [f64]) {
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

/// `x ← Q x` for one column `x` (`m` entries), with `Q` from [`qr_col_piv`] of an `m × n`
/// block: the reflectors applied last to first (`Q = H_0 H_1 ⋯`), so `apply_q` undoes
/// [`apply_qt`] (`QᵀQ = I`).
pub(crate) fn apply_q(qr: &DMatrix<f64>, m: usize, n: usize, beta: &[f64], x: &mut [f64]) {
    let ld = qr.nrows();
    let kmax = m.min(n);
    assert!(m <= ld && n <= qr.ncols() && m <= x.len() && beta.len() >= kmax);
    let r = qr.as_slice();
    for k in (0..kmax).rev() {
        if beta[k] != 0.0 {
            reflect(r, ld, k, m, beta[k], x);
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
