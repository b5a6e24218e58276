//! LAMMPS data files (`atom_style sphere`, 2D, orthogonal or tilted box).
//!
//! Read: a header (`N atoms`, `N atom types`, `xlo xhi`, `ylo yhi`,
//! `zlo zhi`, optional `xy xz yz`), an `Atoms # sphere` section with lines
//! `id type diameter density x y z [ix iy iz]` and an optional `Velocities`
//! section `id vx vy vz wx wy wz`. Positions are shifted so that the cell's
//! lower-left corner is the origin. LAMMPS' density column is mass over the
//! *sphere* volume; softshear's disks have m = π R² whatever it says, and the
//! writer puts the density that gives LAMMPS the same mass, 3/(4R).
//!
//! The reader trusts nothing in the file: counts are checked against the
//! file's size before anything is allocated, repeated header lines and
//! sections are errors (not silent overwrites), and every number must be
//! finite and in range (box, positions within 2^20 box lengths, image
//! flags, diameters, velocities), each error a [`CoreError::Parse`] naming
//! the line (see [`parse_data`]).

use std::path::Path;

use dem_box::{Cell, CellError};

use crate::error::CoreError;
use crate::math::{Image, Real, Vector};
use crate::particles::Particles;

/// The content of a LAMMPS data file.
#[derive(Debug, Clone)]
pub struct LammpsData {
    /// The periodic cell (origin at the box's lower-left corner).
    pub cell: Cell,
    /// The box's lower-left corner (xlo, ylo) in the file.
    pub origin: Vector,
    /// LAMMPS atom ids, in particle order.
    pub ids: Vec<u64>,
    /// The disks (positions relative to `origin`, velocities, ω = w_z,
    /// image flags).
    pub particles: Particles,
}

/// Section keywords of LAMMPS data files (first word of the header line).
const SECTIONS: &[&str] = &[
    "Atoms",
    "Velocities",
    "Masses",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Pair",
    "PairIJ",
    "Bond",
    "Angle",
    "Dihedral",
    "Improper",
    "BondBond",
    "BondAngle",
    "MiddleBondTorsion",
    "EndBondTorsion",
    "AngleTorsion",
    "AngleAngleTorsion",
    "BondBond13",
    "AngleAngle",
];

fn is_section(word: &str) -> bool {
    SECTIONS.contains(&word)
}

