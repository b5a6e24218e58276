//! `cargo xtask sensitivity`: runs (or resumes) the sweeps of the
//! sensitivity study into `out/<sweep>`, merges them, and writes
//! `docs/sensitivity.md` from `xtask/src/sensitivity.md` with every
//! `{{points:<sweep>}}` replaced by that sweep's `merged/points.md` and the
//! sweep figures copied into `docs/sensitivity/<sweep>/`.

use std::path::Path;

use crate::cargo;

/// The sweeps, in the order they run (`examples/sweeps/<name>.toml`).
const SWEEPS: [&str; 4] = [
    "sensitivity",
    "sensitivity_combined",
    "sensitivity_relaxer",
    "paper_confirm",
];

fn softshear(args: &[&str]) -> bool {
    let mut all = vec!["run", "--release", "--bin", "softshear", "--"];
    all.extend_from_slice(args);
    cargo(&all, &[])
}

fn run_sweep(name: &str) -> bool {
    let spec = format!("examples/sweeps/{name}.toml");
    let out = format!("out/{name}");
    softshear(&["sweep", "plan", &spec, "--out", &out])
        && softshear(&["sweep", "local", &out, "-j", "2"])
        && softshear(&["sweep", "merge", &out])
}

fn write_doc() -> Result<(), String> {
    let template = include_str!("sensitivity.md");
    let mut doc = String::from(
        "<!-- Written by `cargo xtask sensitivity` from xtask/src/sensitivity.md: edit that. -->\n",
    );
    doc.push_str(template);
    for name in SWEEPS {
        let merged = Path::new("out").join(name).join("merged");
        let table = std::fs::read_to_string(merged.join("points.md"))
            .map_err(|e| format!("{}: {e}", merged.display()))?;
        doc = doc.replace(&format!("{{{{points:{name}}}}}"), table.trim_end());
        let figures = Path::new("docs/sensitivity").join(name);
        std::fs::create_dir_all(&figures).map_err(|e| e.to_string())?;
        for entry in std::fs::read_dir(merged.join("figures")).map_err(|e| e.to_string())? {
            let p = entry.map_err(|e| e.to_string())?.path();
            if p.extension().is_some_and(|e| e == "svg") {
                std::fs::copy(&p, figures.join(p.file_name().unwrap()))
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    if let Some(at) = doc.find("{{points:") {
        return Err(format!("unknown placeholder at byte {at}"));
    }
    std::fs::write("docs/sensitivity.md", doc).map_err(|e| e.to_string())
}

/// Runs the study's sweeps (resuming what is done) and writes the page.
pub fn sensitivity() -> bool {
    if !SWEEPS.iter().all(|s| run_sweep(s)) {
        return false;
    }
    match write_doc() {
        Ok(()) => {
            eprintln!("docs/sensitivity.md written");
            true
        }
        Err(e) => {
            eprintln!("docs/sensitivity.md: {e}");
            false
        }
    }
}
