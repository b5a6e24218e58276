//! Quasi-static step relaxation: iterations and wall time of FIRE for one
//! compression step (dφ/φ = 1e-3) and one pure-shear step (x scaled by
//! 1 + 1e-3, y by 1/(1 + 1e-3)) from a relaxed packing, at N = 2 000 and
//! N = 20 000 (the LAMMPS packings shipped in `benches/data` and dem-core's `tests/data`), on one and two
//! threads.
//!
//! Run: `cargo bench --bench relax` (prints a table; not a criterion bench,
//! a relaxation is too long to repeat many times). Set `RELAX_STEPS` to the
//! number of steps of each kind (default 3).

use std::time::Instant;

use softshear::dem_core::lammps::read_data_file;
use softshear::dem_core::{ContactParams, System};
use softshear::dem_relax::{Fire, FireParams};

mod common;

fn relaxed(name: &str, fire: &Fire) -> System {
    let path = common::lammps_file(name);
    let d = read_data_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut s = System::new(d.cell, d.particles, ContactParams::default(), 0.3).expect("system");
    fire.relax(&mut s).expect("initial relaxation");
    s
}

fn main() {
    let steps = common::env_count("RELAX_STEPS", 3);
    let fire = Fire::new(FireParams::default()).expect("defaults are valid");
    println!(
        "{:>8} {:>7} {:>11} {:>6} {:>10} {:>9} {:>12}",
        "disks", "threads", "step", "k", "iterations", "wall (s)", "ms/iteration"
    );
    for name in ["pack2k.data", "pack20k.data"] {
        for threads in [1, 2] {
            let pool = common::pool(threads);
            pool.install(|| {
                let mut s = relaxed(name, &fire);
                let n = s.particles().len();
                for kind in ["compression", "shear"] {
                    for k in 0..steps {
                        match kind {
                            "compression" => s.deform(|c| c.scale(1.0 / (1.0f64 + 1e-3).sqrt())),
                            _ => {
                                let a = s.cell().aspect_ratio();
                                s.deform(|c| c.pure_shear_to_aspect(a / (1.0f64 + 1e-3).powi(2)))
                            }
                        }
                        .expect("deformation");
                        let t = Instant::now();
                        let r = fire.relax(&mut s).expect("relaxation");
                        let wall = t.elapsed().as_secs_f64();
                        println!(
                            "{n:>8} {threads:>7} {kind:>11} {k:>6} {:>10} {wall:>9.3} {:>12.3}",
                            r.iterations,
                            1e3 * wall / r.iterations.max(1) as f64
                        );
                    }
                }
            });
        }
    }
}
