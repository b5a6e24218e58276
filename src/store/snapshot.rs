//! The snapshot file: one relaxed state, its integrity header and its checks.
//!
//! ## Format
//!
//! | offset | bytes | content |
//! |---|---|---|
//! | 0 | 8 | the magic [`SNAPSHOT_MAGIC`], `b"SOFTSHR\n"` |
//! | 8 | 4 | [`FORMAT_VERSION`], `u32` little-endian |
//! | 12 | 8 | the run's [`RunConfig::identity`], `u64` little-endian |
//! | 20 | 8 | the payload's length in bytes, `u64` little-endian |
//! | 28 | 8 | the payload's XXH3-64 checksum, `u64` little-endian |
//! | 36 | … | the payload: a [`Snapshot`] in serde + bincode 2, then, only for a run with a [`Predictor`], that predictor in bincode 2, then the run's extensions (each an 8-byte tag and the extension in bincode 2) |
//!
//! The payload uses bincode's standard configuration: little-endian,
//! integers as variable-length (varint) encodings, `f64` as 8
//! little-endian IEEE-754 bytes, sequences prefixed by their length, enums
//! by their variant index, fields in declaration order. Its first field is
//! [`Snapshot::format_version`] again; then the run's [`RunConfig`], the
//! [`Stage`], γ, the cell (h = [[L_x, χ], [0, L_y]] and its cached inverse
//! and reduced basis), the disks (structure of arrays: positions,
//! velocities, angles, angular velocities, radii, masses, wrap counters, …),
//! the contact history ([`ContactHistory`]: i, j, image key, ξ, n_prev), the
//! compression state, the shear log and the relaxation report.
//!
//! The configuration inside has the layout of the configurations before
//! [`ShearParams::predictor`](crate::ShearParams::predictor) existed (the
//! predictor is left out of it): a run without a predictor writes the
//! files it wrote before, byte for byte, and its old states stay valid. A
//! run with a predictor appends the [`Predictor`] after the snapshot
//! (`scale` as an f64, then `max_displacement` as an option: a byte 0 or
//! 1, then the f64), and reading puts it back into the configuration
//! before the identity is checked; a reader of before the predictor
//! rejects such a file (its payload decodes from fewer bytes than it has),
//! and would reject it anyway, since the identity of the configuration it
//! decodes (without the predictor) is not the header's.
//!
//! Likewise the contact law: the stored configuration holds the law's
//! parameters without [`dem_core::ContactLaw`] and rolling resistance, and
//! a run that uses either appends extensions (after the predictor, if
//! any), each the tag `SSEXT` f8 ff 7f (an f64 NaN, which no predictor
//! starts with) and the extension (an enum: its variant index, then its
//! value): the law, the rolling resistance, and the history's rolling
//! springs (a sequence, one per history entry). Runs with the linear law
//! and no rolling resistance write the bytes of before. The shear protocol
//! ([`ShearParams::protocol`](crate::ShearParams::protocol)) is such an
//! extension too: a run of another protocol than pure shear appends it
//! (variant index 3, then the [`crate::ShearProtocol`]: its variant index,
//! 1 for simple shear), and pure-shear runs write the bytes of before.
//! So are the compression's target pressure (variant 4, the f64) and its
//! rolling switch (variant 5, no value: a compression without the rolling
//! resistance).
//!
//! ## Checks on reading
//!
//! [`Snapshot::from_bytes`] rejects, naming the file: a file without the
//! magic (not a snapshot), another format version (naming both), a payload
//! shorter or longer than its header says (truncated or appended), a
//! checksum mismatch (any flipped bit), a payload that does not decode, a
//! configuration whose identity is not the header's, and content that
//! cannot be a state of the protocol ([`Snapshot::validate`]: non-finite or
//! inconsistent disks, cell or springs; a shear log that does not number
//! the states 0, 1, …). The header alone ([`SnapshotHeader::read`]) tells
//! which run a file belongs to without decoding it. Reading needs the types
//! of the same version: from Python, export the states instead
//! (`softshear export`, [`crate::export`]).

