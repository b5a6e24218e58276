//! Fuzzing the LAMMPS data reader: valid files with random byte and line
//! edits must give `Ok` or a typed error, never a panic or an abort; what
//! it accepts must make a sound particle set (and `System::new` on it must
//! not panic either).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use dem_box::Cell;
use dem_core::lammps::{format_data, parse_data};
use dem_core::{ContactParams, Dashpots, Image, Particles, System, Vector};
use proptest::prelude::*;
use test_support::fuzz::{Header, Mutator, Numbers};

/// Fuzz cases per seed file (two seed files).
const CASES: u32 = 128;

/// The first `n` atoms of the LAMMPS-written `pack2k.data`, with their
/// velocities and the header's count set to `n`: a file as LAMMPS writes
/// it (comment line, image flags, `Atoms # sphere`).
fn lammps_written(n: usize) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pack2k.data");
    let text = std::fs::read_to_string(path).unwrap();
    let (head, rest) = text.split_once("Atoms # sphere").unwrap();
    let (atoms, velocities) = rest.split_once("Velocities").unwrap();
    let atoms: Vec<&str> = atoms
        .lines()
        .filter(|l| !l.trim().is_empty())
        .take(n)
        .collect();
    let ids: Vec<&str> = atoms
        .iter()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    let velocities: Vec<&str> = velocities
        .lines()
        .filter(|l| ids.contains(&l.split_whitespace().next().unwrap_or("")))
        .collect();
    assert_eq!(velocities.len(), n);
    format!(
        "{}Atoms # sphere\n\n{}\n\nVelocities\n\n{}\n",
        head.replace("2000 atoms", &format!("{n} atoms")),
        atoms.join("\n"),
        velocities.join("\n")
    )
}

/// A file as softshear writes it: a tilted cell, image flags, velocities
/// and spins, non-consecutive ids.
fn softshear_written() -> String {
    let cell = Cell::new(12.0, 10.0, 2.5).unwrap();
    let pos = (0..12)
        .map(|k| cell.to_cartesian(Vector::new((k % 4) as f64 / 4.0, (k / 4) as f64 / 3.0)))
        .collect();
    let radii = (0..12).map(|k| 0.8 + 0.03 * k as f64).collect();
    let mut p = Particles::new(pos, radii).unwrap();
    p.set_images((0..12).map(|k| Image::new(k % 3 - 1, k % 2)).collect())
        .unwrap();
    for (k, v) in p.velocities_mut().iter_mut().enumerate() {
        *v = Vector::new(0.01 * k as f64, -0.02);
    }
    p.angular_velocities_mut()[5] = 0.3;
    let ids: Vec<u64> = (0..12).map(|k| 100 + 7 * k).collect();
    format_data(&cell, &p, Some(&ids))
}

/// Replacements for a number: non-finite, huge, tiny, negative, counts
/// that overflow or do not fit.
const WILD: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e-300",
    "4.9e-324",
    "1.7976931348623157e308",
    "0",
    "-0",
    "-1",
    "18446744073709551615",
    "1000000000000000",
    "2147483648",
    "-2147483649",
    "2147483647",
    "3",
    "1e15",
];

/// The edits: any byte inserted, numbers delimited by whitespace, half of
/// the line and number edits in the header (its first 20 lines and 30
/// numbers hold most of the structure).
const MUTATOR: Mutator = Mutator {
    wild: WILD,
    insert: &[],
    numbers: Numbers::Whitespace,
    header: Some(Header {
        lines: 20,
        numbers: 30,
    }),
};

/// Parses `bytes` and checks what was accepted. A panic anywhere is a
/// failure of the reader (or of the constructors it feeds).
fn check(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    let parsed = catch_unwind(AssertUnwindSafe(|| parse_data(&text, Path::new("fuzz"))))
        .map_err(|_| "parse_data panicked".to_string())?;
    let Ok(d) = parsed else {
        return Ok(());
    };
    if d.ids.len() != d.particles.len() {
        return Err(format!(
            "{} ids for {} disks",
            d.ids.len(),
            d.particles.len()
        ));
    }
    d.particles
        .validate()
        .map_err(|e| format!("accepted an invalid particle set: {e}"))?;
    d.cell
        .validate()
        .map_err(|e| format!("accepted an invalid cell: {e}"))?;
    catch_unwind(AssertUnwindSafe(|| {
        if let Ok(mut sys) = System::new(d.cell, d.particles, ContactParams::default(), 0.3)
            && sys.compute_forces(Dashpots::On).is_ok()
        {
            assert!(sys.particles().forces().iter().all(|f| f.is_finite()));
            assert!(sys.stress().pressure.is_finite());
        }
    }))
    .map_err(|_| {
        "System::new or the forces on an accepted file panicked or were not finite".to_string()
    })
}

#[test]
fn the_seed_files_are_valid() {
    for text in [lammps_written(40), softshear_written()] {
        let d = parse_data(&text, Path::new("seed")).unwrap();
        assert!(d.particles.len() >= 12);
        assert!(check(text.as_bytes()).is_ok());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    /// 1–4 random edits of a file LAMMPS wrote.
    #[test]
    fn edited_lammps_files_never_panic(edits in MUTATOR.edits()) {
        let mut bytes = lammps_written(40).into_bytes();
        MUTATOR.apply_all(&mut bytes, &edits);
        if let Err(why) = check(&bytes) {
            return Err(TestCaseError::fail(format!("{why} after {edits:?}")));
        }
    }

    /// 1–4 random edits of a file softshear wrote (tilted box, image flags).
    #[test]
    fn edited_softshear_files_never_panic(edits in MUTATOR.edits()) {
        let mut bytes = softshear_written().into_bytes();
        MUTATOR.apply_all(&mut bytes, &edits);
        if let Err(why) = check(&bytes) {
            return Err(TestCaseError::fail(format!("{why} after {edits:?}")));
        }
    }
}
