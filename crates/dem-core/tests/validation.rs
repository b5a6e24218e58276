//! Constructors and `System::from_parts` reject corrupt or degenerate input
//! with typed errors: never a panic, an abort or a NaN later.
//!
//! Stored parts are corrupted through their serialised form (bincode, as
//! snapshots store them), because serde skips the constructors' checks.

use dem_box::{Cell, CellParams};
use dem_core::{
    ContactHistory, ContactParams, CoreError, Dashpots, Image, Particles, System, Vector,
};
use proptest::prelude::*;
use serde::{Deserialize, Serialize};

/// The fields of [`Particles`] in their serialised order, so that tests
/// can corrupt any of them.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct RawParticles {
    pos: Vec<Vector>,
    vel: Vec<Vector>,
    theta: Vec<f64>,
    omega: Vec<f64>,
    force: Vec<Vector>,
    torque: Vec<f64>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    inertia: Vec<f64>,
    image: Vec<Image>,
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

fn to_raw(p: &Particles) -> RawParticles {
    let bytes = bincode::serde::encode_to_vec(p, config()).unwrap();
    bincode::serde::decode_from_slice(&bytes, config())
        .unwrap()
        .0
}

fn from_raw(raw: &RawParticles) -> Particles {
    let bytes = bincode::serde::encode_to_vec(raw, config()).unwrap();
    bincode::serde::decode_from_slice(&bytes, config())
        .unwrap()
        .0
}

fn params() -> ContactParams {
    ContactParams::default()
}

/// 16 unit disks on a 4 × 4 grid of spacing 1.9 in a periodic 7.6 cell:
/// every disk touches its four neighbours, and after a small shear and a
/// second evaluation the springs are loaded. Returns the cell, the disks
/// and the history.
fn loaded_grid() -> (Cell, Particles, Vec<ContactHistory>) {
    let cell = Cell::square(7.6).unwrap();
    let pos = (0..16)
        .map(|k| Vector::new(0.5 + 1.9 * (k % 4) as f64, 0.7 + 1.9 * (k / 4) as f64))
        .collect();
    let p = Particles::new(pos, vec![1.0; 16]).unwrap();
    let mut sys = System::new(cell, p, params(), 0.3).unwrap();
    sys.particles_mut().velocities_mut()[3] = Vector::new(0.01, -0.02);
    sys.compute_forces(Dashpots::On).unwrap();
    sys.deform(|c| c.simple_shear(0.01)).unwrap();
    sys.compute_forces(Dashpots::On).unwrap();
    let history = sys.history();
    assert_eq!(history.len(), 32);
    assert!(history.iter().any(|h| h.xi != 0.0));
    (sys.cell().clone(), sys.particles().clone(), history)
}

/// Whether a system that was accepted is sound: a force evaluation returns
/// (Ok or a typed error) and, if Ok, gives finite forces and pressure.
fn assert_healthy(mut sys: System) {
    if sys.compute_forces(Dashpots::On).is_ok() {
        let p = sys.particles();
        assert!(p.forces().iter().all(|f| f.is_finite()), "non-finite force");
        assert!(
            p.torques().iter().all(|t| t.is_finite()),
            "non-finite torque"
        );
        let pressure = sys.stress().pressure;
        assert!(pressure.is_finite(), "pressure {pressure}");
    }
}

#[test]
fn a_huge_dilute_cell_is_binned_within_bounds() {
    // 1e15 wide with unit disks: (1e15/2.3)² bins overflowed the bin count
    // (a panic in debug builds, an allocation abort in release).
    let cell = Cell::square(1e15).unwrap();
    let p = Particles::new(
        vec![
            Vector::new(1.0, 1.0),
            Vector::new(2.9, 1.0),
            Vector::new(5e14, 5e14),
        ],
        vec![1.0; 3],
    )
    .unwrap();
    let mut sys = System::new(cell, p, params(), 0.3).unwrap();
    let totals = sys.compute_forces(Dashpots::Off).unwrap();
    assert_eq!(totals.contacts, 1);
    assert!((totals.normal_force_sum - 0.1).abs() < 1e-9);
    assert!(sys.stress().pressure.is_finite() && sys.stress().pressure > 0.0);
}

