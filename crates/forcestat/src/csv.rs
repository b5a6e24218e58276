//! Reading and writing contact samples as CSV, so photoelastic or other
//! simulation data can be analysed.
//!
//! # Format
//!
//! * What spreadsheets, pandas (`to_csv`) and R (`write.csv`) write: a
//!   header line of column names, then one row per contact. Fields and
//!   names may be quoted (`"f_n"`), a UTF-8 byte-order mark is skipped, and
//!   the delimiter is `,`, `;` or a tab (the most frequent of them in the
//!   header line). Lines starting with `#` and blank lines are ignored.
//! * Columns in any order. Required: `f_n`, `f_t` and exactly one of
//!   `alpha` (radians; a value beyond ±2π, more than a turn, is refused as
//!   almost surely degrees) or `alpha_deg` (degrees). Optional: `l_x` and `l_y`
//!   (branch vector, both or neither; it need not be parallel to the normal).
//!   Other columns are ignored (e.g. particle ids, R's unnamed row-name
//!   column), or read by [`read_csv_with`].
//! * Each data row has exactly as many fields as the header. Fields are
//!   trimmed of surrounding whitespace and parsed as `f64`.
//!
//! ```
//! let text = "# photoelastic run 3\nf_n,f_t,alpha,l_x,l_y\n1.25,-0.1,0.5,1.755,0.959\n";
//! let set = forcestat::csv::read_csv(text.as_bytes()).unwrap();
//! assert_eq!(set.branch().unwrap()[0], [1.755, 0.959]);
//! ```
//!
//! Errors name the one-based line and the column: malformed rows,
//! non-finite numbers, a negative `f_n`, a zero or overflowing branch
//! vector, and a row at which the sum of `f_n`, `|f_t|` or `F·l` (what the
//! means and the stress add up) overflows.

use crate::error::{ForcestatError, Result};
use crate::sample::ContactSet;
use std::io::{Read, Write};
use std::path::Path;

struct Columns {
    f_n: usize,
    f_t: usize,
    alpha: usize,
    alpha_deg: bool,
    branch: Option<(usize, usize)>,
}

fn csv_err(line: usize, field: &str, message: impl Into<String>) -> ForcestatError {
    ForcestatError::Csv {
        line,
        field: field.to_string(),
        message: message.into(),
    }
}

fn find(line_no: usize, names: &[String], name: &str) -> Result<Option<usize>> {
    let hits: Vec<usize> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| *n == name)
        .map(|(i, _)| i)
        .collect();
    match hits.len() {
        0 => Ok(None),
        1 => Ok(Some(hits[0])),
        _ => Err(csv_err(line_no, name, "column appears more than once")),
    }
}

fn parse_header(line_no: usize, names: &[String]) -> Result<Columns> {
    let find = |name: &str| find(line_no, names, name);
    let required = |name: &str| -> Result<usize> {
        find(name)?.ok_or_else(|| csv_err(line_no, name, "required column missing from header"))
    };
    let f_n = required("f_n")?;
    let f_t = required("f_t")?;
    let (alpha, alpha_deg) = match (find("alpha")?, find("alpha_deg")?) {
        (Some(i), None) => (i, false),
        (None, Some(i)) => (i, true),
        (Some(_), Some(_)) => {
            return Err(csv_err(
                line_no,
                "alpha",
                "give either `alpha` or `alpha_deg`, not both",
            ));
        }
        (None, None) => {
            return Err(csv_err(
                line_no,
                "alpha",
                "required column `alpha` (radians) or `alpha_deg` missing from header",
            ));
        }
    };
    let branch = match (find("l_x")?, find("l_y")?) {
        (Some(x), Some(y)) => Some((x, y)),
        (None, None) => None,
        (Some(_), None) => return Err(csv_err(line_no, "l_y", "`l_x` given without `l_y`")),
        (None, Some(_)) => return Err(csv_err(line_no, "l_x", "`l_y` given without `l_x`")),
    };
    Ok(Columns {
        f_n,
        f_t,
        alpha,
        alpha_deg,
        branch,
    })
}

fn parse_field(line_no: usize, name: &str, raw: &str) -> Result<f64> {
    let v: f64 = raw.trim().parse().map_err(|_| {
        csv_err(
            line_no,
            name,
            format!("cannot parse {:?} as a number", raw.trim()),
        )
    })?;
    if !v.is_finite() {
        return Err(csv_err(line_no, name, format!("value {v} is not finite")));
    }
    Ok(v)
}

