//! Simple shear (`shear.protocol = "simple-shear"`): the affine step of one
//! contact against the law written out by hand, and a whole run through a
//! Lees–Edwards flip whose contacts keep their history. The tests every
//! protocol shares (resume, threads, integrity, sweeps, the frictionless
//! limit) are parameterised over the protocols in their own files.

mod common;

use std::collections::HashMap;

use common::{brute_force_residual, files, run_on};
use softshear::dem_box::{AffineMap, Cell};
use softshear::dem_core::observables::ContactRecord;
use softshear::dem_core::{ContactParams, Dashpots, Particles, System, Vector};
use softshear::dem_relax::{Fire, StopReason};
use softshear::store::{RunDir, ShearRecord};
use softshear::{Control, Observer, OnUnjam, RelaxerChoice, RunConfig, ShearProtocol, Silent};
use test_support::scratch;

fn simple(mut c: RunConfig) -> RunConfig {
    c.shear.protocol = ShearProtocol::SimpleShear;
    c
}

/// The signed angle from a to b.
fn angle(a: Vector, b: Vector) -> f64 {
    a.perp_dot(b).atan2(a.dot(b))
}

/// Two unit disks touching at the angle α of their branch vector
/// l = r_0 − r_1 (|l| = 1.9), sheared by two steps of the protocol's map:
/// the spring takes the arc |F l| Δφ of each affine turn of l, and the force
/// and torque are the law's at the mapped geometry. For l along y the first
/// step is written out in numbers: F l = (1.9 Δγ, 1.9), Δφ = −atan Δγ.
#[test]
fn the_affine_step_of_one_contact_loads_its_spring_as_by_hand() {
    let mut config = simple(RunConfig::default());
    let dg = 1e-3;
    config.shear.dgamma = dg;
    let params = ContactParams::default().without_damping();
    for alpha in [std::f64::consts::FRAC_PI_2, 0.6, 2.5] {
        let d = 1.9;
        let l = d * Vector::new(alpha.cos(), alpha.sin());
        let c = Vector::new(25.0, 20.0);
        let disks = Particles::new(vec![c + l, c], vec![1.0, 1.0]).unwrap();
        let mut sys = System::new(Cell::square(50.0).unwrap(), disks, params, 0.3).unwrap();
        sys.compute_forces(Dashpots::Off).unwrap();
        assert_eq!(sys.contacts()[0].xi, 0.0, "a new contact starts unloaded");
        let mut xi = 0.0;
        let mut branch = l;
        for step in 1..=2 {
            let map = sys
                .deform(|cell| config.shear.step_map(step, cell))
                .unwrap();
            // The protocol's map is simple shear along x by Δγ, no flip in
            // a cell this wide.
            assert_eq!(map.gradient.to_cols_array(), [1.0, 0.0, dg, 1.0]);
            assert!(map.flip.is_none());
            assert_eq!(
                sys.cell().tilt(),
                if step == 1 {
                    dg * 50.0
                } else {
                    2.0 * dg * 50.0
                }
            );
            sys.compute_forces(Dashpots::Off).unwrap();
            let mapped = Vector::new(branch.x + dg * branch.y, branch.y);
            xi += mapped.length() * angle(branch, mapped);
            branch = mapped;
            let got = sys.contacts()[0];
            assert!(
                (got.branch - branch).length() < 1e-13,
                "{:?} vs {branch:?}",
                got.branch
            );
            // To rounding (the kernel turns the stored spring onto the new
            // tangent and adds the arc in its own order of operations).
            assert!(
                (got.xi - xi).abs() < 1e-15 + 1e-12 * xi.abs(),
                "α = {alpha}: ξ = {} vs {xi}",
                got.xi
            );
            if alpha == std::f64::consts::FRAC_PI_2 && step == 1 {
                // By hand: ξ = −1.9 √(1 + 10⁻⁶) atan(10⁻³).
                let hand = -1.9 * (1.0f64 + 1e-6).sqrt() * 1e-3f64.atan();
                assert!((got.xi - hand).abs() < 1e-15);
                assert!((got.xi - (-1.900_000_316_666_5e-3)).abs() < 1e-15);
            }
            // First order: t·(F − I) l = −Δγ d sin²α per step.
            let first_order = -(step as f64) * dg * d * alpha.sin().powi(2);
            let second_order = 3.0 * (step as f64 * dg).powi(2) * d;
            assert!(
                (got.xi - first_order).abs() < second_order,
                "{} vs {first_order}",
                got.xi
            );
            // It sticks: f_t = −k_t ξ, below the cap; the force on disk 0 is
            // f_n n + f_t t and its torque −(R − δ/2) f_t.
            let dist = branch.length();
            let (n, t) = (branch / dist, Vector::new(-branch.y, branch.x) / dist);
            let fn_ = params.kn * (2.0 - dist);
            let ft = -params.kt() * xi;
            assert!(ft.abs() < params.mu * fn_);
            assert!((got.fn_ - fn_).abs() < 1e-14 && (got.ft - ft).abs() < 1e-14);
            let force = fn_ * n + ft * t;
            assert!((sys.particles().forces()[0] - force).length() < 1e-14);
            assert!((sys.particles().forces()[1] + force).length() < 1e-14);
            let lever = 1.0 - 0.5 * (2.0 - dist);
            assert!((sys.particles().torques()[0] + lever * ft).abs() < 1e-14);
        }
    }
}