fn parse_err(path: &Path, line: usize, message: impl Into<String>) -> CoreError {
    CoreError::Parse {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

fn field<T: std::str::FromStr>(
    tokens: &[&str],
    idx: usize,
    name: &str,
    path: &Path,
    line: usize,
) -> Result<T, CoreError> {
    let tok = tokens.get(idx).ok_or_else(|| {
        parse_err(
            path,
            line,
            format!("missing field `{name}` (column {})", idx + 1),
        )
    })?;
    tok.parse::<T>().map_err(|_| {
        parse_err(
            path,
            line,
            format!("field `{name}` = `{tok}` is not a valid number"),
        )
    })
}

/// Reads a LAMMPS data file from disk.
pub fn read_data_file(path: impl AsRef<Path>) -> Result<LammpsData, CoreError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| CoreError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_data(&text, path)
}

/// Fewest bytes an `Atoms` line can take: the six fields the reader needs
/// (`id type diameter density x y`), one character each, five separators
/// and a newline. A header count above `text.len() / MIN_ATOM_LINE` (plus
/// the last line's missing newline) cannot be true.
const MIN_ATOM_LINE: usize = 12;

/// Largest number of box lengths an atom may lie outside the box (2^20, as
/// the neighbour list allows): beyond that a position is corrupt.
const MAX_BOX_LENGTHS: Real = 1_048_576.0;

/// Parses the text of a LAMMPS data file; `path` names it in errors.
///
/// ```
/// let text = "comment\n\n2 atoms\n1 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n\n\
///             Atoms # sphere\n\n1 1 2.0 1.0 1 1 0 0 0 0\n2 1 1.0 1.0 4 1 0 0 0 0\n";
/// let d = dem_core::lammps::parse_data(text, std::path::Path::new("<doc>")).unwrap();
/// assert_eq!(d.ids, vec![1, 2]);
/// assert_eq!(d.particles.radii(), &[1.0, 0.5]);
/// ```
///
/// Every error is a [`CoreError::Parse`] naming the line: besides
/// malformed lines, a header count the file is too short to hold (checked
/// before anything is allocated), a header line or a section given twice, a
/// degenerate box (see [`Cell::new`]), non-finite numbers, a position more
/// than 2^20 box lengths outside the box, image flags beyond
/// ±[`Particles::MAX_IMAGE`], a diameter whose mass or inertia is not a
/// normal number, velocities whose kinetic energy overflows, and a
/// `Velocities` section that does not list every atom exactly once.
pub fn parse_data(text: &str, path: &Path) -> Result<LammpsData, CoreError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    lines.next(); // first line is a comment
    let header = Header::parse(&mut lines, path)?;
    let (n_line, n) = header
        .atoms
        .ok_or_else(|| parse_err(path, 1, "header has no `N atoms` line"))?;
    check_room(text, n, n_line, path)?;
    let (cell, origin) = header.cell(path)?;
    let mut table = AtomTable::with_capacity(n);
    let mut seen_sections: Vec<(String, usize)> = Vec::new();
    let mut section = header.first_section;
    while let Some((sec_line, name)) = section.take() {
        if let Some((_, first)) = seen_sections.iter().find(|s| s.0 == name) {
            return Err(parse_err(
                path,
                sec_line,
                format!("second `{name}` section (the first starts at line {first})"),
            ));
        }
        seen_sections.push((name.clone(), sec_line));
        let (count, next) = read_section(&mut lines, &name, sec_line, path, |t, ln| {
            match name.as_str() {
                "Atoms" => table.atom_line(t, ln, &cell, origin, path),
                "Velocities" => table.velocity_line(t, ln, path),
                _ => Ok(()), // Masses: softshear's masses are π R²
            }
        })?;
        table.check_count(&name, count, n, sec_line, path)?;
        section = next;
    }
    if !seen_sections.iter().any(|s| s.0 == "Atoms") {
        return Err(parse_err(path, 1, "no Atoms section"));
    }
    let (ids, particles) = table.into_parts()?;
    Ok(LammpsData {
        cell,
        origin,
        ids,
        particles,
    })
}

/// The header lines' values, each with the line it came from.
#[derive(Default)]
struct Header {
    atoms: Option<(usize, usize)>,
    x: Option<(usize, Real, Real)>,
    y: Option<(usize, Real, Real)>,
    tilt: Option<(usize, Real)>,
    /// The first section keyword and its line, where the header ends.
    first_section: Option<(usize, String)>,
}

impl Header {
    /// Reads header lines up to the first section keyword; a header line
    /// given twice or not recognised is an error.
    fn parse<'a>(
        lines: &mut impl Iterator<Item = (usize, &'a str)>,
        path: &Path,
    ) -> Result<Header, CoreError> {
        let mut h = Header::default();
        let mut seen: Vec<(&'static str, usize)> = Vec::new();
        let mut once = |what: &'static str, ln: usize| match seen.iter().find(|s| s.0 == what) {
            Some(&(_, first)) => Err(parse_err(
                path,
                ln,
                format!("second `{what}` header line (the first is line {first})"),
            )),
            None => {
                seen.push((what, ln));
                Ok(())
            }
        };
        let bounds = |t: &[&str], lo: &str, hi: &str, ln: usize| -> Result<_, CoreError> {
            Ok((
                ln,
                finite(field(t, 0, lo, path, ln)?, lo, path, ln)?,
                finite(field(t, 1, hi, path, ln)?, hi, path, ln)?,
            ))
        };
        for (ln, raw) in lines {
            let l = content(raw);
            if l.is_empty() {
                continue;
            }
            let t: Vec<&str> = l.split_whitespace().collect();
            if l.ends_with("atoms") && t.len() == 2 {
                once("atoms", ln)?;
                h.atoms = Some((ln, field(&t, 0, "atoms", path, ln)?));
            } else if l.ends_with("atom types") {
                // one type is all softshear uses; nothing to keep
                once("atom types", ln)?;
            } else if l.ends_with("xlo xhi") {
                once("xlo xhi", ln)?;
                h.x = Some(bounds(&t, "xlo", "xhi", ln)?);
            } else if l.ends_with("ylo yhi") {
                once("ylo yhi", ln)?;
                h.y = Some(bounds(&t, "ylo", "yhi", ln)?);
            } else if l.ends_with("zlo zhi") {
                once("zlo zhi", ln)?;
            } else if l.ends_with("xy xz yz") {
                once("xy xz yz", ln)?;
                h.tilt = Some((ln, finite(field(&t, 0, "xy", path, ln)?, "xy", path, ln)?));
            } else if is_section(t[0]) {
                h.first_section = Some((ln, t[0].to_string()));
                break;
            } else {
                return Err(parse_err(
                    path,
                    ln,
                    format!("unrecognised header line `{l}`"),
                ));
            }
        }
        Ok(h)
    }

