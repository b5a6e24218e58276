//! How the cost of the main job grows with the number of disks: the paper
//! protocol's parameters ([`softshear::RunConfig::paper`]) at N = 2 000,
//! 5 000, 10 000, 20 000, 50 000 and 100 000 disks, a few shear steps each
//! after the compression, on one and on two threads.
//!
//! Every N runs in child processes of this bench (it re-executes itself), so
//! each peak resident memory (`VmHWM`) is that N's own: one child makes or
//! checks the cached compressed state (`<target>/bench-cache/paper-n<N>-s<seed>`,
//! made by the protocol itself; its wall time and FIRE iterations are kept
//! beside it, as reruns skip the compression), then one child per thread
//! count resumes [`softshear::run`] on a fresh copy of the cached states and
//! times each shear step from the `shear_state` callbacks. The parent prints
//! a table (time per step, iterations per step, time per FIRE iteration, peak
//! memory per disk, compression time), fits the exponents of
//! t_step ∝ N^a, iterations ∝ N^b, t_iteration ∝ N^c by least squares on the
//! log-log points, and writes `scaling.csv` and the log-log figure
//! `scaling.svg` (drawn by `softshear::figures`).
//!
//! Run: `cargo bench --bench scaling`. Environment:
//! - `SCALING_N` (default `2000,5000,10000,20000,50000,100000`): the sizes;
//! - `SCALING_THREADS` (default `1,2`): the thread counts of the shear steps
//!   (the compression, when a cache is made, runs on `SCALING_COMPRESS_THREADS`,
//!   default 2);
//! - `SCALING_STEPS` (default 3): shear steps per N, from state
//!   `SCALING_FROM` (default 0, the compressed state: the first steps of the
//!   shear; larger values cache the states up to it, which at 100 000 disks
//!   takes long);
//! - `SCALING_REPEATS` (default 1): runs per N and thread count, alternating
//!   the thread counts; each step's time is the fastest of them (the
//!   project's VM is shared, and a run slowed by other work is slower, never
//!   faster);
//! - `SCALING_SEED` (default 1);
//! - `BENCH_IDLE`, `BENCH_IDLE_WAIT`: wait for an idle machine before each
//!   child, as in `benches/protocol.rs` (the table's last column is the idle
//!   fraction before the children, the one before it the load average
//!   after them);
//! - `SCALING_OUT` (default `<target>/bench-out`): where the CSV and the
//!   figure go (`scaling.csv`, `scaling.svg`, and `scaling.png` to look at;
//!   a relative path is taken from the package root, where `cargo bench`
//!   runs the bench).
//!
//! The first run makes the caches: the compression of 100 000 disks takes
//! about half an hour on two cores of the project's AMD EPYC VM (see
//! `docs/performance.md`).

mod common;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use common::runs::{
    CompressionTiming, cache_root, cpu_model, ensure_cached, env_list, fresh_copy, load_average,
    mean, paper_config, peak_memory, shear_to, target_dir, wait_for_idle,
};
use softshear::figures::{
    Axis, Figure, Legend, Panel, PanelKind, Series, Style, render_png, render_svg,
};

const DEFAULT_N: [usize; 6] = [2_000, 5_000, 10_000, 20_000, 50_000, 100_000];

/// Colours of the thread counts and of the compression.
const COLOURS: [[u8; 3]; 4] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
];

/// The settings every process reads from the environment.
struct Settings {
    seed: u64,
    from: usize,
    steps: usize,
    repeats: usize,
}

