//! The force kernel's results are pinned bit for bit: 400 damped steps of
//! the shipped 2 000-disk LAMMPS packing end at positions whose FNV-1a hash
//! is [`PINNED`], on one thread and on two, and in every build. CI runs this
//! test in the native build (`.cargo/config.toml`: `target-cpu=native`,
//! AVX2 or AVX-512 encodings) and in the portable one (`RUSTFLAGS="-C
//! target-cpu=x86-64"`): one constant for both shows that the encodings do
//! not change a bit (Rust never contracts a·b + c into an FMA by itself).
//! A deliberate change of the kernel's arithmetic updates [`PINNED`].

use std::path::Path;

use dem_core::lammps::read_data_file;
use dem_core::{ContactLaw, ContactParams, Dashpots, DynamicsParams, System};

/// FNV-1a of the final positions' bits.
const PINNED: u64 = 0xef22_c5b6_19ec_685e;

fn checksum(s: &System) -> u64 {
    s.particles()
        .positions()
        .iter()
        .flat_map(|r| [r.x.to_bits(), r.y.to_bits()])
        .fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ b).wrapping_mul(0x0000_0100_0000_01b3)
        })
}

fn run(threads: usize) -> u64 {
    let d = read_data_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pack2k.data"))
        .unwrap();
    // The contact law and dynamics of the LAMMPS reference runs.
    let params = ContactParams {
        law: ContactLaw::Linear,
        kn: 1.0,
        kt_ratio: 0.5,
        mu: 0.5,
        rolling: None,
        gamma_n: 0.5,
        gamma_t: 0.25,
    };
    let dynamics = DynamicsParams {
        dt: 0.05,
        drag: 0.2,
        dashpots: Dashpots::On,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut s = System::new(d.cell, d.particles, params, 0.3).unwrap();
        s.run_dynamics(&dynamics, 400).unwrap();
        checksum(&s)
    })
}

#[test]
fn damped_steps_end_at_the_pinned_positions_on_any_thread_count() {
    let one = run(1);
    assert_eq!(one, run(2), "one and two threads differ");
    assert_eq!(
        one, PINNED,
        "the kernel's results changed: if deliberate, set PINNED = {one:#018x}"
    );
}
