//! Every integration test of this package in one binary: each file of tests/ is a
//! module here, so the test command links one test program, not one per file
//! (`cargo test --release --test tests campaign::` runs those of tests/campaign.rs).

mod build_once;
mod campaign;
mod campaign_wide;
mod cli;
mod controllers;
mod docs;
mod docs_tables;
mod faults;
mod fuzz_inputs;
mod lowside;
mod optimal;
mod report;
mod tutorial;
