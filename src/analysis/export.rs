//! Stored states out, in the formats other tools open.
//!
//! | format | files (per run) | opened by |
//! |---|---|---|
//! | [`ExportFormat::LammpsDump`] | `dump.lammpstrj` (disks: `id type radius x y z vx vy omegaz fx fy tqz`, one frame per state, the cell as a triclinic box) and `contacts.lammpstrj` (`ITEM: ENTRIES i j fn ft xi overlap lx ly`, like `compute pair/local`) | OVITO, LAMMPS tools |
//! | [`ExportFormat::Vtu`] | `disks_NNNN.vtu` (points with radius, velocity, force, ω, torque), `contacts_NNNN.vtu` (lines from each disk centre i to x_i − l, cell data f_n, f_t, ξ, overlap, sliding) and `disks.pvd`, `contacts.pvd` (time series keyed by γ) | ParaView, meshio, VTK |
//! | [`ExportFormat::Csv`] | `contacts_NNNN.csv` ([`ContactRow`]: `gamma,i,j,f_n,f_t,alpha,l_x,l_y,overlap,xi,sliding`, what `softshear analyse` and `forcestat::csv::read_csv` read) and `disks_NNNN.csv` ([`DiskRow`]: `id,radius,x,y,theta,vx,vy,omega,fx,fy,torque`) | pandas, R, spreadsheets |
//! | [`ExportFormat::LammpsData`] | `state_NNNN.data` (atom_style sphere) and `state_NNNN.history.csv` ([`HistoryRow`]) | LAMMPS `read_data` |
//!
//! Disk ids are 1-based in the LAMMPS formats (as LAMMPS requires) and
//! 0-based (the snapshot's indices) in CSV and VTU. The branch vector l
//! points from j to i (minimum image), f = f_n n + f_t t acts on i, with
//! n = l/|l| and t = ẑ × n.
//!
//! **LAMMPS data files carry no tangential history**: a `read_data` of
//! `state_NNNN.data` restarts every contact with ξ = 0 and a different
//! relaxed state. The export therefore writes the history beside it,
//! `state_NNNN.history.csv` ([`HistoryRow`]: `i,j,key_x,key_y,xi,n_prev_x,n_prev_y`, the
//! spring ξ and the normal of its last evaluation for every touching pair,
//! keyed by the image-invariant label K), which is everything
//! [`dem_core::System::from_parts`] needs to continue exactly.

use std::fmt::Write as _;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

use dem_core::observables::ContactRecord;
use dem_core::{Dashpots, System};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::store::{RunDir, Snapshot, debug, records_csv, remove_temporaries_in, write_atomic};

/// A format [`export_run`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum ExportFormat {
    /// LAMMPS text dump of the disks plus a local dump of the contacts.
    LammpsDump,
    /// VTK XML unstructured grids (one per state) and ParaView `.pvd` series.
    Vtu,
    /// Contacts and disks as CSV tables.
    Csv,
    /// LAMMPS data files plus the tangential history beside each.
    LammpsData,
}

/// One stored state ready to export: the snapshot's system with its forces
/// evaluated (elastic forces, the relaxed state's), and its contacts.
struct ExportState {
    step: usize,
    gamma: f64,
    sys: System,
    contacts: Vec<ContactRecord>,
}

/// A stored state ready to be handed out: its contacts and summary as
/// stored (the springs ξ of its relaxation's last force evaluation, as the
/// analysis and the shear log see them), and its system with the forces
/// evaluated (the elastic forces at rest, [`Dashpots::Off`]: the disks'
/// forces and torques). What every export format writes, and what the
/// Python bindings hand out as arrays.
#[derive(Debug, Clone)]
pub struct EvaluatedState {
    /// The system, forces evaluated. Its springs have taken one more
    /// (zero-displacement) update, which can move ξ in the last bits: the
    /// contacts are taken before it.
    pub system: System,
    /// The contacts as stored.
    pub contacts: Vec<ContactRecord>,
    /// Stress, coordination and means of the state as stored.
    pub summary: dem_core::observables::StateSummary,
}