#[test]
fn a_cell_whose_area_underflows_is_an_error_not_a_nan_pressure() {
    // Cell::square(1e-300) had area 0 and NaN widths; NaN ≤ needed was
    // false, so the size check passed and the pressure was 0/0.
    assert!(Cell::square(1e-300).is_err());
    // The size check itself holds for the smallest cells allowed.
    let cell = Cell::square(Cell::MIN_LENGTH).unwrap();
    let p = Particles::new(vec![Vector::ZERO], vec![1.0]).unwrap();
    assert!(matches!(
        System::new(cell, p, params(), 0.3),
        Err(CoreError::CellTooSmall { .. })
    ));
}

#[test]
fn coincident_disks_are_an_error() {
    let at = |pos: Vec<Vector>, l: f64| {
        let p = Particles::new(pos, vec![1.0; 3]).unwrap();
        System::new(Cell::square(l).unwrap(), p, params(), 0.3)
    };
    let same = vec![
        Vector::new(1.0, 1.0),
        Vector::new(5.0, 5.0),
        Vector::new(5.0, 5.0),
    ];
    // Binned search (20 wide) and the all-images search of a small cell (5 wide).
    for l in [20.0, 5.5] {
        match at(same.clone(), l) {
            Err(CoreError::CoincidentDisks { i: 1, j: 2 }) => {}
            other => panic!("cell {l}: expected CoincidentDisks, got {other:?}"),
        }
    }
    // On a periodic image of each other: the same point after wrapping.
    let images = vec![
        Vector::new(0.0, 3.0),
        Vector::new(8.0, 8.0),
        Vector::new(20.0, 3.0),
    ];
    assert!(matches!(
        at(images, 20.0),
        Err(CoreError::CoincidentDisks { i: 0, j: 2 })
    ));
    // Moved onto each other later: the next rebuild says so.
    let mut sys = at(
        vec![
            Vector::new(1.0, 1.0),
            Vector::new(2.5, 1.0),
            Vector::new(9.0, 9.0),
        ],
        20.0,
    )
    .unwrap();
    sys.particles_mut().positions_mut()[1] = Vector::new(1.0, 1.0);
    assert!(matches!(
        sys.rebuild_neighbors(),
        Err(CoreError::CoincidentDisks { i: 0, j: 1 })
    ));
}

#[test]
fn absurd_positions_and_image_counters_are_errors() {
    let sys = |pos: Vector, image: Image| {
        let mut p = Particles::new(vec![Vector::new(1.0, 1.0), pos], vec![1.0; 2]).unwrap();
        p.set_images(vec![Image::ZERO, image]).unwrap();
        System::new(Cell::square(10.0).unwrap(), p, params(), 0.3)
    };
    // 1e300 used to be accepted: its wrap count saturated at i32::MAX.
    let e = sys(Vector::new(1e300, 1.0), Image::ZERO).unwrap_err();
    assert!(
        matches!(
            e,
            CoreError::InvalidParticle {
                index: 1,
                field: "position",
                ..
            }
        ),
        "{e}"
    );
    // A counter at i32::MAX overflowed when the wrap was added.
    let e = sys(Vector::new(15.0, 1.0), Image::new(i32::MAX, 0)).unwrap_err();
    assert!(
        matches!(
            e,
            CoreError::InvalidParticle {
                index: 1,
                field: "image",
                ..
            }
        ),
        "{e}"
    );
    // Far but sane: a thousand cells away is wrapped in.
    let mut ok = sys(Vector::new(1e4 + 5.0, 1.0), Image::ZERO).unwrap();
    assert_eq!(ok.particles().images()[1], Image::new(1000, 0));
    assert!(ok.compute_forces(Dashpots::Off).is_ok());
}

#[test]
fn a_flip_whose_relabelling_would_overflow_is_an_error_and_changes_nothing() {
    let mut p = Particles::new(
        vec![Vector::new(1.0, 1.0), Vector::new(5.0, 5.0)],
        vec![1.0; 2],
    )
    .unwrap();
    p.set_images(vec![Image::ZERO, Image::new(0, Particles::MAX_IMAGE)])
        .unwrap();
    let mut sys = System::new(Cell::square(10.0).unwrap(), p, params(), 0.3).unwrap();
    let before = (sys.cell().clone(), sys.particles().clone());
    // A flip by 2^20 cell lengths: 2^20 · 2^28 does not fit in i32.
    let dgamma = f64::from(dem_box::MAX_FLIP_SHIFT);
    let e = sys.deform(|c| c.simple_shear(dgamma)).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter { .. }), "{e}");
    assert_eq!(sys.cell(), &before.0);
    assert_eq!(sys.particles(), &before.1);
}

