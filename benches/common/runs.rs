//! Runs of the real protocol for the benches: the paper protocol's
//! configuration at any size, its states cached in the target directory
//! (made once by the protocol itself, so that reruns skip the
//! compression), fresh copies of a cached run, and shear steps timed by
//! the protocol's own observer callbacks (the shear loop is the library's,
//! not a copy of it).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use softshear::store::{CompressionRecord, RunDir, ShearRecord, Snapshot};
use softshear::{Control, Observer, RunConfig};

/// The target directory: `CARGO_TARGET_DIR` if set, else the directory
/// three levels above the bench binary (`<target>/release/deps/<bench>`).
pub fn target_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("CARGO_TARGET_DIR") {
        return PathBuf::from(dir);
    }
    let exe = std::env::current_exe().expect("the bench binary's path");
    exe.ancestors()
        .nth(3)
        .expect("the bench binary lies in <target>/<profile>/deps")
        .to_path_buf()
}

/// Where cached runs live: `<target>/bench-cache`.
pub fn cache_root() -> PathBuf {
    target_dir().join("bench-cache")
}

/// The paper protocol ([`RunConfig::paper`]) with `n` disks and packing
/// seed `seed`; γ_max is set by whoever runs it.
pub fn paper_config(n: usize, seed: u64) -> RunConfig {
    let mut c = RunConfig::paper();
    c.packing.n = n;
    c.packing.seed = seed;
    c
}

/// How long the compression of a cached run took when it was made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompressionTiming {
    /// Wall time from the start of the run to the stored state 0 (random
    /// packing, compression, state 0), seconds.
    pub seconds: f64,
    /// FIRE iterations of all compression steps.
    pub iterations: usize,
    /// Compression steps tried (accepted and undone).
    pub steps: usize,
    /// Threads of the pool it ran on.
    pub threads: usize,
    /// Peak resident memory (`VmHWM`) of the process that made the cache,
    /// read when it was made, bytes (`None`: not recorded).
    pub peak_bytes: Option<u64>,
}

impl CompressionTiming {
    fn path(dir: &Path) -> PathBuf {
        let name = dir.file_name().expect("a cache directory has a name");
        dir.with_file_name(format!("{}.compression.txt", name.to_string_lossy()))
    }

    fn write(&self, dir: &Path) {
        let text = format!(
            "seconds {}\niterations {}\nsteps {}\nthreads {}\npeak_bytes {}\n",
            self.seconds,
            self.iterations,
            self.steps,
            self.threads,
            self.peak_bytes.map_or("unknown".into(), |p| p.to_string())
        );
        std::fs::write(Self::path(dir), text).expect("compression timing file");
    }

    fn read(dir: &Path) -> Option<CompressionTiming> {
        let text = std::fs::read_to_string(Self::path(dir)).ok()?;
        let field = |key: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(key)?.strip_prefix(' '))
                .map(str::to_owned)
        };
        Some(CompressionTiming {
            seconds: field("seconds")?.parse().ok()?,
            iterations: field("iterations")?.parse().ok()?,
            steps: field("steps")?.parse().ok()?,
            threads: field("threads")?.parse().ok()?,
            peak_bytes: field("peak_bytes").and_then(|p| p.parse().ok()),
        })
    }
}

/// A cached run of a configuration with its states 0, 1, …, `upto`.
#[derive(Debug, Clone)]
pub struct Cached {
    /// The run directory.
    pub dir: PathBuf,
    /// Whether this call made (or completed) it.
    pub made_now: bool,
    /// The compression's cost, if the cache was made from scratch by a
    /// bench that recorded it.
    pub compression: Option<CompressionTiming>,
}

/// Progress of the run that fills the cache, on standard error.
struct CacheObserver {
    start: Instant,
    upto: usize,
    state0_seconds: Option<f64>,
}

impl Observer for CacheObserver {
    fn compression_step(&mut self, r: &CompressionRecord) -> Control {
        eprintln!(
            "  [cache] compression step {:>3}: φ = {:.4}, ⟨δ⟩ = {:.5}, {:>6} iterations, {:>7.1} s",
            r.step,
            r.packing_fraction,
            r.mean_overlap,
            r.iterations,
            self.start.elapsed().as_secs_f64()
        );
        Control::Continue
    }

