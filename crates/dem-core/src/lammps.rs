//! LAMMPS data files (`atom_style sphere`, 2D, orthogonal or tilted box).
//!
//! Read: a header (`N atoms`, `N atom types`, `xlo xhi`, `ylo yhi`,
//! `zlo zhi`, optional `xy xz yz`), an `Atoms # sphere` section with lines
//! `id type diameter density x y z [ix iy iz]` and an optional `Velocities`
//! section `id vx vy vz wx wy wz`. Positions are shifted so that the cell's
//! lower-left corner is the origin. LAMMPS' density column is mass over the
//! *sphere* volume; softshear's disks have m = π R² whatever it says, and the
//! writer puts the density that gives LAMMPS the same mass, 3/(4R).

use std::io::Write;
use std::path::Path;

use dem_box::Cell;

use crate::math::{Image, Real, Vector};
use crate::{CoreError, Particles};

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

/// Parses the text of a LAMMPS data file; `path` names it in errors.
///
/// ```
/// let text = "comment\n\n2 atoms\n1 atom types\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n\n\
///             Atoms # sphere\n\n1 1 2.0 1.0 1 1 0 0 0 0\n2 1 1.0 1.0 4 1 0 0 0 0\n";
/// let d = dem_core::lammps::parse_data(text, std::path::Path::new("<doc>")).unwrap();
/// assert_eq!(d.ids, vec![1, 2]);
/// assert_eq!(d.particles.radii(), &[1.0, 0.5]);
/// ```
pub fn parse_data(text: &str, path: &Path) -> Result<LammpsData, CoreError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    lines.next(); // first line is a comment
    let mut natoms: Option<usize> = None;
    let mut x: Option<(Real, Real)> = None;
    let mut y: Option<(Real, Real)> = None;
    let mut tilt = 0.0;
    let mut section: Option<(usize, String)> = None;
    for (ln, raw) in lines.by_ref() {
        let l = raw.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        if l.ends_with("atoms") && t.len() == 2 {
            natoms = Some(field(&t, 0, "atoms", path, ln)?);
        } else if l.ends_with("atom types") {
            // one type is all softshear uses; nothing to keep
        } else if l.ends_with("xlo xhi") {
            x = Some((
                field(&t, 0, "xlo", path, ln)?,
                field(&t, 1, "xhi", path, ln)?,
            ));
        } else if l.ends_with("ylo yhi") {
            y = Some((
                field(&t, 0, "ylo", path, ln)?,
                field(&t, 1, "yhi", path, ln)?,
            ));
        } else if l.ends_with("zlo zhi") {
        } else if l.ends_with("xy xz yz") {
            tilt = field(&t, 0, "xy", path, ln)?;
        } else if is_section(t[0]) {
            section = Some((ln, t[0].to_string()));
            break;
        } else {
            return Err(parse_err(
                path,
                ln,
                format!("unrecognised header line `{l}`"),
            ));
        }
    }
    let n = natoms.ok_or_else(|| parse_err(path, 1, "header has no `N atoms` line"))?;
    let (xlo, xhi) = x.ok_or_else(|| parse_err(path, 1, "header has no `xlo xhi` line"))?;
    let (ylo, yhi) = y.ok_or_else(|| parse_err(path, 1, "header has no `ylo yhi` line"))?;
    let cell = Cell::new(xhi - xlo, yhi - ylo, tilt)?;
    let origin = Vector::new(xlo, ylo);

    let mut ids = Vec::with_capacity(n);
    let mut pos = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    let mut images = Vec::with_capacity(n);
    let mut vel: Vec<Option<(Vector, Real)>> = Vec::new();
    let mut index_of = std::collections::HashMap::new();
    let mut have_atoms = false;
    while let Some((sec_line, name)) = section.take() {
        let mut count = 0;
        let mut next = None;
        for (ln, raw) in lines.by_ref() {
            let l = raw.split('#').next().unwrap_or("").trim();
            if l.is_empty() {
                continue;
            }
            let first = l.split_whitespace().next().unwrap_or("");
            if is_section(first) {
                next = Some((ln, first.to_string()));
                break;
            }
            let t: Vec<&str> = l.split_whitespace().collect();
            match name.as_str() {
                "Atoms" => {
                    let id: u64 = field(&t, 0, "id", path, ln)?;
                    let d: Real = field(&t, 2, "diameter", path, ln)?;
                    let _density: Real = field(&t, 3, "density", path, ln)?;
                    let px: Real = field(&t, 4, "x", path, ln)?;
                    let py: Real = field(&t, 5, "y", path, ln)?;
                    let img = if t.len() >= 10 {
                        Image::new(field(&t, 7, "ix", path, ln)?, field(&t, 8, "iy", path, ln)?)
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
                    if index_of.insert(id, ids.len()).is_some() {
                        return Err(parse_err(path, ln, format!("duplicate atom id {id}")));
                    }
                    ids.push(id);
                    pos.push(Vector::new(px, py) - origin);
                    radii.push(0.5 * d);
                    images.push(img);
                }
                "Velocities" => {
                    let id: u64 = field(&t, 0, "id", path, ln)?;
                    let vx: Real = field(&t, 1, "vx", path, ln)?;
                    let vy: Real = field(&t, 2, "vy", path, ln)?;
                    let wz: Real = field(&t, 6, "wz", path, ln)?;
                    let Some(&k) = index_of.get(&id) else {
                        return Err(parse_err(
                            path,
                            ln,
                            format!("velocity for unknown atom id {id}"),
                        ));
                    };
                    if vel.is_empty() {
                        vel = vec![None; n];
                    }
                    vel[k] = Some((Vector::new(vx, vy), wz));
                }
                "Masses" => {} // softshear's masses are π R²
                other => {
                    return Err(parse_err(
                        path,
                        sec_line,
                        format!("unsupported section `{other}`"),
                    ));
                }
            }
            count += 1;
        }
        if name == "Atoms" {
            have_atoms = true;
            if count != n {
                return Err(parse_err(
                    path,
                    sec_line,
                    format!("Atoms section has {count} lines, header says {n} atoms"),
                ));
            }
        }
        section = next;
    }
    if !have_atoms {
        return Err(parse_err(path, 1, "no Atoms section"));
    }
    let mut particles = Particles::new(pos, radii)?;
    particles.set_images(images)?;
    for (k, v) in vel.into_iter().enumerate() {
        if let Some((v, w)) = v {
            particles.velocities_mut()[k] = v;
            particles.angular_velocities_mut()[k] = w;
        }
    }
    Ok(LammpsData {
        cell,
        origin,
        ids,
        particles,
    })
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

/// Writes a LAMMPS data file atomically (temporary file, then rename).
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
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    f.write_all(format_data(cell, particles, ids).as_bytes())
        .map_err(io)?;
    f.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}
