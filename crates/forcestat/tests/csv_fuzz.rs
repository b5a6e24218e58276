//! Fuzzing the CSV reader: valid files with random byte and line edits must
//! give `Ok` or a typed error, never a panic; what it accepts must keep the
//! invariants of a `ContactSet` (finite values and sums), so that the
//! estimators give finite numbers or typed errors.

use std::panic::{AssertUnwindSafe, catch_unwind};

use forcestat::anisotropy::fourier_anisotropies;
use forcestat::csv::{read_csv_with, write_csv};
use forcestat::sample::ContactSet;
use proptest::prelude::*;
use test_support::fuzz::{Mutator, Numbers};

/// Fuzz cases per seed file (two seed files).
const CASES: u32 = 128;

/// A file as forcestat writes it: 30 contacts with branch vectors.
fn forcestat_written() -> Vec<u8> {
    let (mut forces, mut branch) = (Vec::new(), Vec::new());
    for k in 0..30 {
        let a = 0.21 * k as f64;
        let (s, c) = a.sin_cos();
        let (fn_, ft) = (0.5 + 0.05 * k as f64, 0.1 - 0.01 * k as f64);
        forces.push([fn_ * c - ft * s, fn_ * s + ft * c]);
        branch.push([1.9 * c, 1.9 * s]);
    }
    let set = ContactSet::from_vectors(&forces, &branch).unwrap();
    let mut out = Vec::new();
    write_csv(&set, &mut out).unwrap();
    out
}

/// A spreadsheet export: byte-order mark, `;`, quoted names, degrees, an
/// extra numeric column and a comment.
fn spreadsheet_written() -> Vec<u8> {
    let mut s =
        String::from("\u{feff}# exported\r\n\"id\";\"gamma\";\"f_n\";\"f_t\";\"alpha_deg\"\r\n");
    for k in 0..20 {
        s.push_str(&format!(
            "\"c{k}\";0.01;{};{};{}\r\n",
            0.3 + 0.1 * k as f64,
            0.02 * k as f64 - 0.2,
            9.0 * k as f64
        ));
    }
    s.into_bytes()
}

/// Replacements for a number.
const WILD: &[&str] = &[
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "1.7976931348623157e308",
    "-1e308",
    "1e300",
    "1e-320",
    "0",
    "-0",
    "-1",
    "\"1\"",
    "",
    "1,5",
    "0x10",
];

/// The edits: separators, quotes, newlines and comment marks inserted as
/// often as any other byte, numbers as runs of number characters (fields
/// may be quoted or `;`-separated).
const MUTATOR: Mutator = Mutator {
    wild: WILD,
    insert: b",;\"\n#",
    numbers: Numbers::NumericRuns,
    header: None,
};

/// Reads `bytes` and checks what was accepted.
fn check(bytes: &[u8]) -> Result<(), String> {
    let read = catch_unwind(AssertUnwindSafe(|| read_csv_with(bytes, &["gamma"])))
        .map_err(|_| "read_csv_with panicked".to_string())?;
    let Ok((set, extra)) = read else {
        return Ok(());
    };
    if let Some(Some(g)) = extra.first()
        && (g.len() != set.len() || g.iter().any(|v| !v.is_finite()))
    {
        return Err(format!(
            "extra column: {} values for {} rows",
            g.len(),
            set.len()
        ));
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !(finite(set.f_n()) && finite(set.f_t()) && finite(set.alpha())) {
        return Err("accepted a non-finite value".into());
    }
    if set.f_n().iter().any(|&f| f < 0.0)
        || set
            .alpha()
            .iter()
            .any(|a| !(0.0..std::f64::consts::PI).contains(a))
    {
        return Err("accepted a negative force or an unfolded angle".into());
    }
    let means_finite = set.mean_f_n().is_finite() && set.mean_abs_f_t().is_finite();
    if !set.is_empty() && !means_finite {
        return Err(format!("mean force overflows: {}", set.mean_f_n()));
    }
    catch_unwind(AssertUnwindSafe(|| {
        if let Ok(f) = set.normalised_f_n() {
            assert!(finite(&f), "normalised forces not finite");
        }
        if let Ok(r) = fourier_anisotropies(&set) {
            for h in [r.fabric, r.normal, r.tangential] {
                assert!(h.amplitude.is_finite() && h.phase.is_finite(), "{h:?}");
            }
        }
        if let Ok(s) = set.stress_tensor(100.0) {
            assert!(s.iter().flatten().all(|v| v.is_finite()), "{s:?}");
        }
    }))
    .map_err(|_| {
        "an estimator on an accepted file panicked or gave a non-finite number".to_string()
    })
}

#[test]
fn the_seed_files_are_valid() {
    for bytes in [forcestat_written(), spreadsheet_written()] {
        let (set, extra) = read_csv_with(bytes.as_slice(), &["gamma"]).unwrap();
        assert!(set.len() >= 20);
        assert_eq!(extra.len(), 1);
        assert!(check(&bytes).is_ok());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    /// 1–4 random edits of a file forcestat wrote.
    #[test]
    fn edited_forcestat_files_never_panic(edits in MUTATOR.edits()) {
        let mut bytes = forcestat_written();
        MUTATOR.apply_all(&mut bytes, &edits);
        if let Err(why) = check(&bytes) {
            return Err(TestCaseError::fail(format!("{why} after {edits:?}")));
        }
    }

    /// 1–4 random edits of a spreadsheet export.
    #[test]
    fn edited_spreadsheet_files_never_panic(edits in MUTATOR.edits()) {
        let mut bytes = spreadsheet_written();
        MUTATOR.apply_all(&mut bytes, &edits);
        if let Err(why) = check(&bytes) {
            return Err(TestCaseError::fail(format!("{why} after {edits:?}")));
        }
    }
}