    fn shear_state(&mut self, r: &ShearRecord) -> Control {
        let t = self.start.elapsed().as_secs_f64();
        if r.step == 0 {
            self.state0_seconds = Some(t);
        }
        eprintln!(
            "  [cache] shear state {:>3}: γ = {:.4}, {:>6} iterations, {:>7.1} s",
            r.step, r.gamma, r.iterations, t
        );
        if r.step >= self.upto {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}

/// The cached run of `config` in `<target>/bench-cache/paper-n<N>-s<seed>`
/// holding states 0..=`upto`: made by [`softshear::run`] (on the current
/// rayon pool) if absent or incomplete, made again from scratch if the
/// directory holds a run of another configuration (γ_max aside).
pub fn ensure_cached(config: &RunConfig, upto: usize) -> Cached {
    let dir = cache_root().join(format!(
        "paper-n{}-s{}",
        config.packing.n, config.packing.seed
    ));
    let store = RunDir::new(&dir);
    let stored = match store.stored_config() {
        Ok(Some(old)) if old.identity() == config.identity() => Some(old),
        Ok(None) => None,
        other => {
            let why = match other {
                Err(e) => e.to_string(),
                _ => "another configuration".to_string(),
            };
            eprintln!("bench cache {}: {why}; made again", dir.display());
            std::fs::remove_dir_all(&dir).expect("remove the stale cache");
            let _ = std::fs::remove_file(CompressionTiming::path(&dir));
            None
        }
    };
    let complete = (0..=upto).all(|k| store.state_path(k).exists());
    let mut made_now = false;
    if !complete {
        made_now = true;
        let from_scratch = !store.compression_path().exists() && !store.state_path(0).exists();
        let mut run = *config;
        // The run may not shrink a stored γ_max; the observer stops at `upto`.
        run.shear.gamma_max = (upto as f64 * run.shear.dgamma)
            .max(stored.map_or(0.0, |c: RunConfig| c.shear.gamma_max));
        eprintln!(
            "bench cache {}: making states 0..={upto} ({} disks, {} threads)",
            dir.display(),
            config.packing.n,
            rayon::current_num_threads()
        );
        let mut obs = CacheObserver {
            start: Instant::now(),
            upto,
            state0_seconds: None,
        };
        softshear::run(&run, &dir, &mut obs).expect("the protocol run that fills the bench cache");
        if let (true, Some(seconds)) = (from_scratch, obs.state0_seconds) {
            let state0 = store.load_state(0).expect("the cached state 0");
            let log = &state0.compression.log;
            CompressionTiming {
                seconds,
                iterations: log.iter().map(|r| r.iterations).sum(),
                steps: log.len(),
                threads: rayon::current_num_threads(),
                peak_bytes: peak_memory(),
            }
            .write(&dir);
        }
        let missing: Vec<usize> = (0..=upto)
            .filter(|&k| !store.state_path(k).exists())
            .collect();
        assert!(
            missing.is_empty(),
            "the protocol stopped before state {upto} (an unjammed state under on_unjam = stop?); missing {missing:?}"
        );
    }
    Cached {
        compression: CompressionTiming::read(&dir),
        dir,
        made_now,
    }
}

/// Copies states 0..=`upto` of the run of `config` in `cache` into a new
/// directory `dest` (removed first), with a `config.json` whose γ_max ends
/// at state `upto`: a run there resumes at state `upto + 1`, and may extend
/// γ_max from there (the stored states carry the γ_max of the run that
/// wrote them, which may be larger).
pub fn fresh_copy(config: &RunConfig, cache: &Path, upto: usize, dest: &Path) {
    if dest.exists() {
        std::fs::remove_dir_all(dest).expect("remove the old copy");
    }
    let (from, to) = (RunDir::new(cache), RunDir::new(dest));
    std::fs::create_dir_all(dest.join("states")).expect("create the copy");
    for k in 0..=upto {
        std::fs::copy(from.state_path(k), to.state_path(k)).expect("copy a cached state");
    }
    let mut c = *config;
    c.shear.gamma_max = upto as f64 * c.shear.dgamma;
    let json = serde_json::to_string_pretty(&c).expect("a configuration serialises");
    std::fs::write(to.config_path(), json).expect("write the copy's config.json");
}

/// One shear step of the protocol, timed.
#[derive(Debug, Clone, Copy)]
pub struct TimedStep {
    /// The protocol's record of the state.
    pub record: ShearRecord,
    /// Wall time from the previous state's callback (or the start of the
    /// shear) to this one's: the system rebuilt from the previous state,
    /// the strain step, the relaxation, the state saved and the logs
    /// written.
    pub seconds: f64,
}

/// Times every `shear_state` callback of a run.
struct StepTimer {
    last: Instant,
    steps: Vec<TimedStep>,
}

impl Observer for StepTimer {
    fn shear_start(&mut self, _done: usize, _total: usize) {
        self.last = Instant::now();
    }

    fn shear_state(&mut self, record: &ShearRecord) -> Control {
        let now = Instant::now();
        self.steps.push(TimedStep {
            record: *record,
            seconds: now.duration_since(self.last).as_secs_f64(),
        });
        self.last = Instant::now();
        Control::Continue
    }
}

/// Runs the protocol of `config` in `dir` (a [`fresh_copy`] or an earlier
/// call's directory) up to state `to` on `pool`, with γ_max = `to` Δγ, and
/// returns the steps it computed, each timed. Empty if the run was already
/// complete (e.g. it stopped at an unjammed state). A run that does not
/// resume from the last copied state (one of them not trusted and
/// recomputed) stops the bench.
pub fn shear_to(
    config: &RunConfig,
    dir: &Path,
    to: usize,
    pool: &rayon::ThreadPool,
) -> Vec<TimedStep> {
    let mut run = *config;
    run.shear.gamma_max = to as f64 * run.shear.dgamma;
    let mut timer = StepTimer {
        last: Instant::now(),
        steps: Vec::new(),
    };
    let stored = RunDir::new(dir).stored_states().expect("the copy's states");
    let resume_at = stored.last().map_or(0, |k| k + 1);
    pool.install(|| softshear::run(&run, dir, &mut timer))
        .expect("the protocol run on the copy");
    if let Some(first) = timer.steps.first() {
        assert_eq!(
            first.record.step,
            resume_at,
            "the run in {} did not resume from its last state (a state was not trusted)",
            dir.display()
        );
    }
    timer.steps
}

/// What a shear step costs besides the relaxation, measured on the
/// stored state `step` of `dir`: rebuilding the system from the snapshot
/// (neighbour list and history) and saving a snapshot, seconds.
pub fn step_overhead(dir: &Path, step: usize) -> (f64, f64) {
    let store = RunDir::new(dir);
    let snap = store.load_state(step).expect("a cached state");
    let t = Instant::now();
    let sys = snap.system().expect("the system of a cached state");
    let rebuild = t.elapsed().as_secs_f64();
    let copy = Snapshot::of(
        &sys,
        &snap.config,
        snap.stage,
        &snap.compression,
        &snap.shear_log,
        snap.relax,
    );
    let path = dir.join("overhead-probe.bin");
    let t = Instant::now();
    copy.save(&path).expect("save a probe snapshot");
    let save = t.elapsed().as_secs_f64();
    std::fs::remove_file(&path).expect("remove the probe snapshot");
    (rebuild, save)
}

/// Peak resident memory of this process (`VmHWM` of `/proc/self/status`),
/// bytes; `None` where there is no such file.
pub fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The load averages over 1, 5 and 15 minutes (`/proc/loadavg`), as
/// printed there, or "unknown": the machine is shared, and a load above its
/// cores' count slows every figure down.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "unknown".into())
}

/// (idle, total) CPU time of all cores since boot, in clock ticks
/// (`/proc/stat`; idle counts idle and I/O wait, total includes steal).
fn cpu_ticks() -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().next()?.strip_prefix("cpu ")?;
    let v: Vec<u64> = line
        .split_whitespace()
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    // user nice system idle iowait irq softirq steal (guest time is in user).
    let total = v.iter().take(8).sum();
    Some((v.get(3)? + v.get(4)?, total))
}

