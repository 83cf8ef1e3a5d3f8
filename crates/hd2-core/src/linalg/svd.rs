//! One-sided Jacobi singular values, with a batched six-column kernel.

use nalgebra::DMatrix;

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
    // Up to six columns (any number of rows: a wide device Jacobian transposed) the norms live
    // on the stack, so the servo's conditioning allocates nothing.
    let (mut small, mut large) = ([0.0; 6], Vec::new());
    let norms: &mut [f64] = if n <= 6 {
        &mut small[..n]
    } else {
        large.resize(n, 0.0);
        &mut large
    };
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

pub(super) const ROUNDS6: [[(usize, usize); 3]; 5] = round_robin6();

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
