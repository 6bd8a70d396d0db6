//! End-to-end tests of the `render` binary (being written).