/// The delimiter of the header line: the most frequent of `,`, `;` and tab
/// outside quotes (`,` when none occurs).
fn sniff_delimiter(text: &str) -> u8 {
    let header = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap_or("");
    let mut quoted = false;
    let mut counts = [0usize; 3];
    for c in header.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => counts[0] += 1,
            ';' if !quoted => counts[1] += 1,
            '\t' if !quoted => counts[2] += 1,
            _ => {}
        }
    }
    let best = (0..3)
        .max_by_key(|&k| (counts[k], usize::from(k == 0)))
        .unwrap_or(0);
    [b',', b';', b'\t'][best]
}

/// Line numbers of byte offsets in a text, counted in the text itself (the
/// csv crate does not count skipped blank lines). Records come in order,
/// so each counts the newlines from the previous one only: counting from
/// the start for every row made reading quadratic in the rows.
#[derive(Debug, Default)]
struct LineCounter {
    /// Offset up to which newlines are counted.
    at: usize,
    /// Newlines before `at`.
    newlines: usize,
}

impl LineCounter {
    /// The one-based line of position `p` (0 without a position).
    fn line_of(&mut self, text: &str, p: Option<&csv::Position>) -> usize {
        let Some(p) = p else {
            return 0;
        };
        let bytes = text.as_bytes();
        let mut at = (p.byte() as usize).min(bytes.len());
        // A record's start may sit before the blank lines it skipped.
        while at < bytes.len() && matches!(bytes[at], b'\n' | b'\r') {
            at += 1;
        }
        if at < self.at {
            *self = LineCounter::default();
        }
        self.newlines += bytes[self.at..at].iter().filter(|&&b| b == b'\n').count();
        self.at = at;
        1 + self.newlines
    }
}

/// Reads contacts from CSV text (see the module docs for the format).
///
/// ```
/// let text = "# demo\nf_n,f_t,alpha_deg\n1.5,-0.25,90\n0.5,0.125,180\n";
/// let set = forcestat::csv::read_csv(text.as_bytes()).unwrap();
/// assert_eq!(set.f_n(), &[1.5, 0.5]);
/// assert!((set.alpha()[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// assert_eq!(set.alpha()[1], 0.0); // 180° folds to 0
/// ```
pub fn read_csv<R: Read>(reader: R) -> Result<ContactSet> {
    Ok(read_csv_with(reader, &[])?.0)
}