    /// The cell and the box's lower-left corner; an invalid box is an error
    /// on the header line that makes it so.
    fn cell(&self, path: &Path) -> Result<(Cell, Vector), CoreError> {
        let (x_line, xlo, xhi) = self
            .x
            .ok_or_else(|| parse_err(path, 1, "header has no `xlo xhi` line"))?;
        let (y_line, ylo, yhi) = self
            .y
            .ok_or_else(|| parse_err(path, 1, "header has no `ylo yhi` line"))?;
        let (tilt_line, xy) = self.tilt.unwrap_or((x_line, 0.0));
        let cell = Cell::new(xhi - xlo, yhi - ylo, xy).map_err(|e| {
            let line = match &e {
                CellError::NonPositiveLength { name: "ly", .. }
                | CellError::NotFinite { name: "ly", .. }
                | CellError::LengthOutOfRange { name: "ly", .. } => y_line,
                CellError::TiltOutOfRange { .. } | CellError::NotFinite { name: "tilt", .. } => {
                    tilt_line
                }
                _ => x_line,
            };
            parse_err(path, line, format!("invalid box: {e}"))
        })?;
        Ok((cell, Vector::new(xlo, ylo)))
    }
}

/// A line without its comment, trimmed.
fn content(raw: &str) -> &str {
    raw.split('#').next().unwrap_or("").trim()
}

/// Each atom needs a line of at least [`MIN_ATOM_LINE`] bytes: a count the
/// text cannot hold is an error before anything is allocated for it.
fn check_room(text: &str, n: usize, n_line: usize, path: &Path) -> Result<(), CoreError> {
    let room = (text.len() + 1) / MIN_ATOM_LINE;
    if n > room {
        return Err(parse_err(
            path,
            n_line,
            format!(
                "header says {n} atoms, but the file's {} bytes hold at most {room} atom lines",
                text.len()
            ),
        ));
    }
    Ok(())
}

