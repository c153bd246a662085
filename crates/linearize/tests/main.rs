//! Every integration test of this package in one binary: each file of tests/ is a
//! module here, so the test command links one test program, not one per file
//! (`cargo test --release --test tests benchmark::` runs those of tests/benchmark.rs).

mod benchmark;
mod jacobian;
mod modes;
mod sharp1971;
mod trim;
