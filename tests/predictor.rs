//! The shear predictor (`shear.predictor`, `softshear::predictor`) on small
//! runs: a predicted run interrupted and resumed equals the uninterrupted
//! run bit for bit, on one thread as on two; it differs from the run
//! without a predictor from the first predicted step on; its snapshots and
//! configuration files carry the predictor, and runs without one keep the
//! files and identities they had before it existed. The runs are of every
//! shear protocol (the predictor takes each protocol's affine map).

mod common;

use std::path::Path;

use common::{files, run_on};
use test_support::scratch;

use softshear::predictor::Predictor;
use softshear::store::{RunDir, ShearRecord, Snapshot};
use softshear::{Control, Observer, RunConfig, ShearProtocol, Silent, run};

/// Every shear protocol.
const PROTOCOLS: [ShearProtocol; 2] = [ShearProtocol::PureShear, ShearProtocol::SimpleShear];

fn predicted(protocol: ShearProtocol) -> RunConfig {
    let mut c = RunConfig::default();
    c.shear.protocol = protocol;
    c.packing.n = 250;
    c.packing.seed = 11;
    c.shear.gamma_max = 0.005;
    c.shear.dgamma = 1e-3;
    c.shear.predictor = Some(Predictor::default());
    c
}

fn assert_same_files(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(
        fa.iter().map(|f| &f.0).collect::<Vec<_>>(),
        fb.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (x, y) in fa.iter().zip(&fb) {
        assert!(x.1 == y.1, "{} differs", x.0);
    }
}

/// Stops after the given number of stored shear states (the state 0 of a
/// compression counts, though a run never stops there).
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

/// The physics of every stored state (cell, disks, springs, log).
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
fn a_predicted_run_resumed_equals_the_uninterrupted_run_on_any_threads() {
    for protocol in PROTOCOLS {
        predicted_run_resumed(protocol);
    }
}

fn predicted_run_resumed(protocol: ShearProtocol) {
    let config = predicted(protocol);
    let tmp = |name: &str| scratch(&format!("{name}-{}", protocol.name()));
    let whole = tmp("whole");
    assert_eq!(run_on(2, &config, &whole, &mut Silent), 6);
    // Stopped after state 1 (the first predicted step, 2, then reads
    // states 0 and 1 back from the store), after state 2 (step 3 reads
    // states 1 and 2 back), then finished on one thread.
    let parts = tmp("parts");
    assert_eq!(run_on(2, &config, &parts, &mut StopAfter(2)), 2);
    assert_eq!(run_on(1, &config, &parts, &mut StopAfter(1)), 3);
    assert_eq!(run_on(1, &config, &parts, &mut Silent), 6);
    assert_same_files(&whole, &parts);
    // The whole run on one thread.
    let one = tmp("one-thread");
    run_on(1, &config, &one, &mut Silent);
    assert_same_files(&whole, &one);

    // The predictor acts from step 2 on: the run without it has the same
    // states 0 and 1, and other states after them.
    let plain = tmp("plain");
    let mut off = config;
    off.shear.predictor = None;
    run_on(2, &off, &plain, &mut Silent);
    let (p, q) = (states(&whole), states(&plain));
    assert_eq!(p[..2], q[..2]);
    assert!(
        (2..p.len()).all(|k| p[k] != q[k]),
        "the predictor changed nothing"
    );
    // Neither run resumes as the other.
    for (dir, other) in [(&plain, &config), (&whole, &off)] {
        let e = run(other, dir, &mut Silent).unwrap_err().to_string();
        assert!(e.contains("shear.predictor"), "{e}");
    }
    for dir in [whole, parts, one, plain] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn a_predictor_of_scale_zero_is_the_run_without_predictor() {
    for protocol in PROTOCOLS {
        scale_zero(protocol);
    }
}

fn scale_zero(protocol: ShearProtocol) {
    // Scale 0 only adds an evaluation at the affinely mapped state, which
    // the relaxation's first evaluation repeats without changing a bit.
    let tmp = |name: &str| scratch(&format!("{name}-{}", protocol.name()));
    let mut zero = predicted(protocol);
    zero.shear.predictor = Some(Predictor {
        scale: 0.0,
        max_displacement: None,
    });
    let mut off = zero;
    off.shear.predictor = None;
    let (a, b) = (scratch("scale-zero"), scratch("scale-off"));
    run_on(2, &zero, &a, &mut Silent);
    run_on(2, &off, &b, &mut Silent);
    assert_eq!(states(&a), states(&b));
    // A gate that no step passes predicts nothing either.
    let mut gated = predicted(protocol);
    gated.shear.predictor = Some(Predictor {
        scale: 1.0,
        max_displacement: Some(1e-12),
    });
    let c = tmp("gated-shut");
    run_on(2, &gated, &c, &mut Silent);
    assert_eq!(states(&c), states(&b));
    for dir in [a, b, c] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn snapshots_carry_the_predictor_after_the_old_layout() {
    for protocol in PROTOCOLS {
        snapshots_carry_the_predictor(protocol);
    }
}

fn snapshots_carry_the_predictor(protocol: ShearProtocol) {
    let config = predicted(protocol);
    let dir = scratch(&format!("snapshot-{}", protocol.name()));
    let mut stop = StopAfter(3);
    run_on(2, &config, &dir, &mut stop);
    let path = RunDir::new(&dir).state_path(2);
    let bytes = std::fs::read(&path).unwrap();
    let snap = Snapshot::from_bytes(&bytes, &path).unwrap();
    assert_eq!(snap.config, config);
    assert_eq!(snap.to_bytes(), bytes);

    // Without the predictor the payload is the same snapshot minus the
    // predictor's bytes: scale (8), the option's tag (1), at its end, or
    // for simple shear before the protocol's extension (the extension tag,
    // 8, its variant index and the protocol's, 1 each).
    let mut plain = snap.clone();
    plain.config.shear.predictor = None;
    let plain_bytes = plain.to_bytes();
    const HEADER: usize = softshear::store::snapshot::HEADER_LEN;
    let after = match protocol {
        ShearProtocol::PureShear => 0,
        _ => 10,
    };
    let at = bytes.len() - after - 9;
    let without_predictor = [&bytes[..at], &bytes[at + 9..]].concat();
    assert_eq!(bytes.len() - plain_bytes.len(), 9);
    assert_eq!(plain_bytes[HEADER..], without_predictor[HEADER..]);
    assert_eq!(Snapshot::from_bytes(&plain_bytes, &path).unwrap(), plain);

    // The predicted state with its predictor cut off (header repaired) is
    // a state of another configuration: refused.
    let mut cut = without_predictor;
    let payload = (cut.len() - HEADER) as u64;
    cut[20..28].copy_from_slice(&payload.to_le_bytes());
    let sum = xxhash_rust::xxh3::xxh3_64(&cut[HEADER..]);
    cut[28..36].copy_from_slice(&sum.to_le_bytes());
    let e = Snapshot::from_bytes(&cut, &path).unwrap_err().to_string();
    assert!(e.contains("not the one its header names"), "{e}");
    // Bytes after the predictor are refused too.
    let mut long = bytes.clone();
    long.push(0);
    let payload = (long.len() - HEADER) as u64;
    long[20..28].copy_from_slice(&payload.to_le_bytes());
    let sum = xxhash_rust::xxh3::xxh3_64(&long[HEADER..]);
    long[28..36].copy_from_slice(&sum.to_le_bytes());
    let e = Snapshot::from_bytes(&long, &path).unwrap_err().to_string();
    assert!(e.contains("not an extension"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn configuration_files_name_the_predictor_only_when_set() {
    let plain = RunConfig::default();
    let json = serde_json::to_string(&plain).unwrap();
    assert!(!json.contains("predictor"), "{json}");
    let mut with = plain;
    with.shear.predictor = Some(Predictor {
        scale: 0.5,
        max_displacement: Some(0.1),
    });
    assert_ne!(with.identity(), plain.identity());
    let text = serde_json::to_string(&with).unwrap();
    assert_eq!(serde_json::from_str::<RunConfig>(&text).unwrap(), with);

    let dir = scratch("files");
    std::fs::create_dir_all(&dir).unwrap();
    let read = |name: &str, body: &str| {
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        RunConfig::from_file(&path)
    };
    let c = read("on.toml", "[shear.predictor]\nscale = 0.5\n").unwrap();
    assert_eq!(
        c.shear.predictor,
        Some(Predictor {
            scale: 0.5,
            max_displacement: None
        })
    );
    let c = read("off.toml", "[shear]\npredictor = \"off\"\n").unwrap();
    assert_eq!(c, plain);
    let c = read("null.json", r#"{"shear": {"predictor": null}}"#).unwrap();
    assert_eq!(c, plain);
    let e = read("typo.toml", "[shear.predictor]\nscal = 0.5\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `scal`"), "{e}");
    let e = read("word.toml", "[shear]\npredictor = \"on\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"off\" or a table"), "{e}");
    let e = read("bad.toml", "[shear.predictor]\nscale = -1.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("predictor.scale"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
