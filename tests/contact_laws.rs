//! The contact law as a configuration choice: a Hertz–Mindlin protocol run
//! reaches force balance in every stored state (checked from the contact
//! list with the law's own formula), the linear law's configurations keep
//! their JSON and identity, sweeps can name `contact.law`, and a
//! compression can leave the rolling resistance out.

use softshear::dem_core::{ContactLaw, Vector};
use softshear::store::RunDir;
use softshear::sweep::SweepSpec;
use softshear::{RunConfig, Silent, run};
use test_support::scratch;

#[test]
fn a_hertz_mindlin_run_is_in_force_balance_in_every_state() {
    let mut config = RunConfig::default();
    config.contact.law = ContactLaw::HertzMindlin;
    config.packing.n = 300;
    config.packing.seed = 3;
    config.shear.gamma_max = 0.006;
    config.shear.dgamma = 1e-3;
    let dir = scratch("hertz");
    let n = run(&config, &dir, &mut Silent).unwrap();
    assert_eq!(n, config.shear.steps() + 1);
    let store = RunDir::new(&dir);
    let mut ratios = Vec::new();
    for k in 0..n {
        let s = store.load_state(k).unwrap();
        let sys = s.system().unwrap();
        assert_eq!(sys.params().law, ContactLaw::HertzMindlin);
        let radii = sys.particles().radii();
        let mut net = vec![Vector::ZERO; radii.len()];
        let mut torque = vec![0.0; radii.len()];
        let contacts = sys.contacts();
        let mean_fn = contacts.iter().map(|c| c.fn_).sum::<f64>() / contacts.len() as f64;
        for c in &contacts {
            let (i, j) = (c.i as usize, c.j as usize);
            let reduced = radii[i] * radii[j] / (radii[i] + radii[j]);
            let a = (reduced * c.overlap).sqrt();
            // Hertz's normal force, and Mindlin's spring below its cap.
            assert!((c.fn_ - config.contact.kn * a * c.overlap).abs() <= 1e-12 * c.fn_);
            let ft = -config.contact.kt() * a * c.xi;
            assert!(c.ft.abs() <= 0.5 * c.fn_ * (1.0 + 1e-12));
            if !c.sliding {
                assert!((c.ft - ft).abs() <= 1e-12 * c.fn_, "state {k}");
            }
            let f = c.force();
            net[i] += f;
            net[j] -= f;
            torque[i] -= (radii[i] - c.overlap / 2.0) * c.ft;
            torque[j] -= (radii[j] - c.overlap / 2.0) * c.ft;
        }
        let tol = config.relaxer.tolerance() * mean_fn * (1.0 + 1e-6);
        for d in 0..radii.len() {
            assert!(
                net[d].length() <= tol,
                "state {k}, disk {d}: |F| = {}",
                net[d].length()
            );
            assert!(
                torque[d].abs() / radii[d] <= tol,
                "state {k}, disk {d}: torque"
            );
        }
        ratios.push(sys.stress().ratio());
    }
    // Shear builds a stress anisotropy.
    assert!(ratios[n - 1] > ratios[0] + 0.02, "τ/p: {ratios:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_linear_law_is_left_out_of_the_json_and_the_identity() {
    let linear = RunConfig::default();
    let json = serde_json::to_string(&linear).unwrap();
    assert!(!json.contains("\"law\""), "{json}");
    let mut hertz = linear;
    hertz.contact.law = ContactLaw::HertzMindlin;
    let json = serde_json::to_string(&hertz).unwrap();
    assert!(json.contains("\"law\":\"hertz-mindlin\""), "{json}");
    assert_ne!(hertz.identity(), linear.identity());
    let back: RunConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, hertz);
}