use std::path::Path;

use dem_box::Cell;
use dem_core::{ContactHistory, Particles, System};
use dem_relax::RelaxReport;
use serde::{Deserialize, Serialize};

use super::records::{CompressionState, ShearRecord};
use crate::error::{Error, Result};
use crate::simulation::config::RunConfig;
use crate::simulation::predictor::Predictor;
use crate::simulation::shear::ShearProtocol;

/// Version of the snapshot format; bumped on incompatible changes
/// (2: FIRE's parameters carry its inertia, [`dem_relax::FireInertia`];
/// 3: the magic header, the protocol's open choices in the configuration
/// and the jammed flag in the shear log; 4: the integrity header —
/// configuration identity, payload length and checksum — and the
/// convergence criterion of every state in the shear log).
pub const FORMAT_VERSION: u32 = 4;

/// The first 8 bytes of every snapshot file.
pub const SNAPSHOT_MAGIC: &[u8; 8] = b"SOFTSHR\n";

/// Length of the header before the payload: magic, version, identity,
/// length, checksum.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 8 + 8;

/// Which part of the protocol a snapshot belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    /// An accepted compression step.
    Compression {
        /// Step number.
        step: usize,
    },
    /// A stored shear state, γ = step · Δγ.
    Shear {
        /// State number (0 = the compressed state).
        step: usize,
    },
}

impl Stage {
    /// The step number within the stage (the state number of a shear state).
    pub fn step(&self) -> usize {
        match *self {
            Stage::Shear { step } | Stage::Compression { step } => step,
        }
    }
}

/// The integrity header of a snapshot file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SnapshotHeader {
    /// The format version.
    pub version: u32,
    /// [`RunConfig::identity`] of the run that wrote it.
    pub config_identity: u64,
    /// Length of the payload in bytes.
    pub payload_len: u64,
    /// XXH3-64 of the payload.
    pub checksum: u64,
}

impl SnapshotHeader {
    /// The header of `bytes`, checked against them: the magic, the format
    /// version, the payload's length and checksum. `path` names the source
    /// in errors.
    pub fn read(bytes: &[u8], path: &Path) -> Result<SnapshotHeader> {
        let header = SnapshotHeader::fixed_fields(bytes, bytes.len() as u64, path)?;
        let sum = xxhash_rust::xxh3::xxh3_64(&bytes[HEADER_LEN..]);
        if sum != header.checksum {
            return Err(Error::Store {
                path: path.to_path_buf(),
                message: format!(
                    "checksum mismatch (stored {:016x}, computed {sum:016x}): the file is corrupt",
                    header.checksum
                ),
            });
        }
        Ok(header)
    }

    /// Reads and checks the header of the file at `path` (the whole file is
    /// read: the checksum covers all of it).
    pub fn read_file(path: &Path) -> Result<SnapshotHeader> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        SnapshotHeader::read(&bytes, path)
    }

    /// Reads only the header of the file at `path` and checks what it can
    /// without the payload: the magic, the format version and the payload's
    /// length against the file's size. The checksum is not verified (a
    /// [`Snapshot::load`] does that); this is for checks across many
    /// files, such as which run each belongs to.
    pub fn peek_file(path: &Path) -> Result<SnapshotHeader> {
        use std::io::Read;
        let io = |e| Error::io(path, e);
        let mut file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let mut head = Vec::with_capacity(HEADER_LEN);
        file.by_ref()
            .take(HEADER_LEN as u64)
            .read_to_end(&mut head)
            .map_err(io)?;
        SnapshotHeader::fixed_fields(&head, len, path)
    }

    /// The fields of the header at the start of `bytes`, checked: the
    /// magic, the length (`file_len`, the whole file's), the format
    /// version and the payload length.
    fn fixed_fields(bytes: &[u8], file_len: u64, path: &Path) -> Result<SnapshotHeader> {
        let fail = |message: String| Error::Store {
            path: path.to_path_buf(),
            message,
        };
        if !bytes.starts_with(SNAPSHOT_MAGIC) {
            return Err(fail(
                "not a softshear snapshot (no SOFTSHR magic header)".into(),
            ));
        }
        if bytes.len() < HEADER_LEN {
            return Err(fail(format!(
                "truncated snapshot: {file_len} bytes, shorter than its {HEADER_LEN}-byte header"
            )));
        }
        let u64_at = |at: usize| {
            u64::from_le_bytes(
                bytes[at..at + 8]
                    .try_into()
                    .expect("8 bytes within the header"),
            )
        };
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(fail(format!(
                "snapshot format {version} is not the supported {FORMAT_VERSION}"
            )));
        }
        let header = SnapshotHeader {
            version,
            config_identity: u64_at(12),
            payload_len: u64_at(20),
            checksum: u64_at(28),
        };
        let payload = file_len - HEADER_LEN as u64;
        if payload != header.payload_len {
            return Err(fail(format!(
                "payload is {payload} bytes, its header says {} (truncated or appended to)",
                header.payload_len
            )));
        }
        Ok(header)
    }
}

