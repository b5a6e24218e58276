//! `softshear::export` on a small stored run, checked with readers that are
//! not ours: meshio (VTU), pandas (CSV) and Python's XML parser (PVD), when
//! python3 has them (`python3 -m pip install meshio pandas`; `.ci/run`
//! installs them), plus LAMMPS data + history read back into a system that
//! continues exactly.

use std::path::{Path, PathBuf};
use std::process::Command;

use softshear::dem_core::lammps::read_data_file;
use softshear::dem_core::{Dashpots, System};
use softshear::export::{ExportFormat, export_run};
use softshear::store::RunDir;
use softshear::{RunConfig, Silent, run};
use test_support::scratch;

fn stored_run() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = scratch("stored-run");
        let mut c = RunConfig::default();
        c.packing.n = 300;
        c.packing.seed = 5;
        c.shear.gamma_max = 0.002;
        c.shear.dgamma = 1e-3;
        assert_eq!(run(&c, &d, &mut Silent).unwrap(), 3);
        d
    })
    .clone()
}

/// The state's system with its forces, and its contacts.
fn state(
    k: usize,
) -> (
    System,
    Vec<softshear::dem_core::observables::ContactRecord>,
    f64,
) {
    let snap = RunDir::new(stored_run()).load_state(k).unwrap();
    let mut sys = snap.system().unwrap();
    sys.compute_forces(Dashpots::Off).unwrap();
    let c = sys.contacts();
    (sys, c, snap.gamma)
}

/// Runs a Python script; `None` (with the reason printed) if python3 or a
/// module it imports is missing.
fn python(script: &str, modules: &[&str]) -> Option<String> {
    let probe = format!("import {}", modules.join(", "));
    let ok = Command::new("python3")
        .args(["-c", &probe])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        test_support::outside_tool_missing(&format!(
            "python3 with {} is not available (python3 -m pip install {})",
            modules.join(", "),
            modules.join(" ")
        ));
        return None;
    }
    let out = Command::new("python3")
        .args(["-c", script])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8(out.stdout).unwrap())
}

