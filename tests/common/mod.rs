//! Helpers shared by the integration tests: running a protocol on a pool,
//! the files of a run directory, and an independent force-balance check of
//! a state.

// Each test file uses some of the helpers.
#![allow(dead_code)]

use std::path::Path;

use softshear::dem_core::{ContactGeometry, System, contact_force};
use softshear::{Observer, RunConfig, run};

/// Independent residual: brute-force O(N²) pair search with the exact
/// minimum image, the stored springs, and the contact law at rest.
pub fn brute_force_residual(sys: &System) -> (f64, f64) {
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

/// Runs (or resumes) `config` into `dir` on a pool of `threads` threads.
pub fn run_on(threads: usize, config: &RunConfig, dir: &Path, obs: &mut dyn Observer) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| run(config, dir, obs)).unwrap()
}

/// Every file of the run directory and its states, by name.
pub fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "states"] {
        let mut names: Vec<_> = std::fs::read_dir(dir.join(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file() && p.file_name().unwrap() != "run.lock")
            .collect();
        names.sort();
        for p in names {
            let name = p.strip_prefix(dir).unwrap().display().to_string();
            out.push((name, std::fs::read(&p).unwrap()));
        }
    }
    out
}
