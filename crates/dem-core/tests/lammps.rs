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
    let dir = std::env::temp_dir().join(format!("softshear-lammps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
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