/// Stops after `n` stored shear states (state 0 counts).
struct StopAfter(usize);
impl Observer for StopAfter {
    fn shear_state(&mut self, _: &ShearRecord) -> Control {
        self.0 = self.0.saturating_sub(1);
        if self.0 == 0 {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}

/// The touching contacts of `sys` by disk pair (i, j) with i < j, disks
/// counted modulo `n` (a doubled cell holds each pair of the original
/// twice; its copies must agree): the spring and the distance.
fn by_pair(sys: &System, n: u32) -> HashMap<(u32, u32), (f64, f64)> {
    let mut map = HashMap::new();
    for r in sys.contacts() {
        let (a, b) = (r.i % n, r.j % n);
        let key = (a.min(b), a.max(b));
        let v = (r.xi, r.branch.length());
        if let Some(old) = map.insert(key, v) {
            // To the rounding of the copies' positions, x + L_x.
            assert!(
                (old.0 - v.0).abs() <= 1e-13 && (old.1 - v.1).abs() <= 1e-13,
                "the copies of pair {key:?} differ: {old:?} vs {v:?}"
            );
        }
    }
    map
}

/// The largest difference of the springs (relative to the largest spring)
/// and of the contact distances between the contacts of `a` and `b`, which
/// must be the same pairs (of `n` disks).
fn contact_difference(a: &System, b: &System, n: u32) -> (f64, f64) {
    let (ca, cb) = (by_pair(a, n), by_pair(b, n));
    let mut keys: Vec<_> = ca.keys().collect();
    keys.sort();
    let mut other: Vec<_> = cb.keys().collect();
    other.sort();
    assert_eq!(keys, other, "the same contacts");
    let scale = ca.values().map(|v| v.0.abs()).fold(0.0, f64::max);
    let mut dxi: f64 = 0.0;
    let mut dl: f64 = 0.0;
    for k in keys {
        dxi = dxi.max((ca[k].0 - cb[k].0).abs() / scale);
        dl = dl.max((ca[k].1 - cb[k].1).abs());
    }
    (dxi, dl)
}

/// `sys` in a cell twice as wide, h′ = [[2 L_x, χ], [0, L_y]]: the same
/// periodic packing (disk i and its copy i + N at x + L_x) with the same
/// springs, whose tilt has room up to L_x before it flips. Each contact
/// (i, j) of image k = (k₁, k₂) between the wrapped positions becomes the
/// contacts (i + c N, j + c′ N) of image ((k₁ + c − c′)/2, k₂) for c = 0, 1
/// and c′ ≡ c + k₁ (mod 2).
fn doubled(sys: &System) -> System {
    let cell = sys.cell();
    let p = sys.particles();
    let n = p.len();
    let a = Vector::new(cell.lx(), 0.0);
    let wrapped: Vec<Vector> = p.positions().iter().map(|&r| cell.wrap(r).0).collect();
    let positions = wrapped
        .iter()
        .copied()
        .chain(wrapped.iter().map(|&w| w + a))
        .collect();
    let radii = p.radii().iter().chain(p.radii()).copied().collect();
    let mut history = Vec::new();
    for h in sys.history() {
        let (i, j) = (h.i as usize, h.j as usize);
        let l = cell.minimum_image(p.positions()[i] - p.positions()[j]).0;
        let k = (cell.inverse() * (wrapped[i] - wrapped[j] - l))
            .round()
            .as_ivec2();
        for c in 0..2 {
            let c2 = (c + k.x).rem_euclid(2);
            let image = softshear::dem_core::Image::new((k.x + c - c2) / 2, k.y);
            let (ii, jj) = ((i + c as usize * n) as u32, (j + c2 as usize * n) as u32);
            let mut e = h;
            if ii < jj {
                (e.i, e.j, e.key_image) = (ii, jj, image);
            } else {
                (e.i, e.j, e.key_image, e.n_prev) = (jj, ii, -image, -h.n_prev);
            }
            history.push(e);
        }
    }
    let wide = Cell::new(2.0 * cell.lx(), cell.ly(), cell.tilt()).unwrap();
    let disks = Particles::new(positions, radii).unwrap();
    System::from_parts(wide, disks, *sys.params(), sys.neighbors().skin(), &history).unwrap()
}

/// A run that shears a small packing past tilt = L_x/2 (γ > 0.5 in its
/// square cell), so that the cell flips at state k = 34 (γ = 0.51): its
/// contacts keep their springs through the flip. State k − 1 is taken from
/// the store and stepped three ways: (1) with the protocol's map and flip;
/// (2) the same packing in a cell twice as wide, which does not flip before
/// γ = 1, with the same gradient; (3) as the failure the test must be able
/// to see, into the flipped cell without the flip's relabelling of the
/// images. (1) and (2) agree to rounding after the affine step (every
/// spring and distance), while (3) restarts the springs of the contacts
/// across the y boundary; relaxed, (1) is stored state k bit for bit, and
/// the states around the flip are in force balance by an independent count.
/// Interrupted just after the flip and resumed on one thread, the run
/// equals the uninterrupted one byte for byte.
#[test]
fn a_whole_run_through_a_lees_edwards_flip_keeps_the_contact_history() {
    let mut config = simple(RunConfig::default());
    config.packing.n = 150;
    config.packing.seed = 2;
    config.shear.dgamma = 0.015;
    config.shear.gamma_max = 0.525;
    config.shear.on_unjam = OnUnjam::Continue;
    let total = config.shear.steps() + 1;
    assert_eq!(total, 36);
    let dir = scratch("flip");
    assert_eq!(run_on(2, &config, &dir, &mut Silent), total);
    let store = RunDir::new(&dir);
    let log = store.load_state(total - 1).unwrap().shear_log;
    let k = 34;
    let before = store.load_state(k - 1).unwrap();
    let after = store.load_state(k).unwrap();
    // γ = k Δγ in the log and the snapshot; the cell flipped once, at
    // state k: its tilt is (γ − 1) L_y, within [−L_x/2, L_x/2].
    let (lx, ly) = (after.cell.lx(), after.cell.ly());
    assert_eq!(lx, ly);
    for (j, r) in log.iter().enumerate() {
        assert_eq!(r.gamma, j as f64 * 0.015);
        assert_eq!(r.aspect, 1.0);
        let tilt = store.load_state(j).unwrap().cell.tilt();
        let wraps = if j < k { 0.0 } else { 1.0 };
        assert!(
            (tilt - (r.gamma - wraps) * ly).abs() < 1e-9 * ly,
            "state {j}"
        );
        assert!(tilt.abs() <= 0.5 * lx);
    }
    assert_eq!(after.gamma, k as f64 * 0.015);
    for r in &log[k - 1..=k] {
        assert!(
            r.jammed && r.criterion == Some(StopReason::Converged),
            "{r:?}"
        );
    }

    let sys_before = before.system().unwrap();
    let n = config.packing.n as u32;
    // The doubled cell holds the same state: the same forces on both copies.
    let mut wide = doubled(&sys_before);
    let mut same = sys_before.clone();
    same.compute_forces(Dashpots::Off).unwrap();
    wide.compute_forces(Dashpots::Off).unwrap();
    let f = same.particles().forces();
    let contacts = same.contacts();
    let mean_fn = contacts.iter().map(|c| c.fn_).sum::<f64>() / contacts.len() as f64;
    for (i, g) in wide.particles().forces().iter().enumerate() {
        // To the rounding of the copies' positions, x + L_x.
        assert!(
            (*g - f[i % n as usize]).length() < 1e-10 * mean_fn,
            "disk {i}: {g:?} vs {:?}",
            f[i % n as usize]
        );
    }
    let (dxi, dl) = contact_difference(&same, &wide, n);
    assert!(dxi < 1e-12 && dl < 1e-13, "doubled: Δξ {dxi:e}, Δl {dl:e}");

    // The step: (1) flips, (2) does not, (3) flips without relabelling.
    let mut flipped = sys_before.clone();
    let map = flipped.deform(|c| config.shear.step_map(k, c)).unwrap();
    let flip = map.flip.expect("state k's step flips the cell");
    assert_eq!(flip.shift, 1);
    let dg = config.shear.dgamma;
    let wide_map = wide.deform(|c| c.simple_shear(dg)).unwrap();
    assert!(wide_map.flip.is_none() && wide_map.gradient == map.gradient);
    let mut not_relabelled = sys_before.clone();
    let flipped_cell = flipped.cell().clone();
    not_relabelled
        .deform(|c| {
            *c = flipped_cell;
            Ok(AffineMap { flip: None, ..map })
        })
        .unwrap();
    not_relabelled.rebuild_neighbors().unwrap();
    for s in [&mut flipped, &mut wide, &mut not_relabelled] {
        s.compute_forces(Dashpots::Off).unwrap();
    }
    // The contacts across the y boundary (image k_y ≠ 0), whose labels the
    // flip changes, hold loaded springs.
    let across: Vec<ContactRecord> = flipped
        .contacts()
        .into_iter()
        .filter(|c| c.image.y != 0 && c.xi.abs() > 1e-4)
        .collect();
    assert!(
        across.len() >= 3,
        "{} loaded contacts across y",
        across.len()
    );
    let (dxi, dl) = contact_difference(&flipped, &wide, n);
    // To rounding (measured 2e-13: the copies' positions x + L_x carry
    // fewer bits); a restarted spring would differ by O(1).
    assert!(
        dxi < 1e-11 && dl < 1e-12,
        "affine step: Δξ {dxi:e}, Δl {dl:e}"
    );
    let broken = by_pair(&not_relabelled, n);
    let lost = across
        .iter()
        .filter(|c| {
            broken
                .get(&(c.i, c.j))
                .is_some_and(|b| (b.0 - c.xi).abs() > 1e-5)
        })
        .count();
    assert_eq!(
        lost,
        across.len(),
        "without the relabelling their springs restart"
    );

    // Relaxed (FIRE), the protocol's step is stored state k, bit for bit,
    // and the states on both sides of the flip balance their forces and
    // torques by an independent count (every pair by the exact minimum
    // image in its own cell, the stored springs). The doubled cell is not
    // relaxed alongside: it has modes of wavelength 2 L_x that the cell
    // has not, and in a step with a rearrangement its two copies part.
    let RelaxerChoice::Fire(params) = config.relaxer else {
        unreachable!("the default relaxer is FIRE")
    };
    let mut flipped = sys_before.clone();
    flipped.deform(|c| config.shear.step_map(k, c)).unwrap();
    Fire { params }.relax(&mut flipped).unwrap();
    assert!(flipped.particles().positions() == after.particles.positions());
    assert!(flipped.history() == after.history);
    for j in [k - 1, k, k + 1] {
        let sys = store.load_state(j).unwrap().system().unwrap();
        let (rf, rt) = brute_force_residual(&sys);
        assert!(
            rf <= 1e-8 * (1.0 + 1e-6) && rt <= 1e-8 * (1.0 + 1e-6),
            "state {j}: {rf:e} {rt:e}"
        );
    }

    // Interrupted after the flip, resumed on one thread: the same run.
    let parts = scratch("flip-parts");
    assert_eq!(run_on(2, &config, &parts, &mut StopAfter(k + 1)), k + 1);
    assert_eq!(run_on(1, &config, &parts, &mut Silent), total);
    let (a, b) = (files(&dir), files(&parts));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(x.1 == y.1, "{} differs", x.0);
    }
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&parts).unwrap();
}

