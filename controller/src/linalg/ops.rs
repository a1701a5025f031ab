//! Allocation-free products of bounded matrices.
//!
//! Why not nalgebra's `gemm`/`mul_to`: for `Dyn`-sized operands whose dimensions all
//! exceed 5, nalgebra hands the product to `matrixmultiply::dgemm`, which allocates a
//! packing buffer on every call (nalgebra 0.35 `blas_uninit.rs`, matrixmultiply 0.3
//! `make_packing_buffer`). These helpers use the column-by-column `gemv`/`axpy`/`dot`
//! paths instead, which never touch the heap; at our sizes (≤ 48) they are as fast.

use super::{BoundedMatrix, LinalgError};

fn check_capacity<const R: usize, const C: usize>(
    what: &'static str,
    rows: usize,
    cols: usize,
) -> Result<(), LinalgError> {
    if rows > R || cols > C {
        return Err(LinalgError::CapacityExceeded {
            what,
            needed: (rows, cols),
            capacity: (R, C),
        });
    }
    Ok(())
}

/// `out = a · b`; `out` is resized to `a.rows() × b.cols()`.
pub fn mul_into<
    const R1: usize,
    const C1: usize,
    const R2: usize,
    const C2: usize,
    const R3: usize,
    const C3: usize,
>(
    out: &mut BoundedMatrix<R3, C3>,
    a: &BoundedMatrix<R1, C1>,
    b: &BoundedMatrix<R2, C2>,
) -> Result<(), LinalgError> {
    if a.cols() != b.rows() {
        return Err(LinalgError::DimensionMismatch {
            what: "mul_into: a.cols == b.rows",
            expected: (a.cols(), b.cols()),
            found: (b.rows(), b.cols()),
        });
    }
    check_capacity::<R3, C3>("mul_into", a.rows(), b.cols())?;
    out.resize(a.rows(), b.cols());
    let (av, bv) = (a.view(), b.view());
    let mut ov = out.view_mut();
    for j in 0..b.cols() {
        // gemv with beta = 0 never reads the old column, and handles a.cols() == 0.
        ov.column_mut(j).gemv(1.0, &av, &bv.column(j), 0.0);
    }
    Ok(())
}

/// `out = aᵀ · b`; `out` is resized to `a.cols() × b.cols()`.
pub fn tr_mul_into<
    const R1: usize,
    const C1: usize,
    const R2: usize,
    const C2: usize,
    const R3: usize,
    const C3: usize,
>(
    out: &mut BoundedMatrix<R3, C3>,
    a: &BoundedMatrix<R1, C1>,
    b: &BoundedMatrix<R2, C2>,
) -> Result<(), LinalgError> {
    if a.rows() != b.rows() {
        return Err(LinalgError::DimensionMismatch {
            what: "tr_mul_into: a.rows == b.rows",
            expected: (a.rows(), b.cols()),
            found: (b.rows(), b.cols()),
        });
    }
    check_capacity::<R3, C3>("tr_mul_into", a.cols(), b.cols())?;
    out.resize(a.cols(), b.cols());
    // nalgebra's tr_mul_to is a loop of dot products (no matrixmultiply path).
    a.view().tr_mul_to(&b.view(), &mut out.view_mut());
    Ok(())
}

/// `out = a · bᵀ`; `out` is resized to `a.rows() × b.rows()`.
pub fn mul_tr_into<
    const R1: usize,
    const C1: usize,
    const R2: usize,
    const C2: usize,
    const R3: usize,
    const C3: usize,
>(
    out: &mut BoundedMatrix<R3, C3>,
    a: &BoundedMatrix<R1, C1>,
    b: &BoundedMatrix<R2, C2>,
) -> Result<(), LinalgError> {
    if a.cols() != b.cols() {
        return Err(LinalgError::DimensionMismatch {
            what: "mul_tr_into: a.cols == b.cols",
            expected: (b.rows(), a.cols()),
            found: (b.rows(), b.cols()),
        });
    }
    check_capacity::<R3, C3>("mul_tr_into", a.rows(), b.rows())?;
    out.resize(a.rows(), b.rows());
    let (av, bv) = (a.view(), b.view());
    let mut ov = out.view_mut();
    ov.fill(0.0);
    // Column j of a·bᵀ is Σ_k b[j,k]·a[:,k]; `b.row(j).transpose()` would allocate.
    for j in 0..b.rows() {
        let mut col = ov.column_mut(j);
        for k in 0..a.cols() {
            col.axpy(bv[(j, k)], &av.column(k), 1.0);
        }
    }
    Ok(())
}