/// The [`EvaluatedState`] of a snapshot.
pub fn evaluated_state(snap: &Snapshot) -> Result<EvaluatedState> {
    let mut system = snap.system()?;
    let contacts = system.contacts();
    let summary = system.summary();
    system.compute_forces(Dashpots::Off)?;
    Ok(EvaluatedState {
        system,
        contacts,
        summary,
    })
}

impl ExportState {
    fn of(snap: &Snapshot) -> Result<ExportState> {
        let state = evaluated_state(snap)?;
        Ok(ExportState {
            step: snap.stage.step(),
            gamma: snap.gamma,
            sys: state.system,
            contacts: state.contacts,
        })
    }
}

/// Writes the states `states` (state numbers; `None`: every stored state)
/// of the run in `run_dir` into `out_dir` in `format`; returns the files
/// written ([`export_ranges`] with one range per number).
///
/// ```no_run
/// use softshear::export::{ExportFormat, export_run};
/// let files = export_run("out/pure_shear_N10000_s1", None, ExportFormat::Vtu, "out/vtu").unwrap();
/// assert!(files.iter().any(|f| f.ends_with("disks.pvd")));
/// ```
pub fn export_run(
    run_dir: impl AsRef<Path>,
    states: Option<&[usize]>,
    format: ExportFormat,
    out_dir: impl AsRef<Path>,
) -> Result<Vec<PathBuf>> {
    let ranges: Option<Vec<RangeInclusive<usize>>> =
        states.map(|list| list.iter().map(|&k| k..=k).collect());
    export_ranges(run_dir, ranges.as_deref(), format, out_dir)
}

/// Writes the states in `ranges` (inclusive ranges of state numbers, in
/// any order, overlapping or not: each state once, in order; `None`: every
/// stored state) of the run in `run_dir` into `out_dir` in `format`;
/// returns the files written, each once. The run is checked as for an
/// analysis first ([`RunDir::checked_series`]: a missing directory, one
/// that is no run or still compresses, a gap or a state of another run is
/// an error naming the file), every range against the stored states
/// before anything is allocated for it, and every exported state's
/// checksum when it is read. Files are written atomically, after the
/// temporaries of interrupted exports in `out_dir` are removed.
pub fn export_ranges(
    run_dir: impl AsRef<Path>,
    ranges: Option<&[RangeInclusive<usize>]>,
    format: ExportFormat,
    out_dir: impl AsRef<Path>,
) -> Result<Vec<PathBuf>> {
    let store = RunDir::new(run_dir.as_ref());
    let stored = store.checked_series()?;
    let wanted = match ranges {
        None => stored,
        Some(ranges) => select(&store, stored.len(), ranges)?,
    };
    remove_temporaries_in(out_dir.as_ref())?;
    let mut out = Files {
        dir: out_dir.as_ref(),
        written: Vec::new(),
    };
    let mut dump = String::new();
    let mut local = String::new();
    let mut series = Vec::new();
    for &k in &wanted {
        let st = ExportState::of(&store.load_state(k)?)?;
        match format {
            ExportFormat::LammpsDump => {
                dump.push_str(&lammps_dump_frame(&st));
                local.push_str(&lammps_local_frame(&st));
            }
            ExportFormat::Vtu => {
                out.text(format!("disks_{:04}.vtu", st.step), vtu_disks(&st))?;
                out.text(format!("contacts_{:04}.vtu", st.step), vtu_contacts(&st))?;
                series.push((st.step, st.gamma));
            }
            ExportFormat::Csv => {
                let contacts = ContactRow::all(&st.contacts, st.gamma);
                out.csv(format!("contacts_{:04}.csv", st.step), &contacts)?;
                out.csv(format!("disks_{:04}.csv", st.step), &DiskRow::all(&st.sys))?;
            }
            ExportFormat::LammpsData => {
                let data = dem_core::lammps::format_data(st.sys.cell(), st.sys.particles(), None);
                out.text(format!("state_{:04}.data", st.step), data)?;
                let history = HistoryRow::all(&st.sys);
                out.csv(format!("state_{:04}.history.csv", st.step), &history)?;
            }
        }
    }
    match format {
        ExportFormat::LammpsDump => {
            out.text("dump.lammpstrj".into(), dump)?;
            out.text("contacts.lammpstrj".into(), local)?;
        }
        ExportFormat::Vtu => {
            out.text("disks.pvd".into(), pvd("disks", &series))?;
            out.text("contacts.pvd".into(), pvd("contacts", &series))?;
        }
        _ => {}
    }
    Ok(out.written)
}

