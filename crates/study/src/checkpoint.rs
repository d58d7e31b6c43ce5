//! The checkpoint of a run in progress (`results.csv.partial`): a tag line naming the
//! ridelab version, the study file's SHA-256 and the shard, then one line per result row,
//! each the row's results.csv line behind the CRC-32 of that line:
//!
//! ```text
//! # ridelab 0.1.0 checkpoint v3 study_sha256=... shard=1/1
//! 1c291ca3 0,5,passive,nonlinear,...
//! ```
//!
//! A run appends the rows of whole blocks of points ([`Plan::block`]); a resume keeps the blocks
//! whose every row is intact (a line cut short by a kill, a damaged or edited line fails
//! its checksum, and the block it belongs to is evaluated again from its first point, as
//! an uninterrupted run evaluates it). The rows of a checkpoint are sorted by point within
//! each run that appended them (a resumed run appends after the rows it kept).

use std::io::BufRead;

use crate::manifest::VERSION;
use crate::results::read_rows_from_line;
use crate::study::{Plan, Shard, Study};
use crate::{Row, StudyError};

/// The file name of the checkpoint in the output directory.
pub const CHECKPOINT: &str = "results.csv.partial";

/// The format of the checkpoint lines, in the tag. v3: the rows of the continuation across
/// the rows of a grid ([`Study`]'s default blocks of whole rows), which a checkpoint of v2,
/// made in other blocks, would not continue as an uninterrupted run does.
const FORMAT: &str = "v3";

/// Hex digits and a space before each row's line.
const PREFIX: usize = 9;

/// The tag line of a checkpoint of study `name` (file SHA-256 `study_sha256`), with its
/// newline.
pub fn tag(name: &str, study_sha256: &str, shard: Shard) -> String {
    format!(
        "# ridelab {VERSION} checkpoint {FORMAT} study={name} study_sha256={study_sha256} \
         shard={shard}\n"
    )
}

/// Appends the checkpoint lines of `rows_csv` (rows as [`crate::write_rows`] writes them,
/// one line each) to `out`.
pub fn protect(rows_csv: &[u8], out: &mut Vec<u8>) {
    let mut rest = rows_csv;
    while !rest.is_empty() {
        let end = memchr::memchr(b'\n', rest).map_or(rest.len(), |i| i + 1);
        let (line, tail) = rest.split_at(end);
        let body = line.strip_suffix(b"\n").unwrap_or(line);
        let sum = crc32fast::hash(body);
        // `{sum:08x} `, without a formatter.
        let mut prefix = [b' '; PREFIX];
        for (i, digit) in prefix[..PREFIX - 1].iter_mut().enumerate() {
            *digit = b"0123456789abcdef"[(sum >> (28 - 4 * i)) as usize & 0xf];
        }
        out.extend_from_slice(&prefix);
        out.extend_from_slice(line);
        rest = tail;
    }
}

/// The results.csv line inside a checkpoint line (with its newline), if its checksum holds.
pub fn verify(line: &[u8]) -> Option<&[u8]> {
    let body = line.strip_suffix(b"\n")?;
    if body.len() < PREFIX || body[PREFIX - 1] != b' ' {
        return None;
    }
    let sum = std::str::from_utf8(&body[..PREFIX - 1]).ok()?;
    let sum = u32::from_str_radix(sum, 16).ok()?;
    (crc32fast::hash(&body[PREFIX..]) == sum).then_some(&line[PREFIX..])
}

/// The point index a results.csv line starts with.
pub fn point_of(line: &[u8]) -> Option<usize> {
    let end = line.iter().position(|&b| b == b',')?;
    std::str::from_utf8(&line[..end]).ok()?.parse().ok()
}

/// Lines of rows to [`scan`]: a checkpoint's after its tag (`protected`, each line behind
/// its checksum) or a results.csv's after its header.
pub struct Lines<'a, R> {
    /// The file's name, for messages.
    pub file: &'a str,
    pub protected: bool,
    pub reader: R,
}

/// What a resume found in a checkpoint.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Scan {
    /// Points kept: every row of their block intact.
    pub points: usize,
    /// Lines whose checksum failed (damaged or edited), a line cut short included.
    pub damaged: usize,
    /// Intact rows of blocks that lost another row, or outside the shard: evaluated again.
    pub dropped: usize,
}