impl Settings {
    fn from_env() -> Settings {
        Settings {
            seed: common::env_count("SCALING_SEED", 1) as u64,
            from: common::env_count("SCALING_FROM", 0),
            steps: common::env_count("SCALING_STEPS", 3).max(1),
            repeats: common::env_count("SCALING_REPEATS", 1).max(1),
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize| -> usize {
        args.get(k)
            .and_then(|s| s.parse().ok())
            .expect("a child's count argument")
    };
    let s = Settings::from_env();
    match args.first().map(String::as_str) {
        Some("--compress-child") => compress_child(&s, arg(1)),
        Some("--shear-child") => shear_child(&s, arg(1), arg(2)),
        _ => parent(&s),
    }
}

/// Child: makes or checks the cache of `n` disks; prints
/// `COMPRESS <made now> <seconds> <iterations> <steps> <threads> <peak bytes>`
/// (the compression's record, kept beside the cache: the peak is that of
/// the process that made it, 0 if not recorded).
fn compress_child(s: &Settings, n: usize) {
    let threads = common::env_count("SCALING_COMPRESS_THREADS", 2);
    let config = paper_config(n, s.seed);
    let cached = common::pool(threads).install(|| ensure_cached(&config, s.from));
    let c = cached.compression;
    println!(
        "COMPRESS {} {} {} {} {} {}",
        cached.made_now,
        c.map_or(f64::NAN, |c| c.seconds),
        c.map_or(0, |c| c.iterations),
        c.map_or(0, |c| c.steps),
        c.map_or(0, |c| c.threads),
        c.and_then(|c| c.peak_bytes).unwrap_or(0)
    );
}

/// Child: times the shear steps of `n` disks on `threads` threads; prints
/// `SHEAR <iterations,…> <seconds,…> <peak bytes>`.
fn shear_child(s: &Settings, n: usize, threads: usize) {
    let config = paper_config(n, s.seed);
    let cached = ensure_cached(&config, s.from);
    let dir = cache_root().join(format!("work-scaling-n{n}-t{threads}"));
    fresh_copy(&config, &cached.dir, s.from, &dir);
    let steps = shear_to(&config, &dir, s.from + s.steps, &common::pool(threads));
    std::fs::remove_dir_all(&dir).expect("remove the copy");
    for t in &steps {
        eprintln!(
            "  {n:>7} disks, {threads} thread(s): step {:>3} (γ = {:.4}) {:>6} iterations {:>8.3} s",
            t.record.step, t.record.gamma, t.record.iterations, t.seconds
        );
    }
    let list = |f: &dyn Fn(&common::runs::TimedStep) -> String| {
        steps.iter().map(f).collect::<Vec<_>>().join(",")
    };
    println!(
        "SHEAR {} {} {}",
        list(&|t| t.record.iterations.to_string()),
        list(&|t| t.seconds.to_string()),
        peak_memory().unwrap_or(0)
    );
}

/// Runs this bench as a child with `args` and returns the words of its
/// stdout line that starts with `tag`.
fn child(args: &[String], tag: &str) -> Vec<String> {
    let exe = std::env::current_exe().expect("the bench binary's path");
    let out = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .expect("start a child");
    assert!(
        out.status.success(),
        "child {args:?} failed: {}",
        out.status
    );
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| l.strip_prefix(tag))
        .unwrap_or_else(|| panic!("child {args:?} printed no {tag} line"))
        .split_whitespace()
        .map(str::to_owned)
        .collect()
}

/// One N on one thread count.
struct Row {
    n: usize,
    threads: usize,
    /// FIRE iterations of each step.
    iterations: Vec<f64>,
    /// Wall time of each step, the fastest of the repeats.
    seconds: Vec<f64>,
    peak: f64,
    /// The 1-minute load average when each of its children ended.
    loads: Vec<f64>,
    /// The idle fraction of the machine over 2 s before each child.
    idle: Vec<f64>,
    compression: Option<CompressionTiming>,
    compression_peak: Option<f64>,
}

impl Row {
    fn iterations(&self) -> f64 {
        mean(&self.iterations)
    }
    fn max_iterations(&self) -> f64 {
        self.iterations.iter().copied().fold(0.0, f64::max)
    }
    fn step_seconds(&self) -> f64 {
        mean(&self.seconds)
    }
    fn load_text(&self) -> String {
        let lo = self.loads.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.loads.iter().copied().fold(0.0, f64::max);
        format!("{lo:.2}–{hi:.2}")
    }
    fn idle_text(&self) -> String {
        let lo = self.idle.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.idle.iter().copied().fold(0.0, f64::max);
        format!("{lo:.2}–{hi:.2}")
    }
    fn iteration_ms(&self) -> f64 {
        1e3 * self.seconds.iter().sum::<f64>() / self.iterations.iter().sum::<f64>()
    }
}

/// A least-squares fit: (slope, intercept or amplitude, standard error of the slope).
type Fit = Option<(f64, f64, f64)>;

/// The fits of one thread count: the exponents a, b, c (with amplitudes)
/// and peak memory as a line in N (bytes per disk, offset).
struct Fits {
    threads: usize,
    a: Fit,
    b: Fit,
    c: Fit,
    mem: Fit,
}

/// Least-squares line y = p + q x: (q, p, standard error of q).
fn line_fit(points: &[[f64; 2]]) -> Fit {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p[0] - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p[0] - mx) * (p[1] - my)).sum();
    let q = sxy / sxx;
    let p = my - q * mx;
    let se = if points.len() > 2 {
        let ss: f64 = points.iter().map(|r| (r[1] - p - q * r[0]).powi(2)).sum();
        (ss / (n - 2.0) / sxx).sqrt()
    } else {
        f64::NAN
    };
    Some((q, p, se))
}