fn export(format: ExportFormat, name: &str) -> PathBuf {
    let out = stored_run().join("export").join(name);
    export_run(stored_run(), None, format, &out).unwrap();
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn vtu_files_open_in_meshio_with_every_disk_and_contact() {
    let out = export(ExportFormat::Vtu, "vtu");
    let (sys, contacts, gamma) = state(2);
    let script = format!(
        "import meshio, xml.etree.ElementTree as ET\n\
         d = meshio.read(r'{dir}/disks_0002.vtu')\n\
         c = meshio.read(r'{dir}/contacts_0002.vtu')\n\
         print(len(d.points), d.point_data['radius'].sum(), d.point_data['force'][:, 0].sum())\n\
         print(sum(len(b.data) for b in c.cells if b.type == 'line'), c.cell_data['f_n'][0].sum(), c.cell_data['f_t'][0].sum())\n\
         t = [float(e.get('timestep')) for e in ET.parse(r'{dir}/disks.pvd').getroot().iter('DataSet')]\n\
         print(len(t), t[-1])\n",
        dir = out.display()
    );
    let Some(text) = python(&script, &["meshio"]) else {
        return;
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    let p = sys.particles();
    assert_eq!(v[0] as usize, p.len());
    assert!(close(v[1], p.radii().iter().sum()));
    assert!(close(v[2], p.forces().iter().map(|f| f.x).sum()));
    assert_eq!(v[3] as usize, contacts.len());
    assert!(close(v[4], contacts.iter().map(|c| c.fn_).sum()));
    assert!(close(v[5], contacts.iter().map(|c| c.ft).sum()));
    assert_eq!(v[6] as usize, 3);
    assert_eq!(v[7], gamma);
}

#[test]
fn contact_csv_reads_in_pandas_and_in_forcestat() {
    let out = export(ExportFormat::Csv, "csv");
    let (_, contacts, gamma) = state(1);
    let file = out.join("contacts_0001.csv");
    let set = softshear::forcestat::csv::read_csv_file(&file).unwrap();
    assert_eq!(set.len(), contacts.len());
    assert_eq!(set.mean_f_n(), {
        let s = softshear::forcestat::sample::ContactSet::from_slices(
            &contacts.iter().map(|c| c.fn_).collect::<Vec<_>>(),
            &contacts.iter().map(|c| c.ft).collect::<Vec<_>>(),
            &contacts.iter().map(|c| c.alpha).collect::<Vec<_>>(),
        )
        .unwrap();
        s.mean_f_n()
    });
    let script = format!(
        "import pandas as pd\n\
         c = pd.read_csv(r'{}')\n\
         print(len(c), c['f_n'].sum(), c['sliding'].sum(), c['gamma'].iloc[0], c['i'].max())\n",
        file.display()
    );
    let Some(text) = python(&script, &["pandas"]) else {
        return;
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(v[0] as usize, contacts.len());
    assert!(close(v[1], contacts.iter().map(|c| c.fn_).sum()));
    assert_eq!(v[2] as usize, contacts.iter().filter(|c| c.sliding).count());
    assert_eq!(v[3], gamma);
    assert_eq!(v[4] as u32, contacts.iter().map(|c| c.i).max().unwrap());
}

#[test]
fn lammps_dump_frames_hold_the_cell_disks_and_contacts() {
    let out = export(ExportFormat::LammpsDump, "dump");
    let dump = std::fs::read_to_string(out.join("dump.lammpstrj")).unwrap();
    let local = std::fs::read_to_string(out.join("contacts.lammpstrj")).unwrap();
    assert_eq!(dump.matches("ITEM: TIMESTEP").count(), 3);
    assert_eq!(
        local
            .matches("ITEM: ENTRIES c_i c_j fn ft xi overlap lx ly")
            .count(),
        3
    );
    let (sys, contacts, _) = state(2);
    // The last frame, read the way LAMMPS's own dump readers do.
    let frame = dump.rsplit("ITEM: TIMESTEP\n").next().unwrap();
    let lines: Vec<&str> = frame.lines().collect();
    assert_eq!(lines[0], "2");
    assert_eq!(lines[2].parse::<usize>().unwrap(), sys.particles().len());
    let bx: Vec<f64> = lines[4].split(' ').map(|s| s.parse().unwrap()).collect();
    let cell = sys.cell();
    assert_eq!(bx[1] - bx[0], cell.lx() + cell.tilt().abs());
    assert_eq!(bx[2], cell.tilt());
    let first: Vec<f64> = lines[8].split(' ').map(|s| s.parse().unwrap()).collect();
    let p = sys.particles();
    assert_eq!(first[0], 1.0);
    assert_eq!(
        [first[2], first[3], first[4]],
        [p.radii()[0], p.positions()[0].x, p.positions()[0].y]
    );
    assert_eq!([first[9], first[10]], [p.forces()[0].x, p.forces()[0].y]);
    let lframe = local.rsplit("ITEM: TIMESTEP\n").next().unwrap();
    assert_eq!(lframe.lines().count(), 8 + contacts.len());
}

/// The data file alone restarts every spring at zero; with the history
/// file beside it the system continues exactly.
#[test]
fn lammps_data_with_its_history_file_continues_exactly() {
    let out = export(ExportFormat::LammpsData, "data");
    let (sys, _, _) = state(2);
    let data = read_data_file(out.join("state_0002.data")).unwrap();
    let history = read_history(&out.join("state_0002.history.csv"));
    assert_eq!(history, sys.history());
    let mut back = System::from_parts(
        data.cell.clone(),
        data.particles.clone(),
        *sys.params(),
        sys.neighbors().skin(),
        &history,
    )
    .unwrap();
    back.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(back.particles().forces(), sys.particles().forces());
    assert_eq!(back.particles().torques(), sys.particles().torques());
    let mut bare = System::from_parts(
        data.cell,
        data.particles,
        *sys.params(),
        sys.neighbors().skin(),
        &[],
    )
    .unwrap();
    bare.compute_forces(Dashpots::Off).unwrap();
    assert_ne!(bare.particles().torques(), sys.particles().torques());
}

fn read_history(path: &Path) -> Vec<softshear::dem_core::ContactHistory> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "i,j,key_x,key_y,xi,n_prev_x,n_prev_y"
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            softshear::dem_core::ContactHistory {
                i: f[0].parse().unwrap(),
                j: f[1].parse().unwrap(),
                key_image: softshear::dem_core::Image::new(
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                ),
                xi: f[4].parse().unwrap(),
                n_prev: softshear::dem_core::Vector::new(
                    f[5].parse().unwrap(),
                    f[6].parse().unwrap(),
                ),
                xi_roll: 0.0,
            }
        })
        .collect()
}

#[test]
fn asking_for_a_state_that_is_not_stored_names_it() {
    let e = export_run(
        stored_run(),
        Some(&[1, 9]),
        ExportFormat::Csv,
        stored_run().join("export").join("bad"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("state 9 is not stored"), "{e}");
}

#[test]
fn a_foreign_or_truncated_file_is_not_a_snapshot() {
    let d = stored_run();
    let good = std::fs::read(d.join("states").join("state_0001.bin")).unwrap();
    assert!(good.starts_with(softshear::store::SNAPSHOT_MAGIC));
    let p = d.join("export").join("foreign.bin");
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    // A LAMMPS data file, and a snapshot without its header.
    for (bytes, says) in [
        (b"LAMMPS data file\n".to_vec(), "no SOFTSHR magic header"),
        (good[8..].to_vec(), "no SOFTSHR magic header"),
        (good[..good.len() / 2].to_vec(), "truncated"),
    ] {
        std::fs::write(&p, bytes).unwrap();
        let e = softshear::store::Snapshot::load(&p)
            .unwrap_err()
            .to_string();
        assert!(e.contains(says) && e.contains("foreign.bin"), "{e}");
    }
}