/// The directory an export writes into, and the files it has written.
struct Files<'a> {
    dir: &'a Path,
    written: Vec<PathBuf>,
}

impl Files<'_> {
    /// Writes the file `name` atomically.
    fn put(&mut self, name: String, bytes: impl FnOnce(&Path) -> Result<Vec<u8>>) -> Result<()> {
        let p = self.dir.join(name);
        write_atomic(&p, &bytes(&p)?)?;
        self.written.push(p);
        Ok(())
    }

    /// Writes the text file `name`.
    fn text(&mut self, name: String, text: String) -> Result<()> {
        self.put(name, |_| Ok(text.into_bytes()))
    }

    /// Writes the CSV file `name` of the records `rows`.
    fn csv<R: Serialize + DeserializeOwned>(&mut self, name: String, rows: &[R]) -> Result<()> {
        self.put(name, |p| records_csv(p, rows))
    }
}

/// The states of `ranges` among the `stored` states 0 … stored − 1, each
/// once and ascending; a range reaching past them is an error naming its
/// first state not stored (checked before any range is expanded).
fn select(store: &RunDir, stored: usize, ranges: &[RangeInclusive<usize>]) -> Result<Vec<usize>> {
    if let Some(r) = ranges.iter().find(|r| *r.end() >= stored) {
        let k = (*r.start()).max(stored);
        return Err(Error::Store {
            path: store.state_path(k),
            message: format!("state {k} is not stored (the run has {stored} states)"),
        });
    }
    let set: std::collections::BTreeSet<usize> = ranges.iter().cloned().flatten().collect();
    Ok(set.into_iter().collect())
}

/// `ITEM: TIMESTEP`, the atom count and the triclinic box of the cell
/// h = [[L_x, χ], [0, L_y]] (LAMMPS: xlo_bound = min(0, χ),
/// xhi_bound = L_x + max(0, χ)); z spans the largest disk.
fn lammps_header(out: &mut String, st: &ExportState, count_item: &str, count: usize) {
    let cell = st.sys.cell();
    let (lx, ly, xy) = (cell.lx(), cell.ly(), cell.tilt());
    let rmax = st
        .sys
        .particles()
        .radii()
        .iter()
        .fold(0.0f64, |a, &r| a.max(r));
    let _ = writeln!(out, "ITEM: TIMESTEP\n{}", st.step);
    let _ = writeln!(out, "ITEM: {count_item}\n{count}");
    let _ = writeln!(out, "ITEM: BOX BOUNDS xy xz yz pp pp pp");
    let _ = writeln!(out, "{:?} {:?} {xy:?}", xy.min(0.0), lx + xy.max(0.0));
    let _ = writeln!(out, "0.0 {ly:?} 0.0");
    let _ = writeln!(out, "{:?} {rmax:?} 0.0", -rmax);
}

