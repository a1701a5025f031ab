//! simulator (see README).
