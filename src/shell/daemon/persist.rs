//! The state file: the last good estimate, kept across restarts.
//!
//! Owns: its format (JSON, tagged with [`Config::vehicle_hash`] so that an
//! estimate is never restored into another vehicle), the atomic write
//! (temporary file created with `O_EXCL` under a fresh name in the same
//! folder, `fsync`, `rename`, `fsync` of the folder: a crash leaves the old
//! file or the new one, never half of one, and no file of that folder is
//! removed that the daemon did not create), and the checks on reading it
//! back: a regular file (a FIFO would block the start, deaf to SIGTERM) of
//! at most [`MAX_STATE_BYTES`]; the plausibility of what it holds is the
//! estimator's (`crates/estimator/src/limits.rs`, `Limits::restorable`).
//!
//! [`Config::vehicle_hash`]: crate::config::Config::vehicle_hash

use super::super::load::{self, MAX_STATE_BYTES};
use crate::estimator::estimate::Estimate;
use crate::estimator::seat_evidence::ledger::Ledger;
use inertiad_can::e2e::secoc::SyncCounters;
use serde::{Deserialize, Serialize};
use std::fs::{self, File};
use std::io::{self, Write};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// File name of the state file in the state directory.
pub const STATE_FILE: &str = "estimate.json";
/// Version of the state file format.
pub const FORMAT: u32 = 1;

/// What the state file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateFile {
    /// Format version ([`FORMAT`]).
    pub format: u32,
    /// The vehicle's name, for people reading the file.
    pub vehicle: String,
    /// [`crate::config::Config::vehicle_hash`] as 16 hex digits.
    pub vehicle_hash: String,
    /// The estimate.
    pub estimate: Estimate,
    /// The boarding ledger, where seat evidence is configured
    /// (docs/seat-evidence.md 3); absent in files of earlier versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ledger: Option<Ledger>,
}

/// The outcome of looking for a state file at start.
#[derive(Debug)]
pub enum Restore {
    /// No state file: start from nothing.
    Missing,
    /// A matching estimate, and the boarding ledger saved with it.
    Found(Box<Estimate>, Option<Ledger>),
    /// A file that cannot be read or parsed (reported, ignored).
    Corrupt(String),
    /// A file of another vehicle configuration (reported, ignored).
    Foreign {
        /// The tag in the file.
        found: String,
        /// This configuration's tag.
        expected: String,
    },
}

/// The tag of a vehicle hash.
#[must_use]
pub fn tag(hash: u64) -> String {
    format!("{hash:016x}")
}

/// Path of the state file in `dir`.
#[must_use]
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(STATE_FILE)
}

/// Read the state file in `dir` and check it against `hash`.
#[must_use]
pub fn load(dir: &Path, hash: u64) -> Restore {
    let path = path_in(dir);
    let bytes = match load::read_regular(&path, MAX_STATE_BYTES) {
        Ok(b) => b,
        Err(e) if e.is_missing() => return Restore::Missing,
        Err(e) => return Restore::Corrupt(format!("{}: {e}", path.display())),
    };
    parse(bytes, &path.display().to_string(), hash)
}

/// A state file's bytes, read from `name`, checked against `hash`: its
/// format and its vehicle; what its estimate holds is the estimator's to
/// judge (on restoring it).
#[must_use]
pub fn parse(bytes: Vec<u8>, name: &str, hash: u64) -> Restore {
    // Read, but not text: say so, and where (not "cannot read").
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            return Restore::Corrupt(format!(
                "{}: not UTF-8 text (invalid byte at offset {} of {})",
                name,
                e.utf8_error().valid_up_to(),
                e.as_bytes().len()
            ));
        }
    };
    let file: StateFile = match serde_json::from_str(&text) {
        Ok(f) => f,
        Err(e) => {
            return Restore::Corrupt(format!("{}:{}:{}: {e}", name, e.line(), e.column()));
        }
    };
    if file.format != FORMAT {
        return Restore::Corrupt(format!(
            "{}: format {} (this version reads {FORMAT})",
            name, file.format
        ));
    }
    let expected = tag(hash);
    if file.vehicle_hash != expected {
        return Restore::Foreign {
            found: file.vehicle_hash,
            expected,
        };
    }
    Restore::Found(Box::new(file.estimate), file.ledger)
}

/// Write `estimate` atomically as the state file in `dir` (created if
/// missing). Returns the file's path.
pub fn save(
    dir: &Path,
    hash: u64,
    vehicle: &str,
    estimate: &Estimate,
    ledger: Option<&Ledger>,
) -> io::Result<PathBuf> {
    fs::create_dir_all(dir)?;
    let path = path_in(dir);
    let file = StateFile {
        format: FORMAT,
        vehicle: vehicle.to_owned(),
        vehicle_hash: tag(hash),
        estimate: estimate.clone(),
        ledger: ledger.cloned(),
    };
    let mut text = serde_json::to_vec_pretty(&file).map_err(io::Error::other)?;
    text.push(b'\n');
    write_atomically(dir, &path, ".estimate-", &text)?;
    Ok(path)
}

