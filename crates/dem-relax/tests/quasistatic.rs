//! The quasi-static steps of `dem_relax::quasistatic`: the compression's
//! contract (target reached within the tolerance, measured here from the
//! contacts by hand; a consistent log; undone steps that put the system
//! back bit for bit; errors that leave everything as it was) and the sign
//! of σ_xy under simple shear (dem-box's `Cell::simple_shear` docs).

use dem_core::observables::ContactRecord;
use dem_core::packing::{PackingParams, random_packing};
use dem_core::{ContactParams, System};
use dem_relax::quasistatic::{
    CompressionError, CompressionParams, CompressionState, CompressionTarget, compress_to,
    compression_step, deform_then_relax,
};
use dem_relax::{Fire, FireParams, RelaxError};
use proptest::prelude::*;

fn packing(n: usize, seed: u64) -> System {
    let (cell, disks) = random_packing(&PackingParams {
        n,
        seed,
        ..Default::default()
    })
    .unwrap();
    System::new(cell, disks, ContactParams::default(), 0.3).unwrap()
}

fn fire() -> Fire {
    Fire::new(FireParams::default()).unwrap()
}

/// ⟨δ⟩ and p = (σ_xx + σ_yy)/2 = Σ_c F·l / (2A), from the contacts.
fn by_hand(sys: &System) -> (f64, f64) {
    let contacts: Vec<ContactRecord> = sys.contacts();
    let n = contacts.len().max(1) as f64;
    let overlap = contacts.iter().map(|c| c.overlap).sum::<f64>() / n;
    let trace: f64 = contacts.iter().map(|c| c.force().dot(c.branch)).sum();
    (overlap, trace / (2.0 * sys.cell().area()))
}

/// The bits of a system's disks and cell.
fn bits(sys: &System) -> Vec<u64> {
    let p = sys.particles();
    let mut v: Vec<u64> = p
        .positions()
        .iter()
        .flat_map(|r| [r.x.to_bits(), r.y.to_bits()])
        .collect();
    v.extend(p.angles().iter().map(|t| t.to_bits()));
    v.extend([sys.cell().lx(), sys.cell().ly(), sys.cell().tilt()].map(f64::to_bits));
    v
}

/// A packing compressed to ⟨δ⟩ = 1e-2.
fn compressed(n: usize, seed: u64) -> System {
    let mut sys = packing(n, seed);
    fire().relax(&mut sys).unwrap();
    compress_to(&mut sys, &fire(), &CompressionParams::default()).unwrap();
    sys
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn a_compression_reaches_its_target_with_a_consistent_log(
        seed in 0u64..1000,
        on_pressure in any::<bool>(),
        value in 3e-3f64..2e-2,
    ) {
        let target = if on_pressure {
            CompressionTarget::Pressure(value)
        } else {
            CompressionTarget::MeanOverlap(value)
        };
        let params = CompressionParams { target, ..Default::default() };
        let mut sys = packing(120, seed);
        fire().relax(&mut sys).unwrap();
        let phi_start = sys.packing_fraction();
        let done = compress_to(&mut sys, &fire(), &params).unwrap();
        prop_assert!(done.state.done);
        // The target, measured from the contacts.
        let (overlap, pressure) = by_hand(&sys);
        let m = if on_pressure { pressure } else { overlap };
        prop_assert!((m / value - 1.0).abs() <= params.tolerance * (1.0 + 1e-9), "{m} against {value}");
        // The log: steps 1, 2, …; φ grows by (1 + s) at every kept step;
        // undone steps overshot, and the next step halved.
        prop_assert_eq!(done.log.len(), done.state.steps);
        let mut phi = phi_start;
        for (k, r) in done.log.iter().enumerate() {
            prop_assert_eq!(r.step, k + 1);
            prop_assert!(r.relative_step >= params.min_step && r.relative_step <= params.max_step);
            prop_assert!((r.packing_fraction / (phi * (1.0 + r.relative_step)) - 1.0).abs() < 1e-12);
            if r.accepted {
                phi = r.packing_fraction;
            } else {
                prop_assert!(r.measure(&target) > value * (1.0 + params.tolerance));
                let next = &done.log[k + 1];
                prop_assert!(next.relative_step <= 0.5 * r.relative_step * (1.0 + 1e-15));
            }
        }
        prop_assert_eq!(sys.packing_fraction(), phi);
        let last = done.log.iter().rev().find(|r| r.accepted).unwrap();
        prop_assert_eq!(last.measure(&target), target.measure_of(&sys));
        prop_assert!((last.mean_overlap - overlap).abs() <= 1e-12 * overlap);
        prop_assert_eq!(done.report.unwrap().iterations, last.iterations);
    }
}

#[test]
fn an_overshooting_step_is_undone_bit_for_bit() {
    let mut sys = compressed(150, 3);
    let now = sys.summary().mean_overlap;
    // A target just above the state: the largest step overshoots it.
    let params = CompressionParams {
        target: CompressionTarget::MeanOverlap(now * 1.001),
        tolerance: 1e-4,
        initial_step: 0.02,
        ..Default::default()
    };
    let mut state = CompressionState::new(&params);
    let before = bits(&sys);
    let step = compression_step(&mut sys, &fire(), &params, &mut state, now).unwrap();
    assert!(!step.record.accepted);
    assert!(step.record.mean_overlap > now * 1.001 * (1.0 + 1e-4));
    assert_eq!(bits(&sys), before);
    assert_eq!(state.steps, 1);
    assert_eq!(state.next_step, 0.5 * step.record.relative_step);
    assert!(!state.done && state.last_jammed.is_none());
}