/// A power law y = A N^q fitted on log-log points: (q, A, standard error of q).
fn power_fit(points: &[[f64; 2]]) -> Fit {
    let logs: Vec<[f64; 2]> = points
        .iter()
        .filter(|p| p[0] > 0.0 && p[1] > 0.0)
        .map(|p| [p[0].ln(), p[1].ln()])
        .collect();
    line_fit(&logs).map(|(q, p, se)| (q, p.exp(), se))
}

fn exponent_text(fit: Fit) -> String {
    match fit {
        Some((q, _, se)) if se.is_finite() => format!("{q:.3} ± {se:.3}"),
        Some((q, _, _)) => format!("{q:.3}"),
        None => "–".into(),
    }
}

fn parent(s: &Settings) {
    let ns = env_list("SCALING_N", &DEFAULT_N);
    let threads = env_list("SCALING_THREADS", &[1, 2]);
    let repeats = s.repeats;
    let out_dir = std::env::var_os("SCALING_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| target_dir().join("bench-out"));
    let cpu = cpu_model();
    println!(
        "scaling bench: {cpu} · paper protocol, seed {}, shear steps {}..={} after state {}, fastest of {repeats} run(s) per step",
        s.seed,
        s.from + 1,
        s.from + s.steps,
        s.from
    );
    println!("load average at the start: {}", load_average());
    println!(
        "{:>7} {:>7} {:>5} {:>9} {:>8} {:>9} {:>9} {:>10} {:>9} {:>9} {:>13} {:>9} {:>9}",
        "N",
        "threads",
        "steps",
        "iter/step",
        "max iter",
        "s/step",
        "ms/iter",
        "ns/iter/N",
        "peak MB",
        "B/disk",
        "compression s",
        "load",
        "idle"
    );
    let mut rows: Vec<Row> = Vec::new();
    for &n in &ns {
        wait_for_idle();
        let c = child(&["--compress-child".into(), n.to_string()], "COMPRESS ");
        let compression = (c[1] != "NaN").then(|| CompressionTiming {
            seconds: c[1].parse().expect("seconds"),
            iterations: c[2].parse().expect("iterations"),
            steps: c[3].parse().expect("steps"),
            threads: c[4].parse().expect("threads"),
            peak_bytes: Some(c[5].parse::<u64>().expect("peak")).filter(|&p| p > 0),
        });
        let compression_peak = compression.and_then(|c| c.peak_bytes).map(|p| p as f64);
        let mut mine: Vec<Row> = threads
            .iter()
            .map(|&t| Row {
                n,
                threads: t,
                iterations: Vec::new(),
                seconds: Vec::new(),
                peak: 0.0,
                loads: Vec::new(),
                idle: Vec::new(),
                compression,
                compression_peak,
            })
            .collect();
        for repeat in 0..repeats {
            for row in mine.iter_mut() {
                row.idle.push(wait_for_idle().unwrap_or(f64::NAN));
                let w = child(
                    &[
                        "--shear-child".into(),
                        n.to_string(),
                        row.threads.to_string(),
                    ],
                    "SHEAR ",
                );
                let nums = |k: usize| -> Vec<f64> {
                    w[k].split(',')
                        .map(|x| x.parse().expect("a number"))
                        .collect()
                };
                let (iterations, seconds) = (nums(0), nums(1));
                if repeat == 0 {
                    row.iterations = iterations;
                    row.seconds = seconds;
                } else {
                    assert_eq!(row.iterations, iterations, "the protocol is deterministic");
                    for (best, s) in row.seconds.iter_mut().zip(seconds) {
                        *best = best.min(s);
                    }
                }
                row.peak = row.peak.max(w[2].parse().expect("peak"));
                row.loads.push(
                    load_average()
                        .split_whitespace()
                        .next()
                        .and_then(|l| l.parse().ok())
                        .unwrap_or(f64::NAN),
                );
            }
        }
        for row in mine {
            println!(
                "{n:>7} {:>7} {:>5} {:>9.0} {:>8.0} {:>9.3} {:>9.3} {:>10.1} {:>9.1} {:>9.0} {:>13} {:>9} {:>9}",
                row.threads,
                row.iterations.len(),
                row.iterations(),
                row.max_iterations(),
                row.step_seconds(),
                row.iteration_ms(),
                1e6 * row.iteration_ms() / n as f64,
                row.peak / 1e6,
                row.peak / n as f64,
                compression.map_or("–".into(), |c| format!("{:.1}", c.seconds)),
                row.load_text(),
                row.idle_text(),
            );
            rows.push(row);
        }
    }

    // Fits per thread count.
    println!();
    let mut fits = Vec::new();
    for &t in &threads {
        let of = |f: &dyn Fn(&Row) -> f64| -> Vec<[f64; 2]> {
            rows.iter()
                .filter(|r| r.threads == t)
                .map(|r| [r.n as f64, f(r)])
                .collect()
        };
        let a = power_fit(&of(&Row::step_seconds));
        let b = power_fit(&of(&Row::iterations));
        let c = power_fit(&of(&Row::iteration_ms));
        let mem = line_fit(&of(&|r| r.peak));
        println!(
            "{t} thread(s): t_step ∝ N^a, a = {}; iterations ∝ N^b, b = {}; t_iteration ∝ N^c, c = {}; peak memory ≈ {:.1} MB + {:.0} B × N",
            exponent_text(a),
            exponent_text(b),
            exponent_text(c),
            mem.map_or(f64::NAN, |m| m.1 / 1e6),
            mem.map_or(f64::NAN, |m| m.0),
        );
        fits.push(Fits {
            threads: t,
            a,
            b,
            c,
            mem,
        });
    }
    let mut compression: Vec<(usize, CompressionTiming)> = Vec::new();
    for r in &rows {
        if let Some(c) = r.compression
            && !compression.iter().any(|(n, _)| *n == r.n)
        {
            compression.push((r.n, c));
        }
    }
    let comp_fit = power_fit(
        &compression
            .iter()
            .map(|(n, c)| [*n as f64, c.seconds])
            .collect::<Vec<_>>(),
    );
    let comp_iter_fit = power_fit(
        &compression
            .iter()
            .map(|(n, c)| [*n as f64, c.iterations as f64])
            .collect::<Vec<_>>(),
    );
    println!(
        "compression (when each cache was made): t ∝ N^{}, iterations ∝ N^{}",
        exponent_text(comp_fit),
        exponent_text(comp_iter_fit)
    );
    for (n, c) in &compression {
        println!(
            "  {n:>7} disks: {:.1} s, {} iterations in {} steps, {} threads",
            c.seconds, c.iterations, c.steps, c.threads
        );
    }

    std::fs::create_dir_all(&out_dir).expect("create the output directory");
    let mut csv = String::from(
        "n,threads,from,steps,iterations_mean,iterations_max,seconds_per_step,ms_per_iteration,peak_bytes,peak_bytes_per_disk,compression_seconds,compression_iterations,compression_steps,compression_threads,compression_peak_bytes,load_1min_min,load_1min_max,idle_min,idle_max\n",
    );
    for r in &rows {
        let c = r.compression;
        let opt = |v: Option<String>| v.unwrap_or_default();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.n,
            r.threads,
            s.from,
            r.iterations.len(),
            r.iterations(),
            r.max_iterations(),
            r.step_seconds(),
            r.iteration_ms(),
            r.peak,
            r.peak / r.n as f64,
            opt(c.map(|c| c.seconds.to_string())),
            opt(c.map(|c| c.iterations.to_string())),
            opt(c.map(|c| c.steps.to_string())),
            opt(c.map(|c| c.threads.to_string())),
            opt(r.compression_peak.map(|p| p.to_string())),
            r.loads.iter().copied().fold(f64::INFINITY, f64::min),
            r.loads.iter().copied().fold(0.0, f64::max),
            r.idle.iter().copied().fold(f64::INFINITY, f64::min),
            r.idle.iter().copied().fold(0.0, f64::max),
        );
    }
    let csv_path = out_dir.join("scaling.csv");
    std::fs::write(&csv_path, csv).expect("write scaling.csv");
    let fig = figure(s, &cpu, &rows, &fits);
    let svg_path = out_dir.join("scaling.svg");
    std::fs::write(&svg_path, render_svg(&fig).expect("render the figure"))
        .expect("write scaling.svg");
    let png_path = out_dir.join("scaling.png");
    std::fs::write(&png_path, render_png(&fig).expect("render the figure"))
        .expect("write scaling.png");
    println!(
        "load average at the end: {}; wrote {}, {} and {}",
        load_average(),
        csv_path.display(),
        svg_path.display(),
        png_path.display()
    );
}