/// [`read_csv`], and the values of the optional numeric columns `extra`
/// (`None` for a column the file does not have), e.g. a state's strain:
///
/// ```
/// let text = "\u{feff}\"gamma\";\"f_n\";\"f_t\";\"alpha\"\n0.01;1;0;0\n0.01;2;0.5;1\n";
/// let (set, extra) = forcestat::csv::read_csv_with(text.as_bytes(), &["gamma", "overlap"]).unwrap();
/// assert_eq!(set.f_n(), &[1.0, 2.0]);
/// assert_eq!(extra, vec![Some(vec![0.01, 0.01]), None]);
/// ```
pub fn read_csv_with<R: Read>(
    mut reader: R,
    extra: &[&str],
) -> Result<(ContactSet, Vec<Option<Vec<f64>>>)> {
    let mut text = String::new();
    reader
        .read_to_string(&mut text)
        .map_err(|source| ForcestatError::Io {
            path: "<reader>".into(),
            source,
        })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    // Comment lines become empty lines, so that line numbers stay the file's.
    let text: String = text
        .split_inclusive('\n')
        .map(|l| {
            if l.trim_start().starts_with('#') {
                "\n"
            } else {
                l
            }
        })
        .collect();
    let text = text.as_str();
    let mut rows = csv::ReaderBuilder::new()
        .delimiter(sniff_delimiter(text))
        .trim(csv::Trim::All)
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut cols: Option<(Columns, usize, Vec<Option<usize>>)> = None;
    let (mut f_n, mut f_t, mut alpha, mut branch) = (vec![], vec![], vec![], vec![]);
    let mut extras: Vec<Vec<f64>> = vec![Vec::new(); extra.len()];
    // Running sums of what the estimators sum: a file whose mean force or
    // stress would overflow is an error at the row where it does.
    let (mut sum_fn, mut sum_ft, mut sum_fl) = (0.0f64, 0.0f64, 0.0f64);
    let overflow = |line_no, field: &str, what: &str| {
        csv_err(
            line_no,
            field,
            format!("the sum of {what} up to this row overflows f64 (values too large to average)"),
        )
    };
    let mut lines = LineCounter::default();
    for record in rows.records() {
        let record =
            record.map_err(|e| csv_err(lines.line_of(text, e.position()), "row", e.to_string()))?;
        let line_no = lines.line_of(text, record.position());
        if record.iter().all(str::is_empty) {
            continue;
        }
        let Some((c, width, extra_at)) = &cols else {
            let names: Vec<String> = record.iter().map(String::from).collect();
            let at = extra
                .iter()
                .map(|e| find(line_no, &names, e))
                .collect::<Result<_>>()?;
            cols = Some((parse_header(line_no, &names)?, names.len(), at));
            continue;
        };
        if record.len() != *width {
            return Err(csv_err(
                line_no,
                "row",
                format!("expected {width} fields, found {}", record.len()),
            ));
        }
        let fnv = parse_field(line_no, "f_n", &record[c.f_n])?;
        if fnv < 0.0 {
            return Err(csv_err(
                line_no,
                "f_n",
                format!("normal force {fnv} is negative"),
            ));
        }
        let ftv = parse_field(line_no, "f_t", &record[c.f_t])?;
        sum_fn += fnv;
        if !sum_fn.is_finite() {
            return Err(overflow(line_no, "f_n", "f_n"));
        }
        sum_ft += ftv.abs();
        if !sum_ft.is_finite() {
            return Err(overflow(line_no, "f_t", "|f_t|"));
        }
        f_n.push(fnv);
        f_t.push(ftv);
        let a_name = if c.alpha_deg { "alpha_deg" } else { "alpha" };
        let a = parse_field(line_no, a_name, &record[c.alpha])?;
        if !c.alpha_deg && a.abs() > std::f64::consts::TAU {
            return Err(csv_err(
                line_no,
                "alpha",
                format!(
                    "α = {a} is more than a turn (2π) in radians: the column holds degrees \
                     (name it `alpha_deg`)"
                ),
            ));
        }
        alpha.push(if c.alpha_deg { a.to_radians() } else { a });
        if let Some((x, y)) = c.branch {
            let l = [
                parse_field(line_no, "l_x", &record[x])?,
                parse_field(line_no, "l_y", &record[y])?,
            ];
            if l == [0.0, 0.0] {
                return Err(csv_err(line_no, "l_x", "branch vector has zero length"));
            }
            let norm = l[0].hypot(l[1]);
            if !norm.is_finite() {
                return Err(csv_err(line_no, "l_x", "branch vector length overflows"));
            }
            sum_fl += (fnv + ftv.abs()) * norm;
            if !sum_fl.is_finite() {
                return Err(overflow(line_no, "l_x", "F·l (the stress)"));
            }
            branch.push(l);
        }
        for (k, at) in extra_at.iter().enumerate() {
            if let Some(i) = at {
                extras[k].push(parse_field(line_no, extra[k], &record[*i])?);
            }
        }
    }
    let Some((_, _, extra_at)) = cols else {
        return Err(csv_err(0, "header", "no header line found"));
    };
    let mut set = ContactSet::from_slices(&f_n, &f_t, &alpha)?;
    if !branch.is_empty() {
        set = set.with_branch_vectors(&branch)?;
    }
    let extras = extra_at
        .iter()
        .zip(extras)
        .map(|(at, v)| at.map(|_| v))
        .collect();
    Ok((set, extras))
}

/// Reads a CSV file (see [`read_csv`]).
pub fn read_csv_file(path: impl AsRef<Path>) -> Result<ContactSet> {
    let p = path.as_ref();
    let file = std::fs::File::open(p).map_err(|source| ForcestatError::Io {
        path: p.display().to_string(),
        source,
    })?;
    read_csv(file)
}

