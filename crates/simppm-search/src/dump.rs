//! The pass dump: one pass's query locations and photons, so benchmarks and
//! tests can replay real passes.
//!
//! Little-endian, no compression:
//!
//! | offset | size | field                                             |
//! |--------|------|---------------------------------------------------|
//! | 0      | 8    | magic `SPPMPASS`                                  |
//! | 8      | 4    | format version, u32 = 2                           |
//! | 12     | 4    | pass index k (1-based), u32                       |
//! | 16     | 4    | search radius r_k (the largest of the pass), f32  |
//! | 20     | 4    | reserved, 0                                       |
//! | 24     | 8    | query count Q, u64                                |
//! | 32     | 8    | photon count P, u64                               |
//! | 40     | 48·Q | queries, [`Query`] layout                         |
//! | …      | 48·P | photons, [`Photon`] layout                        |
//!
//! Every query record holds its own radius ([`Query::radius`]). Version 1,
//! written before queries carried one (their last word reserved, 0), is
//! still read: each query then gets the header's radius.

use crate::{Photon, Query};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"SPPMPASS";
const VERSION: u32 = 2;
/// The version whose queries all searched with the header's radius.
const VERSION_GLOBAL_RADIUS: u32 = 1;
const HEADER: usize = 40;

/// A dumped pass.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PassDump {
    /// Pass index (1-based).
    pub pass: u32,
    /// Search radius of the pass: the largest of its queries' (each query
    /// carries its own).
    pub radius: f32,
    /// Query locations.
    pub queries: Vec<Query>,
    /// Photons.
    pub photons: Vec<Photon>,
}

/// Errors of reading or writing a dump.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DumpError {
    /// The file could not be read or written.
    // The cause is in the message, not also a `source()`: printed with its
    // chain (`{:#}`), it would say the OS's words twice.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        cause: std::io::Error,
    },
    /// The file is not a dump of this version or is truncated.
    #[error("{path}: not a valid pass dump: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl PassDump {
    /// Serialises the dump.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(HEADER + 48 * (self.queries.len() + self.photons.len()));
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&self.pass.to_le_bytes());
        b.extend_from_slice(&self.radius.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes());
        b.extend_from_slice(&(self.queries.len() as u64).to_le_bytes());
        b.extend_from_slice(&(self.photons.len() as u64).to_le_bytes());
        for q in &self.queries {
            for w in bytemuck::cast_slice::<Query, u32>(std::slice::from_ref(q)) {
                b.extend_from_slice(&w.to_le_bytes());
            }
        }
        for p in &self.photons {
            for w in bytemuck::cast_slice::<Photon, u32>(std::slice::from_ref(p)) {
                b.extend_from_slice(&w.to_le_bytes());
            }
        }
        b
    }

    /// Parses a dump; `path` only names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, DumpError> {
        let bad = |message: String| DumpError::Format {
            path: path.to_owned(),
            message,
        };
        if bytes.len() < HEADER || &bytes[..8] != MAGIC {
            return Err(bad("missing the SPPMPASS header".into()));
        }
        let u32_at = |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let u64_at = |o: usize| u64::from(u32_at(o)) | (u64::from(u32_at(o + 4)) << 32);
        let version = u32_at(8);
        if version != VERSION && version != VERSION_GLOBAL_RADIUS {
            return Err(bad(format!("format version {version}, expected {VERSION}")));
        }
        let (nq, np) = (u64_at(24), u64_at(32));
        let expected = (nq.checked_add(np))
            .and_then(|n| n.checked_mul(48))
            .and_then(|n| n.checked_add(HEADER as u64));
        if expected != Some(bytes.len() as u64) {
            return Err(bad(format!(
                "{} bytes for {nq} queries and {np} photons (truncated or corrupt)",
                bytes.len()
            )));
        }
        let words = |range: std::ops::Range<usize>| -> Vec<u32> {
            bytes[range]
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        };
        let q_end = HEADER + 48 * nq as usize;
        let mut queries = bytemuck::cast_slice::<u32, Query>(&words(HEADER..q_end)).to_vec();
        let radius = f32::from_bits(u32_at(16));
        if version == VERSION_GLOBAL_RADIUS {
            for q in &mut queries {
                q.radius = radius;
            }
        }
        let photons = bytemuck::cast_slice::<u32, Photon>(&words(q_end..bytes.len())).to_vec();
        Ok(Self {
            pass: u32_at(12),
            radius,
            queries,
            photons,
        })
    }

    /// Reads a dump file.
    pub fn read(path: &Path) -> Result<Self, DumpError> {
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(|cause| DumpError::Io {
                path: path.to_owned(),
                cause,
            })?;
        Self::from_bytes(&bytes, path)
    }

    /// Writes a dump file atomically (temporary file beside it, then rename).
    pub fn write(&self, path: &Path) -> Result<(), DumpError> {
        let io = |cause| DumpError::Io {
            path: path.to_owned(),
            cause,
        };
        let tmp = temporary_sibling(path);
        let written = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .and_then(|mut f| f.write_all(&self.to_bytes()).and_then(|_| f.sync_all()))
            .and_then(|()| std::fs::rename(&tmp, path));
        if written.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        written.map_err(io)
    }
}

/// `DIR/.NAME.PID-N.tmp` beside `path`, unique to this process and call.
fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_rejects_truncation() {
        let d = PassDump {
            pass: 7,
            radius: 0.25,
            queries: vec![Query::new([1.0, 2.0, 3.0], [0.0, 1.0, 0.0], 9, [0.5; 3], 0.125)],
            photons: vec![Photon::facing([4.0, 5.0, 6.0], [0.0, 0.0, 1.0], [2.0; 3]); 3],
        };
        let b = d.to_bytes();
        assert_eq!(b.len(), 40 + 48 * 4);
        assert_eq!(PassDump::from_bytes(&b, Path::new("x")).ok(), Some(d));
        assert!(PassDump::from_bytes(&b[..b.len() - 1], Path::new("x")).is_err());
        assert!(PassDump::from_bytes(b"garbage", Path::new("x")).is_err());
        // Version 1: the queries search with the header's radius.
        let mut v1 = b.clone();
        v1[8..12].copy_from_slice(&1u32.to_le_bytes());
        v1[40 + 44..40 + 48].copy_from_slice(&0u32.to_le_bytes());
        let old = PassDump::from_bytes(&v1, Path::new("x")).expect("a version-1 dump");
        assert_eq!(old.queries[0].radius, 0.25);
    }
}
