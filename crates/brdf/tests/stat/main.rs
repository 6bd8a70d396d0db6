//! Statistical and closed-form validation of the `brdf` crate (issue 3, "Validation").
//! One test binary, one module per area (ripgrep's layout). Fixed seeds throughout:
//! every run draws the same numbers, so a pass is reproducible.
mod chi2;
mod chi2_tests;
mod integrator;
mod models;
mod util;