/// One relaxed state with everything needed to continue from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// [`FORMAT_VERSION`] at writing.
    pub format_version: u32,
    /// The run's configuration (stored without its predictor and
    /// extensions, which follow the snapshot; see the module docs).
    #[serde(with = "stored_config")]
    pub config: RunConfig,
    /// Where in the protocol.
    pub stage: Stage,
    /// The state's strain γ: the cell's pure-shear strain (1 − a²)/(2a)
    /// for pure shear (and every compression state), k Δγ for state k of
    /// simple shear (the accumulated tilt over L_y; the cell's own tilt
    /// over L_y is γ modulo its Lees–Edwards flips).
    pub gamma: f64,
    /// The cell.
    pub cell: Cell,
    /// The disks (positions, angles, wrap counters; at rest).
    pub particles: Particles,
    /// The tangential history of every contact.
    pub history: Vec<ContactHistory>,
    /// The compression's log and adaptive-step state.
    pub compression: CompressionState,
    /// Summary of every shear state up to this one.
    pub shear_log: Vec<ShearRecord>,
    /// The relaxation that produced this state.
    pub relax: Option<RelaxReport>,
}

impl Snapshot {
    /// The snapshot of `sys` at the given stage.
    pub fn of(
        sys: &System,
        config: &RunConfig,
        stage: Stage,
        compression: &CompressionState,
        shear_log: &[ShearRecord],
        relax: Option<RelaxReport>,
    ) -> Snapshot {
        Snapshot {
            format_version: FORMAT_VERSION,
            config: *config,
            stage,
            gamma: config.shear.strain_of(shear_state(stage), sys.cell()),
            cell: sys.cell().clone(),
            particles: sys.particles().clone(),
            history: sys.history(),
            compression: compression.clone(),
            shear_log: shear_log.to_vec(),
            relax,
        }
    }

    /// Rebuilds the system (neighbour list and history) from the snapshot,
    /// with the contact law of its stage ([`RunConfig::compression_contact`]
    /// while compressing).
    pub fn system(&self) -> Result<System> {
        let contact = match self.stage {
            Stage::Compression { .. } => self.config.compression_contact(),
            Stage::Shear { .. } => self.config.contact,
        };
        Ok(System::from_parts(
            self.cell.clone(),
            self.particles.clone(),
            contact,
            self.config.skin,
            &self.history,
        )?)
    }

    /// Encodes: the header (see the module docs), then bincode 2.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut payload = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .expect("snapshot types serialise infallibly");
        if let Some(predictor) = &self.config.shear.predictor {
            let tail = bincode::serde::encode_to_vec(predictor, bincode::config::standard())
                .expect("a predictor serialises infallibly");
            payload.extend_from_slice(&tail);
        }
        for extension in Extension::of(self) {
            payload.extend_from_slice(&EXTENSION_TAG);
            let tail = bincode::serde::encode_to_vec(extension, bincode::config::standard())
                .expect("an extension serialises infallibly");
            payload.extend_from_slice(&tail);
        }
        let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
        bytes.extend_from_slice(SNAPSHOT_MAGIC);
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&self.config.identity().to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&xxhash_rust::xxh3::xxh3_64(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        bytes
    }