#[test]
fn failed_steps_leave_the_system_and_the_state_as_they_were() {
    let mut sys = compressed(150, 5);
    let now = sys.summary().mean_overlap;
    let before = bits(&sys);
    let params = CompressionParams {
        target: CompressionTarget::MeanOverlap(now * 1.001),
        tolerance: 1e-4,
        ..Default::default()
    };
    let start = CompressionState::new(&params);
    let step = |sys: &mut System, params: &CompressionParams, state: &mut CompressionState| {
        compression_step(sys, &fire(), params, state, now).unwrap_err()
    };
    // The budget, checked before the step.
    let mut state = CompressionState {
        steps: params.max_steps,
        ..start
    };
    let e = step(&mut sys, &params, &mut state);
    assert!(e.to_string().contains("max_steps = 200"), "{e}");
    assert!(
        matches!(e, CompressionError::StepBudget { steps: 200, reached, .. } if reached == now)
    );
    // Parameters and states that are no start.
    for bad in [
        CompressionParams {
            tolerance: 0.0,
            ..params
        },
        CompressionParams {
            target: CompressionTarget::Pressure(f64::NAN),
            ..params
        },
        CompressionParams {
            min_step: 0.5,
            ..params
        },
        CompressionParams {
            max_step: f64::INFINITY,
            ..params
        },
        CompressionParams {
            max_steps: 0,
            ..params
        },
    ] {
        let mut state = start;
        let e = step(&mut sys, &bad, &mut state);
        assert!(
            matches!(e, CompressionError::InvalidParameter { .. }),
            "{e}"
        );
        assert_eq!(state, start);
    }
    let mut state = CompressionState {
        next_step: f64::NAN,
        ..start
    };
    let e = step(&mut sys, &params, &mut state);
    assert!(
        matches!(
            e,
            CompressionError::InvalidParameter {
                name: "next_step",
                ..
            }
        ),
        "{e}"
    );
    let mut state = CompressionState {
        done: true,
        ..start
    };
    assert!(matches!(
        step(&mut sys, &params, &mut state),
        CompressionError::AlreadyDone { .. }
    ));
    // An overshoot at the smallest step.
    let tight = CompressionParams {
        min_step: 0.02,
        initial_step: 0.02,
        max_step: 0.02,
        ..params
    };
    let mut state = CompressionState::new(&tight);
    let e = step(&mut sys, &tight, &mut state);
    assert!(
        matches!(e, CompressionError::Overshoot { step: 1, reached, .. } if reached > now),
        "{e}"
    );
    assert_eq!(state, CompressionState::new(&tight));
    // A relaxation that runs out of iterations.
    let short = Fire::new(FireParams {
        max_iterations: 2,
        ..FireParams::default()
    })
    .unwrap();
    let mut state = start;
    let e = compression_step(&mut sys, &short, &params, &mut state, now).unwrap_err();
    assert!(
        matches!(
            e,
            CompressionError::Relax {
                step: 1,
                source: RelaxError::NotConverged { .. }
            }
        ),
        "{e}"
    );
    assert_eq!(state, start);
    assert_eq!(bits(&sys), before);
}

#[test]
fn a_failed_deformation_is_a_typed_error_and_changes_nothing() {
    let mut sys = compressed(100, 8);
    let before = bits(&sys);
    let e = deform_then_relax(&mut sys, &fire(), |c| c.simple_shear(f64::NAN)).unwrap_err();
    assert!(matches!(e, RelaxError::Deform(_)), "{e}");
    assert_eq!(bits(&sys), before);
}

/// σ_xy of dem-core's stress (compression positive) under simple shear:
/// negative for positive steps, positive for negative ones, the major
/// axis turning towards the shortened diagonal (dem-box's
/// `Cell::simple_shear` docs; physics.md §3.3, §5.1).
#[test]
fn simple_shear_by_a_positive_tilt_gives_a_negative_shear_stress() {
    // Compressed frictionless (an isotropic start), sheared with friction.
    let mut start = packing(400, 11);
    start
        .set_params(ContactParams {
            mu: 0.0,
            ..ContactParams::default()
        })
        .unwrap();
    fire().relax(&mut start).unwrap();
    compress_to(&mut start, &fire(), &CompressionParams::default()).unwrap();
    start.set_params(ContactParams::default()).unwrap();
    fire().relax(&mut start).unwrap();
    let s0 = start.stress();
    // Isotropic compression: |σ_xy| ≪ p.
    assert!(s0.tensor[0][1].abs() < 0.2 * s0.pressure, "{s0:?}");
    for sign in [1.0, -1.0] {
        // One affine step, not relaxed: the elastic response.
        let mut affine = start.clone();
        affine.deform(|c| c.simple_shear(sign * 1e-4)).unwrap();
        let change = affine.stress().tensor[0][1] - s0.tensor[0][1];
        assert!(
            sign * change < 0.0,
            "affine Δσ_xy = {change:e} for Δγ = {sign:e}·1e-4"
        );
        // Relaxed steps to γ = ±0.02.
        let mut sys = start.clone();
        for k in 1..=20 {
            deform_then_relax(&mut sys, &fire(), |c| c.simple_shear(sign * 1e-3)).unwrap();
            let s = sys.stress();
            let sxy = 0.5 * (s.tensor[0][1] + s.tensor[1][0]);
            assert!(
                sign * sxy < 0.0,
                "state {k}: σ_xy = {sxy:e} for the sign {sign}"
            );
            // The major axis on the shortened diagonal's side.
            assert!(sign * s.major_axis < 0.0, "state {k}: θ = {}", s.major_axis);
        }
        let axis = sys.stress().major_axis;
        assert!(
            (axis + sign * std::f64::consts::FRAC_PI_4).abs() < 0.15,
            "θ = {axis} after γ = {}",
            sign * 0.02
        );
    }
}
