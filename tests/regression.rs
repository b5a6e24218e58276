//! A change of results is always a deliberate edit: this test pins a hash of
//! the stored states and analysis tables of a small run (1 000 disks, 8
//! states). If a change of physics, numerics or table format is intended,
//! update `PINNED` to the value the failure prints, and say why in the
//! commit; if it is not intended, the change broke reproducibility.

use std::path::Path;

use softshear::{AnalysisOptions, RunConfig, Silent, analyse_run, run, tables};
use test_support::scratch;

/// FNV-1a of the run's states (in order) and tables (by name).
const PINNED: u64 = 0x02d7_5756_b4da_3eb3;

fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= b as u64;
        *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

fn sorted_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

#[test]
fn a_small_run_reproduces_its_pinned_hash() {
    let dir = scratch("pinned");
    let mut c = RunConfig::default();
    c.packing.n = 1000;
    c.packing.seed = 7;
    c.shear.gamma_max = 0.0035;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let states = pool.install(|| run(&c, &dir, &mut Silent)).unwrap();
    assert_eq!(states, 8);
    let analysis = pool
        .install(|| analyse_run(&dir, &AnalysisOptions::default()))
        .unwrap();
    let tables_dir = dir.join("analysis");
    tables::write_tables(&analysis, &tables_dir).unwrap();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut names = Vec::new();
    for sub in [dir.join("states"), tables_dir] {
        for p in sorted_files(&sub) {
            names.push(p.file_name().unwrap().to_string_lossy().into_owned());
            fnv1a(&mut hash, p.file_name().unwrap().as_encoded_bytes());
            fnv1a(&mut hash, &std::fs::read(&p).unwrap());
        }
    }
    assert_eq!(names.len(), 8 + tables::Table::ALL.len(), "{names:?}");
    assert_eq!(
        hash, PINNED,
        "the results of the pinned small run changed: if deliberate, set PINNED = {hash:#018x}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
