//! The crates composed directly, as a downstream program would, without the
//! `softshear` crate's protocol: a random packing (dem-core's `packing`),
//! compressed with FIRE until the mean overlap reaches a target
//! (dem-relax's `quasistatic::compress_to`), then sheared in simple shear
//! with Lees–Edwards flips (dem-box), each step relaxed
//! (`quasistatic::deform_then_relax`), and the contacts of each state
//! turned into force statistics (forcestat) through
//! `ContactSet::from_records`.
//!
//! ```sh
//! cargo run --release --example compose            # 1 500 disks, a few seconds after the build
//! cargo run --release --example compose -- 4000    # another size
//! ```
//!
//! It prints, per state: γ, τ/p from dem-core's stress, the fabric and
//! normal-force anisotropies from forcestat, and the check τ/p ≈ (a + a_n +
//! a_t)/2 of the anisotropies against the stress.

use dem_core::packing::{PackingParams, random_packing};
use dem_core::{ContactParams, Dashpots, System};
use dem_relax::quasistatic::{
    CompressionParams, CompressionTarget, compress_to, deform_then_relax,
};
use dem_relax::{Fire, FireParams};
use forcestat::anisotropy::fourier_anisotropies;
use forcestat::sample::ContactSet;

/// Mean overlap to compress to (in r̄).
const TARGET_OVERLAP: f64 = 0.01;
/// Strain step and number of shear steps.
const DGAMMA: f64 = 1e-3;
const STEPS: usize = 15;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n = std::env::args().nth(1).map_or(Ok(1500), |a| a.parse())?;
    let (cell, disks) = random_packing(&PackingParams {
        n,
        seed: 1,
        ..Default::default()
    })?;
    let mut sys = System::new(cell, disks, ContactParams::default(), 0.3)?;
    let fire = Fire::new(FireParams::default())?;
    fire.relax(&mut sys)?;

    // Compression: φ → φ(1 + s), relax; past the target, undo and halve s
    // (once jammed, s aims at the target by extrapolation).
    let compression = CompressionParams {
        target: CompressionTarget::MeanOverlap(TARGET_OVERLAP),
        tolerance: 0.05,
        ..Default::default()
    };
    let done = compress_to(&mut sys, &fire, &compression)?;
    let p0 = sys.summary().stress.pressure;
    println!(
        "compressed in {} steps: phi = {:.4}, <delta> = {:.4}, p = {p0:.3e}",
        done.state.steps,
        sys.packing_fraction(),
        sys.summary().mean_overlap
    );

    // Simple shear: tilt by Δγ L_y per step (dem-box flips the cell when
    // the tilt leaves its range), relax, measure.
    println!("gamma    tau/p    a(fabric)  a_n     (a+a_n+a_t)/2  jammed");
    for k in 1..=STEPS {
        deform_then_relax(&mut sys, &fire, |c| c.simple_shear(DGAMMA))?;
        sys.compute_forces(Dashpots::Off)?;
        let summary = sys.summary();
        let set = ContactSet::from_records(&sys.contacts())?;
        let r = fourier_anisotropies(&set)?;
        let stress_ratio = summary.stress.shear / summary.stress.pressure;
        let sum = (r.fabric.amplitude + r.normal.amplitude + r.tangential.amplitude) / 2.0;
        println!(
            "{:.4}   {stress_ratio:.4}   {:.4}     {:.4}  {sum:.4}         {}",
            k as f64 * DGAMMA,
            r.fabric.amplitude,
            r.normal.amplitude,
            summary.is_jammed(p0)
        );
    }
    Ok(())
}