    /// Decodes and checks everything listed in the module docs; `path`
    /// names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Snapshot> {
        let header = SnapshotHeader::read(bytes, path)?;
        let fail = |message: String| Error::Store {
            path: path.to_path_buf(),
            message,
        };
        let payload = &bytes[HEADER_LEN..];
        let (mut snap, mut used): (Snapshot, usize) =
            bincode::serde::decode_from_slice(payload, bincode::config::standard())
                .map_err(|e| fail(format!("payload does not decode: {e}")))?;
        if used < payload.len() && !payload[used..].starts_with(&EXTENSION_TAG) {
            // A predictor follows the snapshot first, if the run has one.
            let (predictor, tail): (Predictor, usize) =
                bincode::serde::decode_from_slice(&payload[used..], bincode::config::standard())
                    .map_err(|e| {
                        fail(format!(
                            "the {} bytes after the snapshot are not a predictor: {e}",
                            payload.len() - used
                        ))
                    })?;
            snap.config.shear.predictor = Some(predictor);
            used += tail;
        }
        while used < payload.len() {
            let rest = &payload[used..];
            let Some(body) = rest.strip_prefix(&EXTENSION_TAG) else {
                return Err(fail(format!(
                    "the {} bytes after byte {used} of the payload are not an extension",
                    rest.len()
                )));
            };
            let (extension, tail): (Extension, usize) =
                bincode::serde::decode_from_slice(body, bincode::config::standard()).map_err(
                    |e| fail(format!("an extension at byte {used} does not decode: {e}")),
                )?;
            extension.apply(&mut snap).map_err(fail)?;
            used += EXTENSION_TAG.len() + tail;
        }
        if used != payload.len() {
            return Err(fail(format!(
                "payload decodes from {used} of its {} bytes",
                payload.len()
            )));
        }
        if snap.format_version != header.version {
            return Err(fail(format!(
                "payload says format {}, header {}",
                snap.format_version, header.version
            )));
        }
        if snap.config.identity() != header.config_identity {
            return Err(fail(
                "the configuration inside is not the one its header names".into(),
            ));
        }
        snap.validate().map_err(fail)?;
        Ok(snap)
    }

    /// Whether the content can be a state of the protocol: the disks, cell
    /// and springs are finite and consistent ([`Particles::validate`],
    /// [`Cell::validate`], [`ContactHistory::validate`]),
    /// every disk lies within a cell length of the cell, γ
    /// is the cell's strain, and the logs are consistent with the stage (a
    /// shear state `k` carries the records of states 0 … k in order; the
    /// compression log has one record per step tried). Returns what is
    /// wrong.
    pub fn validate(&self) -> std::result::Result<(), String> {
        self.config
            .validate()
            .map_err(|e| format!("its configuration is invalid: {e}"))?;
        self.particles
            .validate()
            .map_err(|e| format!("its disks are invalid: {e}"))?;
        self.cell
            .validate()
            .map_err(|e| format!("its cell is invalid: {e}"))?;
        // Stored positions are wrapped into the cell at every neighbour-list
        // rebuild and drift less than the skin between rebuilds.
        if let Some((i, r)) = self
            .particles
            .positions()
            .iter()
            .enumerate()
            .find(|(_, r)| {
                let s = self.cell.to_fractional(**r);
                !(s.x >= -1.0 && s.x <= 2.0 && s.y >= -1.0 && s.y <= 2.0)
            })
        {
            return Err(format!(
                "its disks are invalid: disk {i} at ({:e}, {:e}) lies far outside the cell",
                r.x, r.y
            ));
        }
        ContactHistory::validate(&self.history, &self.particles)
            .map_err(|e| format!("its contact history is invalid: {e}"))?;
        let shear = &self.config.shear;
        let strain = shear.strain_of(shear_state(self.stage), &self.cell);
        if self.gamma.to_bits() != strain.to_bits() {
            return Err(format!(
                "γ = {} is not its state's strain {strain}",
                self.gamma,
            ));
        }
        if shear.protocol == ShearProtocol::SimpleShear {
            check_simple_shear_cell(&self.cell, self.gamma)?;
        }
        let (c, log) = (&self.compression.state, &self.compression.log);
        if log.len() != c.steps {
            return Err(format!(
                "the compression log has {} records for {} steps",
                log.len(),
                c.steps
            ));
        }
        match self.stage {
            Stage::Compression { step } => {
                if step > c.steps || !self.shear_log.is_empty() {
                    return Err(format!(
                        "compression step {step} of {} steps with {} shear records",
                        c.steps,
                        self.shear_log.len()
                    ));
                }
            }
            Stage::Shear { step } => {
                if !c.done {
                    return Err(format!("shear state {step} of an unfinished compression"));
                }
                let numbered = self.shear_log.iter().enumerate().all(|(k, r)| r.step == k);
                if self.shear_log.len() != step + 1 || !numbered {
                    return Err(format!(
                        "shear state {step} carries {} records not numbered 0 … {step}",
                        self.shear_log.len()
                    ));
                }
            }
        }
        Ok(())
    }

    /// Writes the snapshot atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        super::files::write_atomic(path, &self.to_bytes())
    }

    /// The stage that the snapshot in `bytes` holds, from the first fields
    /// of its payload alone (the rest is not decoded): for checks across
    /// many files, such as whether every state sits under its own number.
    /// `path` names the source in errors.
    pub fn stage_in(bytes: &[u8], path: &Path) -> Result<Stage> {
        /// The payload's leading fields, in [`Snapshot`]'s order.
        #[derive(Deserialize)]
        struct Leading {
            _format_version: u32,
            #[serde(deserialize_with = "stored_config::deserialize")]
            _config: RunConfig,
            stage: Stage,
        }
        let payload = bytes.get(HEADER_LEN..).unwrap_or_default();
        let (leading, _): (Leading, usize) =
            bincode::serde::decode_from_slice(payload, bincode::config::standard()).map_err(
                |e| Error::Store {
                    path: path.to_path_buf(),
                    message: format!("payload does not decode: {e}"),
                },
            )?;
        Ok(leading.stage)
    }

    /// Reads and checks a snapshot file ([`Snapshot::from_bytes`]).
    pub fn load(path: &Path) -> Result<Snapshot> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Snapshot::from_bytes(&bytes, path)
    }
}

