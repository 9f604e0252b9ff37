//! The content-addressed stage cache.
//!
//! Layout under the cache root:
//! - `<stage>/<2 hex>/<64 hex key>`: one entry (header + payload).
//! - `index/<stage>/<2 hex>/<64 hex>.json`: the last key computed for one node
//!   identity (experiment, dataset, stage, item, axis values) with its parameters and
//!   input keys, so `plan --explain` can say why a node must be computed.
//!
//! Entry header (all integers little-endian):
//! `b"SPRCACHE"` magic (8) · format version u32 · algorithm version u32 · stage name
//! length u16 + UTF-8 name · payload length u64 · payload blake3 (32) · payload.
//!
//! Every file is published with `io_util::write_atomic` (temporary file in the same
//! directory, fsync, rename), atomic across processes and NFS clients: concurrent
//! writers of one key write identical bytes and the last rename wins. The cache
//! holds all state; there is no lock and no coordinator.

use shapeprint_numerics::io_util::{self, PathError};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"SPRCACHE";
/// Version of the entry container format (not of any stage).
pub const FORMAT_VERSION: u32 = 1;

/// Errors writing to or listing the cache.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error(transparent)]
    Path(#[from] PathError),
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// A cache key: blake3 of the stage's identity and inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Key(pub [u8; 32]);

impl Key {
    pub fn hex(&self) -> String {
        let mut s = String::with_capacity(64);
        for b in self.0 {
            s.push_str(&format!("{b:02x}"));
        }
        s
    }

    pub fn from_hex(s: &str) -> Option<Key> {
        if s.len() != 64 {
            return None;
        }
        let mut out = [0u8; 32];
        for (i, o) in out.iter_mut().enumerate() {
            *o = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(Key(out))
    }
}

impl std::fmt::Display for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.hex())
    }
}

/// Builds keys: every field is length-prefixed so concatenations cannot collide.
pub struct KeyBuilder(blake3::Hasher);

impl KeyBuilder {
    pub fn new(domain: &str) -> Self {
        let mut h = blake3::Hasher::new();
        h.update(b"shapeprint-cache-key-v1\0");
        let mut kb = KeyBuilder(h);
        kb.bytes(domain.as_bytes());
        kb
    }
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.0.update(&(b.len() as u64).to_le_bytes());
        self.0.update(b);
        self
    }
    pub fn u64(&mut self, x: u64) -> &mut Self {
        self.0.update(&x.to_le_bytes());
        self
    }
    pub fn finish(&self) -> Key {
        Key(*self.0.finalize().as_bytes())
    }
}

/// The header of a valid entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EntryHeader {
    pub format_version: u32,
    pub algorithm_version: u32,
    pub stage: String,
    pub payload_len: u64,
}

/// Why an entry could not be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Corruption {
    BadMagic,
    UnknownFormat(u32),
    Truncated { expected: u64, found: u64 },
    ChecksumMismatch,
    WrongStage { expected: String, found: String },
    WrongAlgorithmVersion { expected: u32, found: u32 },
    Unreadable(String),
}

impl std::fmt::Display for Corruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Corruption::BadMagic => write!(f, "not a shapeprint cache entry (bad magic)"),
            Corruption::UnknownFormat(v) => write!(f, "unknown entry format version {v}"),
            Corruption::Truncated { expected, found } => {
                write!(
                    f,
                    "truncated: payload should be {expected} bytes, found {found}"
                )
            }
            Corruption::ChecksumMismatch => write!(f, "payload checksum mismatch"),
            Corruption::WrongStage { expected, found } => {
                write!(
                    f,
                    "entry of stage `{found}` where `{expected}` was expected"
                )
            }
            Corruption::WrongAlgorithmVersion { expected, found } => {
                write!(f, "algorithm version {found}, expected {expected}")
            }
            Corruption::Unreadable(e) => write!(f, "unreadable: {e}"),
        }
    }
}

/// Result of a cache lookup.
#[derive(Debug)]
pub enum Lookup {
    Hit(Vec<u8>),
    Missing,
    Corrupt(Corruption),
}

