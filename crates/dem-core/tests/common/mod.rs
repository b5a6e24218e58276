//! Shared helpers of the dem-core integration tests.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use dem_box::Cell;
use dem_core::{ContactParams, Particles, System, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` disks with radii uniform in [0.8, 1.2] at uniformly random positions
/// (overlaps allowed) in `cell`, at rest, with random angles.
pub fn random_particles(cell: &Cell, n: usize, seed: u64) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pos = (0..n)
        .map(|_| cell.to_cartesian(Vector::new(rng.random(), rng.random())))
        .collect();
    let radii = (0..n).map(|_| rng.random_range(0.8..1.2)).collect();
    let mut p = Particles::new(pos, radii).unwrap();
    for t in p.angles_mut() {
        *t = rng.random_range(-3.0..3.0);
    }
    p
}

/// A system of `n` random disks at packing fraction about `phi`.
pub fn random_system(cell: Cell, n: usize, seed: u64, params: ContactParams) -> System {
    let p = random_particles(&cell, n, seed);
    System::new(cell, p, params, 0.3).unwrap()
}

/// A square cell holding `n` disks of mean radius 1 at packing fraction `phi`.
pub fn square_for(n: usize, phi: f64) -> Cell {
    let area = n as f64 * std::f64::consts::PI * (1.0 + 0.04 / 3.0) / phi;
    Cell::square(area.sqrt()).unwrap()
}

/// Random small displacements and rotations of every disk.
pub fn jiggle(sys: &mut System, amplitude: f64, rng: &mut ChaCha8Rng) {
    let p = sys.particles_mut().view_mut();
    for i in 0..p.pos.len() {
        p.pos[i] +=
            Vector::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * amplitude;
        p.theta[i] += rng.random_range(-1.0..1.0) * amplitude;
    }
}

/// A touching pair's forces recomputed from positions, velocities and the
/// stored spring, independently of the force loop.
pub struct Recomputed {
    /// First disk.
    pub i: usize,
    /// Second disk.
    pub j: usize,
    /// Branch vector r_ij.
    pub branch: Vector,
    /// Contact geometry.
    pub geometry: dem_core::ContactGeometry,
    /// Forces (dashpots included, with the system's law).
    pub force: dem_core::ContactForce,
}

/// Every touching pair of `sys`, recomputed (see [`Recomputed`]).
pub fn recomputed_contacts(sys: &System) -> Vec<Recomputed> {
    use dem_core::{ContactGeometry, contact_force, contact_velocities, effective_mass};
    let p = sys.particles();
    sys.neighbors()
        .pairs()
        .filter(|s| s.touching)
        .map(|s| {
            let (i, j) = (s.i as usize, s.j as usize);
            let r = p.positions()[i] - p.positions()[j] - s.offset;
            let g = ContactGeometry::new(r, p.radii()[i], p.radii()[j]).unwrap();
            let (vn, vt) = contact_velocities(
                &g,
                p.velocities()[i] - p.velocities()[j],
                p.angular_velocities()[i],
                p.angular_velocities()[j],
            );
            // ξ is already capped, so the law reproduces the stored force.
            let mut xi = s.xi;
            let meff = effective_mass(p.mass()[i], p.mass()[j]);
            let force = contact_force(sys.params(), &g, vn, vt, meff, &mut xi);
            Recomputed {
                i,
                j,
                branch: r,
                geometry: g,
                force,
            }
        })
        .collect()
}

/// A file of the tests' data directory.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// One snapshot of a LAMMPS `dump custom`: the columns by name, per atom id.
pub struct Snapshot {
    pub columns: Vec<String>,
    pub rows: HashMap<u64, Vec<f64>>,
}

impl Snapshot {
    pub fn get(&self, id: u64, column: &str) -> f64 {
        let c = self.columns.iter().position(|n| n == column).unwrap();
        self.rows[&id][c]
    }
}

/// The snapshots of a dump, by timestep.
pub fn read_dump(name: &str) -> HashMap<u64, Snapshot> {
    let text = std::fs::read_to_string(data(name)).unwrap();
    let mut out = HashMap::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if line != "ITEM: TIMESTEP" {
            continue;
        }
        let step: u64 = lines.next().unwrap().trim().parse().unwrap();
        assert_eq!(lines.next(), Some("ITEM: NUMBER OF ATOMS"));
        let n: usize = lines.next().unwrap().trim().parse().unwrap();
        let header = lines.find(|l| l.starts_with("ITEM: ATOMS")).unwrap();
        let columns: Vec<String> = header
            .split_whitespace()
            .skip(2)
            .map(String::from)
            .collect();
        let rows = (0..n)
            .map(|_| {
                let v: Vec<f64> = lines
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|x| x.parse().unwrap())
                    .collect();
                (v[0] as u64, v)
            })
            .collect();
        out.insert(step, Snapshot { columns, rows });
    }
    out
}

/// max_i |F_i − F_i^LAMMPS| / max_i |F_i^LAMMPS| and the same for the
/// torques (over max |T|).
pub fn differences(sys: &System, ids: &[u64], lammps: &Snapshot) -> (f64, f64) {
    let p = sys.particles();
    let (mut df, mut fmax, mut dt, mut tmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (k, &id) in ids.iter().enumerate() {
        let f = Vector::new(lammps.get(id, "fx"), lammps.get(id, "fy"));
        let t = lammps.get(id, "tqz");
        df = df.max((p.forces()[k] - f).length());
        fmax = fmax.max(f.length());
        dt = dt.max((p.torques()[k] - t).abs());
        tmax = tmax.max(t.abs());
    }
    (df / fmax, if tmax > 0.0 { dt / tmax } else { dt })
}