#[test]
fn radii_whose_mass_or_inertia_is_not_normal_are_rejected() {
    for r in [1e-200, 1e-80, 1e80, 1e200] {
        let e = Particles::new(vec![Vector::ZERO], vec![r]).unwrap_err();
        assert!(
            matches!(
                e,
                CoreError::InvalidParticle {
                    field: "radius",
                    ..
                }
            ),
            "R = {r}: {e}"
        );
    }
    for r in [1e-70, 1e70] {
        assert!(
            Particles::new(vec![Vector::ZERO], vec![r]).is_ok(),
            "R = {r}"
        );
    }
}

#[test]
fn validate_names_the_array_or_field_of_a_corrupt_particle_set() {
    let (_, p, _) = loaded_grid();
    assert!(p.validate().is_ok());
    let base = to_raw(&p);
    let check = |edit: &dyn Fn(&mut RawParticles), field: &str| {
        let mut raw = base.clone();
        edit(&mut raw);
        let e = from_raw(&raw).validate().unwrap_err();
        let message = e.to_string();
        assert!(message.contains(field), "{field}: {message}");
    };
    check(&|r| r.vel[3].x = f64::NAN, "velocity");
    check(&|r| r.pos[0].y = f64::INFINITY, "position");
    check(&|r| r.theta[5] = f64::NEG_INFINITY, "angle");
    check(&|r| r.omega[2] = f64::NAN, "angular velocity");
    check(&|r| r.force[2].y = f64::NAN, "force");
    check(&|r| r.torque[9] = f64::INFINITY, "torque");
    check(&|r| r.radius[1] = -1.0, "radius");
    check(&|r| r.mass[1] = 2.0, "mass");
    check(&|r| r.inertia[4] = 0.0, "moment of inertia");
    check(&|r| r.image[4] = Image::new(0, i32::MIN), "image");
    check(&|r| r.radius[7] = 1.01, "mass");
    check(&|r| r.omega.truncate(15), "angular velocities");
    check(&|r| r.image.push(Image::ZERO), "images");
    check(&|r| r.vel[8] = Vector::new(1e300, 0.0), "velocity");
    check(&|r| r.omega[8] = -1e300, "angular velocity");
}

#[test]
fn from_parts_rejects_a_corrupt_history() {
    let (cell, p, history) = loaded_grid();
    let rebuild =
        |h: &[ContactHistory]| System::from_parts(cell.clone(), p.clone(), params(), 0.3, h);
    assert!(rebuild(&history).is_ok());
    let corrupt = |edit: &dyn Fn(&mut ContactHistory)| {
        let mut h = history.clone();
        edit(&mut h[5]);
        match rebuild(&h) {
            Err(CoreError::InvalidHistory { index: 5, .. }) => {}
            other => panic!("expected InvalidHistory for entry 5, got {other:?}"),
        }
    };
    // An index past the last disk used to panic (index out of bounds).
    corrupt(&|h| h.j = 16);
    corrupt(&|h| h.i = u32::MAX);
    corrupt(&|h| std::mem::swap(&mut h.i, &mut h.j));
    corrupt(&|h| h.xi = f64::NAN);
    corrupt(&|h| h.n_prev = Vector::new(f64::INFINITY, 0.0));
    corrupt(&|h| h.n_prev = Vector::new(2.0, 0.0));
    corrupt(&|h| h.key_image = Image::new(i32::MAX, 0));
    let mut twice = history.clone();
    twice.insert(6, twice[2]);
    assert!(matches!(
        rebuild(&twice),
        Err(CoreError::InvalidHistory { index: 6, .. })
    ));
}

/// One corruption of a system's stored parts.
#[derive(Debug, Clone)]
enum Edit {
    /// Set one number of one particle array.
    Particle {
        array: usize,
        index: usize,
        component: usize,
        value: f64,
    },
    /// Set one image counter component.
    ParticleImage {
        index: usize,
        component: usize,
        value: i32,
    },
    /// Cut one particle array to `len` entries (or grow it by one).
    Truncate { array: usize, len: usize },
    /// Set one number of one history entry.
    HistoryValue {
        entry: usize,
        field: usize,
        value: f64,
    },
    /// Set one index or image label of one history entry.
    HistoryIndex {
        entry: usize,
        field: usize,
        value: i64,
    },
    /// Drop one history entry (benign: the contact starts afresh).
    DropContact { entry: usize },
    /// Repeat one history entry.
    DuplicateContact { entry: usize },
    /// Set the skin.
    Skin { value: f64 },
    /// Set one cell parameter.
    CellParam { which: usize, value: f64 },
}