/// Encode an entry (header + payload).
pub fn encode_entry(stage: &str, algorithm_version: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 64 + stage.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&algorithm_version.to_le_bytes());
    out.extend_from_slice(&(stage.len() as u16).to_le_bytes());
    out.extend_from_slice(stage.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(blake3::hash(payload).as_bytes());
    out.extend_from_slice(payload);
    out
}

/// Decode and verify an entry: the header, then the payload (a borrowed slice).
pub fn decode_entry(bytes: &[u8]) -> Result<(EntryHeader, &[u8]), Corruption> {
    let mut pos = 0usize;
    let mut take = |n: usize| -> Result<&[u8], Corruption> {
        let s = bytes.get(pos..pos + n).ok_or(Corruption::Truncated {
            expected: (pos + n) as u64,
            found: bytes.len() as u64,
        })?;
        pos += n;
        Ok(s)
    };
    if take(8)? != MAGIC {
        return Err(Corruption::BadMagic);
    }
    let u32le = |s: &[u8]| u32::from_le_bytes([s[0], s[1], s[2], s[3]]);
    let format_version = u32le(take(4)?);
    if format_version != FORMAT_VERSION {
        return Err(Corruption::UnknownFormat(format_version));
    }
    let algorithm_version = u32le(take(4)?);
    let nlen = take(2)?;
    let nlen = u16::from_le_bytes([nlen[0], nlen[1]]) as usize;
    let stage = String::from_utf8(take(nlen)?.to_vec()).map_err(|_| Corruption::BadMagic)?;
    let l = take(8)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(l);
    let payload_len = u64::from_le_bytes(a);
    let mut sum = [0u8; 32];
    sum.copy_from_slice(take(32)?);
    let header_len = pos;
    let found = (bytes.len() - header_len) as u64;
    if found != payload_len {
        return Err(Corruption::Truncated {
            expected: payload_len,
            found,
        });
    }
    let payload = &bytes[header_len..];
    if blake3::hash(payload).as_bytes() != &sum {
        return Err(Corruption::ChecksumMismatch);
    }
    Ok((
        EntryHeader {
            format_version,
            algorithm_version,
            stage,
            payload_len,
        },
        payload,
    ))
}

/// One entry as listed by `cache ls`.
#[derive(Debug, Clone)]
pub struct EntryInfo {
    pub stage: String,
    pub key: Key,
    pub path: PathBuf,
    pub size: u64,
    pub modified: std::time::SystemTime,
}

/// What the index remembers of the last computation of one node identity.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Record {
    pub stage: String,
    pub algorithm_version: u32,
    pub key: String,
    pub params: serde_json::Value,
    /// (input name, input key) in order.
    pub inputs: Vec<(String, String)>,
}

/// Who computed an entry: provenance beside the entry (`index/@origin/<stage>/..`),
/// not part of it, so entries stay byte-identical whoever computed them. The last
/// writer wins when two runs computed the same entry.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Origin {
    /// The computing run's label: `local`, or e.g. `slurm 1234_2` for an array task.
    pub by: String,
    pub host: String,
    pub pid: u32,
    /// Seconds spent computing the entry (without its inputs).
    pub seconds: f64,
    /// When it was published (seconds since the Unix epoch).
    pub unix_time: u64,
}

/// A cache directory.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

fn is_stage_dir_name(s: &str) -> bool {
    !s.is_empty() && s != "index" && !s.starts_with('.')
}

impl Cache {
    /// Open (creating if needed) a cache rooted at `root`.
    pub fn open(root: &Path) -> Result<Cache, CacheError> {
        io_util::create_dir_all(root)?;
        Ok(Cache {
            root: root.to_path_buf(),
        })
    }

