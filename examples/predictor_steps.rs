//! Predictors compared step by step from the same stored states: for every
//! shear step k+1 of a finished run without predictor, the relaxation is
//! started from state k's affine map plus each variant's prediction and
//! its FIRE iterations and τ/p are printed beside the stored step's (which
//! started from the affine map). Paired this way, the comparison is free
//! of the divergence of whole runs (docs/predictor.md).
//!
//! ```text
//! cargo run --release --example predictor_steps -- DIR FROM TO VARIANT...
//! ```
//!
//! with `DIR` a run directory, states `FROM − 1 … TO + 1` stored, and each
//! `VARIANT` one of `s` (the previous step's non-affine field, positions
//! and rotations, times s), `s:max` (only when its largest displacement is
//! at most `max`), `s:smooth:b` (positions only, the field's means over
//! bins of about b r̄, bilinearly interpolated, times s), or `oracle` (the
//! exact non-affine field of step k+1 itself: the bound of any predictor).
//! Each line also gives the cosine between the previous step's non-affine
//! field and the step's own (displacements, rotations).

use softshear::RelaxerChoice;
use softshear::dem_box::Cell;
use softshear::dem_core::{Dashpots, System, Vector};
use softshear::dem_relax::Fire;
use softshear::predictor::NonAffineField;
use softshear::store::{RunDir, Snapshot};

/// A way to start step k+1.
#[derive(Debug, Clone, Copy)]
enum Variant {
    Scaled { scale: f64, max: Option<f64> },
    Smooth { scale: f64, bin: f64 },
    Oracle,
}

fn parse(v: &str) -> Result<Variant, String> {
    let bad = || format!("`{v}` is not a variant (s, s:max, s:smooth:b, oracle)");
    let num = |s: &str| s.parse::<f64>().map_err(|_| bad());
    let parts: Vec<&str> = v.split(':').collect();
    match parts.as_slice() {
        ["oracle"] => Ok(Variant::Oracle),
        [s] => Ok(Variant::Scaled {
            scale: num(s)?,
            max: None,
        }),
        [s, m] => Ok(Variant::Scaled {
            scale: num(s)?,
            max: Some(num(m)?),
        }),
        [s, "smooth", b] => Ok(Variant::Smooth {
            scale: num(s)?,
            bin: num(b)?,
        }),
        _ => Err(bad()),
    }
}

/// The means of `u` over an nb × nb grid of the cell's fractional
/// coordinates, interpolated bilinearly (periodically) at every disk.
fn smoothed(u: &[Vector], pos: &[Vector], cell: &Cell, nb: usize) -> Vec<Vector> {
    let mut sum = vec![Vector::ZERO; nb * nb];
    let mut count = vec![0usize; nb * nb];
    let frac: Vec<Vector> = pos
        .iter()
        .map(|x| cell.to_fractional(cell.wrap(*x).0))
        .collect();
    let bin = |s: f64| ((s * nb as f64) as usize).min(nb - 1);
    for (s, v) in frac.iter().zip(u) {
        let b = bin(s.x) * nb + bin(s.y);
        sum[b] += *v;
        count[b] += 1;
    }
    let mean: Vec<Vector> = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| if c > 0 { *s / c as f64 } else { Vector::ZERO })
        .collect();
    let wrap = |i: f64| (i as i64).rem_euclid(nb as i64) as usize;
    frac.iter()
        .map(|s| {
            let (gx, gy) = (s.x * nb as f64 - 0.5, s.y * nb as f64 - 0.5);
            let (ix, iy) = (gx.floor(), gy.floor());
            let (fx, fy) = (gx - ix, gy - iy);
            let (x0, x1, y0, y1) = (wrap(ix), wrap(ix + 1.0), wrap(iy), wrap(iy + 1.0));
            mean[x0 * nb + y0] * ((1.0 - fx) * (1.0 - fy))
                + mean[x1 * nb + y0] * (fx * (1.0 - fy))
                + mean[x0 * nb + y1] * ((1.0 - fx) * fy)
                + mean[x1 * nb + y1] * (fx * fy)
        })
        .collect()
}

/// The cosine Σ a·b / (|a| |b|) of two fields (0 if either is zero).
fn cosine<T: Copy>(a: &[T], b: &[T], dot: impl Fn(T, T) -> f64) -> f64 {
    let ab: f64 = a.iter().zip(b).map(|(x, y)| dot(*x, *y)).sum();
    let aa: f64 = a.iter().map(|x| dot(*x, *x)).sum();
    let bb: f64 = b.iter().map(|y| dot(*y, *y)).sum();
    if aa > 0.0 && bb > 0.0 {
        ab / (aa * bb).sqrt()
    } else {
        0.0
    }
}

