//! The biaxial test at constant lateral stress through the whole protocol:
//! every stored state has σ_xx within the servo's tolerance of the target
//! (recomputed from the stored state), L_y = L_y⁰ (1 − k Δγ), force and
//! torque balance (checked independently), and a deviator that grows.

mod common;

use common::brute_force_residual;
use softshear::store::RunDir;
use softshear::{RunConfig, ShearProtocol, Silent, run};
use test_support::scratch;

fn config(lateral_stress: Option<f64>) -> RunConfig {
    let mut c = RunConfig::default();
    c.packing.n = 400;
    c.packing.seed = 2;
    c.shear.protocol = ShearProtocol::Biaxial {
        lateral_stress,
        tolerance: 1e-3,
    };
    c.shear.gamma_max = 0.01;
    c.shear.dgamma = 1e-3;
    c
}

/// σ_xx of every shear state 1..n of `store` within 1e-3 of `target`,
/// recomputed from the stored state.
fn assert_lateral_stress(store: &RunDir, n: usize, target: f64) {
    for k in 1..n {
        let sys = store.load_state(k).unwrap().system().unwrap();
        let sxx = sys.stress().tensor[0][0];
        assert!(
            (sxx - target).abs() <= 1e-3 * target,
            "state {k}: σ_xx = {sxx}"
        );
    }
}

#[test]
fn every_state_holds_its_lateral_stress_within_the_tolerance() {
    let config = config(None);
    let dir = scratch("confined");
    let n = run(&config, &dir, &mut Silent).unwrap();
    assert_eq!(n, config.shear.steps() + 1);
    let store = RunDir::new(&dir);
    let s0 = store.load_state(0).unwrap();
    let p0 = s0.system().unwrap().stress().pressure;
    let (ly0, lx0) = (s0.cell.ly(), s0.cell.lx());
    let mut deviators = Vec::new();
    for k in 1..n {
        let s = store.load_state(k).unwrap();
        let sys = s.system().unwrap();
        let st = sys.stress().tensor;
        assert!(
            (st[0][0] - p0).abs() <= 1e-3 * p0,
            "state {k}: σ_xx = {} against p₀ = {p0}",
            st[0][0]
        );
        let gamma = k as f64 * config.shear.dgamma;
        assert_eq!(s.gamma, gamma);
        assert!(
            (s.cell.ly() / ly0 - (1.0 - gamma)).abs() < 1e-12,
            "state {k}"
        );
        assert_eq!(s.cell.tilt(), 0.0);
        let (rf, rt) = brute_force_residual(&sys);
        assert!(
            rf <= config.relaxer.tolerance() * (1.0 + 1e-6),
            "state {k}: r_F {rf}"
        );
        assert!(
            rt <= config.relaxer.tolerance() * (1.0 + 1e-6),
            "state {k}: r_T {rt}"
        );
        deviators.push((st[1][1] - st[0][0]) / p0);
        if k == n - 1 {
            // The lateral axis expanded (dilatancy and Poisson together).
            assert!(s.cell.lx() > lx0, "L_x {} from {lx0}", s.cell.lx());
        }
    }
    // σ_yy − σ_xx grows with the axial strain.
    assert!(deviators[n - 2] > 0.1, "(σ_yy − σ_xx)/p₀: {deviators:?}");
    assert!(deviators[0] < deviators[n - 2]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_given_lateral_stress_is_reached_from_the_first_step() {
    // Half the pressure the compression reached: the first step unloads x.
    let probe = scratch("probe");
    let mut c = config(None);
    c.shear.gamma_max = 0.0;
    run(&c, &probe, &mut Silent).unwrap();
    let p0 = RunDir::new(&probe)
        .load_state(0)
        .unwrap()
        .system()
        .unwrap()
        .stress()
        .pressure;
    std::fs::remove_dir_all(&probe).unwrap();
    let mut config = config(Some(0.5 * p0));
    config.shear.gamma_max = 0.003;
    let dir = scratch("given");
    let n = run(&config, &dir, &mut Silent).unwrap();
    let store = RunDir::new(&dir);
    assert_lateral_stress(&store, n, 0.5 * p0);
    let record = store.load_state(n - 1).unwrap().shear_log[1];
    assert!(record.iterations > 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn biaxial_configurations_are_checked() {
    let mut c = config(Some(-1.0));
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("lateral_stress")
    );
    c = config(None);
    c.shear.predictor = Some(softshear::predictor::Predictor::default());
    assert!(c.validate().unwrap_err().to_string().contains("predictor"));
    c = config(None);
    c.shear.gamma_max = 0.6;
    assert!(c.validate().unwrap_err().to_string().contains("gamma_max"));
    // In a file.
    let json = serde_json::to_string(&config(Some(0.01))).unwrap();
    assert!(
        json.contains("\"protocol\":{\"biaxial\":{\"lateral_stress\":0.01,\"tolerance\":0.001}}"),
        "{json}"
    );
    let back: RunConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, config(Some(0.01)));
}

#[test]
fn compression_to_a_target_pressure_then_biaxial_at_that_pressure() {
    let mut config = config(None);
    config.compression.target_pressure = Some(1e-3);
    config.shear.gamma_max = 0.003;
    let json = serde_json::to_string(&config).unwrap();
    assert!(json.contains("\"target_pressure\":0.001"), "{json}");
    assert!(
        !serde_json::to_string(&RunConfig::default())
            .unwrap()
            .contains("target_pressure")
    );
    let dir = scratch("pressure");
    let n = run(&config, &dir, &mut Silent).unwrap();
    let store = RunDir::new(&dir);
    let s0 = store.load_state(0).unwrap();
    assert_eq!(s0.config, config);
    let p0 = s0.system().unwrap().stress().pressure;
    let tol = config.compression.overlap_tolerance;
    assert!((p0 - 1e-3).abs() <= tol * 1e-3, "p₀ = {p0}");
    // The overlap is whatever that pressure needs, not the target overlap.
    let overlap = s0.system().unwrap().summary().mean_overlap;
    assert!((overlap - config.compression.target_overlap).abs() > tol * overlap);
    assert_lateral_stress(&store, n, p0);
    let mut bad = config;
    bad.compression.target_pressure = Some(-1.0);
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("target_pressure")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
