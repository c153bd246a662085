//! Every integration test of this package in one binary: each file of tests/ is a
//! module here, so the test command links one test program, not one per file
//! (`cargo test --release --test tests belief::` runs those of tests/belief.rs).
//! tests/no_allocation.rs stays a program of its own: it counts the process's allocations.

mod belief;
mod closed_loop;
mod do_no_harm;
mod qp;
