//! A run directory is a checked unit: a cut, edited or deleted log is
//! rebuilt from the states, a corrupt, foreign or missing state is moved
//! aside and recomputed bit for bit, a second process is locked out, and
//! the states of another configuration are refused: for every shear
//! protocol (each test runs them all on its own reference run).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use softshear::store::audit::IntegrityEvent;
use softshear::store::{LockState, SnapshotHeader};
use softshear::store::{RunDir, Snapshot};
use softshear::{Error, Observer, RunConfig, ShearProtocol, Silent, run};
use test_support::scratch;

/// Every shear protocol.
const PROTOCOLS: [ShearProtocol; 3] = [
    ShearProtocol::PureShear,
    ShearProtocol::SimpleShear,
    ShearProtocol::BIAXIAL,
];

fn small(protocol: ShearProtocol) -> RunConfig {
    let mut c = RunConfig::default();
    c.packing.n = 300;
    c.packing.seed = 3;
    c.shear.protocol = protocol;
    c.shear.gamma_max = 0.002;
    c
}

/// Every file under `dir` but the lock and the quarantine, by relative path.
fn contents(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    test_support::dir_contents(dir, |rel| {
        rel == Path::new("run.lock") || rel.starts_with("quarantine")
    })
}

/// An observer that keeps the integrity events.
#[derive(Default)]
struct Events(Vec<IntegrityEvent>);
impl Observer for Events {
    fn integrity(&mut self, e: &IntegrityEvent) {
        self.0.push(e.clone());
    }
}

/// The reference: one uninterrupted run of [`small`] per protocol, computed
/// once.
fn reference(protocol: ShearProtocol) -> &'static BTreeMap<PathBuf, Vec<u8>> {
    type Files = std::sync::OnceLock<BTreeMap<PathBuf, Vec<u8>>>;
    static REF: [Files; 3] = [Files::new(), Files::new(), Files::new()];
    let at = PROTOCOLS.iter().position(|&p| p == protocol).unwrap();
    REF[at].get_or_init(|| {
        let dir = scratch(&format!("reference-{}", protocol.name()));
        assert_eq!(run(&small(protocol), &dir, &mut Silent).unwrap(), 5);
        let c = contents(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        c
    })
}

