//! Criterion bench of the forcestat fits (filled in with the fitting code).

fn main() {}