/// Feeds the lines of section `name` (starting at `sec_line`) to `line`, up
/// to the next section keyword; returns the number of lines and the next
/// section. An unsupported section is an error.
fn read_section<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    name: &str,
    sec_line: usize,
    path: &Path,
    mut line: impl FnMut(&[&str], usize) -> Result<(), CoreError>,
) -> Result<(usize, Option<(usize, String)>), CoreError> {
    let mut count = 0;
    for (ln, raw) in lines {
        let l = content(raw);
        if l.is_empty() {
            continue;
        }
        let first = l.split_whitespace().next().unwrap_or("");
        if is_section(first) {
            return Ok((count, Some((ln, first.to_string()))));
        }
        if !matches!(name, "Atoms" | "Velocities" | "Masses") {
            return Err(parse_err(
                path,
                sec_line,
                format!("unsupported section `{name}`"),
            ));
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        line(&t, ln)?;
        count += 1;
    }
    Ok((count, None))
}

/// The atoms read so far, in file order, and their velocities.
struct AtomTable {
    ids: Vec<u64>,
    pos: Vec<Vector>,
    radii: Vec<Real>,
    images: Vec<Image>,
    /// Empty until a `Velocities` section starts, then one entry per atom.
    vel: Vec<Option<(Vector, Real)>>,
    index_of: std::collections::HashMap<u64, usize>,
}

impl AtomTable {
    fn with_capacity(n: usize) -> AtomTable {
        AtomTable {
            ids: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            radii: Vec::with_capacity(n),
            images: Vec::with_capacity(n),
            vel: Vec::new(),
            index_of: std::collections::HashMap::new(),
        }
    }

    /// One `Atoms` line: `id type diameter density x y z [ix iy iz]`.
    fn atom_line(
        &mut self,
        t: &[&str],
        ln: usize,
        cell: &Cell,
        origin: Vector,
        path: &Path,
    ) -> Result<(), CoreError> {
        let id: u64 = field(t, 0, "id", path, ln)?;
        let d: Real = field(t, 2, "diameter", path, ln)?;
        let density: Real = field(t, 3, "density", path, ln)?;
        finite(density, "density", path, ln)?;
        let px = finite(field(t, 4, "x", path, ln)?, "x", path, ln)?;
        let py = finite(field(t, 5, "y", path, ln)?, "y", path, ln)?;
        let img = if t.len() >= 10 {
            Image::new(field(t, 7, "ix", path, ln)?, field(t, 8, "iy", path, ln)?)
        } else {
            Image::ZERO
        };
        if !(d.is_finite() && d > 0.0) {
            return Err(parse_err(
                path,
                ln,
                format!("diameter {d} must be positive"),
            ));
        }
        let (m, inertia) = disk_mass_inertia(0.5 * d);
        if !(m.is_normal() && inertia.is_normal()) {
            return Err(parse_err(
                path,
                ln,
                format!(
                    "diameter {d} is out of range: the disk's mass or moment of inertia would underflow or overflow"
                ),
            ));
        }
        let r = Vector::new(px, py) - origin;
        let s = cell.to_fractional(r);
        if !(s.is_finite() && s.abs().max_element() <= MAX_BOX_LENGTHS) {
            return Err(parse_err(
                path,
                ln,
                format!("position ({px}, {py}) is more than 2^20 box lengths outside the box"),
            ));
        }
        let limit = Particles::MAX_IMAGE.unsigned_abs();
        if img.x.unsigned_abs() > limit || img.y.unsigned_abs() > limit {
            return Err(parse_err(
                path,
                ln,
                format!("image flags ({}, {}) are beyond ±2^28", img.x, img.y),
            ));
        }
        if self.index_of.insert(id, self.ids.len()).is_some() {
            return Err(parse_err(path, ln, format!("duplicate atom id {id}")));
        }
        self.ids.push(id);
        self.pos.push(r);
        self.radii.push(0.5 * d);
        self.images.push(img);
        Ok(())
    }

    /// One `Velocities` line: `id vx vy vz wx wy wz`.
    fn velocity_line(&mut self, t: &[&str], ln: usize, path: &Path) -> Result<(), CoreError> {
        let id: u64 = field(t, 0, "id", path, ln)?;
        let vx = finite(field(t, 1, "vx", path, ln)?, "vx", path, ln)?;
        let vy = finite(field(t, 2, "vy", path, ln)?, "vy", path, ln)?;
        let wz = finite(field(t, 6, "wz", path, ln)?, "wz", path, ln)?;
        let Some(&k) = self.index_of.get(&id) else {
            return Err(parse_err(
                path,
                ln,
                format!("velocity for unknown atom id {id}"),
            ));
        };
        let (m, inertia) = disk_mass_inertia(self.radii[k]);
        let v = Vector::new(vx, vy);
        if !(0.5 * m * v.length_squared()).is_finite() || !(0.5 * inertia * wz * wz).is_finite() {
            return Err(parse_err(
                path,
                ln,
                format!(
                    "velocity ({vx}, {vy}, w = {wz}) of atom {id} is so large that its kinetic energy overflows"
                ),
            ));
        }
        if self.vel.is_empty() {
            self.vel = vec![None; self.ids.len()];
        }
        if self.vel[k].replace((v, wz)).is_some() {
            return Err(parse_err(
                path,
                ln,
                format!("second velocity for atom id {id}"),
            ));
        }
        Ok(())
    }

    /// A section's line count against what the header and the atoms say.
    fn check_count(
        &self,
        name: &str,
        count: usize,
        n: usize,
        sec_line: usize,
        path: &Path,
    ) -> Result<(), CoreError> {
        if name == "Atoms" && count != n {
            return Err(parse_err(
                path,
                sec_line,
                format!("Atoms section has {count} lines, header says {n} atoms"),
            ));
        }
        if name == "Velocities" && count != self.ids.len() {
            return Err(parse_err(
                path,
                sec_line,
                format!(
                    "Velocities section has {count} lines, but there are {} atoms",
                    self.ids.len()
                ),
            ));
        }
        Ok(())
    }

    /// The atom ids and the disks, checked ([`Particles::new`]), with their
    /// images and velocities.
    fn into_parts(self) -> Result<(Vec<u64>, Particles), CoreError> {
        let mut particles = Particles::new(self.pos, self.radii)?;
        particles.set_images(self.images)?;
        for (k, v) in self.vel.into_iter().enumerate() {
            if let Some((v, w)) = v {
                particles.velocities_mut()[k] = v;
                particles.angular_velocities_mut()[k] = w;
            }
        }
        Ok((self.ids, particles))
    }
}

/// Mass π R² and moment of inertia m R²/2 of a disk of radius `r`, as
/// [`Particles::new`] computes them.
fn disk_mass_inertia(r: Real) -> (Real, Real) {
    let m = std::f64::consts::PI * r * r;
    (m, 0.5 * m * r * r)
}

/// `value` if it is finite, else a parse error naming `name` and the line.
fn finite(value: Real, name: &str, path: &Path, line: usize) -> Result<Real, CoreError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(parse_err(
            path,
            line,
            format!("field `{name}` = {value} is not finite"),
        ))
    }
}

