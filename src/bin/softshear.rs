//! The `softshear` command: `softshear run`, `softshear sweep …`
//! (`softshear --help` lists everything).

fn main() -> std::process::ExitCode {
    softshear::cli::main()
}