/// Writes contacts as CSV with columns `f_n,f_t,alpha[,l_x,l_y]`. Numbers are
/// written in Rust's shortest round-trip form, so [`read_csv`] reads them
/// back bit for bit.
pub fn write_csv<W: Write>(set: &ContactSet, mut out: W) -> Result<()> {
    let io = |source| ForcestatError::Io {
        path: "<writer>".into(),
        source,
    };
    let branch = set.branch();
    if branch.is_some() {
        writeln!(out, "f_n,f_t,alpha,l_x,l_y").map_err(io)?;
    } else {
        writeln!(out, "f_n,f_t,alpha").map_err(io)?;
    }
    for i in 0..set.len() {
        write!(
            out,
            "{:?},{:?},{:?}",
            set.f_n()[i],
            set.f_t()[i],
            set.alpha()[i]
        )
        .map_err(io)?;
        if let Some(b) = branch {
            write!(out, ",{:?},{:?}", b[i][0], b[i][1]).map_err(io)?;
        }
        writeln!(out).map_err(io)?;
    }
    out.flush().map_err(io)
}

/// Writes a CSV file atomically: to a temporary file next to `path`, then
/// renamed over it, so a reader never sees a half-written file.
pub fn write_csv_file(set: &ContactSet, path: impl AsRef<Path>) -> Result<()> {
    let p = path.as_ref();
    let io = |source| ForcestatError::Io {
        path: p.display().to_string(),
        source,
    };
    let mut file = safe_write::AtomicFile::create(p).map_err(io)?;
    write_csv(set, &mut file)?;
    file.commit().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn err_of(text: &str) -> (usize, String, String) {
        match read_csv(text.as_bytes()).unwrap_err() {
            ForcestatError::Csv {
                line,
                field,
                message,
            } => (line, field, message),
            e => panic!("unexpected error {e}"),
        }
    }

    #[test]
    fn reads_well_formed_file_exactly() {
        let text = "# comment\n\n id , f_t,f_n,alpha,l_x,l_y\n7, -0.1,1.25,0.5,1.7551651237807455,0.958851077208406\n8,0.0,0,3.0,-1.9799849932008908,0.2822400161197344\n";
        let s = read_csv(text.as_bytes()).unwrap();
        assert_eq!(s.f_n(), &[1.25, 0.0]);
        assert_eq!(s.f_t(), &[-0.1, 0.0]);
        assert_eq!(s.alpha(), &[0.5, 3.0]);
        let b = s.branch().unwrap();
        assert_eq!(b[0], [1.7551651237807455, 0.958851077208406]);
        assert_eq!(b[1], [-1.9799849932008908, 0.2822400161197344]);
    }

    #[test]
    fn rejects_malformed_rows_with_line_and_field() {
        let (l, f, m) = err_of("f_n,f_t,alpha\n1,2,3\n1,abc,3\n");
        assert_eq!((l, f.as_str()), (3, "f_t"));
        assert!(m.contains("abc"), "{m}");
        let (l, f, _) = err_of("f_n,f_t,alpha\n-1,2,3\n");
        assert_eq!((l, f.as_str()), (2, "f_n"));
        let (l, f, m) = err_of("f_n,f_t,alpha\n1,2\n");
        assert_eq!((l, f.as_str()), (2, "row"));
        assert!(m.contains("expected 3 fields"), "{m}");
        let (l, f, _) = err_of("# x\nf_n,alpha\n1,2\n");
        assert_eq!((l, f.as_str()), (2, "f_t"));
        let (l, f, _) = err_of("f_n,f_t,alpha\n1,2,NaN\n");
        assert_eq!((l, f.as_str()), (2, "alpha"));
        // A branch vector off the normal is data, not an error.
        assert!(read_csv("f_n,f_t,alpha,l_x,l_y\n1,0,0,1,0\n1,0,0.5,1,0\n".as_bytes()).is_ok());
        let (l, f, _) = err_of("f_n,f_t,alpha,l_x\n1,0,0,1\n");
        assert_eq!((l, f.as_str()), (1, "l_y"));
        let (_, f, _) = err_of("# only comments\n");
        assert_eq!(f, "header");
    }

    #[test]
    fn line_numbers_stay_the_files_after_many_rows_comments_and_blank_lines() {
        // The line counter goes on from the previous row: every kind of
        // skipped line between rows must still be counted.
        let mut text = String::from("f_n,f_t,alpha\n");
        let mut line = 1;
        for k in 0..500 {
            match k % 3 {
                0 => text.push_str("# a comment\n"),
                1 => text.push_str("\n\r\n"),
                _ => {}
            }
            line += [1, 2, 0][k % 3];
            text.push_str("1,0.5,1\n");
            line += 1;
        }
        text.push_str("\n# end\n1,x,1\n");
        let (l, f, _) = err_of(&text);
        assert_eq!((l, f.as_str()), (line + 3, "f_t"));
        let (l, f, m) = err_of("f_n,f_t,alpha\n1,0,0.5\n\n2,0,57.3\n");
        assert_eq!((l, f.as_str()), (4, "alpha"));
        assert!(m.contains("alpha_deg"), "{m}");
    }

    proptest! {
        #[test]
        fn write_then_read_round_trips_bitwise(
            rows in proptest::collection::vec((0.0f64..1e3, -1e3f64..1e3, 0.0f64..3.0), 0..40)
        ) {
            let f_n: Vec<f64> = rows.iter().map(|r| r.0).collect();
            let f_t: Vec<f64> = rows.iter().map(|r| r.1).collect();
            let al: Vec<f64> = rows.iter().map(|r| r.2).collect();
            let s = ContactSet::from_slices(&f_n, &f_t, &al).unwrap();
            let mut buf = Vec::new();
            write_csv(&s, &mut buf).unwrap();
            let r = read_csv(buf.as_slice()).unwrap();
            prop_assert_eq!(r.f_n(), s.f_n());
            prop_assert_eq!(r.f_t(), s.f_t());
            prop_assert_eq!(r.alpha(), s.alpha());
        }
    }

    #[test]
    fn atomic_file_round_trip() {
        let dir = std::env::temp_dir().join(format!("forcestat-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.csv");
        let s = ContactSet::from_vectors(&[[0.3, 1.0], [1.0, -0.2]], &[[0.1, 2.0], [1.9, 0.3]])
            .unwrap();
        write_csv_file(&s, &path).unwrap();
        let r = read_csv_file(&path).unwrap();
        assert_eq!(r.f_n(), s.f_n());
        assert_eq!(r.branch(), s.branch());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[cfg(test)]
mod foreign_writers {
    use super::*;

    /// What pandas' `DataFrame.to_csv()` writes (index column included).
    const PANDAS: &str =
        ",f_n,f_t,alpha,l_x,l_y\n0,1.25,-0.1,0.5,1.755,0.959\n1,0.75,0.05,2.0,-0.8,1.8\n";
    /// What R's `write.csv(df)` writes: every name and string quoted, an
    /// unnamed row-name column.
    const R: &str = "\"\",\"id\",\"f_n\",\"f_t\",\"alpha\"\n\"1\",\"a\",1.25,-0.1,0.5\n\"2\",\"b\",0.75,0.05,2\n";
    /// A European spreadsheet: `;` between fields, a byte-order mark.
    const EXCEL: &str =
        "\u{feff}f_n;f_t;alpha_deg\r\n1.25;-0.1;28.6478897565412\r\n0.75;0.05;114.591559026165\r\n";

    #[test]
    fn files_written_by_pandas_r_and_spreadsheets_read_alike() {
        let pandas = read_csv(PANDAS.as_bytes()).unwrap();
        let r = read_csv(R.as_bytes()).unwrap();
        let excel = read_csv(EXCEL.as_bytes()).unwrap();
        let tabs = read_csv(PANDAS.replace(',', "\t").as_bytes()).unwrap();
        for s in [&pandas, &r, &excel, &tabs] {
            assert_eq!(s.f_n(), &[1.25, 0.75]);
            assert_eq!(s.f_t(), &[-0.1, 0.05]);
            assert!((s.alpha()[0] - 0.5).abs() < 1e-12 && (s.alpha()[1] - 2.0).abs() < 1e-12);
        }
        assert_eq!(pandas.branch().unwrap()[1], [-0.8, 1.8]);
        assert_eq!(tabs.branch(), pandas.branch());
    }

    #[test]
    fn quoted_fields_with_delimiters_inside_stay_one_field() {
        let text = "\"note, with comma\",f_n,f_t,alpha\n\"a, b\",1,0,0\n";
        let s = read_csv(text.as_bytes()).unwrap();
        assert_eq!(s.f_n(), &[1.0]);
    }
}
