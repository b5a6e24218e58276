//! Repository automation: `cargo xtask ci`.
fn main() {}
