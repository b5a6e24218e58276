//! LAMMPS data files: the shipped packings, round trips and malformed input.

use std::path::{Path, PathBuf};

use dem_core::lammps::{format_data, parse_data, read_data_file, write_data_file};
use dem_core::{ContactParams, CoreError, Dashpots, System};

/// A packing shipped with the tests (`tests/data`, written by LAMMPS).
fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

#[test]
fn reads_the_lammps_packing() {
    let d = read_data_file(data("pack2k.data")).unwrap();
    assert_eq!(d.particles.len(), 2000);
    assert!((d.cell.lx() - 86.5318834924312).abs() < 1e-12);
    let r = d.particles.radii();
    assert!(r.iter().all(|&x| (0.8..=1.2).contains(&x)));
    let phi = d.particles.disk_area() / d.cell.area();
    assert!((phi - 0.85).abs() < 1e-3, "phi = {phi}");
    // The packing is dense: disks touch.
    let mut s = System::new(d.cell, d.particles, ContactParams::default(), 0.3).unwrap();
    s.compute_forces(Dashpots::Off).unwrap();
    assert!(s.coordination(2).z > 3.0);
}

#[test]
fn round_trip_is_exact() {
    let d = read_data_file(data("pack2k.data")).unwrap();
    let dir = test_support::scratch_dir("round-trip");
    let path = dir.join("out.data");
    write_data_file(&path, &d.cell, &d.particles, Some(&d.ids)).unwrap();
    let e = read_data_file(&path).unwrap();
    assert_eq!(e.ids, d.ids);
    assert_eq!(e.particles.positions(), d.particles.positions());
    assert_eq!(e.particles.radii(), d.particles.radii());
    assert_eq!(e.particles.velocities(), d.particles.velocities());
    assert_eq!(e.particles.images(), d.particles.images());
    assert_eq!(e.cell, d.cell);
    assert!(!path.with_extension("tmp").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn tilted_box_round_trip() {
    let text = "c\n\n1 atoms\n1 atom types\n0 10 xlo xhi\n0 8 ylo yhi\n-0.5 0.5 zlo zhi\n2.5 0 0 xy xz yz\n\nAtoms # sphere\n\n7 1 2 1 3 4 0 1 -2 0\n";
    let d = parse_data(text, Path::new("t")).unwrap();
    assert_eq!(d.cell.tilt(), 2.5);
    let again = parse_data(
        &format_data(&d.cell, &d.particles, Some(&d.ids)),
        Path::new("u"),
    )
    .unwrap();
    assert_eq!(again.cell, d.cell);
    assert_eq!(again.particles.images()[0], glam::IVec2::new(1, -2));
}

fn parse_line_error(text: &str) -> (usize, String) {
    match parse_data(text, Path::new("bad.data")) {
        Err(CoreError::Parse { line, message, .. }) => (line, message),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn malformed_files_name_the_line() {
    let head = "c\n\n2 atoms\n1 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n";
    let (line, msg) =
        parse_line_error(&format!("{head}1 1 2 1 1 1 0 0 0 0\n2 1 x 1 4 1 0 0 0 0\n"));
    assert_eq!(line, 12);
    assert!(msg.contains("diameter"), "{msg}");
    let (line, msg) = parse_line_error(&format!("{head}1 1 2 1 1 1 0 0 0 0\n"));
    assert_eq!(line, 9);
    assert!(msg.contains("1 lines") && msg.contains("2 atoms"), "{msg}");
    let (line, msg) = parse_line_error(&format!("{head}1 1 2 1 1\n2 1 2 1 4 1 0 0 0 0\n"));
    assert_eq!(line, 11);
    assert!(msg.contains("`y`"), "{msg}");
    let (line, msg) =
        parse_line_error(&format!("{head}1 1 2 1 1 1 0 0 0 0\n1 1 2 1 4 1 0 0 0 0\n"));
    assert_eq!(line, 12);
    assert!(msg.contains("duplicate"), "{msg}");
    let (line, _) = parse_line_error("c\n\n2 atoms\nbogus header\n");
    assert_eq!(line, 4);
    let (_, msg) = parse_line_error("c\n\n0 10 xlo xhi\n0 10 ylo yhi\n\nAtoms\n\n");
    assert!(msg.contains("N atoms"), "{msg}");
}

/// A valid two-atom file with velocities, its header and sections as
/// pieces to corrupt: `file(header_extra, atoms, velocities)`.
const HEAD: &str = "c\n\n2 atoms\n1 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n";
const ATOMS: &str = "\nAtoms # sphere\n\n1 1 2 1 1 1 0 0 0 0\n2 1 2 1 4 1 0 0 0 0\n";
const VELOCITIES: &str = "\nVelocities\n\n1 0.1 0 0 0 0 0.5\n2 0 -0.1 0 0 0 0\n";

fn file(head: &str, atoms: &str, velocities: &str) -> String {
    format!("{head}{atoms}{velocities}")
}

#[test]
fn the_pieces_make_a_valid_file() {
    let d = parse_data(&file(HEAD, ATOMS, VELOCITIES), Path::new("ok")).unwrap();
    assert_eq!(d.particles.velocities()[0], dem_core::Vector::new(0.1, 0.0));
    assert_eq!(d.particles.angular_velocities()[0], 0.5);
}

#[test]
fn an_atom_count_the_file_cannot_hold_is_an_error_before_any_allocation() {
    // 1e15 atoms aborted on allocation; 2^64 − 1 panicked (capacity overflow).
    for count in ["1000000000000000", "18446744073709551615", "3"] {
        let head = HEAD.replace("2 atoms", &format!("{count} atoms"));
        let text = file(&head, ATOMS, "");
        let (line, msg) = parse_line_error(&text);
        if count == "3" {
            // Small enough to be plausible: the Atoms count check reports it.
            assert_eq!(line, 9, "{msg}");
            assert!(msg.contains("2 lines"), "{msg}");
        } else {
            assert_eq!(line, 3, "{count}: {msg}");
            assert!(msg.contains("hold at most"), "{count}: {msg}");
        }
    }
}

#[test]
fn a_repeated_section_or_header_line_is_an_error_not_an_overwrite() {
    // A second Velocities section used to overwrite the first silently.
    let twice = VELOCITIES.replace("0.1 0 0", "9 9 0");
    let (line, msg) = parse_line_error(&file(HEAD, ATOMS, &format!("{VELOCITIES}{twice}")));
    assert_eq!(line, 19, "{msg}");
    assert!(
        msg.contains("second `Velocities`") && msg.contains("line 14"),
        "{msg}"
    );
    let (line, msg) = parse_line_error(&file(HEAD, &format!("{ATOMS}{ATOMS}"), ""));
    assert_eq!(line, 14, "{msg}");
    assert!(
        msg.contains("second `Atoms`") && msg.contains("line 9"),
        "{msg}"
    );
    let head = format!("{HEAD}0 20 xlo xhi\n");
    let (line, msg) = parse_line_error(&file(&head, ATOMS, ""));
    assert_eq!(line, 8, "{msg}");
    assert!(
        msg.contains("second `xlo xhi`") && msg.contains("line 5"),
        "{msg}"
    );
    // A velocity given twice for one atom, or missing for one.
    let dup = "\nVelocities\n\n1 0.1 0 0 0 0 0\n1 0 -0.1 0 0 0 0\n";
    let (line, msg) = parse_line_error(&file(HEAD, ATOMS, dup));
    assert_eq!(line, 17, "{msg}");
    assert!(msg.contains("second velocity"), "{msg}");
    let short = "\nVelocities\n\n1 0.1 0 0 0 0 0\n";
    let (line, msg) = parse_line_error(&file(HEAD, ATOMS, short));
    assert_eq!(line, 14, "{msg}");
    assert!(msg.contains("1 lines") && msg.contains("2 atoms"), "{msg}");
}

#[test]
fn non_finite_numbers_are_errors_naming_the_line_and_field() {
    let cases = [
        (
            file(HEAD, ATOMS, &VELOCITIES.replace("0.1 0 0", "NaN 0 0")),
            16,
            "vx",
        ),
        (
            file(HEAD, ATOMS, &VELOCITIES.replace("0 -0.1", "0 inf")),
            17,
            "vy",
        ),
        (
            file(HEAD, ATOMS, &VELOCITIES.replace("0 0.5", "0 -inf")),
            16,
            "wz",
        ),
        (
            file(HEAD, &ATOMS.replace("2 1 1 1", "2 1 NaN 1"), ""),
            11,
            "x",
        ),
        (
            file(HEAD, &ATOMS.replace("2 1 4 1", "2 1 4 inf"), ""),
            12,
            "y",
        ),
        (
            file(HEAD, &ATOMS.replace("1 1 2 1 1", "1 1 2 nan 1"), ""),
            11,
            "density",
        ),
        (
            file(&HEAD.replace("0 10 xlo", "nan 10 xlo"), ATOMS, ""),
            5,
            "xlo",
        ),
        (
            file(&format!("{HEAD}inf 0 0 xy xz yz\n"), ATOMS, ""),
            8,
            "xy",
        ),
    ];
    for (text, want, name) in cases {
        let (line, msg) = parse_line_error(&text);
        assert_eq!(line, want, "{name}: {msg}");
        assert!(
            msg.contains(&format!("`{name}`")) && msg.contains("not finite"),
            "{msg}"
        );
    }
    // The velocity is data, not garbage, up to where its energy overflows.
    let huge = VELOCITIES.replace("0.1 0 0", "1e200 0 0");
    let (line, msg) = parse_line_error(&file(HEAD, ATOMS, &huge));
    assert_eq!(line, 16, "{msg}");
    assert!(msg.contains("kinetic energy"), "{msg}");
}

#[test]
fn absurd_positions_diameters_and_image_flags_are_errors() {
    // x = 1e300 used to be accepted (and the wrap count saturated later).
    let (line, msg) = parse_line_error(&file(HEAD, &ATOMS.replace("2 1 1 1", "2 1 1e300 1"), ""));
    assert_eq!(line, 11, "{msg}");
    assert!(msg.contains("outside the box"), "{msg}");
    // A few box lengths outside is what LAMMPS may write: wrapped later.
    let near = parse_data(
        &file(HEAD, &ATOMS.replace("2 1 1 1", "2 1 -35 1"), ""),
        Path::new("near"),
    )
    .unwrap();
    assert_eq!(near.particles.positions()[0].x, -35.0);
    let (line, msg) = parse_line_error(&file(
        HEAD,
        &ATOMS.replace("1 0 0 0 0\n2", "1 0 536870912 0 0\n2"),
        "",
    ));
    assert_eq!(line, 11, "{msg}");
    assert!(msg.contains("image flags"), "{msg}");
    let (line, msg) = parse_line_error(&file(
        HEAD,
        &ATOMS.replace("1 1 2 1 1", "1 1 1e-200 1 1"),
        "",
    ));
    assert_eq!(line, 11, "{msg}");
    assert!(msg.contains("out of range"), "{msg}");
}

#[test]
fn degenerate_boxes_are_errors_naming_their_line() {
    let cases = [
        ("0 10 xlo xhi", "5 5 xlo xhi", 5),
        ("0 10 xlo xhi", "5 -5 xlo xhi", 5),
        ("0 10 ylo yhi", "0 1e-300 ylo yhi", 6),
        ("0 10 xlo xhi", "-1e308 1e308 xlo xhi", 5),
    ];
    for (from, to, want) in cases {
        let (line, msg) = parse_line_error(&file(&HEAD.replace(from, to), ATOMS, ""));
        assert_eq!(line, want, "{to}: {msg}");
        assert!(msg.contains("invalid box"), "{to}: {msg}");
    }
    // A tilt beyond half the box: LAMMPS' limit too.
    let (line, msg) = parse_line_error(&file(&format!("{HEAD}6 0 0 xy xz yz\n"), ATOMS, ""));
    assert_eq!(line, 8, "{msg}");
    assert!(msg.contains("tilt"), "{msg}");
}