    /// Open an existing cache without creating it.
    pub fn existing(root: &Path) -> Cache {
        Cache {
            root: root.to_path_buf(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn entry_path(&self, stage: &str, key: &Key) -> PathBuf {
        let h = key.hex();
        self.root.join(stage).join(&h[..2]).join(&h)
    }

    /// Whether an entry file exists (not verified).
    pub fn contains(&self, stage: &str, key: &Key) -> bool {
        self.entry_path(stage, key).is_file()
    }

    /// Read and verify an entry against the expected stage and algorithm version.
    pub fn get(&self, stage: &str, algorithm_version: u32, key: &Key) -> Lookup {
        let path = self.entry_path(stage, key);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Lookup::Missing,
            Err(e) => return Lookup::Corrupt(Corruption::Unreadable(e.to_string())),
        };
        match decode_entry(&bytes) {
            Ok((h, payload)) => {
                if h.stage != stage {
                    Lookup::Corrupt(Corruption::WrongStage {
                        expected: stage.into(),
                        found: h.stage,
                    })
                } else if h.algorithm_version != algorithm_version {
                    Lookup::Corrupt(Corruption::WrongAlgorithmVersion {
                        expected: algorithm_version,
                        found: h.algorithm_version,
                    })
                } else {
                    Lookup::Hit(payload.to_vec())
                }
            }
            Err(c) => Lookup::Corrupt(c),
        }
    }

    /// Publish an entry atomically.
    pub fn put(
        &self,
        stage: &str,
        algorithm_version: u32,
        key: &Key,
        payload: &[u8],
    ) -> Result<(), CacheError> {
        let path = self.entry_path(stage, key);
        if let Some(dir) = path.parent() {
            io_util::create_dir_all(dir)?;
        }
        io_util::write_atomic(&path, &encode_entry(stage, algorithm_version, payload))?;
        Ok(())
    }

    fn record_path(&self, stage: &str, identity: &str) -> PathBuf {
        let h = blake3::hash(identity.as_bytes()).to_hex();
        self.root
            .join("index")
            .join(stage)
            .join(&h[..2])
            .join(format!("{h}.json"))
    }

    /// Remember the last key computed for a node identity.
    pub fn write_record(&self, identity: &str, rec: &Record) -> Result<(), CacheError> {
        let path = self.record_path(&rec.stage, identity);
        if let Some(dir) = path.parent() {
            io_util::create_dir_all(dir)?;
        }
        let bytes = serde_json::to_vec(rec).map_err(|e| CacheError::Invalid {
            path: path.clone(),
            message: e.to_string(),
        })?;
        io_util::write_atomic(&path, &bytes)?;
        Ok(())
    }

    fn origin_path(&self, stage: &str, key: &Key) -> PathBuf {
        let h = key.hex();
        self.root
            .join("index")
            .join("@origin")
            .join(stage)
            .join(&h[..2])
            .join(format!("{h}.json"))
    }

    /// Remember who computed an entry.
    pub fn write_origin(&self, stage: &str, key: &Key, origin: &Origin) -> Result<(), CacheError> {
        let path = self.origin_path(stage, key);
        if let Some(dir) = path.parent() {
            io_util::create_dir_all(dir)?;
        }
        let bytes = serde_json::to_vec(origin).map_err(|e| CacheError::Invalid {
            path: path.clone(),
            message: e.to_string(),
        })?;
        io_util::write_atomic(&path, &bytes)?;
        Ok(())
    }

    /// Who computed an entry, if recorded (unreadable records are ignored).
    pub fn read_origin(&self, stage: &str, key: &Key) -> Option<Origin> {
        let bytes = std::fs::read(self.origin_path(stage, key)).ok()?;
        serde_json::from_slice(&bytes).ok()
    }

    /// The last record of a node identity, if any (unreadable records are ignored).
    pub fn read_record(&self, stage: &str, identity: &str) -> Option<Record> {
        let bytes = std::fs::read(self.record_path(stage, identity)).ok()?;
        serde_json::from_slice(&bytes).ok()
    }

    /// All entries (temporary files of interrupted writes are skipped).
    pub fn list(&self) -> Result<Vec<EntryInfo>, CacheError> {
        let mut out = Vec::new();
        let rd = |p: &Path| std::fs::read_dir(p).map_err(|e| PathError::new(p, e));
        if !self.root.is_dir() {
            return Ok(out);
        }
        let mut stages: Vec<_> = rd(&self.root)?.filter_map(|e| e.ok()).collect();
        stages.sort_by_key(|e| e.file_name());
        for s in stages {
            let sname = s.file_name().to_string_lossy().into_owned();
            if !is_stage_dir_name(&sname) || !s.path().is_dir() {
                continue;
            }
            let mut shards: Vec<_> = rd(&s.path())?.filter_map(|e| e.ok()).collect();
            shards.sort_by_key(|e| e.file_name());
            for sh in shards {
                if !sh.path().is_dir() {
                    continue;
                }
                let mut files: Vec<_> = rd(&sh.path())?.filter_map(|e| e.ok()).collect();
                files.sort_by_key(|e| e.file_name());
                for f in files {
                    let name = f.file_name().to_string_lossy().into_owned();
                    let Some(key) = Key::from_hex(&name) else {
                        continue;
                    };
                    let md = f.metadata().map_err(|e| PathError::new(f.path(), e))?;
                    out.push(EntryInfo {
                        stage: sname.clone(),
                        key,
                        path: f.path(),
                        size: md.len(),
                        modified: md.modified().unwrap_or(std::time::UNIX_EPOCH),
                    });
                }
            }
        }
        Ok(out)
    }

    /// Temporary files left by interrupted writes (`.name.tmp-*`), anywhere in the cache.
    pub fn temporaries(&self) -> Vec<PathBuf> {
        fn walk(p: &Path, out: &mut Vec<PathBuf>) {
            if let Ok(rd) = std::fs::read_dir(p) {
                for e in rd.flatten() {
                    let path = e.path();
                    if path.is_dir() {
                        walk(&path, out);
                    } else if e.file_name().to_string_lossy().contains(".tmp-") {
                        out.push(path);
                    }
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.root, &mut out);
        out.sort();
        out
    }

    /// Verify one listed entry: its header names its own stage, and its payload matches.
    pub fn verify(&self, e: &EntryInfo) -> Result<EntryHeader, Corruption> {
        let bytes = std::fs::read(&e.path).map_err(|x| Corruption::Unreadable(x.to_string()))?;
        let (h, _) = decode_entry(&bytes)?;
        if h.stage != e.stage {
            return Err(Corruption::WrongStage {
                expected: e.stage.clone(),
                found: h.stage,
            });
        }
        Ok(h)
    }

    /// Delete entries not in `keep`, oldest first; with `max_size`, stop as soon as
    /// the cache is at most that many bytes. Also deletes temporaries older than an
    /// hour (younger ones may belong to a running writer). Returns (deleted, bytes).
    pub fn gc(
        &self,
        keep: &std::collections::HashSet<(String, Key)>,
        max_size: Option<u64>,
    ) -> Result<(usize, u64), CacheError> {
        let mut entries = self.list()?;
        let mut total: u64 = entries.iter().map(|e| e.size).sum();
        entries.sort_by_key(|e| e.modified);
        let mut deleted = 0;
        let mut freed = 0;
        for e in entries {
            if max_size.is_some_and(|m| total <= m) {
                break;
            }
            if keep.contains(&(e.stage.clone(), e.key)) {
                continue;
            }
            std::fs::remove_file(&e.path).map_err(|x| PathError::new(&e.path, x))?;
            total -= e.size;
            freed += e.size;
            deleted += 1;
        }
        let hour = std::time::Duration::from_secs(3600);
        for t in self.temporaries() {
            let old = std::fs::metadata(&t)
                .and_then(|m| m.modified())
                .ok()
                .and_then(|m| m.elapsed().ok())
                .is_some_and(|age| age > hour);
            if old {
                let _ = std::fs::remove_file(&t);
            }
        }
        Ok((deleted, freed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(n: u64) -> Key {
        KeyBuilder::new("t").u64(n).finish()
    }

    #[test]
    fn roundtrip_and_layout() {
        let d = tempfile::tempdir().unwrap();
        let c = Cache::open(d.path()).unwrap();
        let k = key(1);
        assert!(matches!(c.get("square", 1, &k), Lookup::Missing));
        c.put("square", 1, &k, b"hello").unwrap();
        assert_eq!(c.read_origin("square", &k), None);
        let o = Origin {
            by: "slurm 7_1".into(),
            host: "h".into(),
            pid: 3,
            seconds: 0.5,
            unix_time: 9,
        };
        c.write_origin("square", &k, &o).unwrap();
        assert_eq!(c.read_origin("square", &k), Some(o));
        // Provenance is not an entry.
        assert_eq!(c.list().unwrap().len(), 1);
        let p = c.entry_path("square", &k);
        let h = k.hex();
        assert_eq!(p, d.path().join("square").join(&h[..2]).join(&h));
        match c.get("square", 1, &k) {
            Lookup::Hit(b) => assert_eq!(b, b"hello"),
            other => panic!("{other:?}"),
        }
        let l = c.list().unwrap();
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].key, k);
        assert_eq!(l[0].stage, "square");
        assert!(c.verify(&l[0]).is_ok());
    }

    #[test]
    fn flipped_byte_and_truncation_are_detected() {
        let d = tempfile::tempdir().unwrap();
        let c = Cache::open(d.path()).unwrap();
        let k = key(2);
        c.put("s", 3, &k, &[7u8; 100]).unwrap();
        let p = c.entry_path("s", &k);
        let mut b = std::fs::read(&p).unwrap();
        let last = b.len() - 1;
        b[last] ^= 0x01;
        std::fs::write(&p, &b).unwrap();
        assert!(matches!(
            c.get("s", 3, &k),
            Lookup::Corrupt(Corruption::ChecksumMismatch)
        ));
        b[last] ^= 0x01;
        std::fs::write(&p, &b[..b.len() - 10]).unwrap();
        assert!(matches!(
            c.get("s", 3, &k),
            Lookup::Corrupt(Corruption::Truncated {
                expected: 100,
                found: 90
            })
        ));
        std::fs::write(&p, &b[..5]).unwrap();
        assert!(matches!(
            c.get("s", 3, &k),
            Lookup::Corrupt(Corruption::Truncated { .. })
        ));
        std::fs::write(&p, &b).unwrap();
        assert!(matches!(
            c.get("s", 4, &k),
            Lookup::Corrupt(Corruption::WrongAlgorithmVersion {
                expected: 4,
                found: 3
            })
        ));
        assert!(matches!(c.get("s", 3, &k), Lookup::Hit(_)));
    }

    #[test]
    fn key_fields_are_length_prefixed() {
        let a = KeyBuilder::new("x").bytes(b"ab").bytes(b"c").finish();
        let b = KeyBuilder::new("x").bytes(b"a").bytes(b"bc").finish();
        assert_ne!(a, b);
        assert_eq!(Key::from_hex(&a.hex()), Some(a));
    }

    #[test]
    fn gc_keeps_reachable_and_respects_max_size() {
        let d = tempfile::tempdir().unwrap();
        let c = Cache::open(d.path()).unwrap();
        for n in 0..4 {
            c.put("s", 1, &key(n), &[0u8; 1000]).unwrap();
        }
        let keep: std::collections::HashSet<_> = [("s".to_string(), key(0))].into();
        let size = c.list().unwrap()[0].size;
        // Enough room for three entries: delete one unreachable entry only.
        let (n, _) = c.gc(&keep, Some(3 * size)).unwrap();
        assert_eq!(n, 1);
        assert_eq!(c.list().unwrap().len(), 3);
        let (n, _) = c.gc(&keep, None).unwrap();
        assert_eq!(n, 2);
        let l = c.list().unwrap();
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].key, key(0));
    }

    #[test]
    fn records_roundtrip() {
        let d = tempfile::tempdir().unwrap();
        let c = Cache::open(d.path()).unwrap();
        let r = Record {
            stage: "s".into(),
            algorithm_version: 2,
            key: key(5).hex(),
            params: serde_json::json!({"a": 1}),
            inputs: vec![("load".into(), key(6).hex())],
        };
        c.write_record("exp/ds/s/item0", &r).unwrap();
        assert_eq!(c.read_record("s", "exp/ds/s/item0"), Some(r));
        assert_eq!(c.read_record("s", "other"), None);
        // Records are not entries.
        assert!(c.list().unwrap().is_empty());
    }
}