/// The shear state number of a stage (`None` while compressing).
fn shear_state(stage: Stage) -> Option<usize> {
    match stage {
        Stage::Shear { step } => Some(step),
        Stage::Compression { .. } => None,
    }
}

/// Whether `cell` is the cell of a simple-shear state at strain `gamma`:
/// its tilt is γ L_y modulo L_x (the Lees–Edwards flips), to the rounding
/// the steps accumulate, and within [−L_x/2, L_x/2].
fn check_simple_shear_cell(cell: &Cell, gamma: f64) -> std::result::Result<(), String> {
    let (lx, ly, tilt) = (cell.lx(), cell.ly(), cell.tilt());
    let turns = (gamma * ly - tilt) / lx;
    let off = (turns - turns.round()).abs();
    if !(off <= 1e-9 * (1.0 + gamma) && tilt.abs() <= 0.5 * lx * (1.0 + 1e-12)) {
        return Err(format!(
            "its cell's tilt {tilt} is not γ L_y = {} modulo L_x = {lx} within [−L_x/2, L_x/2]",
            gamma * ly
        ));
    }
    Ok(())
}

/// Marks an [`Extension`] after the snapshot: eight bytes that read as an
/// f64 NaN, which a predictor (whose first field, its scale, is finite)
/// never starts with.
const EXTENSION_TAG: [u8; 8] = *b"SSEXT\xf8\xff\x7f";

