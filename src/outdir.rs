//! Output directories: files written through a temporary name and a rename (so that no
//! output is ever half-written), the leftovers of a killed writer, and which run a
//! directory belongs to (so that two studies' or two shards' outputs are never mixed).

use std::fs;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use ridelab_study::{checkpoint, Manifest, Shard};

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The run's duration, kept out of the manifest so that outputs are a function of the
/// study file alone.
pub const TIMING: &str = "timing.json";

/// Files a run writes whatever its figures.
const RUN_FILES: [&str; 4] = ["results.csv", "index.html", "study.toml", MANIFEST];

/// A file being written under a temporary name in its directory; [`AtomicFile::commit`]
/// renames it into place, and dropping it uncommitted removes it.
pub struct AtomicFile {
    tmp: PathBuf,
    target: PathBuf,
    file: Option<BufWriter<fs::File>>,
    behind: Option<SyncBehind>,
}

/// The disk writes of a large file started while it is written ([`AtomicFile::sync_behind`]).
struct SyncBehind {
    /// The bytes written between two syncs.
    every: u64,
    /// The bytes written since the last sync began.
    written: u64,
    /// The sync under way, on a thread of its own.
    pending: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

impl AtomicFile {
    pub fn create(dir: &Path, name: &str) -> Result<Self> {
        let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
        let file =
            fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        Ok(Self {
            tmp,
            target: dir.join(name),
            file: Some(BufWriter::with_capacity(1 << 20, file)),
            behind: None,
        })
    }

    /// Syncs the file to disk on a thread of its own after every `every` bytes written
    /// (while no earlier sync is under way), so that [`AtomicFile::commit`] waits only for
    /// the last of them: for a file written over a long run (results.csv, 42 MB in the
    /// throughput study, whose sync at the end took 0.11 s).
    pub fn sync_behind(mut self, every: u64) -> Self {
        self.behind = Some(SyncBehind {
            every,
            written: 0,
            pending: None,
        });
        self
    }

    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        Write::write_all(self, bytes)
            .with_context(|| format!("cannot write {}", self.target.display()))
    }

    /// Begins a sync ([`AtomicFile::sync_behind`]) once `every` bytes were written since
    /// the last one began, if that one is over; `n` bytes were just written.
    fn sync_behind_after(&mut self, n: usize) -> std::io::Result<()> {
        let (Some(behind), Some(file)) = (&mut self.behind, &self.file) else {
            return Ok(());
        };
        behind.written += n as u64;
        let idle = behind.pending.as_ref().is_none_or(|p| p.is_finished());
        if behind.written >= behind.every && idle {
            if let Some(done) = behind.pending.take() {
                join_sync(done)?;
            }
            let clone = file.get_ref().try_clone()?;
            behind.pending = Some(std::thread::spawn(move || clone.sync_data()));
            behind.written = 0;
        }
        Ok(())
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("committed once");
        let pending = self.behind.take().and_then(|b| b.pending);
        let result = (|| -> std::io::Result<()> {
            if let Some(p) = pending {
                join_sync(p)?;
            }
            let file = file.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            fs::rename(&self.tmp, &self.target)
        })();
        result.with_context(|| format!("cannot write {}", self.target.display()))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self
            .file
            .as_mut()
            .expect("an uncommitted file is open")
            .write(buf)?;
        self.sync_behind_after(n)?;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file
            .as_mut()
            .expect("an uncommitted file is open")
            .flush()
    }
}

