//! `softshear calibrate`: the search on a synthetic objective with a known
//! optimum (no DEM), the same sequence after a kill, clear errors for bad
//! specs, and a real 300-disk calibration of two knobs end to end, killed
//! and resumed.

use std::path::Path;
use std::process::Command;

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use softshear::calibrate::{CalibrationSpec, Knob, Observation, Scale, Surrogate, propose};
use test_support::scratch;

fn two_knobs(budget: usize, batch: usize) -> CalibrationSpec {
    CalibrationSpec {
        base: serde_json::Map::new(),
        seeds: vec![1],
        knobs: vec![
            Knob {
                field: "compression.mu".into(),
                range: Some([0.0, 0.5]),
                scale: Scale::Linear,
                choices: None,
            },
            Knob {
                field: "compression.target_overlap".into(),
                range: Some([0.003, 0.012]),
                scale: Scale::Log,
                choices: None,
            },
        ],
        target: Vec::new(),
        budget,
        batch,
        initial: Some(6),
        design_seed: 3,
    }
}

/// The synthetic distance: a bowl with its minimum 0.05 at (0.3, 0.7) in
/// unit coordinates, times seeded log-normal noise of 5 % (the
/// seed-to-seed scatter of a real evaluation).
fn synthetic(x: &[f64], noise: &mut ChaCha8Rng) -> f64 {
    let bowl = 0.05 + 2.0 * ((x[0] - 0.3).powi(2) + (x[1] - 0.7).powi(2));
    let g: f64 = (0..12).map(|_| noise.random::<f64>()).sum::<f64>() - 6.0;
    bowl * (0.05 * g).exp()
}

/// The whole sequence of a calibration of the synthetic objective, rounds
/// of `batch` points, from `obs` already finished.
fn run_synthetic(spec: &CalibrationSpec, mut obs: Vec<Observation>) -> Vec<Observation> {
    while obs.len() < spec.budget {
        let first = obs.len();
        let count = spec.batch.min(spec.budget - first);
        for x in propose(spec, &obs, first, count) {
            // The noise of evaluation k is its own seed's, as a run's is.
            let mut noise = ChaCha8Rng::seed_from_u64(1000 + obs.len() as u64);
            let distance = synthetic(&x, &mut noise);
            obs.push(Observation { x, distance });
        }
    }
    obs
}

#[test]
fn the_search_finds_a_known_optimum_in_its_budget() {
    let spec = two_knobs(30, 2);
    let obs = run_synthetic(&spec, Vec::new());
    let s = Surrogate::fit(&obs).unwrap();
    let best = obs
        .iter()
        .min_by(|a, b| s.predict(&a.x).0.total_cmp(&s.predict(&b.x).0))
        .unwrap();
    let miss = ((best.x[0] - 0.3).powi(2) + (best.x[1] - 0.7).powi(2)).sqrt();
    // Within 0.05 of the optimum (a bowl value within 10 % of its minimum)
    // after 30 noisy evaluations, 6 of them the initial design (a random
    // search of 30 points gets there one time in four).
    assert!(
        miss < 0.05,
        "best {:?} is {miss:.3} from (0.3, 0.7)",
        best.x
    );
    // And better than the initial design's best by the true bowl.
    let bowl = |x: &[f64]| 0.05 + 2.0 * ((x[0] - 0.3).powi(2) + (x[1] - 0.7).powi(2));
    let design_best = obs[..6]
        .iter()
        .map(|o| bowl(&o.x))
        .fold(f64::INFINITY, f64::min);
    assert!(
        bowl(&best.x) < design_best,
        "{} vs {design_best}",
        bowl(&best.x)
    );
}

