//! `BoundedMatrix`: a run-time sized matrix inside fixed storage.
//!
//! nalgebra's fixed-size types need the size at compile time, but the bay count is chosen
//! at run time (1..=16). Zero-padding to the capacity would make every product cost the
//! 16-bay price, so instead the matrix keeps its used `rows × cols` corner and hands out
//! nalgebra views of it; products go through `gemm`-style calls into other views, which
//! never allocate.

use nalgebra::{Dyn, MatrixView, MatrixViewMut, SMatrix, U1};

/// A `rows × cols` matrix stored in the top-left corner of an `R × C` array.
/// Entries outside the used corner are kept at zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundedMatrix<const R: usize, const C: usize> {
    data: SMatrix<f64, R, C>,
    rows: usize,
    cols: usize,
}

/// A column vector of run-time length inside capacity `R`.
pub type BoundedVector<const R: usize> = BoundedMatrix<R, 1>;

/// Read-only view of the used corner.
pub type View<'a, const R: usize> = MatrixView<'a, f64, Dyn, Dyn, U1, nalgebra::Const<R>>;
/// Mutable view of the used corner.
pub type ViewMut<'a, const R: usize> = MatrixViewMut<'a, f64, Dyn, Dyn, U1, nalgebra::Const<R>>;

impl<const R: usize, const C: usize> BoundedMatrix<R, C> {
    /// Capacity in rows.
    pub const MAX_ROWS: usize = R;
    /// Capacity in columns.
    pub const MAX_COLS: usize = C;

    /// A zero matrix of the given used size.
    ///
    /// # Panics
    /// When the size exceeds the capacity: that is a programming error (sizes come from
    /// validated configuration), never a consequence of input data.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        assert!(
            rows <= R && cols <= C,
            "{rows}x{cols} exceeds capacity {R}x{C}"
        );
        Self {
            data: SMatrix::zeros(),
            rows,
            cols,
        }
    }

    /// The identity of the given order.
    pub fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n, n);
        for i in 0..n {
            m.data[(i, i)] = 1.0;
        }
        m
    }

    /// Used rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Used columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Changes the used size and zeroes the used corner, as `zeros` would; only the old and
    /// new corners are touched (everything outside is zero already), so reusing a matrix
    /// costs what its used size costs, not its capacity.
    pub fn reset(&mut self, rows: usize, cols: usize) {
        self.resize(rows, cols);
        self.view_mut().fill(0.0);
    }

    /// Makes this the identity of order `n`, touching only the used corners.
    pub fn set_identity(&mut self, n: usize) {
        self.reset(n, n);
        for i in 0..n {
            self.data[(i, i)] = 1.0;
        }
    }

    /// Makes this a copy of `other`, touching only the used corners.
    pub fn assign(&mut self, other: &Self) {
        self.resize(other.rows, other.cols);
        self.view_mut().copy_from(&other.view());
    }

    /// Entry (i, j) of the used corner.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        debug_assert!(i < self.rows && j < self.cols);
        self.data[(i, j)]
    }

    /// Sets entry (i, j) of the used corner.
    pub fn set(&mut self, i: usize, j: usize, value: f64) {
        debug_assert!(i < self.rows && j < self.cols);
        self.data[(i, j)] = value;
    }

    /// A matrix of the given used size with entries `f(i, j)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f64) -> Self {
        let mut m = Self::zeros(rows, cols);
        for j in 0..cols {
            for i in 0..rows {
                m.data[(i, j)] = f(i, j);
            }
        }
        m
    }

    /// Changes the used size keeping the entries both sizes share; entries that leave the
    /// used corner are zeroed so the zero-outside invariant holds. Cheaper than `reset`
    /// when the caller overwrites the corner anyway (only the dropped band is touched).
    ///
    /// # Panics
    /// When the size exceeds the capacity (a programming error, as in `zeros`).
    pub fn resize(&mut self, rows: usize, cols: usize) {
        assert!(
            rows <= R && cols <= C,
            "{rows}x{cols} exceeds capacity {R}x{C}"
        );
        for j in 0..self.cols {
            let first_dropped = if j < cols { rows } else { 0 };
            for i in first_dropped..self.rows {
                self.data[(i, j)] = 0.0;
            }
        }
        self.rows = rows;
        self.cols = cols;
    }

    /// True when every used entry is finite (no NaN, no infinity).
    pub fn is_finite(&self) -> bool {
        self.view().iter().all(|x| x.is_finite())
    }

    /// Largest absolute used entry (0 for an empty matrix).
    pub fn max_abs(&self) -> f64 {
        self.view().iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    /// The transpose, in transposed capacity.
    pub fn transpose(&self) -> BoundedMatrix<C, R> {
        BoundedMatrix::<C, R>::from_fn(self.cols, self.rows, |i, j| self.data[(j, i)])
    }

    /// A view of the used corner.
    pub fn view(&self) -> View<'_, R> {
        self.data.view((0, 0), (self.rows, self.cols))
    }

    /// A mutable view of the used corner.
    pub fn view_mut(&mut self) -> ViewMut<'_, R> {
        self.data.view_mut((0, 0), (self.rows, self.cols))
    }

    /// The whole storage (entries outside the used corner are zero).
    pub fn storage(&self) -> &SMatrix<f64, R, C> {
        &self.data
    }
}

impl<const R: usize> BoundedMatrix<R, 1> {
    /// A column vector holding a copy of `values`.
    ///
    /// # Panics
    /// When `values` is longer than the capacity (a programming error).
    pub fn from_slice(values: &[f64]) -> Self {
        let mut v = Self::zeros(values.len(), 1);
        v.as_mut_slice().copy_from_slice(values);
        v
    }

    /// Used length of the vector.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// True when the vector has no used entries.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The used entries (a column is contiguous in column-major storage).
    pub fn as_slice(&self) -> &[f64] {
        &self.data.as_slice()[..self.rows]
    }

    /// The used entries, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data.as_mut_slice()[..self.rows]
    }

    /// Euclidean norm of the used entries.
    pub fn norm(&self) -> f64 {
        self.view().norm()
    }

    /// `self ← self + a·x` over the used entries.
    ///
    /// # Panics
    /// When the lengths differ (a programming error).
    pub fn axpy(&mut self, a: f64, x: &Self) {
        assert_eq!(self.rows, x.rows, "axpy: length mismatch");
        for (y, &x) in self.as_mut_slice().iter_mut().zip(x.as_slice()) {
            *y += a * x;
        }
    }
}

impl<const R: usize, const C: usize> Default for BoundedMatrix<R, C> {
    /// The 0×0 matrix.
    fn default() -> Self {
        Self::zeros(0, 0)
    }
}

impl<const R: usize, const C: usize> core::ops::Index<(usize, usize)> for BoundedMatrix<R, C> {
    type Output = f64;
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        debug_assert!(i < self.rows && j < self.cols);
        &self.data[(i, j)]
    }
}

impl<const R: usize, const C: usize> core::ops::IndexMut<(usize, usize)> for BoundedMatrix<R, C> {
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        debug_assert!(i < self.rows && j < self.cols);
        &mut self.data[(i, j)]
    }
}