/// What the edit must give.
#[derive(Debug, PartialEq)]
enum Expect {
    Err,
    Ok,
    Either,
}

fn wild_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e300),
        Just(-1e300),
        Just(1e-300),
        Just(0.0),
        Just(-1.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE / 4.0),
        -10.0..10.0f64,
    ]
}

fn wild_i64() -> impl Strategy<Value = i64> {
    prop_oneof![
        Just(i64::from(i32::MAX)),
        Just(i64::from(i32::MIN)),
        Just(i64::from(u32::MAX)),
        Just(16),
        Just(17),
        Just(1 << 29),
        -3..20i64,
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (0..9usize, 0..16usize, 0..2usize, wild_f64())
            .prop_map(|(array, index, component, value)| Edit::Particle { array, index, component, value }),
        1 => (0..16usize, 0..2usize, prop_oneof![Just(i32::MAX), Just(i32::MIN), Just(1 << 29), -5..5i32])
            .prop_map(|(index, component, value)| Edit::ParticleImage { index, component, value }),
        1 => (0..10usize, 0..18usize).prop_map(|(array, len)| Edit::Truncate { array, len }),
        2 => (0..32usize, 0..3usize, wild_f64())
            .prop_map(|(entry, field, value)| Edit::HistoryValue { entry, field, value }),
        2 => (0..32usize, 0..4usize, wild_i64())
            .prop_map(|(entry, field, value)| Edit::HistoryIndex { entry, field, value }),
        1 => (0..32usize).prop_map(|entry| Edit::DropContact { entry }),
        1 => (0..32usize).prop_map(|entry| Edit::DuplicateContact { entry }),
        1 => wild_f64().prop_map(|value| Edit::Skin { value }),
        1 => (0..3usize, wild_f64()).prop_map(|(which, value)| Edit::CellParam { which, value }),
    ]
}