fn refuse(file: &str, message: String) -> StudyError {
    StudyError::Results {
        file: file.to_string(),
        message,
    }
}

/// What a checkpoint's tag says it belongs to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tag {
    /// The study's name.
    pub study: String,
    pub study_sha256: String,
    /// The shard, as written (`I/N`).
    pub shard: String,
}

/// Reads a checkpoint's tag line.
///
/// # Errors
///
/// [`StudyError::Results`] saying what the file is instead: empty, not a checkpoint, or
/// one of another ridelab version or format.
pub fn parse_tag(file: &str, first: &[u8]) -> Result<Tag, StudyError> {
    if first.is_empty() {
        return Err(refuse(
            file,
            "the checkpoint is empty (nothing to resume)".into(),
        ));
    }
    let text = String::from_utf8_lossy(first);
    let text = text.trim_end();
    let Some(rest) = text.strip_prefix("# ridelab ") else {
        return Err(refuse(
            file,
            "not a ridelab checkpoint (its first line has no checkpoint tag)".into(),
        ));
    };
    let words: Vec<&str> = rest.split(' ').collect();
    let field = |name: &str| {
        words
            .iter()
            .find_map(|w| w.strip_prefix(name).and_then(|w| w.strip_prefix('=')))
            .unwrap_or("?")
            .to_string()
    };
    if words.first() != Some(&VERSION) || words.get(2) != Some(&FORMAT) {
        return Err(refuse(
            file,
            format!(
                "a checkpoint of ridelab {} ({}); this ridelab {VERSION} cannot resume it",
                words.first().unwrap_or(&"?"),
                words.get(2).unwrap_or(&"an older format")
            ),
        ));
    }
    Ok(Tag {
        study: field("study"),
        study_sha256: field("study_sha256"),
        shard: field("shard"),
    })
}

/// Checks a checkpoint's tag line against the study file and shard of this run.
///
/// # Errors
///
/// [`StudyError::Results`] saying what the file is: empty, not a checkpoint, or one of
/// another version, study file or shard.
pub fn check_tag(
    file: &str,
    first: &[u8],
    study_sha256: &str,
    shard: Shard,
) -> Result<(), StudyError> {
    let tag = parse_tag(file, first)?;
    if tag.study_sha256 != study_sha256 {
        return Err(refuse(
            file,
            format!(
                "the checkpoint belongs to another study file (study `{}`, study_sha256 {}; \
                 this one {study_sha256})",
                tag.study, tag.study_sha256
            ),
        ));
    }
    if tag.shard != shard.to_string() {
        return Err(refuse(
            file,
            format!(
                "the checkpoint belongs to shard {} of this study, not {shard}",
                tag.shard
            ),
        ));
    }
    Ok(())
}

