//! Bounded dense linear algebra: matrices whose size is chosen at run time inside a
//! compile-time capacity, so the control step never touches the heap.

mod bounded;

pub use bounded::BoundedMatrix;