fn lammps_dump_frame(st: &ExportState) -> String {
    let disks = DiskRow::all(&st.sys);
    let mut s = String::new();
    lammps_header(&mut s, st, "NUMBER OF ATOMS", disks.len());
    s.push_str("ITEM: ATOMS id type radius x y z vx vy omegaz fx fy tqz\n");
    for d in &disks {
        let _ = writeln!(
            s,
            "{} 1 {:?} {:?} {:?} 0 {:?} {:?} {:?} {:?} {:?} {:?}",
            d.id + 1,
            d.radius,
            d.x,
            d.y,
            d.vx,
            d.vy,
            d.omega,
            d.fx,
            d.fy,
            d.torque
        );
    }
    s
}

fn lammps_local_frame(st: &ExportState) -> String {
    let mut s = String::new();
    lammps_header(&mut s, st, "NUMBER OF ENTRIES", st.contacts.len());
    s.push_str("ITEM: ENTRIES c_i c_j fn ft xi overlap lx ly\n");
    for c in &st.contacts {
        let _ = writeln!(
            s,
            "{} {} {:?} {:?} {:?} {:?} {:?} {:?}",
            c.i + 1,
            c.j + 1,
            c.fn_,
            c.ft,
            c.xi,
            c.overlap,
            c.branch.x,
            c.branch.y
        );
    }
    s
}

/// A row of `contacts_NNNN.csv`: one contact of a state, what
/// [`forcestat::csv::read_csv`] and `softshear analyse` read. Numbers as
/// `{:?}` (`0.25`, `1e-7`): the shortest digits that read back to the
/// same bits. Lengths in the mean radius r̄, forces in k_n r̄.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactRow {
    /// Strain γ of the state.
    #[serde(serialize_with = "debug")]
    pub gamma: f64,
    /// First disk (0-based).
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Normal force f_n = k_n δ.
    #[serde(serialize_with = "debug")]
    pub f_n: f64,
    /// Signed tangential force f_t along t = ẑ × n.
    #[serde(serialize_with = "debug")]
    pub f_t: f64,
    /// Orientation α = atan2(n_y, n_x) folded into [0, π), radians from x.
    #[serde(serialize_with = "debug")]
    pub alpha: f64,
    /// Branch vector l from j to i (minimum image), x.
    #[serde(serialize_with = "debug")]
    pub l_x: f64,
    /// Branch vector l, y.
    #[serde(serialize_with = "debug")]
    pub l_y: f64,
    /// Overlap δ.
    #[serde(serialize_with = "debug")]
    pub overlap: f64,
    /// Tangential spring ξ.
    #[serde(serialize_with = "debug")]
    pub xi: f64,
    /// 1 if the contact slides (|f_t| = μ f_n), else 0.
    pub sliding: u8,
}

impl ContactRow {
    /// The rows of the contacts of a state at strain `gamma`.
    pub fn all(contacts: &[ContactRecord], gamma: f64) -> Vec<ContactRow> {
        contacts
            .iter()
            .map(|c| ContactRow {
                gamma,
                i: c.i,
                j: c.j,
                f_n: c.fn_,
                f_t: c.ft,
                alpha: c.alpha,
                l_x: c.branch.x,
                l_y: c.branch.y,
                overlap: c.overlap,
                xi: c.xi,
                sliding: c.sliding.into(),
            })
            .collect()
    }
}

/// A row of `disks_NNNN.csv`: one disk of a state, its forces evaluated
/// (the elastic forces at rest); also what a frame of `dump.lammpstrj`
/// writes. Numbers as `{:?}`. Lengths in r̄, forces in k_n r̄, torques in
/// k_n r̄².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiskRow {
    /// Index of the disk in the snapshot (0-based).
    pub id: usize,
    /// Radius.
    #[serde(serialize_with = "debug")]
    pub radius: f64,
    /// Position, x.
    #[serde(serialize_with = "debug")]
    pub x: f64,
    /// Position, y.
    #[serde(serialize_with = "debug")]
    pub y: f64,
    /// Rotation angle θ, radians.
    #[serde(serialize_with = "debug")]
    pub theta: f64,
    /// Velocity, x.
    #[serde(serialize_with = "debug")]
    pub vx: f64,
    /// Velocity, y.
    #[serde(serialize_with = "debug")]
    pub vy: f64,
    /// Angular velocity ω.
    #[serde(serialize_with = "debug")]
    pub omega: f64,
    /// Force, x.
    #[serde(serialize_with = "debug")]
    pub fx: f64,
    /// Force, y.
    #[serde(serialize_with = "debug")]
    pub fy: f64,
    /// Torque.
    #[serde(serialize_with = "debug")]
    pub torque: f64,
}

