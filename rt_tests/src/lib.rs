//! rt_tests (see README).
