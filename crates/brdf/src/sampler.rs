//! Deterministic random numbers: a sample is a function of
//! (seed, pixel, sample index, dimension) only.
