//! The compression / shear protocol end to end, on small packings, for
//! every shear protocol (pure and simple shear): each test runs them all.

mod common;

use common::brute_force_residual;
use softshear::dem_box::strain_from_aspect;
use softshear::dem_core::{ContactParams, Dashpots, System};
use softshear::dem_relax::{DampedDynamics, DampedParams, Fire, FireParams};
use softshear::store::{RunDir, ShearRecord};
use softshear::{Control, Observer, RunConfig, ShearProtocol, Silent, run};
use test_support::scratch;

/// Every shear protocol.
const PROTOCOLS: [ShearProtocol; 2] = [ShearProtocol::PureShear, ShearProtocol::SimpleShear];

fn small_config(n: usize, seed: u64, protocol: ShearProtocol) -> RunConfig {
    let mut c = RunConfig::default();
    c.packing.n = n;
    c.packing.seed = seed;
    c.shear.protocol = protocol;
    c.shear.gamma_max = 0.02;
    c.shear.dgamma = 1e-3;
    c
}

#[test]
fn full_run_obeys_the_protocol() {
    for protocol in PROTOCOLS {
        full_run(protocol);
    }
}

fn full_run(protocol: ShearProtocol) {
    // 1 000 disks: smaller packings can lose their stress anisotropy in a
    // single avalanche within the 21 states, whatever the relaxer.
    let mut config = small_config(1000, 7, protocol);
    let simple = protocol == ShearProtocol::SimpleShear;
    if simple {
        // Both protocols stretch and compress by ±Δγ/2 per step, but simple
        // shear also turns the packing with the flow (by −Δγ/2), away from
        // the fixed axes the strain rate compresses: its τ/p rises more
        // slowly (this packing: 0.09 at γ = 0.02, against 0.14 under pure
        // shear), so it is sheared twice as far.
        config.shear.gamma_max *= 2.0;
        config.shear.dgamma *= 2.0;
    }
    let dir = scratch(&format!("full-{}", protocol.name()));
    let n = common::run_on(2, &config, &dir, &mut Silent);
    assert_eq!(n, config.shear.steps() + 1);
    let store = RunDir::new(&dir);
    assert_eq!(store.stored_states().unwrap(), (0..n).collect::<Vec<_>>());

    // Compression stopped at the target overlap, jammed.
    let s0 = store.load_state(0).unwrap();
    let sys0 = s0.system().unwrap();
    let sum0 = sys0.summary();
    let target = config.compression.target_overlap;
    assert!((sum0.mean_overlap - target).abs() <= config.compression.overlap_tolerance * target);
    assert!(sum0.stress.pressure > 0.0);
    // Frictional isostatic bound is Z = 3 (μ → ∞); μ = 0.5 packings sit above it.
    assert!(
        sum0.coordination.z_without_rattlers > 3.0,
        "Z = {}",
        sum0.coordination.z_without_rattlers
    );
    let a0 = s0.cell.area();
    let mut ratios = Vec::new();
    let mut axes = Vec::new();
    for k in 0..n {
        let s = store.load_state(k).unwrap();
        // Constant area, and γ = kΔγ matches the aspect ratio (pure shear)
        // or the tilt (simple shear: L_x and L_y stay those of state 0, and
        // no flip before γ = 1/2).
        assert!(((s.cell.area() - a0) / a0).abs() < 1e-12, "state {k}");
        let gamma = k as f64 * config.shear.dgamma;
        if simple {
            assert_eq!((s.cell.lx(), s.cell.ly()), (s0.cell.lx(), s0.cell.ly()));
            assert!(
                (s.cell.tilt() / s.cell.ly() - gamma).abs() < 1e-12,
                "state {k}"
            );
            assert_eq!(s.gamma, gamma);
        } else {
            assert!(
                (strain_from_aspect(s.cell.aspect_ratio()) - gamma).abs() < 1e-12,
                "state {k}"
            );
            assert_eq!(s.cell.tilt(), 0.0);
        }
        assert!((s.gamma - gamma).abs() < 1e-12);
        let st = s.system().unwrap().stress();
        ratios.push(st.ratio());
        axes.push(st.major_axis.to_degrees());
    }
    // τ/p grows from ≈ 0 with γ: the median of the late half of the
    // states is well above τ/p(0), and under pure shear so is the mean of
    // the last five. (Simple shear admits slip along x through the whole
    // periodic cell: at 1 000 disks single avalanches take τ/p back near
    // τ/p(0), as at γ = 0.036 here.)
    assert!(ratios[0] < 0.05, "τ/p(0) = {}", ratios[0]);
    let mut late_half = ratios[n / 2..].to_vec();
    late_half.sort_by(f64::total_cmp);
    let median = late_half[late_half.len() / 2];
    assert!(
        median > ratios[0] + 0.04,
        "{}: τ/p: {ratios:?}",
        protocol.name()
    );
    if !simple {
        let late: f64 = ratios[n - 5..].iter().sum::<f64>() / 5.0;
        assert!(late > ratios[0] + 0.05, "τ/p: {ratios:?}");
    }
    // The major principal stress lies along the axis the strain rate
    // shortens (pure shear: y, 90°; simple shear: (1, −1), −45°), not along
    // the one it stretches: closer to it in every late state. Under simple
    // shear the offset includes the stress axis's departure from −45° as
    // the packing turns with the flow (non-coaxiality: up to ≈ 15° at
    // 1 000 disks for γ ≤ 0.04 over seeds 1, 2, 3, 7). A finite packing's own
    // initial fabric tilts it by a persistent offset of order 200°/√N
    // (≈ 6° at 1 000 disks, ≈ 1.4° at the paper's 20 000, which reports
    // < 1.13°). At 1 000 disks the mean offset of the late states of one
    // packing was 1.2–16.5° over seeds 1–12 in two builds whose arithmetic
    // differs by rounding (mean 6.9°), so one packing is held to three times
    // the scale.
    let late_axes = &axes[n / 2..];
    let axis = protocol.compression_axis_deg();
    // The angle between two axes, in [0°, 90°].
    let between = |t: f64| {
        (t - axis)
            .rem_euclid(180.0)
            .min((axis - t).rem_euclid(180.0))
    };
    let offsets: Vec<f64> = late_axes.iter().map(|&t| between(t)).collect();
    assert!(
        offsets.iter().all(|&d| d < 45.0),
        "major axes {late_axes:?}"
    );
    let mean_off = offsets.iter().sum::<f64>() / offsets.len() as f64;
    assert!(
        mean_off < 200.0 / (config.packing.n as f64).sqrt() * 3.0,
        "major axes {late_axes:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Stops the run after the given number of observer calls.
struct StopAfter {
    compression_steps: Option<usize>,
    shear_states: Option<usize>,
    seen_c: usize,
    seen_s: usize,
}

impl Observer for StopAfter {
    fn compression_step(&mut self, _: &softshear::store::CompressionRecord) -> Control {
        self.seen_c += 1;
        if Some(self.seen_c) == self.compression_steps {
            Control::Stop
        } else {
            Control::Continue
        }
    }
    fn shear_state(&mut self, _: &ShearRecord) -> Control {
        self.seen_s += 1;
        if Some(self.seen_s) == self.shear_states {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}

#[test]
fn interrupt_and_resume_equals_an_uninterrupted_run() {
    // And the biaxial test, whose servo's trials must resume the same way.
    for protocol in PROTOCOLS.into_iter().chain([ShearProtocol::BIAXIAL]) {
        interrupt_and_resume(protocol);
    }
}

fn interrupt_and_resume(protocol: ShearProtocol) {
    let mut config = small_config(250, 11, protocol);
    config.shear.gamma_max = 0.006;
    let whole = scratch(&format!("whole-{}", protocol.name()));
    common::run_on(2, &config, &whole, &mut Silent);
    let parts = scratch(&format!("parts-{}", protocol.name()));
    // Stop during compression, twice, then during shear, then finish.
    let stopped = common::run_on(
        2,
        &config,
        &parts,
        &mut StopAfter {
            compression_steps: Some(5),
            shear_states: None,
            seen_c: 0,
            seen_s: 0,
        },
    );
    assert_eq!(stopped, 0);
    common::run_on(
        2,
        &config,
        &parts,
        &mut StopAfter {
            compression_steps: Some(7),
            shear_states: None,
            seen_c: 0,
            seen_s: 0,
        },
    );
    let k = common::run_on(
        2,
        &config,
        &parts,
        &mut StopAfter {
            compression_steps: None,
            shear_states: Some(3),
            seen_c: 0,
            seen_s: 0,
        },
    );
    assert!(k < config.shear.steps() + 1, "the run must have been cut");
    // A resumed run on one thread: the result must not depend on it either.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    one.install(|| run(&config, &parts, &mut Silent)).unwrap();
    let a = common::files(&whole);
    let b = common::files(&parts);
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1, "{}: {} differs", protocol.name(), x.0);
    }
    std::fs::remove_dir_all(&whole).unwrap();
    std::fs::remove_dir_all(&parts).unwrap();
}

#[test]
fn resuming_with_another_configuration_is_refused() {
    for protocol in PROTOCOLS {
        resuming_with_another_configuration(protocol);
    }
}

fn resuming_with_another_configuration(protocol: ShearProtocol) {
    let config = small_config(60, 1, protocol);
    let dir = scratch(&format!("mismatch-{}", protocol.name()));
    common::run_on(
        2,
        &config,
        &dir,
        &mut StopAfter {
            compression_steps: Some(1),
            shear_states: None,
            seen_c: 0,
            seen_s: 0,
        },
    );
    let mut other = config;
    other.contact.mu = 0.3;
    let err = run(&other, &dir, &mut Silent).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("contact.mu") || msg.contains("mu"), "{msg}");
    // Nor may the states of one protocol be continued by another; the
    // message names both values (the default spelled out).
    let other = PROTOCOLS.into_iter().find(|&p| p != protocol).unwrap();
    let mut other_protocol = config;
    other_protocol.shear.protocol = other;
    let msg = run(&other_protocol, &dir, &mut Silent)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("shear.protocol")
            && msg.contains(protocol.name())
            && msg.contains(other.name()),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fire_reaches_the_criterion_confirmed_independently() {
    for protocol in PROTOCOLS {
        fire_reaches_the_criterion(protocol);
    }
}

fn fire_reaches_the_criterion(protocol: ShearProtocol) {
    let mut config = small_config(300, 3, protocol);
    config.shear.gamma_max = 0.002;
    let dir = scratch(&format!("fire-{}", protocol.name()));
    common::run_on(2, &config, &dir, &mut Silent);
    let store = RunDir::new(&dir);
    for k in store.stored_states().unwrap() {
        let s = store.load_state(k).unwrap();
        let report = s.relax.unwrap();
        assert!(report.residuals.force <= 1e-8 && report.residuals.torque <= 1e-8);
        let sys = s.system().unwrap();
        let (rf, rt) = brute_force_residual(&sys);
        assert!(
            rf <= 1e-8 * (1.0 + 1e-6) && rt <= 1e-8 * (1.0 + 1e-6),
            "state {k}: {rf:e} {rt:e}"
        );
        // And a real frictional state: some springs are loaded.
        assert!(sys.history().iter().any(|h| h.xi.abs() > 1e-6));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fire_and_damped_dynamics_agree_on_a_frictionless_packing() {
    let params = ContactParams {
        mu: 0.0,
        ..ContactParams::default()
    };
    let (cell, disks) = softshear::random_packing(&softshear::PackingParams {
        n: 300,
        seed: 5,
        ..Default::default()
    })
    .unwrap();
    let mut sys = System::new(cell, disks, params, 0.3).unwrap();
    // Compress well past frictionless jamming (φ_J ≈ 0.84) and relax.
    sys.scale_to_packing_fraction(0.86).unwrap();
    let fire = Fire::new(FireParams::default()).unwrap();
    fire.relax(&mut sys).unwrap();
    // One quasi-static step, relaxed both ways from the same state.
    sys.deform(|c| c.scale(1.0 / (1.0f64 + 1e-3).sqrt()))
        .unwrap();
    let mut a = sys.clone();
    let mut b = sys.clone();
    let ra = fire.relax(&mut a).unwrap();
    let damped = DampedDynamics {
        params: DampedParams {
            dt: 0.1,
            drag: 0.2,
            ..Default::default()
        },
    };
    let rb = damped.relax(&mut b).unwrap();
    assert!(rb.iterations > ra.iterations);
    let (pa, pb) = (a.stress().pressure, b.stress().pressure);
    assert!(pa > 0.0);
    // Same energy minimum: pressures agree to 1e-6 relative.
    assert!(
        ((pa - pb) / pa).abs() < 1e-6,
        "FIRE p = {pa}, damped p = {pb}"
    );
    let _ = Dashpots::Off;
}

/// A frictionless packing sheared in small steps, every state relaxed: the
/// stress tensor σ = (1/A) Σ_c F ⊗ l, summed here from the contacts, is the
/// system's and symmetric to rounding (no tangential force turns a
/// contact's force off its branch vector), and τ/p → 0 as γ → 0: it starts
/// at the packing's finite-size anisotropy (≲ 1/√N) and the deviatoric
/// stress gained since γ = 0, Δs(γ) = s(γ) − s(0), is O(γ) (|Δs|/p below
/// 20 γ; measured 4–11 γ over seeds 3–5), its major axis at the first step
/// the axis the step compresses: y for pure shear, −45° for simple shear
/// (45° apart, so the check tells the protocols apart; measured within
/// 16° of it over seeds 3–5).
#[test]
fn a_frictionless_packing_has_a_symmetric_stress_and_tau_over_p_vanishing_with_gamma() {
    for protocol in PROTOCOLS {
        frictionless(protocol);
    }
}

fn frictionless(protocol: ShearProtocol) {
    let mut config = small_config(300, 4, protocol);
    config.contact.mu = 0.0;
    config.shear.dgamma = 1e-4;
    config.shear.gamma_max = 5e-4;
    let dir = scratch(&format!("frictionless-{}", protocol.name()));
    assert_eq!(common::run_on(2, &config, &dir, &mut Silent), 6);
    let store = RunDir::new(&dir);
    let name = protocol.name();
    // [σ_xx, σ_xy, σ_yx, σ_yy] and p of every state, by hand.
    let stresses: Vec<([f64; 4], f64)> = (0..6)
        .map(|k| {
            let s = store.load_state(k).unwrap();
            let sys = s.system().unwrap();
            let mut t = [0.0; 4];
            for c in sys.contacts() {
                assert!(c.ft == 0.0 && c.xi == 0.0, "{name} state {k}: {c:?}");
                let n = c.branch.normalize();
                let f = c.fn_ * n;
                t[0] += f.x * c.branch.x;
                t[1] += f.x * c.branch.y;
                t[2] += f.y * c.branch.x;
                t[3] += f.y * c.branch.y;
            }
            let area = s.cell.area();
            let t = t.map(|v| v / area);
            let p = 0.5 * (t[0] + t[3]);
            let lib = sys.stress();
            let lib_t = [
                lib.tensor[0][0],
                lib.tensor[0][1],
                lib.tensor[1][0],
                lib.tensor[1][1],
            ];
            for (a, b) in t.iter().zip(&lib_t) {
                assert!(
                    (a - b).abs() < 1e-12 * p,
                    "{name} state {k}: {t:?} vs {lib_t:?}"
                );
            }
            assert!(
                (t[1] - t[2]).abs() < 1e-12 * p,
                "{name} state {k}: σ_xy = {}, σ_yx = {}",
                t[1],
                t[2]
            );
            assert!(lib.antisymmetric.abs() < 1e-12 * p);
            (t, p)
        })
        .collect();
    let deviator = |t: &[f64; 4]| [0.5 * (t[0] - t[3]), 0.5 * (t[1] + t[2])];
    let (t0, p0) = &stresses[0];
    let ratio0 = deviator(t0)[0].hypot(deviator(t0)[1]) / p0;
    let bound = 2.0 / (config.packing.n as f64).sqrt();
    assert!(ratio0 < bound, "{name}: τ/p(0) = {ratio0}, above {bound}");
    for (k, (t, p)) in stresses.iter().enumerate().skip(1) {
        let gamma = k as f64 * config.shear.dgamma;
        let (s, s0) = (deviator(t), deviator(t0));
        let d = [s[0] - s0[0], s[1] - s0[1]];
        let gained = d[0].hypot(d[1]) / p;
        assert!(
            gained > 0.0 && gained < 20.0 * gamma,
            "{name} state {k}: |Δs|/p = {gained:e} at γ = {gamma}"
        );
        if k == 1 {
            let theta = 0.5 * d[1].atan2(d[0]).to_degrees();
            let axis = protocol.compression_axis_deg();
            let off = (theta - axis)
                .rem_euclid(180.0)
                .min((axis - theta).rem_euclid(180.0));
            assert!(
                off < 30.0,
                "{name}: Δs has its major axis at {theta}°, {off}° from {axis}°"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