/// The fraction of the machine's CPU time that was idle over the next
/// `window` (`/proc/stat`, all cores; VM steal time counts as busy);
/// `None` where there is no such file.
pub fn idle_fraction(window: Duration) -> Option<f64> {
    let (i0, t0) = cpu_ticks()?;
    std::thread::sleep(window);
    let (i1, t1) = cpu_ticks()?;
    (t1 > t0).then(|| (i1 - i0) as f64 / (t1 - t0) as f64)
}

/// Before a timed run: the idle fraction of the machine over 2 s. With
/// `BENCH_IDLE` set to a fraction (e.g. 0.9), waits until a 2-s window is at
/// least that idle, for at most `BENCH_IDLE_WAIT` seconds (default 900), and
/// says on standard error how long it waited. The machine is shared: a pool
/// of two threads with a third busy process waits at every join for the
/// thread that is not running, and is then slower than one thread.
pub fn wait_for_idle() -> Option<f64> {
    let window = Duration::from_secs(2);
    let want: Option<f64> = std::env::var("BENCH_IDLE")
        .ok()
        .and_then(|s| s.parse().ok());
    let max_wait = Duration::from_secs(super::env_count("BENCH_IDLE_WAIT", 900) as u64);
    let start = Instant::now();
    loop {
        let idle = idle_fraction(window);
        match (want, idle) {
            (Some(w), Some(f)) if f < w && start.elapsed() < max_wait => continue,
            _ => {}
        }
        if want.is_some() && start.elapsed() > 2 * window {
            eprintln!(
                "  waited {:.0} s for an idle machine (idle {:.2})",
                start.elapsed().as_secs_f64(),
                idle.unwrap_or(f64::NAN)
            );
        }
        return idle;
    }
}

/// The CPU's model name (`/proc/cpuinfo`), or "unknown CPU".
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// A comma-separated list of counts in the environment variable `name`,
/// or `default` if it is unset or empty.
pub fn env_list(name: &str, default: &[usize]) -> Vec<usize> {
    match std::env::var(name) {
        Ok(s) if !s.trim().is_empty() => s
            .split(',')
            .map(|x| {
                x.trim()
                    .parse()
                    .unwrap_or_else(|_| panic!("{name}: `{x}` is not a count"))
            })
            .collect(),
        _ => default.to_vec(),
    }
}

/// Mean, or NaN for no values.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Median, or NaN for no values.
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}