impl DiskRow {
    /// The rows of the disks of `sys`.
    pub fn all(sys: &System) -> Vec<DiskRow> {
        let p = sys.particles();
        (0..p.len())
            .map(|k| {
                let (r, v, f) = (p.positions()[k], p.velocities()[k], p.forces()[k]);
                DiskRow {
                    id: k,
                    radius: p.radii()[k],
                    x: r.x,
                    y: r.y,
                    theta: p.angles()[k],
                    vx: v.x,
                    vy: v.y,
                    omega: p.angular_velocities()[k],
                    fx: f.x,
                    fy: f.y,
                    torque: p.torques()[k],
                }
            })
            .collect()
    }
}

/// A row of `state_NNNN.history.csv`: the tangential spring of one
/// touching pair, keyed as [`dem_core::System::from_parts`] takes it.
/// Numbers as `{:?}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// First disk (i < j, 0-based).
    pub i: u32,
    /// Second disk.
    pub j: u32,
    /// Image-invariant label K = k + n_i − n_j, x.
    pub key_x: i32,
    /// K, y.
    pub key_y: i32,
    /// Signed tangential spring ξ, in r̄.
    #[serde(serialize_with = "debug")]
    pub xi: f64,
    /// Unit normal at the spring's last evaluation, x.
    #[serde(serialize_with = "debug")]
    pub n_prev_x: f64,
    /// The normal, y.
    #[serde(serialize_with = "debug")]
    pub n_prev_y: f64,
}

impl HistoryRow {
    /// The rows of the contact history of `sys`.
    pub fn all(sys: &System) -> Vec<HistoryRow> {
        sys.history()
            .iter()
            .map(|h| HistoryRow {
                i: h.i,
                j: h.j,
                key_x: h.key_image.x,
                key_y: h.key_image.y,
                xi: h.xi,
                n_prev_x: h.n_prev.x,
                n_prev_y: h.n_prev.y,
            })
            .collect()
    }
}

/// A `<DataArray>` of `Float64` values with `components` per tuple.
fn data_array(out: &mut String, name: &str, components: usize, values: impl Iterator<Item = f64>) {
    let _ = write!(
        out,
        "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">"
    );
    for v in values {
        let _ = write!(out, "{v:?} ");
    }
    out.push_str("</DataArray>\n");
}