/// Applies `edit` to the parts and says what [`System::from_parts`] must
/// return. `None` for the cell: the corrupt cell did not deserialise (the
/// typed error a loader gets before from_parts).
fn apply(
    edit: &Edit,
    cell: &Cell,
    raw: &mut RawParticles,
    history: &mut Vec<ContactHistory>,
    skin: &mut f64,
) -> (Option<Cell>, Expect) {
    let mut out_cell = Some(cell.clone());
    let expect = match *edit {
        Edit::Particle {
            array,
            index,
            component,
            value,
        } => {
            let finite = value.is_finite();
            let set_vec = |v: &mut Vec<Vector>| {
                if component == 0 {
                    v[index].x = value
                } else {
                    v[index].y = value
                }
            };
            match array {
                // Positions, velocities, forces: any finite value is data
                // (a far position is a typed error, a huge velocity is not).
                0 => set_vec(&mut raw.pos),
                1 => set_vec(&mut raw.vel),
                2 => set_vec(&mut raw.force),
                3 => raw.theta[index] = value,
                4 => raw.omega[index] = value,
                5 => raw.torque[index] = value,
                6 => raw.radius[index] = value,
                7 => raw.mass[index] = value,
                _ => raw.inertia[index] = value,
            }
            // Radii, masses and inertia are tied together: any change of
            // one breaks m = π R² or I = m R²/2.
            let original = [1.0, std::f64::consts::PI, 0.5 * std::f64::consts::PI];
            if !finite || (array >= 6 && value != original[array - 6]) {
                Expect::Err
            } else if array == 0 {
                // A position far outside the cell is an error, one nearby
                // is data (however much the disks then overlap).
                Expect::Either
            } else if (array == 1 || array == 4) && value.abs() > 1e150 {
                // A velocity whose kinetic energy overflows.
                Expect::Err
            } else {
                // Large velocities, any angle and stale forces are data.
                Expect::Ok
            }
        }
        Edit::ParticleImage {
            index,
            component,
            value,
        } => {
            if component == 0 {
                raw.image[index].x = value
            } else {
                raw.image[index].y = value
            }
            if value.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs() {
                Expect::Err
            } else {
                Expect::Ok
            }
        }
        Edit::Truncate { array, len } => {
            let n = raw.pos.len();
            let len = if len == n { n + 1 } else { len };
            macro_rules! resize {
                ($v:expr) => {{
                    let fill = $v[0].clone();
                    $v.resize(len, fill)
                }};
            }
            match array {
                0 => resize!(raw.pos),
                1 => resize!(raw.vel),
                2 => resize!(raw.theta),
                3 => resize!(raw.omega),
                4 => resize!(raw.force),
                5 => resize!(raw.torque),
                6 => resize!(raw.radius),
                7 => resize!(raw.mass),
                8 => resize!(raw.inertia),
                _ => resize!(raw.image),
            }
            Expect::Err
        }
        Edit::HistoryValue {
            entry,
            field,
            value,
        } => {
            let h = &mut history[entry];
            match field {
                0 => h.xi = value,
                1 => h.n_prev.x = value,
                _ => h.n_prev.y = value,
            }
            if !value.is_finite() || (field > 0 && (h.n_prev.length_squared() - 1.0).abs() > 1e-6) {
                Expect::Err
            } else {
                // Any finite spring is data (the Coulomb cap bounds its force).
                Expect::Ok
            }
        }
        Edit::HistoryIndex {
            entry,
            field,
            value,
        } => {
            let h = &mut history[entry];
            match field {
                0 => h.i = value as u32,
                1 => h.j = value as u32,
                2 => h.key_image.x = value as i32,
                _ => h.key_image.y = value as i32,
            }
            let h = *h;
            let duplicate = history
                .iter()
                .filter(|o| (o.i, o.j, o.key_image) == (h.i, h.j, h.key_image))
                .count()
                > 1;
            let bad_index = h.i >= h.j || h.j >= 16;
            let bad_image = h.key_image.x.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs()
                || h.key_image.y.unsigned_abs() > Particles::MAX_IMAGE.unsigned_abs();
            if bad_index || bad_image || duplicate {
                Expect::Err
            } else {
                // Another valid key: the entry matches no pair (or another
                // one) and is dropped or attached at the rebuild.
                Expect::Ok
            }
        }
        Edit::DropContact { entry } => {
            history.remove(entry);
            Expect::Ok
        }
        Edit::DuplicateContact { entry } => {
            let h = history[entry];
            history.push(h);
            Expect::Err
        }
        Edit::Skin { value } => {
            *skin = value;
            if !(value.is_finite() && value > 0.0) || value >= 7.6 - 2.0 {
                Expect::Err
            } else {
                Expect::Either
            }
        }
        Edit::CellParam { which, value } => {
            let mut c: CellParams = cell.clone().into();
            match which {
                0 => c.lx = value,
                1 => c.ly = value,
                _ => c.tilt = value,
            }
            out_cell = Cell::try_from(c).ok();
            Expect::Either
        }
    };
    (out_cell, expect)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A valid system's parts with one value corrupted: from_parts returns
    /// a typed error (always for a non-finite number, a bad index or a
    /// truncated array) or, for a benign change, a system whose forces and
    /// pressure are finite. It never panics.
    #[test]
    fn from_parts_survives_one_corrupt_value(edit in edit()) {
        let (cell, particles, history0) = loaded_grid();
        let mut raw = to_raw(&particles);
        let mut history = history0.clone();
        let mut skin = 0.3;
        let (cell, expect) = apply(&edit, &cell, &mut raw, &mut history, &mut skin);
        let Some(cell) = cell else {
            // The corrupt cell failed to deserialise: already a typed error.
            return Ok(());
        };
        let particles = from_raw(&raw);
        let result = std::panic::catch_unwind(|| {
            System::from_parts(cell, particles, params(), skin, &history)
        });
        let result = match result {
            Ok(r) => r,
            Err(_) => return Err(TestCaseError::fail(format!("from_parts panicked on {edit:?}"))),
        };
        match (&result, expect) {
            (Ok(_), Expect::Err) => prop_assert!(false, "{edit:?} was accepted"),
            (Err(e), Expect::Ok) => prop_assert!(false, "{edit:?} was rejected: {e}"),
            _ => {}
        }
        if let Ok(sys) = result {
            let healthy = std::panic::catch_unwind(move || assert_healthy(sys));
            prop_assert!(healthy.is_ok(), "accepted {edit:?} but the system is unsound");
        }
    }
}