/// A part of the configuration that the stored configuration leaves out
/// while it is at its default, appended after the snapshot (and after a
/// predictor) as [`EXTENSION_TAG`] and the extension in bincode 2, so that
/// runs that do not use it keep the bytes (and old states) of before it
/// existed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Extension {
    /// A contact law other than the linear one
    /// ([`dem_core::ContactParams::law`]).
    ContactLaw(dem_core::ContactLaw),
    /// Rolling resistance ([`dem_core::ContactParams::rolling`]).
    Rolling(dem_core::RollingResistance),
    /// The rolling springs ξ_r of the history, entry by entry (only with
    /// rolling resistance).
    RollingSprings(Vec<f64>),
    /// A shear protocol other than pure shear
    /// ([`ShearParams::protocol`](crate::ShearParams::protocol)).
    ShearProtocol(ShearProtocol),
    /// The compression's target pressure
    /// ([`crate::CompressionParams::target_pressure`]).
    TargetPressure(f64),
    /// A compression without the rolling resistance
    /// ([`crate::CompressionParams::rolling`] = `false`).
    CompressionWithoutRolling,
}

impl Extension {
    /// The extensions `snap` needs, in their order in the file.
    fn of(snap: &Snapshot) -> Vec<Extension> {
        let contact = &snap.config.contact;
        let mut out = Vec::new();
        if !contact.law.is_linear() {
            out.push(Extension::ContactLaw(contact.law));
        }
        if let Some(rolling) = contact.rolling {
            out.push(Extension::Rolling(rolling));
            out.push(Extension::RollingSprings(
                snap.history.iter().map(|h| h.xi_roll).collect(),
            ));
        }
        let protocol = snap.config.shear.protocol;
        if !protocol.is_pure_shear() {
            out.push(Extension::ShearProtocol(protocol));
        }
        if let Some(p) = snap.config.compression.target_pressure {
            out.push(Extension::TargetPressure(p));
        }
        if !snap.config.compression.rolling {
            out.push(Extension::CompressionWithoutRolling);
        }
        out
    }

    /// Puts the extension back into the decoded snapshot.
    fn apply(self, snap: &mut Snapshot) -> std::result::Result<(), String> {
        match self {
            Extension::ContactLaw(law) => snap.config.contact.law = law,
            Extension::Rolling(rolling) => snap.config.contact.rolling = Some(rolling),
            Extension::RollingSprings(springs) => {
                if springs.len() != snap.history.len() {
                    return Err(format!(
                        "{} rolling springs for {} history entries",
                        springs.len(),
                        snap.history.len()
                    ));
                }
                for (h, xi_roll) in snap.history.iter_mut().zip(springs) {
                    h.xi_roll = xi_roll;
                }
            }
            Extension::ShearProtocol(ShearProtocol::PureShear) => {
                return Err("an extension names pure shear, which is never stored".into());
            }
            Extension::ShearProtocol(protocol) => snap.config.shear.protocol = protocol,
            Extension::TargetPressure(p) => snap.config.compression.target_pressure = Some(p),
            Extension::CompressionWithoutRolling => snap.config.compression.rolling = false,
        }
        Ok(())
    }
}

/// The configuration as the snapshot stores it: [`RunConfig`] without
/// [`ShearParams::predictor`](crate::ShearParams::predictor), the
/// extensions' fields (contact law, rolling resistance, shear protocol,
/// the compression's target pressure and rolling switch), field for
/// field in the order of [`RunConfig`] (so the bytes are those of the
/// configurations before the predictor). The destructurings name every
/// field, so a new field of [`RunConfig`] or [`ShearParams`] does not
/// compile here until it is given a place in the format.
mod stored_config {
    use dem_core::{ContactLaw, ContactParams};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use crate::simulation::config::{
        CompressionParams, OnUnjam, RelaxerChoice, RunConfig, ShearParams, SpringLoading,
    };
    use dem_core::packing::PackingParams;