/// One measure of a row.
type Measure = fn(&Row) -> f64;

/// The log-log figure: a panel per measure, markers per thread count and
/// the fitted power laws dashed.
fn figure(s: &Settings, cpu: &str, rows: &[Row], fits: &[Fits]) -> Figure {
    let n_axis = || Axis::log("N (disks)");
    let (lo, hi) = rows.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
        (lo.min(r.n as f64), hi.max(r.n as f64))
    });
    let ns: Vec<f64> = {
        let mut v: Vec<f64> = rows.iter().map(|r| r.n as f64).collect();
        v.dedup();
        v
    };
    let area = |k: usize| {
        let (c, r) = ((k % 2) as f64, (k / 2) as f64);
        [
            c / 2.0,
            0.07 + r * 0.93 / 2.0,
            (c + 1.0) / 2.0,
            0.07 + (r + 1.0) * 0.93 / 2.0,
        ]
    };
    let panel = |k: usize, title: &str, y: &str| Panel {
        area: area(k),
        title: title.into(),
        kind: PanelKind::Cartesian,
        x: n_axis(),
        y: Axis::log(y),
        series: Vec::new(),
        legend: Legend::UpperLeft,
    };
    let mut panels = vec![
        panel(0, "time per shear step", "s"),
        panel(1, "FIRE iterations per shear step", "iterations"),
        panel(2, "time per FIRE iteration", "ms"),
        panel(3, "peak resident memory per disk", "bytes per disk"),
    ];
    // Whole decades on the log axes, so that each has labelled ticks.
    let decades = |f: &dyn Fn(&Row) -> f64| {
        let (lo, hi) = rows
            .iter()
            .map(f)
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        [
            10f64.powf(lo.log10().floor()),
            10f64.powf(hi.log10().ceil()),
        ]
    };
    if !rows.is_empty() {
        let x = decades(&|r| r.n as f64);
        for (k, f) in [
            (0, Row::step_seconds as Measure),
            (1, Row::iterations),
            (2, Row::iteration_ms),
        ] {
            let y = decades(&f);
            panels[k].x = n_axis().range(x[0], x[1]);
            panels[k].y = Axis::log(panels[k].y.label.clone()).range(y[0], y[1]);
        }
        let top = rows
            .iter()
            .map(|r| r.peak / r.n as f64)
            .fold(0.0f64, f64::max);
        panels[3].x = n_axis().range(x[0], x[1]);
        panels[3].y = Axis::linear("bytes per disk").range(0.0, 1.1 * top);
    }
    let measures: [(usize, Measure); 3] = [
        (0, Row::step_seconds),
        (1, Row::iterations),
        (2, Row::iteration_ms),
    ];
    for (i, fit) in fits.iter().enumerate() {
        let Fits {
            threads: t,
            a,
            b,
            c,
            mem,
        } = fit;
        let colour = COLOURS[i % COLOURS.len()];
        let mine: Vec<&Row> = rows.iter().filter(|r| r.threads == *t).collect();
        let threads = if *t == 1 {
            "1 thread".to_string()
        } else {
            format!("{t} threads")
        };
        for ((k, f), (fit, sym)) in measures.iter().zip([(a, "a"), (b, "b"), (c, "c")]) {
            // Iterations do not depend on the thread count: drawn once.
            if *k == 1 && i > 0 {
                continue;
            }
            let label = if *k == 1 {
                "every thread count".to_string()
            } else {
                threads.clone()
            };
            let pts = mine.iter().map(|r| [r.n as f64, f(r)]).collect();
            panels[*k].series.push(Series::new(
                label,
                Style::Markers { filled: true },
                colour,
                pts,
            ));
            if let Some((q, amp, se)) = fit {
                let line = [lo, hi].iter().map(|&n| [n, amp * n.powf(*q)]).collect();
                panels[*k].series.push(Series::new(
                    format!("N^{sym}, {sym} = {q:.2} ± {se:.2}"),
                    Style::Dashed,
                    colour,
                    line,
                ));
            }
        }
        let pts = mine
            .iter()
            .map(|r| [r.n as f64, r.peak / r.n as f64])
            .collect();
        panels[3].series.push(Series::new(
            format!("shear, {threads}"),
            Style::Markers { filled: true },
            colour,
            pts,
        ));
        if let Some((slope, offset, _)) = mem {
            let line = ns.iter().map(|&n| [n, offset / n + slope]).collect();
            panels[3].series.push(Series::new(
                format!("{:.0} MB / N + {slope:.0} B", offset / 1e6),
                Style::Dashed,
                colour,
                line,
            ));
        }
    }
    let mut comp: Vec<[f64; 2]> = Vec::new();
    for r in rows {
        if let Some(p) = r.compression_peak
            && !comp.iter().any(|c| c[0] == r.n as f64)
        {
            comp.push([r.n as f64, p / r.n as f64]);
        }
    }
    if !comp.is_empty() {
        panels[3].series.push(Series::new(
            "compression",
            Style::Markers { filled: false },
            COLOURS[3],
            comp,
        ));
    }
    panels[3].legend = Legend::UpperRight;
    Figure {
        name: "scaling".into(),
        title: format!(
            "Cost against N: paper protocol, shear steps {}–{}, seed {}, fastest of {} run(s) ({cpu})",
            s.from + 1,
            s.from + s.steps,
            s.seed,
            s.repeats
        ),
        caption: "Time per shear step, FIRE iterations per step, time per iteration and peak memory per disk against the number of disks, with least-squares power laws.".into(),
        size: (1400, 1000),
        panels,
    }
}
