//! `cargo xtask sensitivity`: runs (or resumes) the sweeps of the
//! sensitivity study into `out/<sweep>` and the calibration against the
//! paper into `out/<calibration>`, merges them, and writes
//! `docs/sensitivity.md` from `xtask/src/sensitivity.md` with every
//! `{{points:<sweep>}}` replaced by that sweep's `merged/points.md`, every
//! `{{calibration:<name>}}` by the calibration's `calibration.md`, and the
//! figures copied into `docs/sensitivity/<name>/`.

use std::path::Path;

use crate::tools::cargo;

/// The sweeps, in the order they run (`examples/sweeps/<name>.toml`).
const SWEEPS: [&str; 5] = [
    "sensitivity",
    "sensitivity_combined",
    "sensitivity_relaxer",
    "paper_confirm",
    "paper_calibrated",
];

/// The calibrations (`examples/calibration/<spec>.toml` into
/// `out/<name>`), after the sweeps.
const CALIBRATIONS: [(&str, &str); 1] = [("calibrate-paper", "paper")];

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

fn run_calibration(name: &str, spec: &str) -> bool {
    let spec = format!("examples/calibration/{spec}.toml");
    let out = format!("out/{name}");
    softshear(&["calibrate", &spec, "--out", &out, "-j", "2"])
}

/// Copies the SVG figures of `from` into `docs/sensitivity/<name>/`.
fn copy_figures(from: &Path, name: &str) -> Result<(), String> {
    crate::tools::copy_svgs(from, &Path::new("docs/sensitivity").join(name))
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
        copy_figures(&merged.join("figures"), name)?;
    }
    for (name, _) in CALIBRATIONS {
        let out = Path::new("out").join(name);
        let page = std::fs::read_to_string(out.join("calibration.md"))
            .map_err(|e| format!("{}: {e}", out.display()))?;
        // The page without its title, its figure links into docs/.
        let body = page
            .split_once('\n')
            .map_or("", |(_, rest)| rest)
            .trim()
            .replace("](figures/", &format!("](sensitivity/{name}/"))
            .replace(".png)", ".svg)");
        doc = doc.replace(&format!("{{{{calibration:{name}}}}}"), &body);
        copy_figures(&out.join("figures"), name)?;
    }
    if let Some(at) = doc.find("{{points:").or(doc.find("{{calibration:")) {
        return Err(format!("unknown placeholder at byte {at}"));
    }
    std::fs::write("docs/sensitivity.md", doc).map_err(|e| e.to_string())
}

/// Runs the study's sweeps (resuming what is done) and writes the page.
pub fn sensitivity() -> bool {
    if !SWEEPS.iter().all(|s| run_sweep(s))
        || !CALIBRATIONS
            .iter()
            .all(|(name, spec)| run_calibration(name, spec))
    {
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