    #[derive(Serialize, Deserialize)]
    struct StoredShear {
        gamma_max: f64,
        dgamma: f64,
        spring_loading: SpringLoading,
        on_unjam: OnUnjam,
    }

    /// The contact law's parameters without the law and the rolling
    /// resistance (extensions).
    #[derive(Serialize, Deserialize)]
    struct StoredContact {
        kn: f64,
        kt_ratio: f64,
        mu: f64,
        gamma_n: f64,
        gamma_t: f64,
    }

    impl StoredContact {
        fn of(p: &ContactParams) -> StoredContact {
            let ContactParams {
                law: _,
                rolling: _,
                kn,
                kt_ratio,
                mu,
                gamma_n,
                gamma_t,
            } = *p;
            StoredContact {
                kn,
                kt_ratio,
                mu,
                gamma_n,
                gamma_t,
            }
        }

        fn linear(self) -> ContactParams {
            ContactParams {
                law: ContactLaw::Linear,
                rolling: None,
                kn: self.kn,
                kt_ratio: self.kt_ratio,
                mu: self.mu,
                gamma_n: self.gamma_n,
                gamma_t: self.gamma_t,
            }
        }
    }

    /// The compression's parameters without the target pressure and the
    /// rolling switch (extensions).
    #[derive(Serialize, Deserialize)]
    struct StoredCompression {
        target_overlap: f64,
        overlap_tolerance: f64,
        initial_step: f64,
        max_step: f64,
        min_step: f64,
        max_steps: usize,
        mu: Option<f64>,
    }

    impl StoredCompression {
        fn of(c: &CompressionParams) -> StoredCompression {
            let CompressionParams {
                target_overlap,
                overlap_tolerance,
                initial_step,
                max_step,
                min_step,
                max_steps,
                mu,
                target_pressure: _,
                rolling: _,
            } = *c;
            StoredCompression {
                target_overlap,
                overlap_tolerance,
                initial_step,
                max_step,
                min_step,
                max_steps,
                mu,
            }
        }

        fn without_extensions(self) -> CompressionParams {
            CompressionParams {
                target_overlap: self.target_overlap,
                overlap_tolerance: self.overlap_tolerance,
                initial_step: self.initial_step,
                max_step: self.max_step,
                min_step: self.min_step,
                max_steps: self.max_steps,
                mu: self.mu,
                target_pressure: None,
                rolling: true,
            }
        }
    }

    #[derive(Serialize, Deserialize)]
    struct StoredConfig {
        packing: PackingParams,
        contact: StoredContact,
        skin: f64,
        relaxer: RelaxerChoice,
        compression: StoredCompression,
        shear: StoredShear,
    }

    pub(super) fn serialize<S: Serializer>(config: &RunConfig, s: S) -> Result<S::Ok, S::Error> {
        let RunConfig {
            packing,
            contact,
            skin,
            relaxer,
            compression,
            shear:
                ShearParams {
                    protocol: _,
                    gamma_max,
                    dgamma,
                    spring_loading,
                    on_unjam,
                    predictor: _,
                },
        } = *config;
        StoredConfig {
            packing,
            contact: StoredContact::of(&contact),
            skin,
            relaxer,
            compression: StoredCompression::of(&compression),
            shear: StoredShear {
                gamma_max,
                dgamma,
                spring_loading,
                on_unjam,
            },
        }
        .serialize(s)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<RunConfig, D::Error> {
        let StoredConfig {
            packing,
            contact,
            skin,
            relaxer,
            compression,
            shear:
                StoredShear {
                    gamma_max,
                    dgamma,
                    spring_loading,
                    on_unjam,
                },
        } = StoredConfig::deserialize(d)?;
        Ok(RunConfig {
            packing,
            contact: contact.linear(),
            skin,
            relaxer,
            compression: compression.without_extensions(),
            shear: ShearParams {
                protocol: crate::simulation::shear::ShearProtocol::PureShear,
                gamma_max,
                dgamma,
                spring_loading,
                on_unjam,
                predictor: None,
            },
        })
    }
}
