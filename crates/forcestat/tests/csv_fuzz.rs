//! Fuzzing the CSV reader: valid files with random byte and line edits must
//! give `Ok` or a typed error, never a panic; what it accepts must keep the
//! invariants of a `ContactSet` (finite values and sums), so that the
//! estimators give finite numbers or typed errors.

use std::panic::{AssertUnwindSafe, catch_unwind};

use forcestat::anisotropy::fourier_anisotropies;
use forcestat::csv::{read_csv_with, write_csv};
use forcestat::sample::ContactSet;
use proptest::prelude::*;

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

/// One edit of a file's bytes.
#[derive(Debug, Clone)]
enum Edit {
    FlipBit { at: usize, bit: u8 },
    InsertByte { at: usize, byte: u8 },
    DeleteByte { at: usize },
    DuplicateLine { line: usize },
    DeleteLine { line: usize },
    SwapLines { a: usize, b: usize },
    ReplaceNumber { nth: usize, with: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        1 => (any::<usize>(), 0..8u8).prop_map(|(at, bit)| Edit::FlipBit { at, bit }),
        1 => (any::<usize>(), prop_oneof![Just(b','), Just(b';'), Just(b'"'), Just(b'\n'), Just(b'#'), any::<u8>()])
            .prop_map(|(at, byte)| Edit::InsertByte { at, byte }),
        1 => any::<usize>().prop_map(|at| Edit::DeleteByte { at }),
        1 => any::<usize>().prop_map(|line| Edit::DuplicateLine { line }),
        1 => any::<usize>().prop_map(|line| Edit::DeleteLine { line }),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::SwapLines { a, b }),
        3 => (any::<usize>(), 0..WILD.len())
            .prop_map(|(nth, with)| Edit::ReplaceNumber { nth, with }),
    ]
}

fn apply(bytes: &mut Vec<u8>, edit: &Edit) {
    let split = |bytes: &[u8]| -> Vec<Vec<u8>> {
        bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect()
    };
    match *edit {
        Edit::FlipBit { at, bit } => {
            if !bytes.is_empty() {
                let at = at % bytes.len();
                bytes[at] ^= 1 << bit;
            }
        }
        Edit::InsertByte { at, byte } => {
            let at = at % (bytes.len() + 1);
            bytes.insert(at, byte);
        }
        Edit::DeleteByte { at } => {
            if !bytes.is_empty() {
                let at = at % bytes.len();
                bytes.remove(at);
            }
        }
        Edit::DuplicateLine { line } | Edit::DeleteLine { line } => {
            let mut lines = split(bytes);
            let k = line % lines.len();
            if matches!(edit, Edit::DuplicateLine { .. }) {
                let l = lines[k].clone();
                lines.insert(k, l);
            } else {
                lines.remove(k);
            }
            *bytes = lines.join(&b'\n');
        }
        Edit::SwapLines { a, b } => {
            let mut lines = split(bytes);
            let n = lines.len();
            lines.swap(a % n, b % n);
            *bytes = lines.join(&b'\n');
        }
        Edit::ReplaceNumber { nth, with } => {
            let text = String::from_utf8_lossy(bytes).into_owned();
            // Numeric fields: maximal runs of number characters that parse.
            let is_num = |c: char| c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E');
            let mut spans = Vec::new();
            let mut start = None;
            for (i, c) in text.char_indices().chain([(text.len(), ' ')]) {
                match (is_num(c), start) {
                    (true, None) => start = Some(i),
                    (false, Some(s)) => {
                        if text[s..i].parse::<f64>().is_ok() {
                            spans.push(s..i);
                        }
                        start = None;
                    }
                    _ => {}
                }
            }
            if !spans.is_empty() {
                let span = spans[nth % spans.len()].clone();
                let mut t = text;
                t.replace_range(span, WILD[with]);
                *bytes = t.into_bytes();
            }
        }
    }
}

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
    fn edited_forcestat_files_never_panic(edits in prop::collection::vec(edit(), 1..5)) {
        let mut bytes = forcestat_written();
        for e in &edits {
            apply(&mut bytes, e);
        }
        if let Err(why) = check(&bytes) {
            return Err(TestCaseError::fail(format!("{why} after {edits:?}")));
        }
    }

    /// 1–4 random edits of a spreadsheet export.
    #[test]
    fn edited_spreadsheet_files_never_panic(edits in prop::collection::vec(edit(), 1..5)) {
        let mut bytes = spreadsheet_written();
        for e in &edits {
            apply(&mut bytes, e);
        }
        if let Err(why) = check(&bytes) {
            return Err(TestCaseError::fail(format!("{why} after {edits:?}")));
        }
    }
}
