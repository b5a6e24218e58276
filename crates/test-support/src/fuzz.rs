//! Edits of a valid file's bytes, for the tests that feed readers hostile
//! files (dem-core's LAMMPS and snapshot readers, forcestat's CSV reader):
//! a flipped bit, an inserted or deleted byte, a duplicated, deleted or
//! swapped line, a number replaced by one of a list of wild values.
//!
//! A [`Mutator`] says what the file format makes interesting: which
//! values are wild, which bytes are worth inserting, how numbers are
//! delimited, and whether the edits favour the header.
//!
//! ```
//! use test_support::fuzz::{Edit, Mutator, Numbers};
//! const WILD: [&str; 2] = ["nan", "-1"];
//! let m = Mutator { wild: &WILD, insert: &[], numbers: Numbers::Whitespace, header: None };
//! let mut bytes = b"a 1\nb 2.5".to_vec();
//! m.apply(&mut bytes, &Edit::ReplaceNumber { nth: 1, with: 0 });
//! assert_eq!(bytes, b"a 1\nb nan");
//! m.apply(&mut bytes, &Edit::SwapLines { a: 0, b: 1 });
//! assert_eq!(bytes, b"b nan\na 1");
//! ```

use std::ops::Range;

use proptest::prelude::*;
use proptest::strategy::{BoxedStrategy, Union};

/// One edit of a file's bytes. Positions are reduced modulo the file's
/// length (or its number of lines or numbers) when applied.
#[derive(Debug, Clone)]
pub enum Edit {
    /// Flip bit `bit` of the byte at `at`.
    FlipBit {
        /// The byte.
        at: usize,
        /// The bit, 0–7.
        bit: u8,
    },
    /// Insert `byte` before position `at` (or at the end).
    InsertByte {
        /// The position.
        at: usize,
        /// The byte.
        byte: u8,
    },
    /// Delete the byte at `at`.
    DeleteByte {
        /// The position.
        at: usize,
    },
    /// Duplicate a line.
    DuplicateLine {
        /// The line.
        line: usize,
    },
    /// Delete a line.
    DeleteLine {
        /// The line.
        line: usize,
    },
    /// Swap two lines.
    SwapLines {
        /// One line.
        a: usize,
        /// The other.
        b: usize,
    },
    /// Replace the `nth` number by `wild[with]`.
    ReplaceNumber {
        /// The number.
        nth: usize,
        /// The index into [`Mutator::wild`].
        with: usize,
    },
}

/// How the numbers of a file are delimited.
#[derive(Debug, Clone, Copy)]
pub enum Numbers {
    /// Whitespace-separated tokens that parse as `f64` (LAMMPS data and
    /// dump files).
    Whitespace,
    /// Maximal runs of `0-9 . - + e E` that parse as `f64` (CSV fields).
    NumericRuns,
}

/// Favour the header: half of the line edits pick one of the first
/// `lines` lines, and half of the number edits one of the first
/// `numbers` numbers.
#[derive(Debug, Clone, Copy)]
pub struct Header {
    /// Lines counted as the header.
    pub lines: usize,
    /// Numbers counted as the header.
    pub numbers: usize,
}

/// What a file format makes worth trying.
#[derive(Debug, Clone, Copy)]
pub struct Mutator {
    /// The replacement values of [`Edit::ReplaceNumber`].
    pub wild: &'static [&'static str],
    /// Bytes inserted as often as any byte at all (each as often as a
    /// uniformly drawn byte); empty: uniformly drawn bytes only.
    pub insert: &'static [u8],
    /// How numbers are delimited.
    pub numbers: Numbers,
    /// Whether edits favour the header.
    pub header: Option<Header>,
}