/// Write `text` as `path` in `dir`: a temporary file of `prefix` created
/// with `O_EXCL`, synced, renamed over `path`, the folder synced.
fn write_atomically(dir: &Path, path: &Path, prefix: &str, text: &[u8]) -> io::Result<()> {
    // Removed when dropped unless persisted: only ever this file.
    let mut temp = tempfile::Builder::new()
        .prefix(prefix)
        .suffix(".tmp")
        .permissions(fs::Permissions::from_mode(0o666))
        .tempfile_in(dir)?;
    temp.write_all(text)?;
    temp.as_file().sync_all()?;
    temp.persist(path).map_err(|e| e.error)?;
    // The rename itself is durable once the folder is synced.
    File::open(dir)?.sync_all()?;
    Ok(())
}

/// File name of the SecOC trip counter in the state directory.
pub const TRIP_FILE: &str = "secoc-trip.json";

/// The SecOC trip counter, kept across restarts (docs/e2e.md): one more at
/// every start of a daemon with secured inputs, written before the first
/// frame is verified, so that no freshness value of an earlier run is
/// accepted again. A file of its own beside the state file, which holds an
/// estimate only once there is a good one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TripFile {
    /// Format version ([`FORMAT`]).
    pub format: u32,
    /// The trip counter of the last start; absent reads as 0.
    #[serde(default)]
    pub trip_counter: u16,
}

/// The trip counter last written in `dir`: 0 when there is no file.
///
/// # Errors
/// A file that cannot be read or parsed, with its path and why.
pub fn load_trip(dir: &Path) -> Result<u16, String> {
    let path = dir.join(TRIP_FILE);
    let Some(file) = read_counter_file::<TripFile>(&path, |f| f.format)? else {
        return Ok(0);
    };
    Ok(file.trip_counter)
}

/// A SecOC counter file of this version's format, `None` when it is
/// missing: the one reading `load_trip` and `load_sync` share.
fn read_counter_file<T: serde::de::DeserializeOwned>(
    path: &Path,
    format: impl Fn(&T) -> u32,
) -> Result<Option<T>, String> {
    let bytes = match load::read_regular(path, MAX_STATE_BYTES) {
        Ok(b) => b,
        Err(e) if e.is_missing() => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let file: T = serde_json::from_slice(&bytes)
        .map_err(|e| format!("{}:{}:{}: {e}", path.display(), e.line(), e.column()))?;
    if format(&file) != FORMAT {
        return Err(format!(
            "{}: format {} (this version reads {FORMAT})",
            path.display(),
            format(&file)
        ));
    }
    Ok(Some(file))
}

/// File name of the counters last learnt from Toyota's SecOC
/// synchronisation message, in the state directory.
pub const SYNC_FILE: &str = "secoc-sync.json";

/// The trip and reset counters of the last synchronisation message the
/// daemon took (`[can.secoc_sync]`, docs/e2e.md), written when they
/// change, before the next frame is read: after a restart only a newer
/// message moves the receivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyncFile {
    /// Format version ([`FORMAT`]).
    pub format: u32,
    /// The trip counter.
    pub trip_counter: u16,
    /// The reset counter (20 bits).
    pub reset_counter: u32,
}

/// The counters last written in `dir`, if any.
///
/// # Errors
/// A file that cannot be read or parsed, with its path and why.
pub fn load_sync(dir: &Path) -> Result<Option<SyncCounters>, String> {
    let path = dir.join(SYNC_FILE);
    let Some(file) = read_counter_file::<SyncFile>(&path, |f| f.format)? else {
        return Ok(None);
    };
    Ok(Some(SyncCounters {
        trip: file.trip_counter,
        reset: file.reset_counter,
    }))
}

/// Write the learnt counters to `dir`, atomically.
///
/// # Errors
/// The file cannot be written, in words.
pub fn save_sync(dir: &Path, counters: SyncCounters) -> Result<(), String> {
    let path = dir.join(SYNC_FILE);
    let file = SyncFile {
        format: FORMAT,
        trip_counter: counters.trip,
        reset_counter: counters.reset,
    };
    let write = || -> io::Result<()> {
        fs::create_dir_all(dir)?;
        let mut text = serde_json::to_vec_pretty(&file).map_err(io::Error::other)?;
        text.push(b'\n');
        write_atomically(dir, &path, ".secoc-sync-", &text)
    };
    write().map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// Start a trip: the counter in `dir` plus one (wrapping at 16 bits, as
/// Toyota's trip counter does), written atomically, returned.
///
/// # Errors
/// The file cannot be read, parsed or written, in words.
pub fn next_trip(dir: &Path) -> Result<u16, String> {
    let trip = load_trip(dir)?.wrapping_add(1);
    let path = dir.join(TRIP_FILE);
    let file = TripFile {
        format: FORMAT,
        trip_counter: trip,
    };
    let write = || -> io::Result<()> {
        fs::create_dir_all(dir)?;
        let mut text = serde_json::to_vec_pretty(&file).map_err(io::Error::other)?;
        text.push(b'\n');
        write_atomically(dir, &path, ".secoc-trip-", &text)
    };
    write().map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(trip)
}
