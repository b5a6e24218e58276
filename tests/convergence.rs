//! Convergence is honest: a state that met only the absolute force floor
//! is flagged, counted unjammed and never fitted; fits need data that span
//! the saturation; a compression that cannot reach its target fails with a
//! clear error within a bounded number of steps.

use dem_relax::StopReason;
use softshear::store::RunDir;
use softshear::tables::{CriterionCounts, summary};
use softshear::{AnalysisOptions, Error, OnUnjam, RunConfig, Silent, analyse_run, run};
use test_support::scratch;

#[test]
fn states_at_the_force_floor_are_flagged_unjammed_and_left_out_of_every_fit() {
    // Barely compressed: pure shear unjams it and the forces fall to the
    // rounding level, where only the absolute floor can be met.
    let mut c = RunConfig::default();
    c.packing.n = 300;
    c.packing.seed = 2;
    c.compression.target_overlap = 1e-4;
    c.shear.gamma_max = 0.01;
    c.shear.dgamma = 1e-3;
    c.shear.on_unjam = OnUnjam::Continue;
    let dir = scratch("floor");
    run(&c, &dir, &mut Silent).unwrap();
    let last = RunDir::new(&dir).load_state(c.shear.steps()).unwrap();
    let log = &last.shear_log;
    let at_floor: Vec<_> = log
        .iter()
        .filter(|r| r.criterion == Some(StopReason::ForceFloor))
        .collect();
    assert!(
        !at_floor.is_empty(),
        "the test needs states at the force floor: {:?}",
        log.iter()
            .map(|r| (r.criterion, r.pressure))
            .collect::<Vec<_>>()
    );
    for r in &at_floor {
        assert!(!r.jammed, "state {} at the floor counted as jammed", r.step);
        // What the floor let through: relative residuals far above the tolerance.
        assert!(r.residual_force > 1e-8 || r.residual_torque > 1e-8);
    }
    let csv = std::fs::read_to_string(dir.join("shear.csv")).unwrap();
    assert!(
        csv.lines().next().unwrap().ends_with(",jammed,criterion"),
        "{csv}"
    );
    assert_eq!(csv.matches(",force-floor").count(), at_floor.len());
    // States with too few contacts for statistics end the analysed series.
    let a = analyse_run(&dir, &AnalysisOptions::default()).unwrap();
    let analysed = a.states.len();
    assert_eq!(analysed + a.not_analysed.len(), log.len());
    assert!(a.unjammed_at.is_some());
    let sm = summary(&a);
    let counts = CriterionCounts::of(&a.states);
    let floor_analysed = log[..analysed]
        .iter()
        .filter(|r| r.criterion == Some(StopReason::ForceFloor))
        .count();
    assert_eq!(counts.force_floor, floor_analysed);
    assert_eq!(
        counts.relative + counts.force_floor + counts.no_contacts,
        analysed
    );
    assert_eq!(sm.criteria, counts);
    for (s, r) in a.states.iter().zip(log) {
        assert_eq!(s.jammed, r.jammed, "state {}", r.step);
    }
    // Fits use only the states before the first unjammed one.
    let jammed = a.states.iter().take_while(|s| s.jammed).count();
    assert!(jammed < a.states.len());
    if let Some(f) = &a.stress_ratio_fit {
        assert!(f.x_last <= a.states[jammed.max(1) - 1].gamma + 1e-15);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_compression_that_cannot_reach_its_target_fails_within_max_steps() {
    let mut c = RunConfig::default();
    c.packing.n = 200;
    c.compression.target_overlap = 1e-6;
    c.compression.max_steps = 10;
    c.shear.gamma_max = 0.001;
    let dir = scratch("maxsteps");
    match run(&c, &dir, &mut Silent) {
        Err(Error::Compression { step, message }) => {
            assert_eq!(step, 10);
            assert!(message.contains("max_steps = 10"), "{message}");
        }
        other => panic!("expected a compression failure, got {other:?}"),
    }
    let log = std::fs::read_to_string(dir.join("compression.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 10);
    std::fs::remove_dir_all(&dir).unwrap();
}