/// The analysis takes the protocol from the stored configuration: under
/// simple shear it bins orientations from each state's own major principal
/// stress axis θ_σ (α′ = α − θ_σ), under pure shear from y (α′ = α − π/2),
/// counted here by hand from the contacts' branch vectors; the principal
/// axis's rotation is reported from the strain's compression axis (−45°
/// or 90°); the summary names the protocol only when it is not pure shear.
#[test]
fn the_analysis_measures_orientations_in_the_protocols_frame() {
    use std::f64::consts::{FRAC_PI_2, PI};
    for protocol in [ShearProtocol::PureShear, ShearProtocol::SimpleShear] {
        let mut config = RunConfig::default();
        config.packing.n = 300;
        config.packing.seed = 5;
        config.shear.protocol = protocol;
        config.shear.gamma_max = 0.002;
        config.shear.dgamma = 1e-3;
        let dir = scratch(&format!("frame-{}", protocol.name()));
        assert_eq!(run_on(2, &config, &dir, &mut Silent), 3);
        let analysis = softshear::analyse_run(&dir, &Default::default()).unwrap();
        assert_eq!(analysis.protocol, protocol);
        let store = RunDir::new(&dir);
        let w = PI / 12.0;
        let bins = |rel: &dyn Fn(f64) -> f64, contacts: &[ContactRecord]| {
            let mut counts = vec![0u64; 12];
            for c in contacts {
                let a = rel(c.branch.y.atan2(c.branch.x));
                let bin = ((a + 0.5 * w).rem_euclid(PI) / w).floor() as usize;
                counts[bin.min(11)] += 1;
            }
            counts
        };
        for (k, state) in analysis.states.iter().enumerate() {
            let sys = store.load_state(k).unwrap().system().unwrap();
            let contacts = sys.contacts();
            let theta = sys.stress().major_axis;
            let from_y = bins(&|a| a - FRAC_PI_2, &contacts);
            let from_stress = bins(&|a| a - theta, &contacts);
            let (expected, axis) = match protocol {
                ShearProtocol::PureShear => (&from_y, 90.0),
                _ => (&from_stress, -45.0),
            };
            assert_eq!(
                &state.p_alpha.counts,
                expected,
                "{} state {k}",
                protocol.name()
            );
            assert_ne!(from_y, from_stress, "the frames differ");
            let rotation = (theta.to_degrees() - axis + 90.0).rem_euclid(180.0) - 90.0;
            assert!((state.axis_rotation_deg - rotation).abs() < 1e-9);
        }
        let summary = softshear::tables::summary(&analysis);
        assert_eq!(summary.protocol, protocol);
        let json = serde_json::to_string(&summary).unwrap();
        assert_eq!(
            json.contains("\"protocol\":\"simple-shear\""),
            protocol != ShearProtocol::PureShear
        );
        assert_eq!(
            json.contains("protocol"),
            protocol != ShearProtocol::PureShear
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// `shear.protocol` in configuration files: left out of the JSON for pure
/// shear (so the identity of every pure-shear run is that of before it
/// existed), written and read back for simple shear, read from TOML, an
/// unknown protocol named with the known ones; γ_max ≥ 1 is a pure-shear
/// limit (a = √(1 + γ²) − γ) that simple shear, with its flips, has not.
#[test]
fn configuration_files_name_the_protocol_only_when_not_pure_shear() {
    let plain = RunConfig::default();
    let json = serde_json::to_string(&plain).unwrap();
    assert!(!json.contains("protocol"), "{json}");
    let sheared = simple(plain);
    assert_ne!(sheared.identity(), plain.identity());
    let text = serde_json::to_string(&sheared).unwrap();
    assert!(
        text.contains(r#""shear":{"protocol":"simple-shear","#),
        "{text}"
    );
    assert_eq!(serde_json::from_str::<RunConfig>(&text).unwrap(), sheared);
    assert_eq!(
        serde_json::from_str::<RunConfig>(
            &json.replace(r#""shear":{"#, r#""shear":{"protocol":"pure-shear","#)
        )
        .unwrap(),
        plain
    );
    let dir = scratch("config-files");
    std::fs::create_dir_all(&dir).unwrap();
    let read = |name: &str, body: &str| {
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        RunConfig::from_file(&path)
    };
    let c = read("simple.toml", "[shear]\nprotocol = \"simple-shear\"\n").unwrap();
    assert_eq!(c, sheared);
    let e = read("bad.toml", "[shear]\nprotocol = \"triaxial\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("triaxial") && e.contains("simple-shear"), "{e}");
    // The biaxial test by its bare name has its defaults.
    let c = read("biaxial.toml", "[shear]\nprotocol = \"biaxial\"\n").unwrap();
    assert_eq!(c.shear.protocol, softshear::ShearProtocol::BIAXIAL);
    let e = read("far.toml", "[shear]\ngamma_max = 1.5\ndgamma = 0.1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("gamma_max"), "{e}");
    let c = read(
        "far-simple.toml",
        "[shear]\nprotocol = \"simple-shear\"\ngamma_max = 1.5\ndgamma = 0.1\n",
    )
    .unwrap();
    assert_eq!(c.shear.steps(), 15);
    std::fs::remove_dir_all(&dir).unwrap();
}
