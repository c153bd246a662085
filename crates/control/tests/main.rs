//! Every integration test of this package in one binary: each file of tests/ is a
//! module here, so the test command links one test program, not one per file
//! (`cargo test --release --test tests ekf::` runs those of tests/ekf.rs).

mod caps;
mod ekf;
mod prediction;
mod riccati;
mod sensing;
mod verdict;