/// A VTU file of `points` (x, y, 0) with cells of `cell_type` (VTK 1:
/// vertex, 3: line) of `per_cell` consecutive points each.
fn vtu(
    points: &[[f64; 2]],
    cell_type: u8,
    per_cell: usize,
    point_data: &str,
    cell_data: &str,
) -> String {
    let cells = points.len() / per_cell;
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n",
    );
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{cells}\">",
        points.len()
    );
    s.push_str("<Points>\n");
    data_array(
        &mut s,
        "Points",
        3,
        points.iter().flat_map(|p| [p[0], p[1], 0.0]),
    );
    s.push_str(
        "</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">",
    );
    for k in 0..points.len() {
        let _ = write!(s, "{k} ");
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">");
    for c in 1..=cells {
        let _ = write!(s, "{} ", c * per_cell);
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">");
    for _ in 0..cells {
        let _ = write!(s, "{cell_type} ");
    }
    s.push_str("</DataArray>\n</Cells>\n");
    let _ = write!(
        s,
        "<PointData>\n{point_data}</PointData>\n<CellData>\n{cell_data}</CellData>\n"
    );
    s.push_str("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}

fn vtu_disks(st: &ExportState) -> String {
    let p = st.sys.particles();
    let points: Vec<[f64; 2]> = p.positions().iter().map(|r| [r.x, r.y]).collect();
    let mut pd = String::new();
    data_array(&mut pd, "radius", 1, p.radii().iter().copied());
    data_array(
        &mut pd,
        "velocity",
        3,
        p.velocities().iter().flat_map(|v| [v.x, v.y, 0.0]),
    );
    data_array(
        &mut pd,
        "force",
        3,
        p.forces().iter().flat_map(|f| [f.x, f.y, 0.0]),
    );
    data_array(&mut pd, "omega", 1, p.angular_velocities().iter().copied());
    data_array(&mut pd, "torque", 1, p.torques().iter().copied());
    vtu(&points, 1, 1, &pd, "")
}

fn vtu_contacts(st: &ExportState) -> String {
    let pos = st.sys.particles().positions();
    // Each contact is a line from x_i to x_i − l: the image of j that
    // touches i, so no line spans the periodic cell.
    let points: Vec<[f64; 2]> = st
        .contacts
        .iter()
        .flat_map(|c| {
            let a = pos[c.i as usize];
            let b = a - c.branch;
            [[a.x, a.y], [b.x, b.y]]
        })
        .collect();
    let mut cd = String::new();
    data_array(&mut cd, "f_n", 1, st.contacts.iter().map(|c| c.fn_));
    data_array(&mut cd, "f_t", 1, st.contacts.iter().map(|c| c.ft));
    data_array(&mut cd, "xi", 1, st.contacts.iter().map(|c| c.xi));
    data_array(&mut cd, "overlap", 1, st.contacts.iter().map(|c| c.overlap));
    data_array(
        &mut cd,
        "sliding",
        1,
        st.contacts.iter().map(|c| c.sliding as u8 as f64),
    );
    vtu(&points, 3, 2, "", &cd)
}

/// A ParaView collection: one dataset per state at timestep γ.
fn pvd(stem: &str, series: &[(usize, f64)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n",
    );
    for (step, gamma) in series {
        let _ = writeln!(
            s,
            "<DataSet timestep=\"{gamma:?}\" part=\"0\" file=\"{stem}_{step:04}.vtu\"/>"
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::field_names;

    /// The columns of the export CSVs, as the module documents them and
    /// their readers (forcestat, pandas, the Python tests) take them.
    #[test]
    fn the_export_csvs_keep_their_columns() {
        let header = |names: &[&str]| names.join(",");
        assert_eq!(
            header(field_names::<ContactRow>()),
            "gamma,i,j,f_n,f_t,alpha,l_x,l_y,overlap,xi,sliding"
        );
        assert_eq!(
            header(field_names::<DiskRow>()),
            "id,radius,x,y,theta,vx,vy,omega,fx,fy,torque"
        );
        assert_eq!(
            header(field_names::<HistoryRow>()),
            "i,j,key_x,key_y,xi,n_prev_x,n_prev_y"
        );
    }

    /// A state without contacts still has the header, which is what
    /// [`forcestat::csv::read_csv`] needs to read it as empty.
    #[test]
    fn a_contacts_csv_of_no_contacts_is_its_header() {
        let text = records_csv(Path::new("contacts_0000.csv"), &ContactRow::all(&[], 0.0)).unwrap();
        assert_eq!(
            text,
            b"gamma,i,j,f_n,f_t,alpha,l_x,l_y,overlap,xi,sliding\n"
        );
        let set = forcestat::csv::read_csv(text.as_slice()).unwrap();
        assert!(set.is_empty());
    }
}