/// The outcome of a sync begun by [`AtomicFile::sync_behind`].
fn join_sync(pending: std::thread::JoinHandle<std::io::Result<()>>) -> std::io::Result<()> {
    pending
        .join()
        .unwrap_or_else(|_| Err(std::io::Error::other("the sync's thread panicked")))
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `dir/name` through a temporary file and a rename.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(dir, name)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Whether `name` is a temporary file of [`AtomicFile`]: `.NAME.tmpPID`.
fn is_leftover(name: &str) -> bool {
    name.strip_prefix('.')
        .and_then(|n| n.rsplit_once(".tmp"))
        .is_some_and(|(stem, pid)| {
            !stem.is_empty() && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
        })
}

/// Removes the temporary files a killed writer left in `dir`; returns how many.
pub fn remove_leftovers(dir: &Path) -> Result<usize> {
    let mut removed = 0;
    let entries = fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        if name.to_str().is_some_and(is_leftover) {
            fs::remove_file(entry.path())
                .with_context(|| format!("cannot remove {}", entry.path().display()))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// The manifest in `dir`, if there is one that reads.
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>> {
    let path = dir.join(MANIFEST);
    match fs::read_to_string(&path) {
        Ok(text) => Ok(Manifest::from_json(&path.display().to_string(), &text).ok()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

/// The tag line of the checkpoint in `dir`, if there is one.
pub fn checkpoint_tag_line(dir: &Path) -> Result<Option<Vec<u8>>> {
    let path = dir.join(checkpoint::CHECKPOINT);
    match fs::File::open(&path) {
        Ok(f) => {
            let mut line = Vec::new();
            BufReader::new(f)
                .read_until(b'\n', &mut line)
                .with_context(|| format!("cannot read {}", path.display()))?;
            Ok(Some(line))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

/// Who a run is: the study's name, its file's SHA-256 and the shard (the whole plan for a
/// run without `--shard` and for a merge).
#[derive(Debug, Clone, Copy)]
pub struct Identity<'a> {
    pub study: &'a str,
    pub study_sha256: &'a str,
    pub shard: Shard,
}

/// Whose outputs a directory holds, compared with this run.
enum Holder {
    /// Nothing, or this run's own (the same study file and shard): a rerun or a resume.
    Own,
    /// An earlier version of this study file (same name and shard, another SHA-256).
    Earlier(String),
    /// Another run, or files of no run.
    Other(String),
}

/// Makes sure `dir` holds nothing of another run before this one writes there. A
/// directory of the same study file and shard is this run's own (a rerun or a resume). The
/// outputs or checkpoint of an earlier version of the same study (same name and shard,
/// edited since) are removed, and that is said. Anything else is refused, unless `force`,
/// in which case the other run's files (those its manifest lists, its checkpoint and
/// timing) are removed first.
pub fn claim(dir: &Path, me: Identity, force: bool) -> Result<()> {
    let manifest = read_manifest(dir)?;
    let holder = holder(dir, me, manifest.as_ref())?;
    match holder {
        Holder::Own => return Ok(()),
        Holder::Earlier(what) => say!("ridelab: {}: replacing {what}", dir.display()),
        Holder::Other(message) if !force => {
            bail!("{message}; use another --out directory, or --force to replace them")
        }
        Holder::Other(_) => {}
    }
    let mut old: Vec<String> = manifest.map(|m| m.files).unwrap_or_default();
    old.extend(
        [MANIFEST, TIMING, checkpoint::CHECKPOINT]
            .iter()
            .map(|s| s.to_string()),
    );
    remove_files(dir, &old)
}

fn holder(dir: &Path, me: Identity, manifest: Option<&Manifest>) -> Result<Holder> {
    let mine = |study: &str, sha: &str, shard: &str| {
        if study != me.study || shard != me.shard.to_string() {
            None
        } else {
            Some(sha == me.study_sha256)
        }
    };
    let mut earlier = None;
    if let Some(m) = manifest {
        match mine(&m.study, &m.study_sha256, &m.shard().to_string()) {
            Some(true) => {}
            Some(false) => {
                earlier = Some(format!(
                    "the outputs of an earlier version of study `{}` (study_sha256 {})",
                    m.study, m.study_sha256
                ));
            }
            None => {
                return Ok(Holder::Other(format!(
                    "{} holds the outputs of another run (study `{}`, study_sha256 {}, {}); \
                     refusing to mix them with this run's (study `{}`, {})",
                    dir.display(),
                    m.study,
                    m.study_sha256,
                    describe_shard(m.shard()),
                    me.study,
                    describe_shard(me.shard)
                )))
            }
        }
    } else if dir.join(MANIFEST).exists() {
        return Ok(Holder::Other(format!(
            "{}: {MANIFEST} is not a ridelab manifest; refusing to write beside it",
            dir.display()
        )));
    }
    match checkpoint_tag_line(dir)? {
        // An empty checkpoint is a run killed before its first row: nothing to mix.
        Some(line) if !line.is_empty() => {
            let file = dir.join(checkpoint::CHECKPOINT).display().to_string();
            let tag = checkpoint::parse_tag(&file, &line).map_err(anyhow::Error::from);
            match tag.map(|t| (mine(&t.study, &t.study_sha256, &t.shard), t)) {
                Ok((Some(true), _)) => {}
                Ok((Some(false), t)) => {
                    earlier.get_or_insert(format!(
                        "the checkpoint of an earlier version of study `{}` (study_sha256 {})",
                        t.study, t.study_sha256
                    ));
                }
                Ok((None, t)) => {
                    return Ok(Holder::Other(format!(
                        "{file}: the checkpoint of another run (study `{}`, study_sha256 {}, \
                         shard {}); refusing to mix it with this run's (study `{}`, {})",
                        t.study,
                        t.study_sha256,
                        t.shard,
                        me.study,
                        describe_shard(me.shard)
                    )))
                }
                Err(e) => return Ok(Holder::Other(e.to_string())),
            }
        }
        Some(_) => {}
        None if manifest.is_none() => {
            let found: Vec<&str> = RUN_FILES
                .into_iter()
                .filter(|f| dir.join(f).exists())
                .collect();
            if !found.is_empty() {
                return Ok(Holder::Other(format!(
                    "{} holds {} but no {MANIFEST}: not the directory of a finished ridelab \
                     run; refusing to overwrite",
                    dir.display(),
                    found.join(", ")
                )));
            }
        }
        None => {}
    }
    Ok(earlier.map_or(Holder::Own, Holder::Earlier))
}

/// Removes `names` from `dir`, ignoring those that do not exist; a name that is not a
/// plain file name (a manifest edited to list `../x`) is never followed.
pub fn remove_files(dir: &Path, names: &[String]) -> Result<()> {
    for name in names {
        if Path::new(name).file_name().and_then(|n| n.to_str()) != Some(name.as_str()) {
            continue;
        }
        let path = dir.join(name);
        match fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("cannot remove {}", path.display())),
        }
    }
    Ok(())
}

fn describe_shard(s: Shard) -> String {
    if s.is_all() {
        "the whole plan".into()
    } else {
        format!("shard {s}")
    }
}

#[cfg(test)]
mod tests {
    use super::{is_leftover, AtomicFile};

    #[test]
    fn a_file_synced_behind_its_writes_holds_them_all_once_committed() {
        let dir = std::env::temp_dir().join(format!("ridelab-sync-behind-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut expected = Vec::new();
        // Syncs after every 1000 bytes: many begin (and some are skipped while one is under
        // way) while the file is written.
        let mut f = AtomicFile::create(&dir, "big.csv")
            .unwrap()
            .sync_behind(1000);
        for i in 0..2000 {
            let line = format!("{i},{}\n", i * i);
            expected.extend_from_slice(line.as_bytes());
            f.write_all(line.as_bytes()).unwrap();
        }
        f.commit().unwrap();
        assert_eq!(std::fs::read(dir.join("big.csv")).unwrap(), expected);
        // Dropped uncommitted, it leaves nothing, whatever sync is under way.
        let mut g = AtomicFile::create(&dir, "other.csv")
            .unwrap()
            .sync_behind(10);
        g.write_all(&expected).unwrap();
        drop(g);
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, ["big.csv"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn leftovers_are_our_temporary_names_only() {
        assert!(is_leftover(".index.html.tmp1234"));
        assert!(is_leftover(".results.csv.partial.tmp7"));
        assert!(!is_leftover("index.html"));
        assert!(!is_leftover(".index.html.tmp"));
        assert!(!is_leftover(".tmp12"));
        assert!(!is_leftover(".notes.tmpx1"));
    }
}
