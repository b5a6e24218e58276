//! Kill the real `softshear run` with SIGKILL — right before and right
//! after each kind of file write, and at seeded random moments — resume
//! it, and compare every output byte for byte with an uninterrupted run.
//! Resumes alternate between 1 and 2 threads. A run with the shear
//! predictor, which reads the two states before each step back, is killed
//! around every state it writes, and a simple-shear and a biaxial run
//! around two of their states each (their files differ from pure shear's
//! only by the protocol after each snapshot; `tests/integrity.rs` repairs
//! every protocol's files).

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use test_support::scratch;

const EXE: &str = env!("CARGO_BIN_EXE_softshear");
const ARGS: [&str; 8] = [
    "run",
    "-n",
    "300",
    "--seed",
    "5",
    "--gamma-max",
    "0.002",
    "-o",
];

fn command(dir: &Path, threads: usize) -> Command {
    let mut c = Command::new(EXE);
    c.args(ARGS)
        .arg(dir)
        .args(["--threads", &threads.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// [`command`] of a run with the shear predictor.
fn predicted(dir: &Path, threads: usize) -> Command {
    let mut c = command(dir, threads);
    c.args(["--predictor", "1"]);
    c
}

/// [`command`] of a simple-shear run.
fn simple(dir: &Path, threads: usize) -> Command {
    let mut c = command(dir, threads);
    c.args(["--protocol", "simple-shear"]);
    c
}

/// [`command`] of a biaxial run.
fn biaxial(dir: &Path, threads: usize) -> Command {
    let mut c = command(dir, threads);
    c.args(["--protocol", "biaxial"]);
    c
}

/// Every file under `dir` but the lock, by relative path.
fn contents(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    test_support::dir_contents(dir, |rel| rel == Path::new("run.lock"))
}

/// The kind of a written file: the configuration, the compression
/// checkpoint or log, a state, the shear log, an analysis table, a figure,
/// the report.
fn kind(path: &str) -> &'static str {
    let p = Path::new(path);
    let name = p.file_name().unwrap().to_string_lossy();
    let dir = p.parent().unwrap().file_name().unwrap().to_string_lossy();
    match (dir.as_ref(), name.as_ref()) {
        ("states", _) => "state",
        ("analysis", _) => "table",
        ("figures", _) => "figure",
        (_, "config.json") => "config",
        (_, "compression.bin") => "compression checkpoint",
        (_, "compression.csv") => "compression log",
        (_, "shear.csv") => "shear log",
        (_, "report.md") => "report",
        _ => panic!("a write of an unknown kind: {path}"),
    }
}

/// A small seeded generator (SplitMix64), so the test needs no crate.
struct Seeded(u64);
impl Seeded {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn assert_same(dir: &Path, reference: &BTreeMap<PathBuf, Vec<u8>>, what: &str) {
    let got = contents(dir);
    let names: BTreeSet<_> = got.keys().collect();
    let want: BTreeSet<_> = reference.keys().collect();
    assert_eq!(names, want, "{what}: other files");
    for (rel, bytes) in reference {
        assert!(got[rel] == *bytes, "{what}: {} differs", rel.display());
    }
}

#[test]
fn sigkill_at_any_moment_then_resume_gives_the_uninterrupted_output() {
    // The reference, with the list of its atomic writes, in the directory
    // every later run uses (the report names its directory).
    let dir = scratch("kill");
    let writes_log = dir.with_extension("writes");
    let _ = std::fs::remove_file(&writes_log);
    let start = Instant::now();
    let status = command(&dir, 2)
        .env("SOFTSHEAR_FAULT_LOG", &writes_log)
        .status()
        .unwrap();
    let run_time = start.elapsed();
    assert!(status.success());
    let reference = contents(&dir);
    let writes: Vec<String> = std::fs::read_to_string(&writes_log)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert!(writes.len() > 20, "{writes:?}");

    // Kill points: right after the last write of every kind of file (the
    // window in which a log used to stay one row short), right before the
    // rename of a random write of every kind, and seeded random writes.
    let mut rng = Seeded(0x5eed);
    let mut points = BTreeSet::new();
    let kinds: BTreeSet<&str> = writes.iter().map(|w| kind(w)).collect();
    assert_eq!(kinds.len(), 8, "{kinds:?}");
    for k in &kinds {
        let of_kind: Vec<usize> = (1..=writes.len())
            .filter(|&n| kind(&writes[n - 1]) == *k)
            .collect();
        points.insert((*of_kind.last().unwrap(), "after"));
        points.insert((of_kind[rng.below(of_kind.len() as u64) as usize], "before"));
    }
    while points.len() < kinds.len() * 2 + 6 {
        let n = rng.below(writes.len() as u64) as usize + 1;
        let at = if rng.below(2) == 0 { "before" } else { "after" };
        points.insert((n, at));
    }
    let mut kills = 0;
    for (i, &(n, at)) in points.iter().enumerate() {
        let _ = std::fs::remove_dir_all(&dir);
        let status = command(&dir, 1 + i % 2)
            .env("SOFTSHEAR_FAULT_KILL", format!("{n}:{at}"))
            .status()
            .unwrap();
        assert_eq!(
            status.signal(),
            Some(9),
            "write {n} ({}) {at} the rename: not killed",
            writes[n - 1]
        );
        kills += 1;
        let status = command(&dir, 2 - i % 2).status().unwrap();
        assert!(status.success(), "resume after write {n} {at}: {status}");
        assert_same(
            &dir,
            &reference,
            &format!("killed at write {n} ({}) {at}", writes[n - 1]),
        );
    }

    // Kills at seeded random moments, several in one run, until it finishes.
    let budget = run_time.as_millis() as u64;
    for round in 0..3 {
        let _ = std::fs::remove_dir_all(&dir);
        let mut killed_here = 0;
        loop {
            let mut child = command(&dir, 1 + (round + killed_here) % 2)
                .spawn()
                .unwrap();
            let delay = Duration::from_millis(rng.below(budget.max(10)));
            let deadline = Instant::now() + delay;
            let mut done = None;
            while Instant::now() < deadline {
                if let Some(s) = child.try_wait().unwrap() {
                    done = Some(s);
                    break;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            match done {
                Some(s) => {
                    assert!(s.success(), "round {round}: {s}");
                    break;
                }
                None => {
                    child.kill().unwrap();
                    let s = child.wait().unwrap();
                    if s.signal() == Some(9) {
                        kills += 1;
                        killed_here += 1;
                    }
                }
            }
            assert!(killed_here < 50, "round {round} never finishes");
        }
        assert_same(&dir, &reference, &format!("random kills, round {round}"));
    }
    assert!(kills >= 20, "only {kills} kills");
    eprintln!(
        "{kills} SIGKILLs survived ({} kinds of file, {} writes per run, {:.1} s per run)",
        kinds.len(),
        writes.len(),
        run_time.as_secs_f64()
    );
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(&writes_log).unwrap();
}

/// Runs `make`'s command to the end (the reference), then kills it right
/// before and right after writing each state that `pick` chooses (by its
/// place among the state writes) and resumes it, alternating 1 and 2
/// threads: every resumed run's files are the reference's. Returns the
/// run's directory (`name`, holding the last resumed run), which the
/// caller removes.
fn kill_around_states(
    name: &str,
    make: &dyn Fn(&Path, usize) -> Command,
    pick: &dyn Fn(usize, usize) -> bool,
) -> PathBuf {
    let dir = scratch(name);
    let writes_log = dir.with_extension("writes");
    let _ = std::fs::remove_file(&writes_log);
    let status = make(&dir, 2)
        .env("SOFTSHEAR_FAULT_LOG", &writes_log)
        .status()
        .unwrap();
    assert!(status.success());
    let reference = contents(&dir);
    let writes: Vec<String> = std::fs::read_to_string(&writes_log)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let states: Vec<usize> = (1..=writes.len())
        .filter(|&n| kind(&writes[n - 1]) == "state")
        .collect();
    assert!(states.len() >= 5, "{writes:?}");
    for (i, &n) in states.iter().enumerate() {
        if !pick(i, states.len()) {
            continue;
        }
        for at in ["before", "after"] {
            let _ = std::fs::remove_dir_all(&dir);
            let status = make(&dir, 1 + i % 2)
                .env("SOFTSHEAR_FAULT_KILL", format!("{n}:{at}"))
                .status()
                .unwrap();
            assert_eq!(status.signal(), Some(9), "write {n} {at}: not killed");
            let status = make(&dir, 2 - i % 2).status().unwrap();
            assert!(status.success(), "resume after write {n} {at}: {status}");
            assert_same(
                &dir,
                &reference,
                &format!("{name}: killed at write {n} ({}) {at}", writes[n - 1]),
            );
        }
    }
    std::fs::remove_file(&writes_log).unwrap();
    dir
}

#[test]
fn sigkill_around_every_state_of_a_predicted_run_then_resume_gives_its_output() {
    let dir = kill_around_states("kill-predicted", &predicted, &|_, _| true);
    let plain = scratch("kill-plain");
    assert!(command(&plain, 2).status().unwrap().success());
    let last = |d: &Path| std::fs::read(d.join("states/state_0004.bin")).unwrap();
    assert_ne!(last(&dir), last(&plain), "the predictor changed nothing");
    std::fs::remove_dir_all(&plain).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigkill_around_states_of_a_simple_shear_run_then_resume_gives_its_output() {
    // A shear state in the middle and the last one.
    let dir = kill_around_states("kill-simple", &simple, &|i, n| i == 2 || i == n - 1);
    let snap = softshear::store::RunDir::new(&dir).load_state(4).unwrap();
    assert_eq!(
        snap.config.shear.protocol,
        softshear::ShearProtocol::SimpleShear
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigkill_around_states_of_a_biaxial_run_then_resume_gives_its_output() {
    // A shear state in the middle and the last one.
    let dir = kill_around_states("kill-biaxial", &biaxial, &|i, n| i == 2 || i == n - 1);
    let snap = softshear::store::RunDir::new(&dir).load_state(4).unwrap();
    assert_eq!(
        snap.config.shear.protocol,
        softshear::ShearProtocol::BIAXIAL
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