impl Mutator {
    /// The strategy of one edit: each kind equally likely, number
    /// replacements three times as likely.
    pub fn edit(&self) -> BoxedStrategy<Edit> {
        let byte: BoxedStrategy<u8> = if self.insert.is_empty() {
            any::<u8>().boxed()
        } else {
            Union::new(
                self.insert
                    .iter()
                    .map(|&b| Just(b).boxed())
                    .chain([any::<u8>().boxed()]),
            )
            .boxed()
        };
        prop_oneof![
            1 => (any::<usize>(), 0..8u8).prop_map(|(at, bit)| Edit::FlipBit { at, bit }),
            1 => (any::<usize>(), byte).prop_map(|(at, byte)| Edit::InsertByte { at, byte }),
            1 => any::<usize>().prop_map(|at| Edit::DeleteByte { at }),
            1 => any::<usize>().prop_map(|line| Edit::DuplicateLine { line }),
            1 => any::<usize>().prop_map(|line| Edit::DeleteLine { line }),
            1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::SwapLines { a, b }),
            3 => (any::<usize>(), 0..self.wild.len())
                .prop_map(|(nth, with)| Edit::ReplaceNumber { nth, with }),
        ]
        .boxed()
    }

    /// The strategy of the fuzz tests' cases: one to four edits.
    pub fn edits(&self) -> BoxedStrategy<Vec<Edit>> {
        prop::collection::vec(self.edit(), 1..5).boxed()
    }

    /// Applies `edits` to `bytes` in turn.
    pub fn apply_all(&self, bytes: &mut Vec<u8>, edits: &[Edit]) {
        for e in edits {
            self.apply(bytes, e);
        }
    }

    /// Applies `edit` to `bytes`.
    pub fn apply(&self, bytes: &mut Vec<u8>, edit: &Edit) {
        match *edit {
            Edit::FlipBit { at, bit } => {
                if !bytes.is_empty() {
                    let at = at % bytes.len();
                    bytes[at] ^= 1 << bit;
                }
            }
            Edit::InsertByte { at, byte } => {
                let at = at % (bytes.len() + 1);
                bytes.insert(at, byte);
            }
            Edit::DeleteByte { at } => {
                if !bytes.is_empty() {
                    let at = at % bytes.len();
                    bytes.remove(at);
                }
            }
            Edit::DuplicateLine { line } | Edit::DeleteLine { line } => {
                let mut lines = split_lines(bytes);
                let k = self.pick(line, lines.len(), self.header.map(|h| h.lines));
                if matches!(edit, Edit::DuplicateLine { .. }) {
                    let l = lines[k].clone();
                    lines.insert(k, l);
                } else {
                    lines.remove(k);
                }
                *bytes = lines.join(&b'\n');
            }
            Edit::SwapLines { a, b } => {
                let mut lines = split_lines(bytes);
                let h = self.header.map(|h| h.lines);
                let (a, b) = (self.pick(a, lines.len(), h), self.pick(b, lines.len(), h));
                lines.swap(a, b);
                *bytes = lines.join(&b'\n');
            }
            Edit::ReplaceNumber { nth, with } => {
                let text = String::from_utf8_lossy(bytes).into_owned();
                let spans = self.number_spans(&text);
                if !spans.is_empty() {
                    let k = self.pick(nth, spans.len(), self.header.map(|h| h.numbers));
                    let mut t = text;
                    t.replace_range(spans[k].clone(), self.wild[with]);
                    *bytes = t.into_bytes();
                }
            }
        }
    }

    /// Index `k` reduced into `0..len`; with a header of `head` items,
    /// even `k` pick within the header.
    fn pick(&self, k: usize, len: usize, head: Option<usize>) -> usize {
        match head {
            _ if len == 0 => 0,
            None => k % len,
            Some(h) if k.is_multiple_of(2) => (k / 2) % len.min(h),
            Some(_) => (k / 2) % len,
        }
    }

    /// The byte ranges of the numbers of `text`.
    fn number_spans(&self, text: &str) -> Vec<Range<usize>> {
        let in_token = |c: char| match self.numbers {
            Numbers::Whitespace => !c.is_whitespace(),
            Numbers::NumericRuns => c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E'),
        };
        let mut spans = Vec::new();
        let mut start = None;
        for (i, c) in text.char_indices().chain([(text.len(), ' ')]) {
            match (in_token(c), start) {
                (true, None) => start = Some(i),
                (false, Some(s)) => {
                    if text[s..i].parse::<f64>().is_ok() {
                        spans.push(s..i);
                    }
                    start = None;
                }
                _ => {}
            }
        }
        spans
    }
}

/// The lines of `bytes` (split at `\n`; a final newline gives an empty
/// last line, so joining gives the bytes back).
fn split_lines(bytes: &[u8]) -> Vec<Vec<u8>> {
    bytes.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const WILD: [&str; 2] = ["nan", "1e308"];
    const CSV: Mutator = Mutator {
        wild: &WILD,
        insert: b",;",
        numbers: Numbers::NumericRuns,
        header: None,
    };
    const HEADED: Mutator = Mutator {
        wild: &WILD,
        insert: &[],
        numbers: Numbers::Whitespace,
        header: Some(Header {
            lines: 2,
            numbers: 1,
        }),
    };

    #[test]
    fn numbers_are_delimited_as_the_format_says() {
        let mut csv = b"f_n,f_t\n1.5,-2e-3".to_vec();
        CSV.apply(&mut csv, &Edit::ReplaceNumber { nth: 1, with: 1 });
        assert_eq!(csv, b"f_n,f_t\n1.5,1e308");
        // By whitespace "1.5,-2e-3" is one token that is not a number.
        let mut ws = b"f_n,f_t\n1.5,-2e-3 7".to_vec();
        HEADED.apply(&mut ws, &Edit::ReplaceNumber { nth: 3, with: 0 });
        assert_eq!(ws, b"f_n,f_t\n1.5,-2e-3 nan");
    }

    #[test]
    fn even_indices_stay_in_the_header() {
        for k in (0..40).step_by(2) {
            let mut b = b"a\nb\nc\nd\ne".to_vec();
            HEADED.apply(&mut b, &Edit::DeleteLine { line: k });
            let left = String::from_utf8(b).unwrap();
            assert!(left.ends_with("c\nd\ne"), "{k}: {left}");
        }
    }

    proptest! {
        #[test]
        fn edits_never_panic_and_keep_line_edits_lossless(
            bytes in prop::collection::vec(any::<u8>(), 0..64),
            edits in CSV.edits(),
            a in 0..usize::MAX / 2,
        ) {
            let mut b = bytes.clone();
            CSV.apply_all(&mut b, &edits);
            HEADED.apply_all(&mut b, &edits);
            // Swapping a line with itself gives the bytes back.
            let mut same = bytes.clone();
            HEADED.apply(&mut same, &Edit::SwapLines { a: 2 * a, b: 2 * a });
            prop_assert_eq!(same, bytes);
        }
    }
}