/// Reads the rows of a checkpoint after its tag line (with `protected`; otherwise of a
/// results.csv after its header) and calls `keep` with the rows of each point of the whole
/// blocks ([`Plan::block`]) of `shard` (every point of the block in order, each with every case
/// in study order and every line intact) and their lines as read, each point once. A block
/// that lacks a point or a row is left out whole: its points are evaluated again from the
/// block's first, so that they continue from the same points as in an uninterrupted run.
/// `done[p]` is set for every point kept.
///
/// # Errors
///
/// [`StudyError::Results`] naming the line for an intact line that is not a row of this
/// study's plan (which a checksum cannot catch: the file was written for another plan),
/// or an I/O error's message.
pub fn scan<R: BufRead>(
    study: &Study,
    plan: &Plan,
    shard: Shard,
    lines_in: Lines<'_, R>,
    done: &mut [bool],
    mut keep: impl FnMut(&[Row], &[u8]) -> Result<(), StudyError>,
) -> Result<Scan, StudyError> {
    let Lines {
        file,
        protected,
        mut reader,
    } = lines_in;
    let mut scan = Scan::default();
    let mut batch = Batch::default();
    // The point being read: its rows, its lines as read, and the number of lines.
    let mut current: Option<(usize, Vec<Row>, Vec<u8>)> = None;
    // The block being read: its whole points so far, until it is known whole.
    let mut pending: Option<Pending> = None;
    let mut flush =
        |pending: Option<Pending>, scan: &mut Scan, done: &mut [bool]| -> Result<(), StudyError> {
            let Some(block) = pending else {
                return Ok(());
            };
            if block.broken || block.points.len() != plan.block(block.index).len() {
                scan.dropped += block.rows;
                return Ok(());
            }
            for (point, rows, lines) in &block.points {
                done[*point] = true;
                scan.points += 1;
                keep(rows, lines)?;
            }
            Ok(())
        };
    let mut finish = |group: Option<(usize, Vec<Row>, Vec<u8>)>,
                      pending: &mut Option<Pending>,
                      scan: &mut Scan,
                      done: &mut [bool]|
     -> Result<(), StudyError> {
        let Some((point, rows, lines)) = group else {
            return Ok(());
        };
        let whole = rows.len() == study.cases.len()
            && rows.iter().zip(&study.cases).all(|(r, c)| r.case == *c)
            && shard.contains(point, plan.block_size())
            && !done[point];
        let index = plan.block_of(point);
        if pending.as_ref().is_some_and(|b| b.index != index) {
            flush(pending.take(), scan, done)?;
        }
        let block = pending.get_or_insert_with(|| Pending {
            index,
            points: Vec::new(),
            broken: false,
            rows: 0,
        });
        block.rows += rows.len();
        // Only the block's points in order, each once, make it whole.
        if block.broken || !whole || point != plan.block(index).start + block.points.len() {
            block.broken = true;
            block.points.clear();
        } else {
            block.points.push((point, rows, lines));
        }
        Ok(())
    };
    let mut line = Vec::new();
    let mut number = 1; // the tag or header is line 1
    loop {
        line.clear();
        let n = reader
            .read_until(b'\n', &mut line)
            .map_err(|e| refuse(file, e.to_string()))?;
        if n > 0 {
            number += 1;
            let row = if protected {
                verify(&line)
            } else {
                line.ends_with(b"\n").then_some(&line[..])
            };
            match row {
                Some(row) => {
                    let point = point_of(row).filter(|&p| p < plan.len()).ok_or_else(|| {
                        refuse(
                            file,
                            format!("line {number}: not a row of this study's plan"),
                        )
                    })?;
                    batch.items.push(Item::Row {
                        point,
                        line: number,
                        raw: line.len(),
                        csv: row.len(),
                    });
                    batch.raw.extend_from_slice(&line);
                    batch.csv.extend_from_slice(row);
                }
                None => {
                    scan.damaged += 1;
                    batch.items.push(Item::Break);
                }
            }
        }
        if n == 0 || batch.csv.len() >= BATCH_BYTES {
            let mut rows = batch.parse(study, plan, file)?.into_iter();
            let mut raw_at = 0;
            for item in batch.items.drain(..) {
                match item {
                    Item::Break => finish(current.take(), &mut pending, &mut scan, done)?,
                    Item::Row { point, raw, .. } => {
                        if current.as_ref().is_some_and(|(p, _, _)| *p != point) {
                            finish(current.take(), &mut pending, &mut scan, done)?;
                        }
                        let group = current.get_or_insert_with(|| (point, Vec::new(), Vec::new()));
                        group.1.extend(rows.next());
                        group.2.extend_from_slice(&batch.raw[raw_at..raw_at + raw]);
                        raw_at += raw;
                    }
                }
            }
            batch.raw.clear();
            batch.csv.clear();
        }
        if n == 0 {
            break;
        }
    }
    finish(current.take(), &mut pending, &mut scan, done)?;
    flush(pending.take(), &mut scan, done)?;
    Ok(scan)
}

/// The block [`scan`] is reading: its index, its whole points so far in order (their
/// point, rows and lines as read), whether a point was missing, cut short or out of order,
/// and the rows read.
struct Pending {
    index: usize,
    points: Vec<(usize, Vec<Row>, Vec<u8>)>,
    broken: bool,
    rows: usize,
}

