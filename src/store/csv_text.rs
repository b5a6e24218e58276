//! CSV text of typed records (the csv crate): the one writer behind every
//! CSV file softshear writes (the logs, the analysis tables, the export
//! CSVs), the record's field names as its header, and the two number
//! formats of those files.

use std::fmt::Display;
use std::path::Path;

use serde::de::{self, Deserialize, DeserializeOwned, Deserializer, Visitor};
use serde::{Serialize, Serializer};

use crate::error::{Error, Result};

/// The CSV text of `rows` for the file `path` (named by the errors): a
/// header row, then one row per record, `\n` line ends. The header is
/// `header` when given (written even for no rows), else the record's field
/// names taken from the first row (none for no rows).
pub(crate) fn csv_bytes<T: Serialize>(
    path: &Path,
    header: Option<&[&str]>,
    rows: &[T],
) -> Result<Vec<u8>> {
    let err = |what: &str, e: &dyn Display| Error::Store {
        path: path.to_path_buf(),
        message: format!("cannot write {what}: {e}"),
    };
    let mut w = csv::WriterBuilder::new()
        .has_headers(header.is_none())
        .from_writer(Vec::new());
    if let Some(h) = header {
        w.write_record(h).map_err(|e| err("a CSV header", &e))?;
    }
    for r in rows {
        w.serialize(r).map_err(|e| err("a CSV row", &e))?;
    }
    w.into_inner().map_err(|e| err("CSV", &e))
}

/// The CSV text of the records `rows` with a header of their field names
/// ([`field_names`]), which a file of no rows has too.
pub(crate) fn records_csv<T: Serialize + DeserializeOwned>(
    path: &Path,
    rows: &[T],
) -> Result<Vec<u8>> {
    csv_bytes(path, Some(field_names::<T>()), rows)
}

/// The field names of the record `T` in declaration order, as serde names
/// them (after `rename`): the header the csv crate writes for it, known
/// without a row. Empty for a type that is not a struct with named fields.
///
/// Read from what `T`'s derived `Deserialize` hands to
/// [`Deserializer::deserialize_struct`], the one list serde keeps of them.
pub fn field_names<T: DeserializeOwned>() -> &'static [&'static str] {
    let mut names = FieldNames(&[]);
    // Always an error: the names are all that is wanted.
    let _ = T::deserialize(&mut names);
    names.0
}

/// A deserialiser that only records the fields of the struct asked of it.
struct FieldNames(&'static [&'static str]);

impl<'de> Deserializer<'de> for &mut FieldNames {
    type Error = de::value::Error;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
        Err(de::Error::custom("not a struct with named fields"))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Self::Error> {
        self.0 = fields;
        Err(de::Error::custom("field names only"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map enum identifier ignored_any
    }
}

/// A number in the analysis tables' format, `{:e}` (Rust's `LowerExp`:
/// the shortest digits that read back to the same bits, `1.5e-3`, `0e0`,
/// `NaN`, `inf`, `-inf`), counts too (`1.2e1`); for
/// `#[serde(with = "exp")]` on `f64` and `usize` fields.
pub(crate) mod exp {
    use super::*;

    /// A number the tables write as an `f64`.
    pub trait Number: Sized {
        /// The value written.
        fn to_f64(&self) -> f64;
        /// The value read back, if `x` is one.
        fn from_f64(x: f64) -> Option<Self>;
    }

    impl Number for f64 {
        fn to_f64(&self) -> f64 {
            *self
        }
        fn from_f64(x: f64) -> Option<f64> {
            Some(x)
        }
    }

    impl Number for usize {
        fn to_f64(&self) -> f64 {
            *self as f64
        }
        fn from_f64(x: f64) -> Option<usize> {
            // Whole, non-negative and exact in an f64 (≤ 2⁵³).
            (x >= 0.0 && x.fract() == 0.0 && x <= 9_007_199_254_740_992.0).then_some(x as usize)
        }
    }

    pub fn serialize<T: Number, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:e}", v.to_f64()))
    }

    pub fn deserialize<'de, T: Number, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        let x = f64::deserialize(d)?;
        T::from_f64(x).ok_or_else(|| de::Error::custom(format!("{x:e} is not a count")))
    }
}

/// A number in the export CSVs' format, `{:?}` (Rust's `Debug`: the
/// shortest digits that read back to the same bits, `1.0`, `0.25`,
/// `1e-7`, `NaN`, `inf`); for `#[serde(serialize_with = "debug")]` on
/// `f64` fields (an `f64` reads it back as it is).
pub(crate) fn debug<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{v:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Serialize, serde::Deserialize)]
    struct Row {
        #[serde(with = "exp")]
        step: usize,
        #[serde(rename = "x (m)", with = "exp")]
        x: f64,
        #[serde(serialize_with = "debug")]
        y: f64,
    }

    #[test]
    fn field_names_are_the_header_the_csv_crate_writes() {
        assert_eq!(field_names::<Row>(), ["step", "x (m)", "y"]);
        let rows = [Row {
            step: 1200,
            x: 1e-7,
            y: 1e-7,
        }];
        let auto = csv_bytes(Path::new("t.csv"), None, &rows).unwrap();
        assert_eq!(auto, records_csv(Path::new("t.csv"), &rows).unwrap());
        assert_eq!(
            String::from_utf8(auto).unwrap(),
            "step,x (m),y\n1.2e3,1e-7,1e-7\n"
        );
        assert!(field_names::<f64>().is_empty());
        assert!(field_names::<(f64, f64)>().is_empty());
    }

    #[test]
    fn a_file_of_no_rows_has_the_header() {
        let none: [Row; 0] = [];
        let text = records_csv(Path::new("t.csv"), &none).unwrap();
        assert_eq!(text, b"step,x (m),y\n");
        assert!(
            csv_bytes(Path::new("t.csv"), None, &none)
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn both_formats_are_those_of_rust_and_read_back_to_the_same_bits() {
        let values = [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.5e-5,
            2.5e-4,
            1e16,
            123456.789,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let rows: Vec<Row> = values
            .iter()
            .enumerate()
            .map(|(k, &v)| Row {
                step: k,
                x: v,
                y: v,
            })
            .collect();
        let text = records_csv(Path::new("t.csv"), &rows).unwrap();
        let expected: String = std::iter::once("step,x (m),y\n".to_string())
            .chain(
                values
                    .iter()
                    .enumerate()
                    .map(|(k, v)| format!("{:e},{v:e},{v:?}\n", k as f64)),
            )
            .collect();
        assert_eq!(String::from_utf8(text.clone()).unwrap(), expected);
        let back: Vec<Row> = csv::Reader::from_reader(text.as_slice())
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap();
        for (r, b) in rows.iter().zip(&back) {
            assert_eq!(r.step, b.step);
            for (v, w) in [(r.x, b.x), (r.y, b.y)] {
                assert!(v.to_bits() == w.to_bits() || (v.is_nan() && w.is_nan()));
            }
        }
    }

    #[test]
    fn a_count_reads_back_only_as_a_whole_number() {
        for bad in ["1.5e0", "-1e0", "NaN", "1e300"] {
            let text = format!("step,x (m),y\n{bad},0e0,0.0\n");
            let r: Result<Vec<Row>, _> = csv::Reader::from_reader(text.as_bytes())
                .deserialize()
                .collect();
            assert!(r.is_err(), "{bad}");
        }
    }
}
