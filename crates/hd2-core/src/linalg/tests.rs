//! The kernels against nalgebra's decompositions and their defining identities.

use super::qr::*;
use super::solve::*;
use super::svd::*;
use super::*;
use nalgebra::DMatrix;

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