/// Writes the text of a LAMMPS data file for `particles` in `cell` (origin
/// at 0), with the given ids (1..=N when `None`).
pub fn format_data(cell: &Cell, particles: &Particles, ids: Option<&[u64]>) -> String {
    use std::fmt::Write as _;
    let n = particles.len();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "LAMMPS data file written by softshear (atom_style sphere, 2D)\n"
    );
    let _ = writeln!(s, "{n} atoms\n1 atom types\n");
    let _ = writeln!(s, "0 {:?} xlo xhi", cell.lx());
    let _ = writeln!(s, "0 {:?} ylo yhi", cell.ly());
    let _ = writeln!(s, "-0.5 0.5 zlo zhi");
    if cell.tilt() != 0.0 {
        let _ = writeln!(s, "{:?} 0 0 xy xz yz", cell.tilt());
    }
    let _ = writeln!(s, "\nAtoms # sphere\n");
    let id = |k: usize| ids.map_or(k as u64 + 1, |v| v[k]);
    for k in 0..n {
        let r = particles.radii()[k];
        let p = particles.positions()[k];
        let img = particles.images()[k];
        let _ = writeln!(
            s,
            "{} 1 {:?} {:?} {:?} {:?} 0 {} {} 0",
            id(k),
            2.0 * r,
            0.75 / r,
            p.x,
            p.y,
            img.x,
            img.y
        );
    }
    let _ = writeln!(s, "\nVelocities\n");
    for k in 0..n {
        let v = particles.velocities()[k];
        let w = particles.angular_velocities()[k];
        let _ = writeln!(s, "{} {:?} {:?} 0 0 0 {:?}", id(k), v.x, v.y, w);
    }
    s
}

/// Writes a LAMMPS data file atomically: a reader sees the old file or the
/// whole new one, never a part (a temporary file beside it, synced, then
/// renamed over it).
pub fn write_data_file(
    path: impl AsRef<Path>,
    cell: &Cell,
    particles: &Particles,
    ids: Option<&[u64]>,
) -> Result<(), CoreError> {
    let path = path.as_ref();
    let io = |source| CoreError::Io {
        path: path.to_path_buf(),
        source,
    };
    safe_write::write(path, format_data(cell, particles, ids).as_bytes()).map_err(io)
}
