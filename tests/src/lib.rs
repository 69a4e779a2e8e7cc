//! Whole-system tests of pour: see `tests/`.
