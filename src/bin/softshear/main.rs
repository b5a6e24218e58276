//! The `softshear` command: `softshear run`, `softshear sweep …`
//! (`softshear --help` lists everything).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