#[test]
fn a_sweep_can_compare_the_laws() {
    let spec: SweepSpec = toml::from_str(
        "seeds = [1]\n[[axes]]\nfield = \"contact.law\"\nvalues = [\"linear\", \"hertz-mindlin\"]\n",
    )
    .unwrap();
    let runs = spec.expand("laws.toml".as_ref()).unwrap();
    let laws: Vec<ContactLaw> = runs.iter().map(|r| r.config.contact.law).collect();
    assert_eq!(laws, [ContactLaw::Linear, ContactLaw::HertzMindlin]);
    let mut default = RunConfig::default();
    default.packing.seed = 1;
    assert_eq!(runs[0].config.identity(), default.identity());
    // Rolling resistance as an axis: its tables.
    let rolling: SweepSpec = toml::from_str(
        "[[axes]]\nfield = \"contact.rolling\"\n\
         values = [{ kr_ratio = 0.25, mu_r = 0.05 }, { kr_ratio = 0.5, mu_r = 0.1 }]\n",
    )
    .unwrap();
    let runs = rolling.expand("rolling.toml".as_ref()).unwrap();
    let got: Vec<_> = runs.iter().map(|r| r.config.contact.rolling).collect();
    assert_eq!(
        got,
        [
            Some(softshear::dem_core::RollingResistance {
                kr_ratio: 0.25,
                mu_r: 0.05
            }),
            Some(softshear::dem_core::RollingResistance {
                kr_ratio: 0.5,
                mu_r: 0.1
            }),
        ]
    );
    let bad: SweepSpec =
        toml::from_str("[[axes]]\nfield = \"contact.law\"\nvalues = [\"hooke\"]\n").unwrap();
    let e = bad.expand("bad.toml".as_ref()).unwrap_err().to_string();
    assert!(e.contains("hooke"), "{e}");
}