fn copy_reference(protocol: ShearProtocol, name: &str) -> PathBuf {
    let dir = scratch(&format!("{name}-{}", protocol.name()));
    for (rel, bytes) in reference(protocol) {
        let p = dir.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
    dir
}

/// Runs again and returns the events.
fn rerun(protocol: ShearProtocol, dir: &Path) -> Vec<IntegrityEvent> {
    let mut ev = Events::default();
    assert_eq!(run(&small(protocol), dir, &mut ev).unwrap(), 5);
    ev.0
}

#[test]
fn cut_edited_and_deleted_logs_are_rebuilt_from_the_states() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "logs");
        let shear = dir.join("shear.csv");
        let text = std::fs::read_to_string(&shear).unwrap();
        let cut: Vec<&str> = text.lines().collect();
        std::fs::write(&shear, cut[..cut.len() - 1].join("\n") + "\n").unwrap();
        std::fs::remove_file(dir.join("compression.csv")).unwrap();
        std::fs::write(dir.join("states/state_0004.bin.tmp"), b"half a write").unwrap();
        std::fs::write(dir.join("shear.csv.tmp"), b"half a write").unwrap();
        let ev = rerun(protocol, &dir);
        assert_eq!(contents(&dir), *reference(protocol));
        let rewrote = ev
            .iter()
            .filter(|e| matches!(e, IntegrityEvent::RewroteLog(_)))
            .count();
        let removed = ev
            .iter()
            .filter(|e| matches!(e, IntegrityEvent::RemovedTemporary(_)))
            .count();
        assert_eq!((rewrote, removed), (2, 2), "{ev:?}");
        // An edited value is rewritten too.
        std::fs::write(&shear, text.replacen("0.", "9.", 1)).unwrap();
        assert_eq!(rerun(protocol, &dir).len(), 1);
        assert_eq!(contents(&dir), *reference(protocol));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_flipped_bit_in_a_state_is_detected_quarantined_and_recomputed_exactly() {
    for protocol in PROTOCOLS {
        for (name, at) in [("first", 0usize), ("middle", 2), ("last", 4)] {
            let dir = copy_reference(protocol, &format!("bitflip-{name}"));
            let path = dir.join(format!("states/state_{at:04}.bin"));
            let mut bytes = std::fs::read(&path).unwrap();
            let k = bytes.len() / 2 + 17 * at;
            bytes[k] ^= 0x10;
            std::fs::write(&path, &bytes).unwrap();
            let e = Snapshot::load(&path).unwrap_err().to_string();
            assert!(e.contains("checksum mismatch"), "{e}");
            let ev = rerun(protocol, &dir);
            let quarantined: Vec<_> = ev
                .iter()
                .filter_map(|e| match e {
                    IntegrityEvent::Quarantined { file, .. } => Some(file.clone()),
                    _ => None,
                })
                .collect();
            // The corrupt state and every state after it.
            assert_eq!(quarantined.len(), 5 - at, "{ev:?}");
            assert_eq!(quarantined[0], path);
            assert_eq!(contents(&dir), *reference(protocol), "{name}");
            let why =
                std::fs::read_to_string(dir.join(format!("quarantine/state_{at:04}.bin.reason")))
                    .unwrap();
            assert!(why.contains("checksum"), "{why}");
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}

#[test]
fn a_nan_or_huge_position_written_into_a_state_is_rejected() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "nan");
        let path = dir.join("states/state_0003.bin");
        let good = Snapshot::load(&path).unwrap();
        for bad in [f64::NAN, 1e300] {
            let mut snap = good.clone();
            snap.particles.positions_mut()[7].x = bad;
            // Re-encoded with a valid checksum: only the content check can tell.
            std::fs::write(&path, snap.to_bytes()).unwrap();
            let e = Snapshot::load(&path).unwrap_err().to_string();
            assert!(e.contains("state_0003.bin"), "{e}");
            assert!(e.contains("invalid"), "{e}");
        }
        // Without its checksum fixed, the edit is a checksum mismatch.
        let mut bytes = good.to_bytes();
        let at = bytes.len() - 200;
        bytes[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        assert!(
            Snapshot::load(&path)
                .unwrap_err()
                .to_string()
                .contains("checksum")
        );
        rerun(protocol, &dir);
        assert_eq!(contents(&dir), *reference(protocol));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_corrupt_compression_checkpoint_is_recomputed() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "compression");
        // An interrupted run: the compression is stored, no shear state yet.
        std::fs::remove_dir_all(dir.join("states")).unwrap();
        let ckpt = dir.join("compression.bin");
        let mut bytes = std::fs::read(&ckpt).unwrap();
        bytes.truncate(bytes.len() - 100);
        std::fs::write(&ckpt, &bytes).unwrap();
        let ev = rerun(protocol, &dir);
        assert!(
        ev.iter().any(|e| matches!(e, IntegrityEvent::Quarantined { reason, .. } if reason.contains("truncated"))),
        "{ev:?}"
    );
        assert_eq!(contents(&dir), *reference(protocol));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn gaps_are_recomputed_and_an_analysis_refuses_them() {
    for protocol in PROTOCOLS {
        for missing in [0usize, 2] {
            let dir = copy_reference(protocol, &format!("gap-{missing}"));
            std::fs::remove_file(dir.join(format!("states/state_{missing:04}.bin"))).unwrap();
            let e = softshear::analyse_run(&dir, &Default::default())
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("state_{missing:04}.bin")) && e.contains("missing"),
                "{e}"
            );
            let ev = rerun(protocol, &dir);
            let quarantined = ev
                .iter()
                .filter(|e| matches!(e, IntegrityEvent::Quarantined { .. }))
                .count();
            assert_eq!(quarantined, 4 - missing, "{ev:?}");
            assert_eq!(contents(&dir), *reference(protocol));
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}

#[test]
fn a_state_of_another_configuration_is_quarantined_and_analyses_refuse_it() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "foreign");
        let other_dir = scratch("foreign-other");
        let mut other = small(protocol);
        other.packing.seed = 4;
        run(&other, &other_dir, &mut Silent).unwrap();
        std::fs::copy(
            other_dir.join("states/state_0003.bin"),
            dir.join("states/state_0003.bin"),
        )
        .unwrap();
        let e = softshear::analyse_run(&dir, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("state_0003.bin") && e.contains("another configuration"),
            "{e}"
        );
        let ev = rerun(protocol, &dir);
        assert!(
            matches!(&ev[0], IntegrityEvent::Quarantined { reason, .. } if reason.contains("another configuration")),
            "{ev:?}"
        );
        assert_eq!(contents(&dir), *reference(protocol));
        std::fs::remove_dir_all(&dir).unwrap();
        std::fs::remove_dir_all(&other_dir).unwrap();
    }
}