/// `y ← α·a·x + β·y` for a vector `y` of length `a.rows()` (β = 0: `y` is not read and
/// is resized).
pub fn gemv_into<const R1: usize, const C1: usize, const R2: usize, const R3: usize>(
    y: &mut BoundedMatrix<R3, 1>,
    alpha: f64,
    a: &BoundedMatrix<R1, C1>,
    x: &BoundedMatrix<R2, 1>,
    beta: f64,
) -> Result<(), LinalgError> {
    if a.cols() != x.rows() || (beta != 0.0 && y.rows() != a.rows()) {
        return Err(LinalgError::DimensionMismatch {
            what: "gemv_into: a.cols == x.rows, y.rows == a.rows",
            expected: (a.cols(), a.rows()),
            found: (x.rows(), y.rows()),
        });
    }
    check_capacity::<R3, 1>("gemv_into", a.rows(), 1)?;
    if beta == 0.0 {
        y.resize(a.rows(), 1);
    }
    y.view_mut()
        .column_mut(0)
        .gemv(alpha, &a.view(), &x.view().column(0), beta);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m<const R: usize, const C: usize>(
        rows: usize,
        cols: usize,
        seed: f64,
    ) -> BoundedMatrix<R, C> {
        BoundedMatrix::from_fn(rows, cols, |i, j| ((i * 7 + j * 13) as f64 * seed).sin())
    }

    fn dense<const R: usize, const C: usize>(a: &BoundedMatrix<R, C>) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(a.rows(), a.cols(), |i, j| a[(i, j)])
    }

    #[test]
    fn products_match_nalgebra_and_keep_zero_padding() {
        let a: BoundedMatrix<24, 48> = m(11, 30, 0.3);
        let b: BoundedMatrix<48, 48> = m(30, 17, 0.7);
        let bt: BoundedMatrix<48, 48> = m(17, 30, 0.9);
        let c: BoundedMatrix<24, 48> = m(11, 9, 1.1);
        // Start from a larger used size so that resize must clear the dropped band.
        let mut out = BoundedMatrix::<48, 48>::from_fn(40, 40, |_, _| 5.0);
        mul_into(&mut out, &a, &b).unwrap();
        assert!((dense(&out) - dense(&a) * dense(&b)).amax() < 1e-13);
        let s = out.storage();
        assert!(s
            .iter()
            .enumerate()
            .all(|(k, &x)| (k % 48 < 11 && k / 48 < 17) || x == 0.0));
        mul_tr_into(&mut out, &a, &bt).unwrap();
        assert!((dense(&out) - dense(&a) * dense(&bt).transpose()).amax() < 1e-13);
        tr_mul_into(&mut out, &a, &c).unwrap();
        assert!((dense(&out) - dense(&a).transpose() * dense(&c)).amax() < 1e-13);
        let x: BoundedMatrix<48, 1> = m(30, 1, 0.2);
        let mut y = BoundedMatrix::<24, 1>::from_fn(11, 1, |_, _| 1.0);
        gemv_into(&mut y, 2.0, &a, &x, -1.0).unwrap();
        let expect = dense(&a) * dense(&x) * 2.0 - nalgebra::DMatrix::from_element(11, 1, 1.0);
        assert!((dense(&y) - expect).amax() < 1e-13);
    }

    #[test]
    fn size_errors_are_reported() {
        let a: BoundedMatrix<24, 48> = m(11, 30, 0.3);
        let mut small = BoundedMatrix::<8, 8>::zeros(0, 0);
        assert!(matches!(
            mul_into(&mut small, &a, &a),
            Err(LinalgError::DimensionMismatch { .. })
        ));
        let b: BoundedMatrix<48, 48> = m(30, 17, 0.7);
        assert!(matches!(
            mul_into(&mut small, &a, &b),
            Err(LinalgError::CapacityExceeded { .. })
        ));
    }
}
