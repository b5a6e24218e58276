//! Setting configuration fields by their dotted paths (`compression.mu`,
//! `shear.protocol.biaxial.tolerance`): the one mechanism behind the
//! command's flags, sweep axes and calibration knobs.
//!
//! Edits apply, in order, to the configuration's JSON with every optional
//! field spelled out (so `shear.predictor` exists to be set even while
//! unset); the result is read back as a [`RunConfig`], where an unknown
//! field or a value of the wrong type is an error; and only the merged
//! configuration is validated, so that every value is judged with the others
//! in force (a `dgamma` is checked against the `gamma_max` it will run with).

use serde::Serialize;
use serde_json::Value;

use crate::error::{Error, Result};
use crate::simulation::config::{RunConfig, spell_out_unset};

/// One edit of a configuration: the dotted path of a field and its value,
/// as JSON (TOML's `nan` arrives as null, which only an optional field
/// takes).
///
/// ```
/// use softshear::{FieldEdit, RunConfig};
/// let c = RunConfig::default()
///     .with_fields(&[FieldEdit::new("compression.mu", 0.2), FieldEdit::new("packing.n", 300)])
///     .unwrap();
/// assert_eq!((c.compression.mu, c.packing.n), (Some(0.2), 300));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FieldEdit {
    /// The field's dotted path, e.g. `contact.mu`.
    pub path: String,
    /// Its new value.
    pub value: Value,
}

impl FieldEdit {
    /// The edit setting `path` to `value` (anything that serialises as the
    /// field does).
    pub fn new(path: impl Into<String>, value: impl Serialize) -> FieldEdit {
        FieldEdit {
            path: path.into(),
            // Numbers, strings, options and the configuration's own types
            // all serialise; a map with non-string keys, the one failure,
            // is no field's value.
            value: serde_json::to_value(value).unwrap_or(Value::Null),
        }
    }
}

impl FieldEdit {
    /// The edits that turn `from` into `to`: one per leaf field whose value
    /// differs, in the order of their paths. A preset defined as a
    /// configuration ([`RunConfig::paper_match`]) is applied to another
    /// (a file) as the edits between the defaults and the preset.
    ///
    /// ```
    /// use softshear::{FieldEdit, RunConfig};
    /// let edits = FieldEdit::between(&RunConfig::default(), &RunConfig::paper());
    /// assert_eq!(edits, vec![FieldEdit::new("packing.n", 20_000)]);
    /// let preset = RunConfig::paper_match();
    /// let mut file = RunConfig::default();
    /// file.contact.mu = 0.3;
    /// let c = file.with_fields(&FieldEdit::between(&RunConfig::default(), &preset)).unwrap();
    /// assert_eq!((c.contact.mu, c.compression.mu), (0.3, preset.compression.mu));
    /// ```
    pub fn between(from: &RunConfig, to: &RunConfig) -> Vec<FieldEdit> {
        let mut edits = Vec::new();
        leaf_differences(
            &ConfigFields::of(from).0,
            &ConfigFields::of(to).0,
            "",
            &mut edits,
        );
        edits
    }
}

/// Appends to `out` an edit for every leaf under `prefix` where `a` and `b`
/// differ (a field present on one side only is a leaf of the other's
/// value).
fn leaf_differences(a: &Value, b: &Value, prefix: &str, out: &mut Vec<FieldEdit>) {
    let path = |key: &str| {
        if prefix.is_empty() {
            key.to_string()
        } else {
            format!("{prefix}.{key}")
        }
    };
    match (a, b) {
        (Value::Object(ma), Value::Object(mb)) if ma.keys().eq(mb.keys()) => {
            for (key, va) in ma {
                leaf_differences(va, &mb[key], &path(key), out);
            }
        }
        _ if a != b => out.push(FieldEdit {
            path: prefix.to_string(),
            value: b.clone(),
        }),
        _ => {}
    }
}

/// Why a set of edits gives no configuration.
#[derive(Debug, thiserror::Error)]
pub enum EditError {
    /// Edit `index` names no field.
    #[error("{message}")]
    Path {
        /// Which edit.
        index: usize,
        /// Why (naming the fields that exist where the path went wrong).
        message: String,
    },
    /// The edited JSON is no configuration (a value of the wrong type).
    #[error("{0}")]
    Read(String),
    /// The merged configuration is invalid.
    #[error(transparent)]
    Invalid(Box<Error>),
}

