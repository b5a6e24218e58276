//! The main job: random packing → isotropic compression → quasi-static pure
//! shear, storing every relaxed state, then the analysis and report.
//!
//! `cargo run --release --example pure_shear` runs the embedded default
//! (10 000 disks, about 1.5 minutes on two cores); `--paper` runs the paper's
//! size (20 000 disks). An interrupted run resumes from its output
//! directory. The options are those of `softshear run` (`--help`): this
//! example compiles the command's own module (`src/bin/softshear/cli/`).

#[path = "../src/bin/softshear/cli/mod.rs"]
mod cli;

fn main() -> std::process::ExitCode {
    cli::pure_shear_main()
}