#[test]
fn a_deleted_config_does_not_let_another_configuration_continue_the_states() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "config");
        // An unfinished run of μ = 0.5 ...
        std::fs::remove_file(dir.join("states/state_0004.bin")).unwrap();
        std::fs::remove_file(dir.join("config.json")).unwrap();
        // ... continued with μ = 0.3: refused, naming the field.
        let mut c = small(protocol);
        c.contact.mu = 0.3;
        match run(&c, &dir, &mut Silent) {
            Err(Error::ConfigMismatch { what, .. }) => {
                assert!(what.contains("mu") && what.contains("0.5"), "{what}")
            }
            other => panic!("expected a configuration mismatch, got {other:?}"),
        }
        assert!(!dir.join("states/state_0004.bin").exists());
        // The right configuration restores config.json and finishes the run.
        rerun(protocol, &dir);
        assert_eq!(contents(&dir), *reference(protocol));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_second_process_is_locked_out_naming_the_holder() {
    let dir = scratch("lock");
    let store = RunDir::new(&dir);
    assert_eq!(store.lock_state(), LockState::Free);
    let held = store.lock().unwrap();
    match store.lock_state() {
        LockState::Held(Some(h)) => assert_eq!(h.pid, std::process::id()),
        other => panic!("{other:?}"),
    }
    // A second lock (its own open file description: as another process) fails.
    let e = run(&small(ShearProtocol::PureShear), &dir, &mut Silent).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, Error::Locked { .. }), "{text}");
    assert!(
        text.contains(&format!("pid {}", std::process::id())),
        "{text}"
    );
    drop(held);
    assert_eq!(store.lock_state(), LockState::Free);
    // A killed holder leaves its name in the file, but not the lock.
    std::fs::write(
        store.lock_path(),
        r#"{"host":"elsewhere","pid":4242,"since":1,"slurm_job":null}"#,
    )
    .unwrap();
    assert!(matches!(store.lock_state(), LockState::Stale(h) if h.pid == 4242));
    let relock = store.lock().unwrap();
    drop(relock);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn headers_name_the_configuration_and_catch_truncation_and_appending() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "header");
        let path = dir.join("states/state_0001.bin");
        let bytes = std::fs::read(&path).unwrap();
        let h = SnapshotHeader::read(&bytes, &path).unwrap();
        assert_eq!(h.config_identity, small(protocol).identity());
        let mut longer = bytes.clone();
        longer.push(0);
        let e = SnapshotHeader::read(&longer, &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("appended"), "{e}");
        let e = SnapshotHeader::read(&bytes[..20], &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
        let e = SnapshotHeader::read(b"not a snapshot at all, really", &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("magic"), "{e}");

        // The header alone (what an analysis checks across its states) agrees
        // with the full read, catches what needs no payload, and leaves the
        // checksum to the load.
        assert_eq!(SnapshotHeader::peek_file(&path).unwrap(), h);
        let write = |name: &str, b: &[u8]| {
            let p = dir.join(name);
            std::fs::write(&p, b).unwrap();
            p
        };
        let e = SnapshotHeader::peek_file(&write("longer.bin", &longer)).unwrap_err();
        assert!(e.to_string().contains("appended"), "{e}");
        let e = SnapshotHeader::peek_file(&write("short.bin", &bytes[..20])).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 1;
        let p = write("flipped.bin", &flipped);
        assert_eq!(SnapshotHeader::peek_file(&p).unwrap(), h);
        let e = SnapshotHeader::read_file(&p).unwrap_err();
        assert!(e.to_string().contains("checksum"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn an_analysis_refuses_a_state_whose_payload_is_corrupt() {
    for protocol in PROTOCOLS {
        let dir = copy_reference(protocol, "corrupt-payload");
        let path = dir.join("states/state_0002.bin");
        let mut bytes = std::fs::read(&path).unwrap();
        let k = bytes.len() / 2;
        bytes[k] ^= 0x10;
        std::fs::write(&path, &bytes).unwrap();
        let e = softshear::analyse_run(&dir, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("state_0002") && e.contains("checksum"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// A simple-shear state carries its protocol after the snapshot, as an
/// extension (the tag `SSEXT` f8 ff 7f, the extension's variant index 3,
/// the protocol's index 1; `softshear::store::snapshot`): without it, with
/// pure shear or an unknown protocol in its place, or cut short, the file
/// is refused (resealed, so that the content check is what refuses it),
/// and a pure-shear state carries nothing there.
#[test]
fn the_protocol_after_a_snapshot_is_checked() {
    use softshear::store::snapshot::HEADER_LEN;
    const TAG: &[u8; 8] = b"SSEXT\xf8\xff\x7f";
    let path = Path::new("edited.bin");
    let pure = &reference(ShearProtocol::PureShear)[Path::new("states/state_0002.bin")];
    assert!(!pure.windows(8).any(|w| w == TAG));
    let simple = &reference(ShearProtocol::SimpleShear)[Path::new("states/state_0002.bin")];
    let snap = Snapshot::from_bytes(simple, path).unwrap();
    assert_eq!(snap.config, small(ShearProtocol::SimpleShear));
    // The extension ends the payload.
    let tail = simple.len() - TAG.len() - 2;
    assert_eq!(&simple[tail..tail + 8], TAG);
    assert_eq!(simple[simple.len() - 2..], [3, 1]);
    let reseal = |mut b: Vec<u8>| {
        let len = (b.len() - HEADER_LEN) as u64;
        let sum = xxhash_rust::xxh3::xxh3_64(&b[HEADER_LEN..]);
        b[20..28].copy_from_slice(&len.to_le_bytes());
        b[28..36].copy_from_slice(&sum.to_le_bytes());
        b
    };
    let error = |b: Vec<u8>| {
        Snapshot::from_bytes(&reseal(b), path)
            .unwrap_err()
            .to_string()
    };
    let e = error(simple[..tail].to_vec());
    assert!(e.contains("not the one its header names"), "{e}");
    let mut as_pure = simple.clone();
    *as_pure.last_mut().unwrap() = 0;
    let e = error(as_pure);
    assert!(e.contains("names pure shear"), "{e}");
    let mut unknown = simple.clone();
    *unknown.last_mut().unwrap() = 9;
    let e = error(unknown);
    assert!(e.contains("does not decode"), "{e}");
    let e = error(simple[..simple.len() - 1].to_vec());
    assert!(e.contains("does not decode"), "{e}");
    let mut longer = simple.clone();
    longer.push(0);
    let e = error(longer);
    assert!(e.contains("not an extension"), "{e}");
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    /// A valid snapshot's bytes, with the header rewritten to match an
    /// edited payload (so that the content checks, not the checksum, are
    /// what is tested).
    fn reseal(mut bytes: Vec<u8>) -> Vec<u8> {
        let header = softshear::store::snapshot::HEADER_LEN;
        let len = (bytes.len() - header) as u64;
        let sum = xxhash_rust::xxh3::xxh3_64(&bytes[header..]);
        bytes[20..28].copy_from_slice(&len.to_le_bytes());
        bytes[28..36].copy_from_slice(&sum.to_le_bytes());
        bytes
    }

    fn state_bytes(protocol: ShearProtocol) -> &'static Vec<u8> {
        &reference(protocol)[Path::new("states/state_0003.bin")]
    }

    #[derive(Debug, Clone)]
    enum Edit {
        Flip(usize, u8),
        Set(usize, u8),
        Insert(usize, u8),
        Delete(usize),
        /// Eight bytes replaced by a special f64 (NaN, inf, 1e300, -1, 0).
        Float(usize, usize),
    }

    fn edit() -> impl Strategy<Value = Edit> {
        prop_oneof![
            (any::<usize>(), 1u8..=255).prop_map(|(i, b)| Edit::Flip(i, b)),
            (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
            (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
            any::<usize>().prop_map(Edit::Delete),
            (any::<usize>(), 0usize..5).prop_map(|(i, k)| Edit::Float(i, k)),
        ]
    }

    fn apply(bytes: &mut Vec<u8>, e: &Edit) {
        let header = softshear::store::snapshot::HEADER_LEN;
        let at = |i: usize, n: usize| header + i % (n - header);
        match *e {
            Edit::Flip(i, b) => {
                let k = at(i, bytes.len());
                bytes[k] ^= b;
            }
            Edit::Set(i, b) => {
                let k = at(i, bytes.len());
                bytes[k] = b;
            }
            Edit::Insert(i, b) => {
                let k = at(i, bytes.len());
                bytes.insert(k, b);
            }
            Edit::Delete(i) => {
                let k = at(i, bytes.len());
                bytes.remove(k);
            }
            Edit::Float(i, k) => {
                let v = [f64::NAN, f64::INFINITY, 1e300, -1.0, 0.0][k];
                let p = at(i, bytes.len() - 8);
                bytes[p..p + 8].copy_from_slice(&v.to_le_bytes());
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Random edits of a valid snapshot, resealed: the reader returns a
        /// typed error or a snapshot that rebuilds into a system (or fails
        /// to, with a typed error) — it never panics.
        #[test]
        fn edited_snapshots_are_ok_or_typed_errors(
            edits in prop::collection::vec(edit(), 1..4),
            protocol in prop::sample::select(PROTOCOLS.to_vec()),
        ) {
            let state_bytes = || state_bytes(protocol);
            let mut bytes = state_bytes().clone();
            for e in &edits {
                apply(&mut bytes, e);
            }
            let path = Path::new("fuzzed.bin");
            if let Ok(snap) = Snapshot::from_bytes(&reseal(bytes.clone()), path)
                && let Ok(sys) = snap.system()
            {
                prop_assert!(sys.particles().positions().iter().all(|p| p.is_finite()));
            }
            // Unsealed, any edit of the payload is a checksum mismatch.
            if bytes.len() == state_bytes().len() && bytes != *state_bytes() {
                let e = Snapshot::from_bytes(&bytes, path).unwrap_err().to_string();
                prop_assert!(e.contains("checksum"), "{}", e);
            }
        }
    }
}

/// A file outside the run directory that no command may write.
fn victim(name: &str) -> PathBuf {
    let p = scratch(&format!("victim-{name}")).with_extension("txt");
    std::fs::write(&p, b"precious").unwrap();
    p
}

#[test]
fn a_run_lock_that_is_a_symbolic_or_hard_link_is_refused_and_its_target_untouched() {
    for name in ["symlink", "hardlink"] {
        let dir = scratch(&format!("locklink-{name}"));
        std::fs::create_dir_all(&dir).unwrap();
        let target = victim(&format!("lock-{name}"));
        let lock = dir.join("run.lock");
        match name {
            "symlink" => std::os::unix::fs::symlink(&target, &lock).unwrap(),
            _ => std::fs::hard_link(&target, &lock).unwrap(),
        }
        let e = run(&small(ShearProtocol::PureShear), &dir, &mut Silent)
            .unwrap_err()
            .to_string();
        assert!(e.contains("run.lock") && e.contains("link"), "{e}");
        assert_eq!(std::fs::read(&target).unwrap(), b"precious");
        assert_eq!(RunDir::new(&dir).lock_state(), LockState::Free);
        assert!(!dir.join("states").exists());
        std::fs::remove_dir_all(&dir).unwrap();
        std::fs::remove_file(&target).unwrap();
    }
}

#[test]
fn leftover_temporaries_that_are_links_are_removed_never_written_through() {
    let protocol = ShearProtocol::PureShear;
    let dir = copy_reference(protocol, "tmplinks");
    let target = victim("tmplinks");
    let export = dir.join("export").join("csv");
    let links = [
        dir.join("config.json.tmp"),
        dir.join("states/state_0004.bin.tmp"),
        dir.join("analysis/summary.json.tmp"),
        dir.join("analysis/stress.csv.tmp"),
        export.join("contacts_0001.csv.tmp"),
    ];
    for l in &links {
        std::fs::create_dir_all(l.parent().unwrap()).unwrap();
        std::os::unix::fs::symlink(&target, l).unwrap();
    }
    rerun(protocol, &dir);
    let analysis = softshear::analyse_run(&dir, &Default::default()).unwrap();
    softshear::write_results(&dir, &analysis).unwrap();
    softshear::export::export_run(&dir, None, softshear::export::ExportFormat::Csv, &export)
        .unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"precious");
    for l in &links {
        assert!(
            std::fs::symlink_metadata(l).is_err(),
            "{} is left",
            l.display()
        );
    }
    for f in [
        dir.join("analysis/summary.json"),
        export.join("contacts_0001.csv"),
    ] {
        let meta = std::fs::symlink_metadata(&f).unwrap();
        assert!(meta.is_file() && !meta.is_symlink(), "{}", f.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(&target).unwrap();
}

#[test]
fn swapped_or_overwritten_states_are_out_of_order_quarantined_and_recomputed() {
    for protocol in PROTOCOLS {
        for (name, from, to) in [("swapped", 1usize, 3usize), ("copied-over", 2, 4)] {
            let dir = copy_reference(protocol, &format!("order-{name}"));
            let state = |k: usize| dir.join(format!("states/state_{k:04}.bin"));
            let (a, b) = (
                std::fs::read(state(from)).unwrap(),
                std::fs::read(state(to)).unwrap(),
            );
            std::fs::write(state(to), &a).unwrap();
            if name == "swapped" {
                std::fs::write(state(from), &b).unwrap();
            }
            let ev = rerun(protocol, &dir);
            // The first file that does not hold its own state.
            let first = if name == "swapped" { from } else { to };
            assert!(
                ev.iter().any(|e| matches!(e, IntegrityEvent::Quarantined { file, reason, .. }
                    if file.ends_with(format!("state_{first:04}.bin")) && reason.contains("out of order"))),
                "{ev:?}"
            );
            assert_eq!(contents(&dir), *reference(protocol));
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}

#[test]
fn a_missing_truncated_or_foreign_checkpoint_beside_the_states_is_recomputed_exactly() {
    for protocol in PROTOCOLS {
        let foreign = {
            let other = PROTOCOLS.iter().find(|&&p| p != protocol).unwrap();
            reference(*other)[Path::new("compression.bin")].clone()
        };
        for name in ["missing", "truncated", "foreign"] {
            let dir = copy_reference(protocol, &format!("checkpoint-{name}"));
            let ckpt = dir.join("compression.bin");
            let bytes = std::fs::read(&ckpt).unwrap();
            match name {
                "missing" => std::fs::remove_file(&ckpt).unwrap(),
                "truncated" => std::fs::write(&ckpt, &bytes[..bytes.len() - 100]).unwrap(),
                _ => std::fs::write(&ckpt, &foreign).unwrap(),
            }
            let ev = rerun(protocol, &dir);
            let said = ev.iter().any(|e| match e {
                IntegrityEvent::Restored { file, .. } => file == &ckpt && name == "missing",
                IntegrityEvent::Quarantined { file, reason, .. } => {
                    file == &ckpt
                        && reason.contains(if name == "truncated" {
                            "truncated"
                        } else {
                            "another configuration"
                        })
                }
                _ => false,
            });
            assert!(said, "{name}: {ev:?}");
            assert_eq!(contents(&dir), *reference(protocol), "{name}");
            // Restored, it is trusted as it is.
            assert!(rerun(protocol, &dir).is_empty());
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}