/// A base configuration to edit by field paths: its JSON with every
/// optional field spelled out.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigFields(Value);

impl ConfigFields {
    /// The fields of `base`.
    pub fn of(base: &RunConfig) -> ConfigFields {
        let mut value = serde_json::to_value(base).unwrap_or(Value::Null);
        spell_out_unset(&mut value);
        ConfigFields(value)
    }

    /// Whether `path` names a field, or why not.
    pub fn check_path(&self, path: &str) -> std::result::Result<(), String> {
        field_slot(&mut self.0.clone(), path).map(|_| ())
    }

    /// Whether the field at `path` may be unset (take null).
    pub fn admits_null(&self, path: &str) -> std::result::Result<bool, String> {
        let mut value = self.0.clone();
        *field_slot(&mut value, path)? = Value::Null;
        Ok(serde_json::from_value::<RunConfig>(value).is_ok())
    }

    /// The base with `edits` applied in order, validated as a whole.
    pub fn apply(&self, edits: &[FieldEdit]) -> std::result::Result<RunConfig, EditError> {
        let mut value = self.0.clone();
        for (index, e) in edits.iter().enumerate() {
            *field_slot(&mut value, &e.path)
                .map_err(|message| EditError::Path { index, message })? = e.value.clone();
        }
        let config: RunConfig =
            serde_json::from_value(value).map_err(|e| EditError::Read(e.to_string()))?;
        config
            .validate()
            .map_err(|e| EditError::Invalid(Box::new(e)))?;
        Ok(config)
    }
}

impl RunConfig {
    /// This configuration with `edits` applied in order ([`FieldEdit`]),
    /// validated as a whole. An edit whose path names no field, or whose
    /// value the field cannot take, is [`Error::Field`] naming it.
    ///
    /// ```
    /// use softshear::{FieldEdit, RunConfig};
    /// let e = RunConfig::default()
    ///     .with_fields(&[FieldEdit::new("compression.muu", 0.2)])
    ///     .unwrap_err();
    /// assert!(e.to_string().contains("unknown field `muu`"), "{e}");
    /// // Judged merged: Δγ = 0.05 alone exceeds the default γ_max = 0.03.
    /// let dgamma = FieldEdit::new("shear.dgamma", 0.05);
    /// assert!(RunConfig::default().with_fields(&[dgamma.clone()]).is_err());
    /// let c = RunConfig::default()
    ///     .with_fields(&[dgamma, FieldEdit::new("shear.gamma_max", 0.1)])
    ///     .unwrap();
    /// assert_eq!((c.shear.dgamma, c.shear.gamma_max), (0.05, 0.1));
    /// ```
    pub fn with_fields(&self, edits: &[FieldEdit]) -> Result<RunConfig> {
        ConfigFields::of(self).apply(edits).map_err(|e| match e {
            EditError::Path { index, message } => Error::Field {
                path: edits[index].path.clone(),
                message,
            },
            EditError::Read(message) => Error::Field {
                path: edits
                    .iter()
                    .map(|e| e.path.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                message,
            },
            EditError::Invalid(e) => *e,
        })
    }
}

/// The slot of a dotted field path in a configuration's JSON, or why there
/// is none (naming the fields that exist where the path went wrong).
fn field_slot<'a>(value: &'a mut Value, path: &str) -> std::result::Result<&'a mut Value, String> {
    let mut at = value;
    let mut walked = String::new();
    for key in path.split('.') {
        let Value::Object(map) = at else {
            return Err(format!(
                "`{walked}` has no fields, so `{path}` does not exist"
            ));
        };
        if !map.contains_key(key) {
            let known: Vec<&str> = map.keys().map(String::as_str).collect();
            let place = if walked.is_empty() {
                "the configuration".to_string()
            } else {
                format!("`{walked}`")
            };
            return Err(format!(
                "unknown field `{key}` in `{path}`: {place} has {}",
                known.join(", ")
            ));
        }
        at = map.get_mut(key).expect("the key was just found");
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(key);
    }
    Ok(at)
}
