//! Every integration test of this package in one binary: each file of tests/ is a
//! module here, so the test command links one test program, not one per file
//! (`cargo test --release --test tests appendix_b::` runs those of tests/appendix_b.rs).

mod appendix_b;
mod bad_input;
mod far_outside;
mod invariants;
mod sensors;
mod sharp1971;
mod simulation;
mod symmetry_variants;
mod tyres;
