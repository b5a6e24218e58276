//! The protocol's open choices (friction during compression, what loads
//! the springs at a strain step) and the unjamming guard, on small runs;
//! the spring loading and extending a run for every shear protocol.

mod common;

use std::path::Path;

use softshear::store::RunDir;
use softshear::{OnUnjam, RunConfig, ShearProtocol, Silent, SpringLoading, analyse_run, run};
use test_support::scratch;

/// Every shear protocol.
const PROTOCOLS: [ShearProtocol; 3] = [
    ShearProtocol::PureShear,
    ShearProtocol::SimpleShear,
    ShearProtocol::BIAXIAL,
];

fn small_config() -> RunConfig {
    let mut c = RunConfig::default();
    c.packing.n = 300;
    c.packing.seed = 3;
    c.shear.gamma_max = 0.004;
    c.shear.dgamma = 1e-3;
    c
}

/// The physics of every stored state (cell, disks, springs, log), without
/// the configuration the snapshot also carries.
fn states(dir: &Path) -> Vec<String> {
    let store = RunDir::new(dir);
    store
        .stored_states()
        .unwrap()
        .into_iter()
        .map(|k| {
            let s = store.load_state(k).unwrap();
            format!("{:?}", (s.cell, s.particles, s.history, s.shear_log))
        })
        .collect()
}

#[test]
fn compression_friction_equal_to_the_shear_friction_changes_nothing() {
    let base = small_config();
    let explicit = RunConfig {
        compression: softshear::CompressionParams {
            mu: Some(base.contact.mu),
            ..base.compression
        },
        ..base
    };
    let (a, b) = (scratch("mu-none"), scratch("mu-same"));
    common::run_on(2, &base, &a, &mut Silent);
    common::run_on(2, &explicit, &b, &mut Silent);
    assert_eq!(states(&a), states(&b));
}

#[test]
fn frictionless_compression_shears_from_unloaded_springs_with_friction_on() {
    let mut c = small_config();
    c.compression.mu = Some(0.0);
    let dir = scratch("mu-zero");
    common::run_on(2, &c, &dir, &mut Silent);
    let store = RunDir::new(&dir);
    let s0 = store.load_state(0).unwrap();
    assert!(!s0.history.is_empty());
    assert!(
        s0.history.iter().all(|h| h.xi == 0.0),
        "a frictionless packing holds no tangential spring"
    );
    assert_eq!(s0.system().unwrap().params().mu, c.contact.mu);
    // Friction is on from the first shear step: springs load, some held
    // below the Coulomb cap.
    let s1 = store.load_state(1).unwrap();
    assert!(s1.history.iter().any(|h| h.xi != 0.0));
    // And the shear differs from a run compressed with friction.
    let with = scratch("mu-with");
    common::run_on(2, &small_config(), &with, &mut Silent);
    assert_ne!(states(&dir)[1], states(&with)[1]);
}

#[test]
fn relaxation_only_loading_changes_the_path_but_not_the_compressed_state() {
    for protocol in PROTOCOLS {
        relaxation_only_loading(protocol);
    }
}

fn relaxation_only_loading(protocol: ShearProtocol) {
    let mut affine = small_config();
    affine.shear.protocol = protocol;
    let mut relaxed = affine;
    relaxed.shear.spring_loading = SpringLoading::RelaxationOnly;
    let name = protocol.name();
    let (a, b) = (
        scratch(&format!("affine-{name}")),
        scratch(&format!("relax-only-{name}")),
    );
    common::run_on(2, &affine, &a, &mut Silent);
    common::run_on(2, &relaxed, &b, &mut Silent);
    let (sa, sb) = (states(&a), states(&b));
    assert_eq!(sa[0], sb[0], "the loading acts only at shear steps");
    assert_ne!(sa[1], sb[1]);
    // Both relax every state to the tolerance.
    for dir in [&a, &b] {
        let last = RunDir::new(dir).load_state(4).unwrap();
        for r in &last.shear_log[1..] {
            assert!(
                r.residual_force <= 1e-8 && r.residual_torque <= 1e-8,
                "{r:?}"
            );
        }
    }
}

/// A packing compressed barely past jamming unjams under pure shear at
/// constant area within a few steps.
fn fragile() -> RunConfig {
    let mut c = small_config();
    c.compression.target_overlap = 1e-4;
    c.shear.gamma_max = 0.02;
    c.shear.dgamma = 5e-4;
    c
}