#[test]
fn states_of_a_hertz_mindlin_run_with_a_predictor_read_back_whole() {
    let mut config = RunConfig::default();
    config.contact.law = ContactLaw::HertzMindlin;
    config.packing.n = 120;
    config.shear.gamma_max = 0.002;
    config.shear.predictor = Some(softshear::predictor::Predictor::default());
    let dir = scratch("tails");
    let n = run(&config, &dir, &mut Silent).unwrap();
    let store = RunDir::new(&dir);
    for k in 0..n {
        let s = store.load_state(k).unwrap();
        assert_eq!(s.config, config, "state {k}");
    }
    // Without the law's extension the payload is another configuration's:
    // the file is rejected, not read as a linear run.
    let path = dir.join("states/state_0000.bin");
    let bytes = std::fs::read(&path).unwrap();
    let snap = softshear::store::Snapshot::from_bytes(&bytes, &path).unwrap();
    let mut linear = snap.clone();
    linear.config.contact.law = ContactLaw::Linear;
    let mut forged = linear.to_bytes();
    forged[12..20].copy_from_slice(&config.identity().to_le_bytes());
    let e = softshear::store::Snapshot::from_bytes(&forged, &path).unwrap_err();
    assert!(
        e.to_string().contains("checksum") || e.to_string().contains("header"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_with_rolling_resistance_balances_its_rolling_torques_and_reads_back_whole() {
    let mut config = RunConfig::default();
    config.contact.rolling = Some(softshear::dem_core::RollingResistance {
        kr_ratio: 0.25,
        mu_r: 0.05,
    });
    config.packing.n = 300;
    config.packing.seed = 5;
    config.shear.gamma_max = 0.004;
    config.shear.dgamma = 1e-3;
    let dir = scratch("rolling");
    let n = run(&config, &dir, &mut Silent).unwrap();
    let store = RunDir::new(&dir);
    let s = store.load_state(n - 1).unwrap();
    assert_eq!(s.config, config);
    let sys = s.system().unwrap();
    let radii = sys.particles().radii();
    let contacts = sys.contacts();
    // The rolling springs survived the file, and some are at their cap.
    let loaded = contacts.iter().filter(|c| c.xi_roll != 0.0).count();
    assert!(
        loaded > contacts.len() / 2,
        "{loaded} of {}",
        contacts.len()
    );
    let capped = contacts
        .iter()
        .filter(|c| {
            let (ri, rj) = (radii[c.i as usize], radii[c.j as usize]);
            let cap = ri * rj / (ri + rj) * 0.05 * c.fn_;
            (c.rolling_torque.abs() - cap).abs() <= 1e-9 * cap
        })
        .count();
    assert!(capped > 0, "no contact at the rolling cap");
    // Torque balance on every disk, tangential and rolling torques together.
    let mut torque = vec![0.0; radii.len()];
    let mean_fn = contacts.iter().map(|c| c.fn_).sum::<f64>() / contacts.len() as f64;
    for c in &contacts {
        let (i, j) = (c.i as usize, c.j as usize);
        torque[i] += -(radii[i] - c.overlap / 2.0) * c.ft + c.rolling_torque;
        torque[j] += -(radii[j] - c.overlap / 2.0) * c.ft - c.rolling_torque;
    }
    let tol = config.relaxer.tolerance() * mean_fn * (1.0 + 1e-6);
    for (d, t) in torque.iter().enumerate() {
        assert!(t.abs() / radii[d] <= tol, "disk {d}: torque {t}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_compression_without_rolling_resistance_switches_it_on_for_the_shear() {
    let rolling = Some(softshear::dem_core::RollingResistance {
        kr_ratio: 0.25,
        mu_r: 0.05,
    });
    let mut plain = RunConfig::default();
    plain.packing.n = 300;
    plain.packing.seed = 5;
    plain.shear.gamma_max = 0.002;
    plain.shear.dgamma = 1e-3;
    let mut config = plain;
    config.contact.rolling = rolling;
    config.compression.rolling = false;
    // Left out of the JSON at its default, named when off.
    let json = |c: &RunConfig| serde_json::to_value(c).unwrap()["compression"].to_string();
    assert!(!json(&plain).contains("rolling"), "{}", json(&plain));
    assert!(
        json(&config).contains("\"rolling\":false"),
        "{}",
        json(&config)
    );
    let back: RunConfig = serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
    assert_eq!(back, config);
    assert_eq!(config.compression_contact().rolling, None);
    // Without rolling resistance there is nothing to leave out.
    let mut pointless = plain;
    pointless.compression.rolling = false;
    let e = pointless.validate().unwrap_err().to_string();
    assert!(e.contains("compression.rolling"), "{e}");

    let (dir, plain_dir) = (
        scratch("compress-without-rolling"),
        scratch("compress-plain"),
    );
    let n = run(&config, &dir, &mut Silent).unwrap();
    run(&plain, &plain_dir, &mut Silent).unwrap();
    let (store, plain_store) = (RunDir::new(&dir), RunDir::new(&plain_dir));
    // State 0 is the packing the law without rolling resistance compresses
    // to, bit for bit, with every rolling spring at zero and the shear's law.
    let s0 = store.load_state(0).unwrap();
    let p0 = plain_store.load_state(0).unwrap();
    assert_eq!(s0.config, config);
    assert_eq!(s0.particles.positions(), p0.particles.positions());
    assert_eq!(s0.particles.angles(), p0.particles.angles());
    assert!(s0.history.iter().all(|h| h.xi_roll == 0.0));
    assert_eq!(s0.system().unwrap().params().rolling, rolling);
    // The shear loads the rolling springs.
    let last = store.load_state(n - 1).unwrap().system().unwrap();
    let contacts = last.contacts();
    let loaded = contacts.iter().filter(|c| c.xi_roll != 0.0).count();
    assert!(
        loaded > contacts.len() / 2,
        "{loaded} of {}",
        contacts.len()
    );
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&plain_dir).unwrap();
}

#[test]
fn a_failed_compression_with_rolling_resistance_names_the_way_around_it() {
    let mut config = RunConfig::default();
    config.packing.n = 300;
    config.contact.rolling = Some(softshear::dem_core::RollingResistance {
        kr_ratio: 0.25,
        mu_r: 0.05,
    });
    // Too few iterations for any jammed compression step.
    let softshear::RelaxerChoice::Fire(fire) = &mut config.relaxer else {
        unreachable!("FIRE is the default relaxer")
    };
    fire.max_iterations = 20;
    let hint = "--compress-without-rolling";
    let dir = scratch("rolling-hint");
    let e = run(&config, &dir, &mut Silent).unwrap_err().to_string();
    assert!(e.contains("compression step") && e.contains(hint), "{e}");
    config.contact.rolling = None;
    let _ = std::fs::remove_dir_all(&dir);
    let e = run(&config, &dir, &mut Silent).unwrap_err().to_string();
    assert!(e.contains("compression step") && !e.contains(hint), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
