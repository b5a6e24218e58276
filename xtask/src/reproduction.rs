//! `cargo xtask reproduction`: the paper-size runs, then a page written from
//! each report (with the commit, CPU and wall time of the run) and its SVG
//! figures copied beside it: `--paper` into `docs/reproduction.md` and
//! `docs/reproduction/`, the calibrated `--preset paper-match` into
//! `docs/reproduction-paper-match.md` and `docs/reproduction-paper-match/`.

use std::path::Path;
use std::process::Command;

/// One reproduction page: the run's flags, where it runs, and where its
/// page and figures go.
struct Page {
    /// `pure_shear` flags.
    flags: &'static [&'static str],
    /// The run directory.
    run: &'static str,
    /// The page, under docs/.
    page: &'static str,
    /// The figures' folder, under docs/ (the page links into it).
    figures: &'static str,
    /// The page's title and what the run is.
    intro: &'static str,
}

const PAPER_INTRO: &str = "# Reproduction of Boberski, Shaebani & Wolf at the paper's size\n\n\
    This page is the full-size result of softshear: 20 000 frictional disks \
    (radii uniform in [0.8, 1.2] r̄, k_t/k_n = 0.5, μ = 0.5), compressed \
    isotropically to a mean overlap ⟨δ⟩ = 0.01 r̄ and sheared quasi-statically at \
    constant area from γ = 0 to 0.03 in steps of 5·10⁻⁴, every state relaxed with \
    FIRE to max|F|, max|T|/R ≤ 10⁻⁸ ⟨f_n⟩: the protocol of arXiv:1409.7804 with the \
    parameters it states (`--paper`). Which unstated choices move the numbers is \
    in [sensitivity.md](sensitivity.md); the protocol with those choices calibrated \
    against the paper's table is [reproduction-paper-match.md](reproduction-paper-match.md).";

const PRESET_INTRO: &str = "# The paper's protocol, calibrated (`--preset paper-match`)\n\n\
    The paper states its system but not how its packing was made or what loads \
    the tangential springs at a strain step. This page is the run of \
    `--preset paper-match`: the 20 000 disks of [reproduction.md](reproduction.md) \
    (`--paper`) with the springs loaded by the relaxation only and the packing \
    compressed with friction μ_c = 0.413 (μ = 0.5 in the shear) to ⟨δ⟩ = 0.00495, \
    the point `softshear calibrate` found against the paper's table and three \
    packings confirmed at this size ([calibration.md](calibration.md), \
    [sensitivity.md](sensitivity.md)). One packing (seed 1) is shown here.";

const PAGES: [Page; 2] = [
    Page {
        flags: &["--paper"],
        run: "out/paper",
        page: "reproduction.md",
        figures: "reproduction",
        intro: PAPER_INTRO,
    },
    Page {
        flags: &["--preset", "paper-match"],
        run: "out/paper-match",
        page: "reproduction-paper-match.md",
        figures: "reproduction-paper-match",
        intro: PRESET_INTRO,
    },
];

fn output_of(program: &str, args: &[&str]) -> String {
    Command::new(program)
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn cpu_model() -> String {
    output_of("lscpu", &[])
        .lines()
        .find_map(|l| l.strip_prefix("Model name:"))
        .map_or("unknown".into(), |m| m.trim().to_string())
}

/// Sum of the `iterations` column of a run log (from row `skip` on), its
/// row count and its largest value.
fn iterations(csv: &Path, skip: usize) -> Result<(u64, usize, u64), String> {
    let text = std::fs::read_to_string(csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or(format!("{}: empty", csv.display()))?;
    let col = header
        .split(',')
        .position(|c| c == "iterations")
        .ok_or(format!("{}: no iterations column", csv.display()))?;
    let values: Vec<u64> = lines
        .skip(skip)
        .filter_map(|l| l.split(',').nth(col)?.parse().ok())
        .collect();
    Ok((
        values.iter().sum(),
        values.len(),
        values.iter().copied().max().unwrap_or(0),
    ))
}

fn write_doc(page: &Page, seconds: f64) -> Result<(), String> {
    let run = Path::new(page.run);
    let report = std::fs::read_to_string(run.join("report.md"))
        .map_err(|e| format!("{}/report.md: {e}", page.run))?;
    let body = report
        .split_once("\n## ")
        .map(|(_, rest)| format!("## {rest}"))
        .ok_or("report.md has no sections")?
        .replace("](figures/", &format!("]({}/", page.figures))
        // docs/ keeps the SVGs only.
        .replace(".png)", ".svg)");
    let (compression, c_steps, _) = iterations(&run.join("compression.csv"), 0)?;
    // Row 0 of the shear log is the compressed state (its iterations are
    // the last compression step's).
    let (shear, shear_steps, shear_max) = iterations(&run.join("shear.csv"), 1)?;
    let shear_steps = shear_steps.max(1);
    let commit = output_of("git", &["rev-parse", "--short", "HEAD"]);
    // Only the code decides the results: docs being edited do not count.
    let dirty = !output_of(
        "git",
        &[
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--",
            "src",
            "crates",
            "examples",
            "Cargo.toml",
            "Cargo.lock",
        ],
    )
    .is_empty();
    crate::tools::copy_svgs(&run.join("figures"), &Path::new("docs").join(page.figures))?;
    let doc = format!(
        "{intro}\n\n\
         The joint fit of Eq. (6), hence a_b(γ), is made by least squares on the binned \
         P(f_n, α) (`binned-lsq`), with the free maximum-likelihood fit beside it (its m, n \
         and its step scatter ratio r in the table, its a_b in Fig. 5). Of the estimators \
         studied in [ab-estimators.md](ab-estimators.md), the binned fit is the one whose \
         a_b(γ) is smooth with errors a seed ensemble confirms, and the one whose \
         saturation matches the paper's a_b = 0.51 tanh(124.5 γ) in m; no estimator gives \
         the paper's rate n.\n\n\
         ## How it was made\n\n\
         ```sh\ncargo xtask reproduction   # = cargo run --release --example pure_shear -- {flags} --out {run},\n\
         \x20                          #   then this page from {run}/report.md\n```\n\n\
         - Code: commit `{commit}`{dirty}.\n\
         - CPU: {cpu}, two threads.\n\
         - Wall time of the run (packing, compression, shear, analysis, report): **{seconds:.1} s**.\n\
         - Relaxation: {compression} FIRE iterations over {c_steps} compression steps; \
         {shear} over {shear_steps} shear steps ({mean:.0} per step on average, {shear_max} at most).\n\
         - The run is a pure function of its configuration (`{run}/config.json`): \
         rerunning gives bit-identical states on any thread count, and an interrupted \
         run resumes to the same result.\n\n{body}",
        dirty = if dirty {
            " with uncommitted changes"
        } else {
            ""
        },
        intro = page.intro,
        flags = page.flags.join(" "),
        run = page.run,
        cpu = cpu_model(),
        mean = shear as f64 / shear_steps as f64,
    );
    std::fs::write(Path::new("docs").join(page.page), doc).map_err(|e| e.to_string())
}

/// Runs the paper-size protocols and regenerates their pages.
pub fn reproduction() -> bool {
    PAGES.iter().all(|page| {
        let Some(seconds) = crate::tools::paper_run(page.flags, page.run) else {
            return false;
        };
        match write_doc(page, seconds) {
            Ok(()) => {
                eprintln!("docs/{} written ({seconds:.1} s run)", page.page);
                true
            }
            Err(e) => {
                eprintln!("docs/{}: {e}", page.page);
                false
            }
        }
    })
}