#[test]
fn an_unjammed_state_stops_the_run_and_no_fit_uses_it() {
    let c = fragile();
    let dir = scratch("unjam-stop");
    let stored = common::run_on(2, &c, &dir, &mut Silent);
    let total = c.shear.steps() + 1;
    assert!(
        stored < total,
        "the fragile packing must unjam ({stored} of {total} states)"
    );
    let store = RunDir::new(&dir);
    let last = store.load_state(stored - 1).unwrap();
    let log = &last.shear_log;
    assert!(!log.last().unwrap().jammed);
    assert!(log[..log.len() - 1].iter().all(|r| r.jammed));
    // Resuming a run that stopped unjammed adds nothing.
    assert_eq!(common::run_on(2, &c, &dir, &mut Silent), stored);
    assert_eq!(store.stored_states().unwrap().len(), stored);
    let shear_csv = std::fs::read_to_string(dir.join("shear.csv")).unwrap();
    let header: Vec<&str> = shear_csv.lines().next().unwrap().split(',').collect();
    let jammed = header.iter().position(|&h| h == "jammed").unwrap();
    let last_row: Vec<&str> = shear_csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last_row[jammed], "false");

    let a = analyse_run(&dir, &Default::default()).unwrap();
    let gamma = log.last().unwrap().gamma;
    assert_eq!(a.unjammed_at, Some(a.states[stored - 1].gamma));
    assert!((a.unjammed_at.unwrap() - gamma).abs() < 1e-12);
    let s = softshear::tables::summary(&a);
    assert_eq!(s.jammed_states, stored - 1);

    // With `continue` the run goes on to γ_max, and the analysis still
    // stops its fits at the first unjammed state.
    let mut go_on = c;
    go_on.shear.on_unjam = OnUnjam::Continue;
    let dir2 = scratch("unjam-continue");
    assert_eq!(common::run_on(2, &go_on, &dir2, &mut Silent), total);
    let a2 = analyse_run(&dir2, &Default::default()).unwrap();
    assert_eq!(a2.unjammed_at, a.unjammed_at);
    assert_eq!(
        softshear::tables::summary(&a2).jammed_states,
        s.jammed_states
    );
}

#[test]
fn a_finished_run_extends_to_a_larger_gamma_max_as_if_run_at_once() {
    for protocol in PROTOCOLS {
        extends(protocol);
    }
}

fn extends(protocol: ShearProtocol) {
    let mut short = small_config();
    short.shear.protocol = protocol;
    // This packing (φ = 0.789, below frictionless jamming) liquefies at
    // γ = 0.005 under simple shear: going on past it keeps every state.
    short.shear.on_unjam = OnUnjam::Continue;
    let mut long = short;
    long.shear.gamma_max = 0.006;
    let name = protocol.name();
    let (a, b) = (
        scratch(&format!("extend-{name}")),
        scratch(&format!("at-once-{name}")),
    );
    assert_eq!(common::run_on(2, &short, &a, &mut Silent), 5);
    assert_eq!(common::run_on(2, &long, &a, &mut Silent), 7);
    assert_eq!(common::run_on(2, &long, &b, &mut Silent), 7);
    assert_eq!(states(&a), states(&b));
    assert_eq!(
        RunConfig::from_file(RunDir::new(&a).config_path()).unwrap(),
        long
    );
    // Shortening or changing anything else is still refused.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let e = pool
        .install(|| run(&short, &a, &mut Silent))
        .unwrap_err()
        .to_string();
    assert!(e.contains("gamma_max"), "{e}");
    let mut other = long;
    other.contact.mu = 0.3;
    let e = pool
        .install(|| run(&other, &a, &mut Silent))
        .unwrap_err()
        .to_string();
    assert!(e.contains("mu"), "{e}");
}

#[test]
fn strain_steps_never_pass_gamma_max_and_absurd_steps_are_named() {
    let mut c = RunConfig::default();
    // k Δγ ≤ γ_max: 0.0049 in steps of 1e-3 stops at 0.004.
    c.shear.gamma_max = 0.0049;
    c.shear.dgamma = 1e-3;
    assert_eq!(c.shear.steps(), 4);
    assert!(c.validate().is_ok());
    // A step larger than γ_max (it used to store γ = 2 γ_max).
    c.shear.gamma_max = 0.005;
    c.shear.dgamma = 0.01;
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("dgamma") && e.contains("larger than gamma_max"),
        "{e}"
    );
    // A step so small that the state count overflows (it used to store γ = 0 only).
    c.shear.dgamma = 1e-300;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("more than the maximum"), "{e}");
    c.shear.dgamma = c.shear.gamma_max / (softshear::MAX_SHEAR_STATES as f64 - 1.0);
    assert!(c.validate().is_ok());
    // The defaults and every strain grid of the study are exact.
    for (g, d, k) in [
        (0.03, 5e-4, 60),
        (0.03, 2.5e-4, 120),
        (0.03, 1e-3, 30),
        (0.0035, 5e-4, 7),
    ] {
        c.shear.gamma_max = g;
        c.shear.dgamma = d;
        assert_eq!(c.shear.steps(), k, "{g} / {d}");
    }
    // γ_max = 0: the compressed state only, whatever the step.
    c.shear.gamma_max = 0.0;
    c.shear.dgamma = 5e-4;
    assert!(c.validate().is_ok());
    assert_eq!(c.shear.steps(), 0);
}