#[test]
fn a_resumed_search_proposes_the_same_points_bit_for_bit() {
    let spec = two_knobs(16, 3);
    let whole = run_synthetic(&spec, Vec::new());
    // Killed after 7 evaluations (mid-round): the finished ones, as read
    // back from calibration.csv's text, and the sequence goes on.
    let reread: Vec<Observation> = whole[..7]
        .iter()
        .map(|o| Observation {
            x: o.x
                .iter()
                .map(|v| format!("{v:?}").parse().unwrap())
                .collect(),
            distance: format!("{:?}", o.distance).parse().unwrap(),
        })
        .collect();
    // A round restarts at its first evaluation: 7 = 2 rounds of 3 + 1.
    let resumed = run_synthetic(&spec, reread[..6].to_vec());
    assert_eq!(whole.len(), resumed.len());
    for (a, b) in whole.iter().zip(&resumed) {
        assert_eq!(
            a.x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            b.x.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
    // The proposals are not all the design's: the surrogate took over.
    assert!(whole.len() > spec.initial_design());
}

fn spec_error(name: &str, text: &str) -> String {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("spec.toml");
    std::fs::write(&path, text).unwrap();
    let e = CalibrationSpec::load(&path).unwrap_err().to_string();
    assert!(e.contains("spec.toml"), "the error names the file: {e}");
    e
}

const KNOBS: &str = "budget = 4\n[[knobs]]\nfield = \"compression.mu\"\nrange = [0.0, 0.5]\n";

#[test]
fn bad_specs_are_errors_that_name_the_field() {
    let e = spec_error("unknown", &format!("budgets = 3\n{KNOBS}"));
    assert!(e.contains("unknown field `budgets`"), "{e}");
    let e = spec_error(
        "empty",
        "budget = 4\n[[knobs]]\nfield = \"compression.mu\"\nrange = [0.5, 0.5]\n",
    );
    assert!(e.contains("knobs[0].range") && e.contains("empty"), "{e}");
    let e = spec_error(
        "logneg",
        "budget = 4\n[[knobs]]\nfield = \"compression.mu\"\nrange = [0.0, 0.5]\nscale = \"log\"\n",
    );
    assert!(
        e.contains("knobs[0].range") && e.contains("positive"),
        "{e}"
    );
    let e = spec_error(
        "field",
        "budget = 4\n[[knobs]]\nfield = \"compression.muu\"\nrange = [0.0, 0.5]\n",
    );
    assert!(
        e.contains("knobs[0].field") && e.contains("unknown field `muu`"),
        "{e}"
    );
    let e = spec_error(
        "quantity",
        &format!("{KNOBS}[[target]]\nquantity = \"gamma_0\"\nvalue = 0.005\ntolerance = 0.001\n"),
    );
    assert!(
        e.contains("target[0].quantity") && e.contains("unknown quantity `gamma_0`"),
        "{e}"
    );
    let e = spec_error(
        "tolerance",
        &format!("{KNOBS}[[target]]\nquantity = \"gamma0\"\nvalue = 0.005\ntolerance = 0\n"),
    );
    assert!(e.contains("target[0].tolerance"), "{e}");
    let e = spec_error(
        "value",
        "budget = 4\n[[knobs]]\nfield = \"packing.n\"\nrange = [-5.0, 10.0]\n",
    );
    assert!(e.contains("knobs["), "{e}");
    let e = spec_error("batch", &format!("batch = 9\n{KNOBS}"));
    assert!(e.contains("`batch`"), "{e}");
    let e = spec_error("none", "budget = 4\nknobs = []\n");
    assert!(e.contains("`knobs`"), "{e}");
}

fn softshear() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softshear"))
}

/// Two knobs of a 300-disk protocol, one seed, three evaluations.
const E2E: &str = r#"
seeds = [1]
budget = 3
batch = 1
initial = 2
design_seed = 5

[base]
packing.n = 300
shear.gamma_max = 0.006
shear.dgamma = 0.001

[[knobs]]
field = "compression.mu"
range = [0.0, 0.5]

[[knobs]]
field = "compression.target_overlap"
range = [0.006, 0.012]
scale = "log"

# A user's table: the pressures before and after shear (the paper's numbers
# need saturated states, beyond this short run).
[[target]]
quantity = "p0"
value = 0.004
tolerance = 0.001

[[target]]
quantity = "p_end"
value = 0.004
tolerance = 0.002
weight = 0.5
"#;

fn calibrate(spec: &Path, out: &Path) -> std::process::Child {
    softshear()
        .args(["calibrate"])
        .arg(spec)
        .arg("--out")
        .arg(out)
        .args(["-j", "1", "--threads", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn a_real_calibration_of_two_knobs_killed_and_resumed_gives_the_uninterrupted_result() {
    let root = scratch("e2e");
    std::fs::create_dir_all(&root).unwrap();
    let spec = root.join("spec.toml");
    std::fs::write(&spec, E2E).unwrap();
    let whole = root.join("whole");
    let out = calibrate(&spec, &whole).wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    for f in [
        "calibration.csv",
        "best.toml",
        "best.json",
        "calibration.md",
    ] {
        assert!(whole.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(whole.join("calibration.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(csv.starts_with("evaluation,compression.mu,compression.target_overlap,distance"));
    // The packing before shear, per evaluation: φ of the compressed state
    // as the stored disks give it.
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let phi: f64 = row[header.iter().position(|h| *h == "phi0").unwrap()]
        .parse()
        .unwrap();
    let state = softshear::store::RunDir::new(whole.join("evaluations/eval_0000/tasks/task_0000"))
        .load_state(0)
        .unwrap();
    assert_eq!(phi, state.particles.disk_area() / state.cell.area());
    // Frictional packings jam below the frictionless φ_J ≈ 0.84.
    assert!(phi > 0.75 && phi < 0.9, "φ = {phi}");
    let z0: f64 = row[header.iter().position(|h| *h == "z0").unwrap()]
        .parse()
        .unwrap();
    assert!(z0 > 3.0, "Z = {z0}");
    // The best point is a configuration `softshear run` reads.
    let best = softshear::RunConfig::from_file(whole.join("best.toml")).unwrap();
    assert_eq!(best.packing.n, 300);
    #[cfg(feature = "figures")]
    for f in ["calibration_distance.png", "calibration_surrogate.svg"] {
        assert!(whole.join("figures").join(f).is_file(), "{f} missing");
    }
    // Killed once the first evaluation is done, then the same command.
    let killed = root.join("killed");
    let mut child = calibrate(&spec, &killed);
    let first = killed.join("evaluations/eval_0000/tasks/task_0000/result.json");
    let start = std::time::Instant::now();
    while !first.exists() && start.elapsed().as_secs() < 600 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !killed.join("best.toml").exists(),
        "the kill came after the end"
    );
    let out = calibrate(&spec, &killed).wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let resumed = std::fs::read_to_string(killed.join("calibration.csv")).unwrap();
    // Identical but for the task times.
    let strip = |s: &str| -> Vec<String> {
        s.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(6); // task_time_s
                f.join(",")
            })
            .collect()
    };
    assert_eq!(strip(&csv), strip(&resumed));
    // A larger budget continues the same calibration: the first rows stay.
    std::fs::write(&spec, E2E.replace("budget = 3", "budget = 4")).unwrap();
    let out = calibrate(&spec, &killed).wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let longer = std::fs::read_to_string(killed.join("calibration.csv")).unwrap();
    assert_eq!(strip(&longer)[..4], strip(&csv)[..]);
    assert_eq!(longer.lines().count(), 5);
    // Any other edit of the spec under a calibration is refused.
    std::fs::write(
        &spec,
        E2E.replace("budget = 3", "budget = 4")
            .replace("design_seed = 5", "design_seed = 6"),
    )
    .unwrap();
    let out = calibrate(&spec, &killed).wait_with_output().unwrap();
    assert!(!out.status.success());
}

#[test]
fn help_lists_every_option_with_its_default() {
    let out = softshear().args(["calibrate", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--out",
        "--jobs",
        "--threads",
        "--slurm",
        "--poll",
        "--max-parallel",
        "--time",
        "--cpus-per-task",
        "--mem",
        "--partition",
        "--account",
        "--setup",
        "--exe",
    ] {
        assert!(help.contains(opt), "{opt} missing from:\n{help}");
    }
    for default in ["[default: 2]", "[default: 0]", "[default: 30]"] {
        assert!(help.contains(default), "{default} missing from:\n{help}");
    }
}

#[test]
fn the_shipped_paper_calibration_spec_is_valid() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/calibration/paper.toml");
    let spec = CalibrationSpec::load(&path).unwrap();
    assert_eq!(spec.knobs.len(), 2);
    // The paper's table as target: its six numbers, tolerance = value.
    let t = spec.targets();
    assert_eq!(t.len(), 6);
    assert!(t.iter().all(|q| q.tolerance == q.value.abs()));
}

#[test]
fn the_distance_from_the_paper_table_is_paper_distance() {
    use softshear::ensemble::MeanError;
    use softshear::paper::{PaperNumbers, distance};
    use softshear::sweep::RunNumbers;
    let run = PaperNumbers {
        m: 0.15,
        gamma0: 0.008,
        ab_m: 0.4,
        ab_n: 100.0,
        at_over_an: 0.12,
        delta: 1.7,
    };
    let mut q = vec![
        MeanError {
            mean: 1.0,
            error: 0.0
        };
        RunNumbers::COLUMNS.len()
    ];
    for (name, v) in ["m", "gamma0", "ab_m", "ab_n", "at_over_an", "delta"]
        .iter()
        .zip(run.values())
    {
        let k = RunNumbers::COLUMNS.iter().position(|c| c == name).unwrap();
        q[k] = MeanError {
            mean: v,
            error: 0.01 * v,
        };
    }
    let spec = two_knobs(4, 1);
    let (d, err) = softshear::calibrate::distance(&spec, &q);
    assert!(
        (d - distance(&run)).abs() < 1e-15,
        "{d} vs {}",
        distance(&run)
    );
    // 1 % errors on every number, propagated: ∂D/∂q_k = r_k/(6 P_k D)
    // with r_k = (q_k − P_k)/P_k.
    let paper = softshear::paper::PAPER.values();
    let expected = run
        .values()
        .iter()
        .zip(paper)
        .map(|(v, p)| ((v - p) / p / (6.0 * p * d) * 0.01 * v).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        (err - expected).abs() < 1e-12 * expected,
        "{err} vs {expected}"
    );
}
