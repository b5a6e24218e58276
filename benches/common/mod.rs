//! What the benches share: the LAMMPS reference packings, thread pools, and
//! runs of the real protocol with their cached states ([`runs`]).

use std::path::{Path, PathBuf};

use dem_core::lammps::read_data_file;
use dem_core::{ContactLaw, ContactParams, Dashpots, DynamicsParams, System};

#[allow(dead_code)] // each bench uses a part of it
pub mod runs;

/// A LAMMPS packing shipped with the repository: `pack20k.data` in
/// `benches/data`, `pack2k.data` in dem-core's `tests/data`.
pub fn lammps_file(name: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bench = root.join("benches/data").join(name);
    if bench.exists() {
        bench
    } else {
        root.join("crates/dem-core/tests/data").join(name)
    }
}

/// `pack20k.data` (20 000 disks, φ = 0.85) with the contact law of the
/// LAMMPS reference runs (k_n = 1, k_t/k_n = 0.5, μ = 0.5, γ_n = 0.5,
/// γ_t = 0.25) and its forces evaluated.
#[allow(dead_code)] // not every bench uses it
pub fn pack20k() -> System {
    let d = read_data_file(lammps_file("pack20k.data")).expect("pack20k.data");
    let params = ContactParams {
        law: ContactLaw::Linear,
        kn: 1.0,
        kt_ratio: 0.5,
        mu: 0.5,
        rolling: None,
        gamma_n: 0.5,
        gamma_t: 0.25,
    };
    let mut s = System::new(d.cell, d.particles, params, 0.3).expect("system");
    s.compute_forces(Dashpots::On).expect("forces");
    s
}

/// The damped dynamics of the LAMMPS reference runs: Δt = 0.05, drag 0.2,
/// dashpots on.
#[allow(dead_code)] // not every bench uses it
pub fn lammps_dynamics() -> DynamicsParams {
    DynamicsParams {
        dt: 0.05,
        drag: 0.2,
        dashpots: Dashpots::On,
    }
}

/// The count in the environment variable `name`, or `default` if it is
/// unset or not a number.
#[allow(dead_code)] // not every bench uses it
pub fn env_count(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// A pool of `threads` workers.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}
