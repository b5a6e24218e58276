//! The compression / pure-shear protocol end to end, on small packings.

use std::path::{Path, PathBuf};

use softshear::dem_box::strain_from_aspect;
use softshear::dem_core::{ContactGeometry, ContactParams, Dashpots, System, contact_force};
use softshear::dem_relax::{DampedDynamics, DampedParams, Fire, FireParams};
use softshear::store::{RunDir, ShearRecord};
use softshear::{Control, Observer, RunConfig, Silent, run};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softshear-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn small_config(n: usize, seed: u64) -> RunConfig {
    let mut c = RunConfig::default();
    c.packing.n = n;
    c.packing.seed = seed;
    c.shear.gamma_max = 0.02;
    c.shear.dgamma = 1e-3;
    c
}

/// Runs `config` into a fresh directory on a 2-thread pool.
fn run_in(config: &RunConfig, dir: &Path, obs: &mut dyn Observer) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| run(config, dir, obs)).unwrap()
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "states"] {
        let d = dir.join(sub);
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in names {
            out.push((
                p.strip_prefix(dir).unwrap().display().to_string(),
                std::fs::read(&p).unwrap(),
            ));
        }
    }
    out
}

#[test]
fn full_run_obeys_the_protocol() {
    // 1 000 disks: smaller packings can lose their stress anisotropy in a
    // single avalanche within the 21 states, whatever the relaxer.
    let config = small_config(1000, 7);
    let dir = tmp("full");
    let n = run_in(&config, &dir, &mut Silent);
    assert_eq!(n, config.shear.steps() + 1);
    let store = RunDir::new(&dir);
    assert_eq!(store.stored_states().unwrap(), (0..n).collect::<Vec<_>>());

    // Compression stopped at the target overlap, jammed.
    let s0 = store.load_state(0).unwrap();
    let sys0 = s0.system().unwrap();
    let sum0 = sys0.summary();
    let target = config.compression.target_overlap;
    assert!((sum0.mean_overlap - target).abs() <= config.compression.overlap_tolerance * target);
    assert!(sum0.stress.pressure > 0.0);
    // Frictional isostatic bound is Z = 3 (μ → ∞); μ = 0.5 packings sit above it.
    assert!(
        sum0.coordination.z_without_rattlers > 3.0,
        "Z = {}",
        sum0.coordination.z_without_rattlers
    );
    let a0 = s0.cell.area();
    let mut ratios = Vec::new();
    let mut axes = Vec::new();
    for k in 0..n {
        let s = store.load_state(k).unwrap();
        // Constant area, and γ = kΔγ matches the aspect ratio.
        assert!(((s.cell.area() - a0) / a0).abs() < 1e-12, "state {k}");
        let gamma = k as f64 * config.shear.dgamma;
        assert!(
            (strain_from_aspect(s.cell.aspect_ratio()) - gamma).abs() < 1e-12,
            "state {k}"
        );
        assert!((s.gamma - gamma).abs() < 1e-12);
        let st = s.system().unwrap().stress();
        ratios.push(st.ratio());
        axes.push(st.major_axis.to_degrees());
    }
    // τ/p grows from ≈ 0 with γ.
    assert!(ratios[0] < 0.05, "τ/p(0) = {}", ratios[0]);
    let late: f64 = ratios[n - 5..].iter().sum::<f64>() / 5.0;
    assert!(late > ratios[0] + 0.05, "τ/p: {ratios:?}");
    // The major principal stress lies along the shortened axis (y, 90°), not
    // along x (0°): closer to y in every late state. A finite packing's own
    // initial fabric tilts it by a persistent offset of order 200°/√N
    // (≈ 6° at 1 000 disks, ≈ 1.4° at the paper's 20 000, which reports
    // < 1.13°). At 1 000 disks the mean offset of the late states of one
    // packing was 1.2–16.5° over seeds 1–12 in two builds whose arithmetic
    // differs by rounding (mean 6.9°), so one packing is held to three times
    // the scale.
    let late_axes = &axes[n / 2..];
    let offsets: Vec<f64> = late_axes.iter().map(|t| (t.abs() - 90.0).abs()).collect();
    assert!(
        offsets.iter().all(|&d| d < 45.0),
        "major axes {late_axes:?}"
    );
    let mean_off = offsets.iter().sum::<f64>() / offsets.len() as f64;
    assert!(
        mean_off < 200.0 / (config.packing.n as f64).sqrt() * 3.0,
        "major axes {late_axes:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Stops the run after the given number of observer calls.
struct StopAfter {
    compression_steps: Option<usize>,
    shear_states: Option<usize>,
    seen_c: usize,
    seen_s: usize,
}

impl Observer for StopAfter {
    fn compression_step(&mut self, _: &softshear::store::CompressionRecord) -> Control {
        self.seen_c += 1;
        if Some(self.seen_c) == self.compression_steps {
            Control::Stop
        } else {
            Control::Continue
        }
    }
    fn shear_state(&mut self, _: &ShearRecord) -> Control {
        self.seen_s += 1;
        if Some(self.seen_s) == self.shear_states {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}

#[test]
fn interrupt_and_resume_equals_an_uninterrupted_run() {
    let mut config = small_config(250, 11);
    config.shear.gamma_max = 0.006;
    let whole = tmp("whole");
    run_in(&config, &whole, &mut Silent);
    let parts = tmp("parts");
    // Stop during compression, twice, then during shear, then finish.
    let stopped = run_in(
        &config,
        &parts,
        &mut StopAfter {
            compression_steps: Some(5),
            shear_states: None,
            seen_c: 0,
            seen_s: 0,
        },
    );
    assert_eq!(stopped, 0);
    run_in(
        &config,
        &parts,
        &mut StopAfter {
            compression_steps: Some(7),
            shear_states: None,
            seen_c: 0,
            seen_s: 0,
        },
    );
    let k = run_in(
        &config,
        &parts,
        &mut StopAfter {
            compression_steps: None,
            shear_states: Some(3),
            seen_c: 0,
            seen_s: 0,
        },
    );
    assert!(k < config.shear.steps() + 1, "the run must have been cut");
    // A resumed run on one thread: the result must not depend on it either.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    one.install(|| run(&config, &parts, &mut Silent)).unwrap();
    let a = files(&whole);
    let b = files(&parts);
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1, "{} differs", x.0);
    }
    std::fs::remove_dir_all(&whole).unwrap();
    std::fs::remove_dir_all(&parts).unwrap();
}

#[test]
fn resuming_with_another_configuration_is_refused() {
    let config = small_config(60, 1);
    let dir = tmp("mismatch");
    run_in(
        &config,
        &dir,
        &mut StopAfter {
            compression_steps: Some(1),
            shear_states: None,
            seen_c: 0,
            seen_s: 0,
        },
    );
    let mut other = config;
    other.contact.mu = 0.3;
    let err = run(&other, &dir, &mut Silent).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("contact.mu") || msg.contains("mu"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Independent residual: brute-force O(N²) pair search with the exact
/// minimum image, the stored springs, and the contact law at rest.
fn brute_force_residual(sys: &System) -> (f64, f64) {
    let p = sys.particles();
    let n = p.len();
    let hist: std::collections::HashMap<(u32, u32), f64> =
        sys.history().iter().map(|h| ((h.i, h.j), h.xi)).collect();
    let law = sys.params().without_damping();
    let mut f = vec![softshear::dem_core::Vector::ZERO; n];
    let mut t = vec![0.0; n];
    let (mut sum_fn, mut nc) = (0.0, 0);
    for i in 0..n {
        for j in i + 1..n {
            let (r, _) = sys
                .cell()
                .minimum_image(p.positions()[i] - p.positions()[j]);
            if let Some(g) = ContactGeometry::new(r, p.radii()[i], p.radii()[j]) {
                let mut xi = *hist.get(&(i as u32, j as u32)).unwrap_or(&0.0);
                let c = contact_force(&law, &g, 0.0, 0.0, 1.0, &mut xi);
                let v = c.vector(&g);
                f[i] += v;
                f[j] -= v;
                t[i] -= g.lever_i * c.ft;
                t[j] -= g.lever_j * c.ft;
                sum_fn += c.fn_;
                nc += 1;
            }
        }
    }
    let mean = sum_fn / nc as f64;
    let rf = f.iter().map(|v| v.length()).fold(0.0, f64::max) / mean;
    let rt = (0..n)
        .map(|i| t[i].abs() / p.radii()[i])
        .fold(0.0, f64::max)
        / mean;
    (rf, rt)
}

#[test]
fn fire_reaches_the_criterion_confirmed_independently() {
    let mut config = small_config(300, 3);
    config.shear.gamma_max = 0.002;
    let dir = tmp("fire");
    run_in(&config, &dir, &mut Silent);
    let store = RunDir::new(&dir);
    for k in store.stored_states().unwrap() {
        let s = store.load_state(k).unwrap();
        let report = s.relax.unwrap();
        assert!(report.residuals.force <= 1e-8 && report.residuals.torque <= 1e-8);
        let sys = s.system().unwrap();
        let (rf, rt) = brute_force_residual(&sys);
        assert!(
            rf <= 1e-8 * (1.0 + 1e-6) && rt <= 1e-8 * (1.0 + 1e-6),
            "state {k}: {rf:e} {rt:e}"
        );
        // And a real frictional state: some springs are loaded.
        assert!(sys.history().iter().any(|h| h.xi.abs() > 1e-6));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fire_and_damped_dynamics_agree_on_a_frictionless_packing() {
    let params = ContactParams {
        mu: 0.0,
        ..ContactParams::default()
    };
    let (cell, disks) = softshear::random_packing(&softshear::PackingParams {
        n: 300,
        seed: 5,
        ..Default::default()
    })
    .unwrap();
    let disk_area = disks.disk_area();
    let mut sys = System::new(cell, disks, params, 0.3).unwrap();
    // Compress well past frictionless jamming (φ_J ≈ 0.84) and relax.
    sys.deform(|c| c.scale_to_packing_fraction(0.86, disk_area))
        .unwrap();
    let fire = Fire::new(FireParams::default()).unwrap();
    fire.relax(&mut sys).unwrap();
    // One quasi-static step, relaxed both ways from the same state.
    sys.deform(|c| c.scale(1.0 / (1.0f64 + 1e-3).sqrt()))
        .unwrap();
    let mut a = sys.clone();
    let mut b = sys.clone();
    let ra = fire.relax(&mut a).unwrap();
    let damped = DampedDynamics {
        params: DampedParams {
            dt: 0.1,
            drag: 0.2,
            ..Default::default()
        },
    };
    let rb = damped.relax(&mut b).unwrap();
    assert!(rb.iterations > ra.iterations);
    let (pa, pb) = (a.stress().pressure, b.stress().pressure);
    assert!(pa > 0.0);
    // Same energy minimum: pressures agree to 1e-6 relative.
    assert!(
        ((pa - pb) / pa).abs() < 1e-6,
        "FIRE p = {pa}, damped p = {pb}"
    );
    let _ = Dashpots::Off;
}