/// Bytes of row text parsed at once by [`scan`].
const BATCH_BYTES: usize = 1 << 20;

/// A line read by [`scan`]: an intact row (its point, line number and the lengths of its
/// line as read and of its results.csv text), or a damaged line that ends the point before.
enum Item {
    Row {
        point: usize,
        line: usize,
        raw: usize,
        csv: usize,
    },
    Break,
}

/// The lines [`scan`] has read but not yet parsed.
#[derive(Default)]
struct Batch {
    items: Vec<Item>,
    raw: Vec<u8>,
    csv: Vec<u8>,
}

impl Batch {
    /// The rows of the batch, parsed by one CSV reader; on an error, the rows are parsed one
    /// by one so that the message names the right line.
    fn parse(&self, study: &Study, plan: &Plan, file: &str) -> Result<Vec<Row>, StudyError> {
        if let Ok(rows) = read_rows_from_line(study, plan, file, &self.csv, false, false, 1) {
            return Ok(rows);
        }
        let mut at = 0;
        for item in &self.items {
            if let Item::Row { line, csv, .. } = *item {
                read_rows_from_line(
                    study,
                    plan,
                    file,
                    &self.csv[at..at + csv],
                    false,
                    false,
                    line,
                )?;
                at += csv;
            }
        }
        Err(refuse(file, "rows that do not parse".into()))
    }
}

/// Writes the rows of several sorted sources as one table sorted by point: the k-way merge
/// of the sorted runs of a checkpoint (with `protected`, each line's checksum is checked
/// and removed) or of shards' results.csv files (their headers already consumed). Returns
/// the number of rows written.
///
/// # Errors
///
/// [`StudyError::Results`] naming `file` for a damaged line or an I/O error.
pub fn merge_sorted(
    sources: Vec<Box<dyn BufRead + '_>>,
    protected: bool,
    file: &str,
    out: &mut dyn std::io::Write,
) -> Result<usize, StudyError> {
    let io = |e: std::io::Error| refuse(file, e.to_string());
    struct Head<'a> {
        reader: Box<dyn BufRead + 'a>,
        line: Vec<u8>,
        point: usize,
    }
    let advance = |h: &mut Head| -> Result<bool, StudyError> {
        h.line.clear();
        if h.reader.read_until(b'\n', &mut h.line).map_err(io)? == 0 {
            return Ok(false);
        }
        let row = if protected {
            verify(&h.line)
                .ok_or_else(|| refuse(file, "a line was damaged during the run".into()))?
        } else {
            &h.line[..]
        };
        h.point =
            point_of(row).ok_or_else(|| refuse(file, "a line without a point index".into()))?;
        Ok(true)
    };
    let mut heads = Vec::new();
    for reader in sources {
        let mut h = Head {
            reader,
            line: Vec::new(),
            point: 0,
        };
        if advance(&mut h)? {
            heads.push(h);
        }
    }
    let mut rows = 0;
    while let Some(i) = (0..heads.len()).min_by_key(|&i| heads[i].point) {
        let h = &mut heads[i];
        let skip = if protected { PREFIX } else { 0 };
        out.write_all(&h.line[skip..]).map_err(io)?;
        rows += 1;
        if !advance(h)? {
            heads.swap_remove(i);
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each line behind its CRC-32 as `{:08x} `, a last line without its newline too.
    #[test]
    fn lines_are_protected_by_their_checksums_in_hex() {
        let text: &[u8] = b"0,1.5,x\n\n12,\"a,b\",3\nlast";
        let mut out = Vec::new();
        protect(text, &mut out);
        let mut expected = Vec::new();
        for line in text.split_inclusive(|&b| b == b'\n') {
            let body = line.strip_suffix(b"\n").unwrap_or(line);
            expected.extend_from_slice(format!("{:08x} ", crc32fast::hash(body)).as_bytes());
            expected.extend_from_slice(line);
        }
        assert_eq!(out, expected);
        assert!(
            out.starts_with(format!("{:08x} 0,1.5,x\n", crc32fast::hash(b"0,1.5,x")).as_bytes())
        );
        let mut none = Vec::new();
        protect(b"", &mut none);
        assert!(none.is_empty());
    }
}