/// The non-affine field of the step from `a` to `b` (state `k`).
fn field(
    a: &Snapshot,
    b: &Snapshot,
    k: usize,
) -> Result<NonAffineField, Box<dyn std::error::Error>> {
    let mut cell = a.cell.clone();
    let map = b.config.shear.step_map(k, &mut cell)?;
    Ok(NonAffineField::between(
        &a.particles,
        &map,
        &b.particles,
        &b.cell,
    )?)
}

/// Moves the disks by `s` times the positions `u` only, as
/// [`NonAffineField::apply`] does (the springs take the affine step first).
fn move_by(sys: &mut System, u: &[Vector], s: f64) -> Result<(), Box<dyn std::error::Error>> {
    sys.compute_forces(Dashpots::Off)?;
    for (x, d) in sys.particles_mut().positions_mut().iter_mut().zip(u) {
        *x += s * *d;
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: predictor_steps DIR FROM TO VARIANT...".into());
    }
    let store = RunDir::new(&args[0]);
    let (from, to): (usize, usize) = (args[1].parse()?, args[2].parse()?);
    if from < 1 || to < from {
        return Err("need 1 ≤ FROM ≤ TO".into());
    }
    let variants = args[3..]
        .iter()
        .map(|v| parse(v))
        .collect::<Result<Vec<_>, _>>()?;
    let first = store.load_state(from - 1)?;
    let RelaxerChoice::Fire(params) = first.config.relaxer else {
        return Err("the run was not relaxed with FIRE".into());
    };
    let fire = Fire::new(params)?;
    let mut totals = vec![0usize; variants.len()];
    let mut shifts = vec![0.0f64; variants.len()];
    let mut stored_total = 0;
    let mut cosines = Vec::new();
    let mut states = vec![first, store.load_state(from)?];
    for k in from..=to {
        states.push(store.load_state(k + 1)?);
        let [a, b, c] = [&states[0], &states[1], &states[2]];
        let config = b.config;
        let last = field(a, b, k)?;
        let exact = field(b, c, k + 1)?;
        let next = c.shear_log.last().ok_or("empty shear log")?;
        stored_total += next.iterations;
        let (cu, ct) = (
            cosine(last.displacements(), exact.displacements(), Vector::dot),
            cosine(last.rotations(), exact.rotations(), |x, y| x * y),
        );
        cosines.push((cu, ct));
        let mut line = format!(
            "step {:2}  max|u| {:.3}  cos {cu:.2} {ct:.2}  stored {:5} ({:.4})",
            k + 1,
            last.max_displacement(),
            next.iterations,
            next.stress_ratio
        );
        for (i, v) in variants.iter().enumerate() {
            let mut sys = b.system()?;
            sys.deform(|cell| config.shear.step_map(k + 1, cell))?;
            match *v {
                Variant::Scaled { scale, max } => {
                    if max.is_none_or(|m| last.max_displacement() <= m) {
                        last.apply(&mut sys, scale)?;
                    }
                }
                Variant::Smooth { scale, bin } => {
                    let nb = ((b.cell.lx() / bin).round() as usize).max(1);
                    let u = smoothed(last.displacements(), b.particles.positions(), &b.cell, nb);
                    move_by(&mut sys, &u, scale)?;
                }
                Variant::Oracle => exact.apply(&mut sys, 1.0)?,
            }
            let report = fire.relax(&mut sys)?;
            let ratio = sys.summary().stress.ratio();
            totals[i] += report.iterations;
            shifts[i] += ratio - next.stress_ratio;
            line += &format!(" | {:5} ({ratio:.4})", report.iterations);
        }
        println!("{line}");
        states.remove(0);
    }
    let steps = (to - from + 1) as f64;
    let (cu, ct) = cosines
        .iter()
        .fold((0.0, 0.0), |(a, b), (u, t)| (a + u / steps, b + t / steps));
    println!(
        "steps {}–{}: stored {stored_total} iterations; mean cosine of consecutive \
         non-affine fields {cu:.2} (displacements), {ct:.2} (rotations)",
        from + 1,
        to + 1
    );
    for ((v, total), shift) in variants.iter().zip(&totals).zip(&shifts) {
        println!(
            "{v:?}: {total} iterations ({:+.1} %), mean change of τ/p after one step {:+.5}",
            100.0 * (*total as f64 / stored_total as f64 - 1.0),
            shift / steps
        );
    }
    Ok(())
}
