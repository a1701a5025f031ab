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

    /// Changes the used size, zeroing everything (keeps the zero-outside invariant).
    pub fn reset(&mut self, rows: usize, cols: usize) {
        *self = Self::zeros(rows, cols);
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

impl<const R: usize, const C: usize> core::ops::Index<(usize, usize)> for BoundedMatrix<R, C> {
    type Output = f64;
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        debug_assert!(i < self.rows && j < self.cols);
        &self.data[(i, j)]
    }
}

impl<const R: usize, const C: usize> core::ops::IndexMut<(usize, usize)>
    for BoundedMatrix<R, C>
{
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        debug_assert!(i < self.rows && j < self.cols);
        &mut self.data[(i, j)]
    }
}
