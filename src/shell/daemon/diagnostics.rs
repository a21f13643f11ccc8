//! The UDS server in the daemon: the sans-IO [`Server`] of
//! `inertiad-diagnostics` on the kernel's ISO-TP sockets ([`super::isotp`]),
//! with the daemon carrying out its actions.
//!
//! Owns: the two sockets of `[diagnostics]` (physical requests and
//! responses; functional requests, answered from the response identifier),
//! reopened every [`REOPEN_PERIOD`] while they cannot be opened; the
//! SecurityAccess key (a systemd credential or `run --uds-key FILE`, never
//! the configuration); the vehicle's condition and the standing samples of
//! the calibration routine, decoded from the same frames the gateway reads
//! through a mapping of its own; the DTCs' tests and their file beside the
//! state file; the sensor-offset overlay the daemon owns.
//!
//! The server only reads the estimate (a copy handed over after each
//! update): a tester's requests never reach the gateway, so the broadcast
//! bytes are the same with or without a tester.
//!
//! # The sensor offsets
//!
//! A write of DID 0x0140 or a fit of routine 0xF000 changes
//! `can.suspension.offset_m`. The configuration file is not the daemon's
//! (`/etc/inertiad`, read-only to the service), so the offsets go to an
//! overlay in the state directory, [`OFFSETS_FILE`], written atomically
//! (temporary file, `fsync`, `rename`, `fsync` of the folder) like the
//! state file; it replaces the configured offsets whenever the daemon loads
//! its configuration (start, reload) and is deleted by nobody but an
//! operator. `inertiad calibrate -o` remains the way to put offsets into
//! the configuration itself.

use super::bus::CanBus;
use super::clock::Clock;
use super::isotp::IsoTpSocket;
use super::notify::Notifier;
use super::persist;
use super::{Daemon, LOG_TARGET, update_period};
use crate::codec::Database;
use crate::config::{Config, DiagnosticsConfig};
use crate::diagnostics::did::{InputStatistics, SensorOffsets};
use crate::diagnostics::dtc::{Dtc, DtcStore};
use crate::diagnostics::{
    Action, Addressing, CalibrationFit, FitFailed, Identity, KeyCheck, Outcome, Server, Timing,
    VehicleCondition,
};
use crate::estimator::calibration::{self, MAX_SPEED_MPS, References, StandingLog};
use crate::estimator::estimate::{Estimate, StateReason};
use crate::estimator::input::{InputRole, PerInput, Sample};
use crate::frame::CanFrame;
use crate::gateway::mapping::InputMap;
use crate::gateway::{Counters, Gateway, InputProtection};
use crate::shell::ShellError;
use aes::Aes128;
use cmac::digest::KeyInit;
use cmac::{Cmac, Mac};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use std::fs::{self, File};
use std::io::{self, Write as _};
use std::os::unix::fs::PermissionsExt as _;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;
use tracing::{info, warn};

/// The credential's content that says "no secret installed" (the
/// packaged unit's `SetCredential=` fallback).
pub const NO_SECRET: &str = "none";
/// The overlay of the sensor offsets, in the state directory.
pub const OFFSETS_FILE: &str = "sensor-offsets.json";
/// The DTCs' status bytes, in the state directory.
pub const DTC_FILE: &str = "dtcs.bin";
/// How long the calibration routine collects standing samples: the fit's
/// shortest log ((`calibration::MIN_DURATION_S`, 10 s)) and a second of margin
/// for the first and last frames.
pub const CALIBRATION_COLLECT: Duration = Duration::from_secs(11);
/// How often sockets that could not be opened are tried again.
pub const REOPEN_PERIOD: Duration = Duration::from_secs(2);
/// The response-pending repeat: 0x78 well within P2* (5 s by default),
/// leaving a second for the frames on a loaded bus.
fn pending_repeat(d: &DiagnosticsConfig) -> Duration {
    Duration::from_millis(
        u64::from(d.p2_star_ms)
            .saturating_sub(1000)
            .max(u64::from(d.p2_ms)),
    )
}

/// The SecurityAccess key check: the key is the first
/// [`crate::diagnostics::SEED_LEN`] bytes of AES-128-CMAC (RFC 4493) of
/// the seed under the 16-byte secret. Without a secret nothing unlocks.
#[derive(Clone)]
pub struct CmacKey {
    secret: Option<[u8; 16]>,
}

impl CmacKey {
    /// The key for `seed`, when there is a secret.
    #[must_use]
    pub fn key_of(&self, seed: &[u8]) -> Option<Vec<u8>> {
        let secret = self.secret?;
        let mut mac = <Cmac<Aes128> as KeyInit>::new(&secret.into());
        mac.update(seed);
        let tag = mac.finalize().into_bytes();
        Some(tag[..seed.len().min(16)].to_vec())
    }
}

impl KeyCheck for CmacKey {
    fn key_matches(&self, seed: &[u8], key: &[u8]) -> bool {
        // Constant time is not needed here: the server allows three
        // attempts and then a delay.
        self.key_of(seed).is_some_and(|k| k == key)
    }
}

/// Why the secret could not be read.
fn secret_error(path: &Path, why: &str) -> String {
    format!("{}: {why}", path.display())
}

/// Read the SecurityAccess secret: `explicit` (`run --uds-key FILE`), else
/// the systemd credential `$CREDENTIALS_DIRECTORY/<key_credential>`. The
/// file holds 32 hexadecimal digits (whitespace around them ignored) or 16
/// raw bytes. `Ok(None)`: no credential given (SecurityAccess never
/// unlocks).
///
/// # Errors
/// A file that exists but cannot be read or holds something else.
pub fn read_secret(
    d: &DiagnosticsConfig,
    explicit: Option<&Path>,
) -> Result<Option<[u8; 16]>, String> {
    let path = match explicit {
        Some(p) => p.to_path_buf(),
        None => match std::env::var_os("CREDENTIALS_DIRECTORY") {
            Some(dir) => PathBuf::from(dir).join(&d.key_credential),
            None => return Ok(None),
        },
    };
    let bytes = match fs::read(&path) {
        // The packaged unit's SetCredential= fallback: no secret installed.
        Ok(b) if b.trim_ascii() == NO_SECRET.as_bytes() || b.trim_ascii().is_empty() => {
            return Ok(None);
        }
        Ok(b) => b,
        Err(e) if e.kind() == io::ErrorKind::NotFound && explicit.is_none() => return Ok(None),
        Err(e) => return Err(secret_error(&path, &e.to_string())),
    };
    parse_secret(&bytes)
        .ok_or_else(|| {
            secret_error(
                &path,
                "must hold 32 hexadecimal digits or 16 bytes (the AES-128 key)",
            )
        })
        .map(Some)
}

pub(crate) fn parse_secret(bytes: &[u8]) -> Option<[u8; 16]> {
    let text = std::str::from_utf8(bytes).ok().map(str::trim);
    if let Some(t) = text
        && t.len() == 32
        && t.bytes().all(|b| b.is_ascii_hexdigit())
    {
        let mut out = [0u8; 16];
        for (i, o) in out.iter_mut().enumerate() {
            *o = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).ok()?;
        }
        return Some(out);
    }
    bytes.try_into().ok()
}

/// The overlay file's content.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct OffsetsFile {
    /// What wrote it.
    written_by: String,
    /// `can.suspension.offset_m`, m: FL, FR, RL, RR.
    offset_m: [f64; 4],
}

/// Write `bytes` to `dir/name` atomically (the state file's way).
fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> io::Result<PathBuf> {
    fs::create_dir_all(dir)?;
    let path = dir.join(name);
    let mut temp = tempfile::Builder::new()
        .prefix(".diagnostics-")
        .suffix(".tmp")
        .permissions(fs::Permissions::from_mode(0o666))
        .tempfile_in(dir)?;
    temp.write_all(bytes)?;
    temp.as_file().sync_all()?;
    temp.persist(&path).map_err(|e| e.error)?;
    File::open(dir)?.sync_all()?;
    Ok(path)
}

/// Write the overlay of `offset_m` into `dir`, atomically.
fn write_offsets(dir: &Path, offset_m: [f64; 4]) -> io::Result<PathBuf> {
    let file = OffsetsFile {
        written_by: format!("inertiad {} diagnostics", env!("CARGO_PKG_VERSION")),
        offset_m,
    };
    let mut text = serde_json::to_vec_pretty(&file).map_err(io::Error::other)?;
    text.push(b'\n');
    write_atomic(dir, OFFSETS_FILE, &text)
}

/// The configured offsets replaced by the overlay in `config`'s state
/// directory, if there is one. A broken overlay is reported and ignored.
#[must_use]
pub fn with_offset_overlay(config: Config) -> Config {
    let path = Path::new(&config.daemon.state_directory).join(OFFSETS_FILE);
    let Ok(bytes) = fs::read(&path) else {
        return config;
    };
    let parsed: Result<OffsetsFile, _> = serde_json::from_slice(&bytes);
    match parsed.map_err(|e| e.to_string()).and_then(|o| {
        config
            .modified(|c| c.can.suspension.offset_m = o.offset_m)
            .map_err(|e| e.to_string())
    }) {
        Ok(c) => {
            info!(path = %path.display(), offset_m = ?c.can.suspension.offset_m, "sensor offsets from the diagnostics overlay");
            c
        }
        Err(why) => {
            warn!(path = %path.display(), error = %why, "sensor-offset overlay ignored");
            config
        }
    }
}

/// A request as read from a socket.
type Request = (Addressing, io::Result<Vec<u8>>);

/// The open sockets and their reader tasks.
struct Sockets {
    physical: std::sync::Arc<IsoTpSocket>,
    functional: std::sync::Arc<IsoTpSocket>,
    readers: [JoinHandle<()>; 2],
}

impl Drop for Sockets {
    fn drop(&mut self) {
        for r in &self.readers {
            r.abort();
        }
    }
}

/// A calibration routine collecting standing samples.
struct Collecting {
    log: StandingLog,
    weighed_mass_kg: f64,
    until: tokio::time::Instant,
}

/// What the daemon is to do after a diagnostics event.
#[derive(Debug, Clone, PartialEq)]
pub enum DaemonAction {
    /// Restart the estimator (ECU reset).
    RestartEstimator,
    /// Forget the load: clear the ledger and the state.
    ForgetLoad,
    /// New `can.suspension.offset_m`: to write to the overlay and apply.
    ApplyOffsets([f64; 4]),
}

/// The UDS server, its sockets and its jobs.
pub struct Diagnostics {
    config: DiagnosticsConfig,
    server: Server<CmacKey>,
    sockets: Option<Sockets>,
    retry_at: tokio::time::Instant,
    tx: mpsc::Sender<Request>,
    rx: mpsc::Receiver<Request>,
    map: InputMap,
    params: crate::estimator::params::Params,
    collecting: Option<Collecting>,
    state_dir: PathBuf,
    saved_dtcs: Vec<u8>,
    start: tokio::time::Instant,
    /// The last attempt to open the sockets failed.
    open_failing: bool,
    /// Responses that could not be sent.
    pub send_failures: u64,
    /// Requests answered.
    pub answered: u64,
    /// The last estimate's reason was an input's staleness.
    stale: bool,
    /// Times the estimate went stale for want of an input (DID 0x0130).
    stale_events: u64,
}

/// A seed for the seeds: the kernel's random bytes (`/dev/urandom`, there
/// under the unit's `PrivateDevices=`).
fn entropy() -> [u8; 32] {
    let mut seed = [0u8; 32];
    let read = File::open("/dev/urandom").and_then(|mut f| io::Read::read_exact(&mut f, &mut seed));
    if let Err(e) = read {
        // A poor seed, but a locked server stays locked: the key needs the
        // secret whatever the seed.
        warn!(error = %e, "diagnostics: no /dev/urandom; seeds from the clock");
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
            .as_nanos();
        seed[..16].copy_from_slice(&t.to_le_bytes());
    }
    seed
}

impl Diagnostics {
    /// The server for `config`'s `[diagnostics]`, when enabled; its sockets
    /// are opened by [`Diagnostics::open_if_due`].
    pub fn new(
        config: &Config,
        input_db: Database,
        secret: Option<[u8; 16]>,
    ) -> Result<Option<Self>, String> {
        let Some(d) = config.diagnostics.clone().filter(|d| d.enabled) else {
            return Ok(None);
        };
        let identity = Identity {
            spare_part_number: d.spare_part_number.clone(),
            serial_number: d.serial_number.clone(),
            vin: d.vin.clone(),
            software_version: env!("CARGO_PKG_VERSION").to_owned(),
        };
        let timing = Timing {
            p2_ms: d.p2_ms,
            p2_star_ms: d.p2_star_ms,
            pending_repeat_ns: u64::try_from(pending_repeat(&d).as_nanos()).unwrap_or(u64::MAX),
            ..Timing::default()
        };
        if secret.is_none() {
            warn!(credential = %d.key_credential, "no SecurityAccess secret: the extended services that need it stay locked");
        }
        let map = InputMap::new(config, input_db).map_err(|e| e.to_string())?;
        let state_dir = PathBuf::from(&config.daemon.state_directory);
        let mut dtcs = match fs::read(state_dir.join(DTC_FILE)) {
            Ok(b) => DtcStore::from_bytes(&b).unwrap_or_else(|e| {
                warn!(error = %e, "DTC file ignored");
                DtcStore::new()
            }),
            Err(_) => DtcStore::new(),
        };
        // Every start of the daemon is an operation cycle.
        dtcs.start_operation_cycle();
        let (tx, rx) = mpsc::channel(16);
        let mut server = Server::new(
            identity,
            timing,
            ChaCha8Rng::from_seed(entropy()),
            CmacKey { secret },
        );
        *server.dtcs_mut() = dtcs;
        let now = tokio::time::Instant::now();
        let mut me = Self {
            server,
            sockets: None,
            retry_at: now,
            tx,
            rx,
            map,
            params: config.params(),
            collecting: None,
            saved_dtcs: Vec::new(),
            state_dir,
            start: now,
            open_failing: false,
            send_failures: 0,
            answered: 0,
            stale: false,
            stale_events: 0,
            config: d,
        };
        me.set_config(config);
        me.check_state_file(config);
        Ok(Some(me))
    }

    /// A configuration applied (start, reload, new offsets): the offsets
    /// DID and the calibration DTC follow it.
    pub fn set_config(&mut self, config: &Config) {
        let offsets = config.can.suspension.offset_m;
        self.params = config.params();
        self.server
            .set_sensor_offsets(SensorOffsets::from_mm(offsets.map(|m| m * 1e3)));
        let calibrated =
            self.state_dir.join(OFFSETS_FILE).exists() || offsets.iter().any(|o| o.abs() > 0.0);
        self.server
            .dtcs_mut()
            .report(Dtc::CalibrationNeverDone, !calibrated);
        self.save_dtcs();
    }

    fn check_state_file(&mut self, config: &Config) {
        let unusable = matches!(
            persist::load(&self.state_dir, config.vehicle_hash()),
            persist::Restore::Corrupt(_)
        );
        self.server
            .dtcs_mut()
            .report(Dtc::StateFileUnusable, unusable);
        self.save_dtcs();
    }

    fn now_ns(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    /// Open the sockets if they are closed and the retry is due.
    pub fn open_if_due(&mut self) {
        let now = tokio::time::Instant::now();
        if self.sockets.is_some() || now < self.retry_at {
            return;
        }
        let d = &self.config;
        let open = |rx| {
            IsoTpSocket::open(
                &d.interface,
                rx,
                d.physical_response_id,
                d.extended_ids,
                d.padding,
            )
            .map(std::sync::Arc::new)
        };
        match open(d.physical_request_id).and_then(|p| Ok((p, open(d.functional_request_id)?))) {
            Ok((physical, functional)) => {
                let reader = |s: std::sync::Arc<IsoTpSocket>, a: Addressing| {
                    let tx = self.tx.clone();
                    tokio::spawn(async move {
                        loop {
                            let r = s.recv().await;
                            let failed = r.is_err();
                            if tx.send((a, r)).await.is_err() {
                                return;
                            }
                            if failed {
                                // Let the loop decide; do not spin on a
                                // socket in error.
                                tokio::time::sleep(Duration::from_millis(100)).await;
                            }
                        }
                    })
                };
                let readers = [
                    reader(physical.clone(), Addressing::Physical),
                    reader(functional.clone(), Addressing::Functional),
                ];
                info!(
                    interface = %d.interface,
                    request = %format!("0x{:X}", d.physical_request_id),
                    functional = %format!("0x{:X}", d.functional_request_id),
                    response = %format!("0x{:X}", d.physical_response_id),
                    "diagnostics: serving UDS on ISO-TP"
                );
                self.open_failing = false;
                self.sockets = Some(Sockets {
                    physical,
                    functional,
                    readers,
                });
            }
            Err(e) => {
                // Once per outage in the journal; the retries are quiet.
                if !self.open_failing {
                    warn!(interface = %d.interface, error = %e, "diagnostics: cannot open the ISO-TP sockets (is can-isotp loaded?); retrying every 2 s");
                }
                self.open_failing = true;
                self.retry_at = now + REOPEN_PERIOD;
            }
        }
    }

    /// The next request (pending for ever while none comes).
    pub async fn recv(&mut self) -> Request {
        match self.rx.recv().await {
            Some(r) => r,
            None => std::future::pending().await,
        }
    }

    /// When [`Diagnostics::on_timer`] has something to do.
    pub fn deadline(&self) -> tokio::time::Instant {
        let mut t = self.retry_at.max(self.start);
        if self.sockets.is_some() {
            t = tokio::time::Instant::now() + Duration::from_secs(3600);
        }
        if let Some(c) = &self.collecting {
            t = t.min(c.until);
        }
        if let Some(ns) = self.server.next_deadline_ns() {
            t = t.min(self.start + Duration::from_nanos(ns));
        }
        t
    }

    fn send(&mut self, addressing: Addressing, bytes: &[u8]) {
        let Some(s) = &self.sockets else {
            self.send_failures += 1;
            return;
        };
        let socket = match addressing {
            Addressing::Physical => &s.physical,
            Addressing::Functional => &s.functional,
        };
        if let Err(e) = socket.try_send(bytes) {
            self.send_failures += 1;
            warn!(error = %e, "diagnostics: response not sent");
        } else {
            self.answered += 1;
        }
    }

    /// The outcome's response out, its actions done or handed back.
    fn carry_out(&mut self, out: Outcome, addressing: Addressing) -> Vec<DaemonAction> {
        if let Some(r) = &out.response {
            self.send(addressing, r);
        }
        let mut todo = Vec::new();
        for a in out.actions {
            match a {
                Action::RestartEstimator => todo.push(DaemonAction::RestartEstimator),
                Action::ForgetLoad => todo.push(DaemonAction::ForgetLoad),
                Action::RunCalibrationFit { weighed_mass_kg } => {
                    info!(
                        weighed_mass_kg,
                        "diagnostics: zeroing the ride-height sensors"
                    );
                    self.collecting = Some(Collecting {
                        log: StandingLog::new(),
                        weighed_mass_kg,
                        until: tokio::time::Instant::now() + CALIBRATION_COLLECT,
                    });
                }
                Action::CancelCalibrationFit => self.collecting = None,
                // Written (and applied) off the loop: see `Daemon::rebuild`.
                Action::PersistOffsets(o) => {
                    // Calibrated from now on (the DTC file follows with the
                    // next estimate's save).
                    self.server
                        .dtcs_mut()
                        .report(Dtc::CalibrationNeverDone, false);
                    todo.push(DaemonAction::ApplyOffsets(o.mm().map(|mm| mm * 1e-3)));
                }
                Action::DtcsCleared => self.save_dtcs(),
            }
        }
        todo
    }

    /// One request from a socket.
    pub fn on_request(&mut self, (addressing, r): Request) -> Vec<DaemonAction> {
        match r {
            Ok(bytes) => {
                let now = self.now_ns();
                let out = self.server.handle(&bytes, addressing, now);
                self.carry_out(out, addressing)
            }
            Err(e) => {
                // A broken transfer (ETIMEDOUT, ECOMM) or the interface
                // gone: reopen on the next timer if the socket is done for.
                if matches!(
                    e.raw_os_error(),
                    Some(libc::ENODEV | libc::ENXIO | libc::EBADF)
                ) {
                    warn!(error = %e, "diagnostics: interface gone; reopening");
                    self.sockets = None;
                    self.retry_at = tokio::time::Instant::now() + REOPEN_PERIOD;
                }
                Vec::new()
            }
        }
    }

    /// Timers: open the sockets, end the calibration's collection, the
    /// server's own (0x78 repeat, S3).
    pub fn on_timer(&mut self) -> Vec<DaemonAction> {
        self.open_if_due();
        let mut todo = Vec::new();
        if self
            .collecting
            .as_ref()
            .is_some_and(|c| tokio::time::Instant::now() >= c.until)
            && let Some(c) = self.collecting.take()
        {
            let references = References {
                mass_kg: c.weighed_mass_kg,
                corner_loads_kg: None,
            };
            let result = match calibration::calibrate(&self.params, &c.log, &references) {
                Ok(cal) => {
                    info!(offsets_m = ?cal.new_offset_m, "diagnostics: ride-height sensors zeroed");
                    Ok(CalibrationFit {
                        offsets_mm: cal.new_offset_m.map(|m| m * 1e3),
                        sigmas_mm: cal.sigma_m.map(|m| m * 1e3),
                    })
                }
                Err(e) => {
                    warn!(error = %e, "diagnostics: the calibration fit failed");
                    Err(FitFailed)
                }
            };
            let now = self.now_ns();
            let out = self.server.calibration_finished(result, now);
            todo.extend(self.carry_out(out, Addressing::Physical));
        }
        let now = self.now_ns();
        let out = self.server.poll(now);
        todo.extend(self.carry_out(out, Addressing::Physical));
        todo
    }

    /// A frame the daemon read: the vehicle's condition, and the standing
    /// log while the routine collects.
    pub fn on_frame(&mut self, t_ns: u64, frame: &CanFrame) {
        let Ok(reading) = self.map.decode(frame) else {
            return;
        };
        if let Sample::VehicleStatus(s) = reading.sample {
            self.server.set_vehicle_condition(VehicleCondition {
                standing: s.speed_mps.abs() <= MAX_SPEED_MPS,
                doors_closed: !s.door_open,
            });
        }
        if let Some(c) = &mut self.collecting {
            c.log.push(t_ns, &reading);
        }
    }

    /// An estimate published: the DIDs read it, the DTCs' tests look at
    /// its reason and at each input's protection (E2E and SecOC).
    pub fn on_estimate(
        &mut self,
        e: &Estimate,
        protection: &PerInput<Option<InputProtection>>,
        counters: &Counters,
        estimates: u64,
    ) {
        self.server.update_estimate(e);
        let r = e.reason;
        let stale = matches!(
            r,
            Some(StateReason::SuspensionStale | StateReason::AccelerationStale)
        );
        if stale && !self.stale {
            self.stale_events += 1;
        }
        self.stale = stale;
        let dtcs = self.server.dtcs_mut();
        for role in InputRole::ALL {
            // A role the configuration does not read, or without SecOC,
            // leaves its DTC's test not completed.
            let Some(p) = protection[role] else { continue };
            dtcs.report(Dtc::e2e(role), p.e2e_failed);
            if let Some(failed) = p.secoc_failed {
                dtcs.report(Dtc::secoc(role), failed);
            }
        }
        dtcs.report(
            Dtc::SuspensionStale,
            r == Some(StateReason::SuspensionStale),
        );
        dtcs.report(
            Dtc::AccelerationStale,
            r == Some(StateReason::AccelerationStale),
        );
        dtcs.report(
            Dtc::DisplacementOutOfRange,
            r == Some(StateReason::DisplacementOutOfRange),
        );
        dtcs.report(
            Dtc::SpecificForceOutOfRange,
            r == Some(StateReason::SpecificForceImplausible),
        );
        dtcs.report(
            Dtc::LoadImplausible,
            matches!(
                r,
                Some(StateReason::PayloadImplausible | StateReason::CogImplausible)
            ),
        );
        self.server.set_input_statistics(InputStatistics {
            frames: counters.frames,
            decode_errors: counters.decode_errors + counters.wrong_length,
            e2e_failures: counters.counter_frozen
                + counters.counter_jumps
                + counters.e2e_crc
                + counters.e2e_repeated
                + counters.e2e_wrong_sequence,
            stale_events: self.stale_events,
            estimates,
        });
        self.save_dtcs();
    }

    /// Write the DTCs beside the state file when they changed.
    fn save_dtcs(&mut self) {
        let bytes = self.server.dtcs().to_bytes();
        if bytes == self.saved_dtcs {
            return;
        }
        match write_atomic(&self.state_dir, DTC_FILE, &bytes) {
            Ok(_) => self.saved_dtcs = bytes,
            Err(e) => warn!(error = %e, "diagnostics: cannot write the DTCs"),
        }
    }
}

impl<B: CanBus, C: Clock, N: Notifier> Daemon<B, C, N> {
    /// Start the UDS server if `[diagnostics]` enables it (and the loop
    /// serves it: `run`, not the in-memory tests).
    pub(super) fn start_diagnostics(&mut self) {
        self.diag = None;
        if !self.options.diagnostics {
            return;
        }
        let Some(d) = self
            .loaded
            .config
            .diagnostics
            .as_ref()
            .filter(|d| d.enabled)
        else {
            return;
        };
        let secret = match read_secret(d, self.options.uds_key.as_deref()) {
            Ok(s) => s,
            Err(e) => {
                warn!(target: LOG_TARGET, error = %e, "diagnostics: SecurityAccess secret unreadable; staying locked");
                None
            }
        };
        match Diagnostics::new(&self.loaded.config, self.loaded.input_db.clone(), secret) {
            Ok(Some(mut g)) => {
                g.open_if_due();
                self.diag = Some(g);
            }
            Ok(None) => {}
            Err(e) => warn!(target: LOG_TARGET, error = %e, "diagnostics: not started"),
        }
    }

    /// Carry out what the server asked of the daemon. A new estimator is
    /// built on a blocking thread ([`Rebuild`]): under emulation building
    /// one takes longer than P2, and the loop must go on answering (the old
    /// estimator runs until the new one is swapped in).
    pub(super) fn carry_out(&mut self, todo: Vec<DaemonAction>) {
        for a in todo {
            match a {
                DaemonAction::RestartEstimator => {
                    info!(target: LOG_TARGET, "diagnostics: ECU reset; restarting the estimator");
                    self.rebuild(Then::Restore, None);
                }
                DaemonAction::ForgetLoad => {
                    info!(target: LOG_TARGET, "diagnostics: forgetting the load");
                    self.rebuild(Then::Forget, None);
                }
                DaemonAction::ApplyOffsets(offset_m) => {
                    self.rebuild(Then::Restore, Some(offset_m));
                }
            }
        }
    }

    /// Start building a new gateway for the running configuration on a
    /// thread of its own, so that the loop goes on answering within P2
    /// while it builds; a rebuild asked for while one runs replaces it (the
    /// last one wins).
    fn rebuild(&mut self, then: Then, offset_m: Option<[f64; 4]>) {
        let mut loaded = self.loaded.clone();
        let writes = std::sync::Arc::clone(&self.overlay_writes);
        let ticket = offset_m.map(|_| writes.ask());
        let (tx, rx) = tokio::sync::oneshot::channel();
        let spawned = std::thread::Builder::new()
            .name("inertiad-rebuild".into())
            .spawn(move || {
                let built = (|| {
                    if let Some(offset_m) = offset_m {
                        // The offsets are checked as the configuration's
                        // own, then written, then used.
                        loaded.config = loaded
                            .config
                            .modified(|c| c.can.suspension.offset_m = offset_m)
                            .map_err(|e| ShellError::Config(e.to_string()))?;
                        let dir = Path::new(&loaded.config.daemon.state_directory);
                        // Two writes asked for in quick succession run on two
                        // threads: the older one must not land last.
                        let written = writes
                            .write_if_latest(ticket.unwrap_or(0), || write_offsets(dir, offset_m))
                            .map_err(|e| {
                                ShellError::Internal(format!("cannot write the sensor offsets: {e}"))
                            })?;
                        if let Some(path) = written {
                            info!(target: LOG_TARGET, path = %path.display(), ?offset_m, "diagnostics: sensor offsets written");
                        }
                    }
                    let gateway = loaded.gateway()?;
                    Ok((loaded.config, gateway))
                })();
                let _ = tx.send(built);
            });
        if let Err(e) = spawned {
            warn!(target: LOG_TARGET, error = %e, "diagnostics: cannot start a thread; the estimator is not restarted");
            return;
        }
        // A forget asked for after a restore still forgets; new offsets
        // asked for before still apply (the newer build carries them).
        let then = match &self.rebuilding {
            Some(r) if r.then == Then::Forget => Then::Forget,
            _ => then,
        };
        self.rebuilding = Some(Rebuild { rx, then });
    }

    /// The new gateway built: swapped in, as a reload swaps one in (the
    /// old one's counters kept, the update grid started again), then
    /// restored from the last good estimate in memory (as a reload to the
    /// same vehicle carries it over; no file is read or written on the
    /// loop) or, to forget the load, from nothing, the state file removed.
    pub(super) fn rebuilt(
        &mut self,
        result: Result<Built, tokio::sync::oneshot::error::RecvError>,
    ) {
        let Some(Rebuild { then, .. }) = self.rebuilding.take() else {
            return;
        };
        let (config, gateway) = match result {
            Ok(Ok(built)) => built,
            Ok(Err(e)) => {
                warn!(target: LOG_TARGET, error = %e, "diagnostics: the estimator could not be rebuilt");
                return;
            }
            // The thread ended without a result (it panicked).
            Err(_) => {
                warn!(target: LOG_TARGET, "diagnostics: the estimator's rebuild ended without a result");
                return;
            }
        };
        self.retired = self.counters();
        let mut gateway = gateway;
        gateway.carry_freshness(&self.gateway);
        self.gateway = gateway;
        if config != self.loaded.config {
            self.loaded.config = config;
            if let Some(d) = &mut self.diag {
                d.set_config(&self.loaded.config);
            }
        }
        self.persistence.restart(&self.loaded.config);
        self.next_idle = Instant::now() + update_period(&self.loaded.config);
        self.last_state = None;
        self.tx.clear();
        match then {
            Then::Restore => {
                let carry = self.last_good.clone().or_else(|| self.restored.clone());
                if let Some(e) = carry
                    && let Err(why) = self.gateway.restore(&e)
                {
                    warn!(target: LOG_TARGET, error = %why, "last estimate not carried over: implausible for the new configuration");
                }
            }
            Then::Forget => {
                self.last_good = None;
                self.restored = None;
                self.persistence.dirty = false;
                let path = persist::path_in(Path::new(&self.loaded.config.daemon.state_directory));
                if let Err(e) = fs::remove_file(&path)
                    && e.kind() != io::ErrorKind::NotFound
                {
                    warn!(target: LOG_TARGET, path = %path.display(), error = %e, "cannot remove the state file");
                }
            }
        }
        info!(target: LOG_TARGET, "diagnostics: estimator restarted");
    }
}

/// The overlay's writes in the order the tester asked for them: each
/// rebuild writes on a thread of its own, and a later request's thread may
/// run before an earlier one's, so each takes a ticket on the loop and
/// writes only while its ticket is the latest, under a lock that orders the
/// check and the write against the other threads'.
#[derive(Debug, Default)]
pub struct OverlayWrites {
    latest: std::sync::atomic::AtomicU64,
    lock: std::sync::Mutex<()>,
}

impl OverlayWrites {
    /// A ticket for a new write, newer than every earlier one.
    fn ask(&self) -> u64 {
        self.latest
            .fetch_add(1, std::sync::atomic::Ordering::SeqCst)
            + 1
    }

    /// Run `write` if `ticket` is still the latest; `None` when a newer
    /// request superseded it (its thread writes the newer offsets).
    fn write_if_latest<T>(
        &self,
        ticket: u64,
        write: impl FnOnce() -> io::Result<T>,
    ) -> io::Result<Option<T>> {
        let _held = self
            .lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if self.latest.load(std::sync::atomic::Ordering::SeqCst) != ticket {
            return Ok(None);
        }
        write().map(Some)
    }
}

/// A rebuild's result: the configuration it was built for and the gateway.
pub(super) type Built = Result<(Config, Gateway), ShellError>;

/// What follows a rebuild of the estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Then {
    /// Restore from the last good estimate (ECU reset, new offsets).
    Restore,
    /// Start from nothing and remove the state file (forget the load).
    Forget,
}

/// A gateway being built on a thread of its own (dropped: its result is
/// discarded).
pub(super) struct Rebuild {
    rx: tokio::sync::oneshot::Receiver<Built>,
    then: Then,
}

/// The rebuild's result; pending for ever without one.
pub(super) async fn rebuild_done(
    r: Option<&mut Rebuild>,
) -> Result<Built, tokio::sync::oneshot::error::RecvError> {
    match r {
        Some(r) => (&mut r.rx).await,
        None => std::future::pending().await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_older_overlay_write_that_runs_last_does_not_land() {
        let writes = OverlayWrites::default();
        let (older, newer) = (writes.ask(), writes.ask());
        let mut landed = Vec::new();
        // The newer thread first, then the older one.
        for ticket in [newer, older] {
            let w = writes.write_if_latest(ticket, || {
                landed.push(ticket);
                Ok(())
            });
            assert!(w.is_ok());
        }
        assert_eq!(landed, [newer]);
        // Each written before the next is asked for: both land, in order.
        let mut landed = Vec::new();
        for _ in 0..2 {
            let ticket = writes.ask();
            let _ = writes.write_if_latest(ticket, || {
                landed.push(ticket);
                Ok(())
            });
        }
        assert_eq!(landed, [newer + 1, newer + 2]);
    }

    #[test]
    fn the_key_is_the_rfc_4493_cmac_of_the_seed_cut_to_its_length() {
        // RFC 4493 section 4, Example 2: K 2b7e1516 28aed2a6 abf71588
        // 09cf4f3c, M 6bc1bee2 2e409f96 e93d7e11 7393172a, CMAC 070a16b4
        // 6b4d4144 f79bdd9d d04a287c.
        let k = CmacKey {
            secret: parse_secret(b"2b7e151628aed2a6abf7158809cf4f3c\n"),
        };
        let m = [
            0x6b, 0xc1, 0xbe, 0xe2, 0x2e, 0x40, 0x9f, 0x96, 0xe9, 0x3d, 0x7e, 0x11, 0x73, 0x93,
            0x17, 0x2a,
        ];
        assert_eq!(
            k.key_of(&m).unwrap(),
            [
                0x07, 0x0a, 0x16, 0xb4, 0x6b, 0x4d, 0x41, 0x44, 0xf7, 0x9b, 0xdd, 0x9d, 0xd0, 0x4a,
                0x28, 0x7c
            ]
        );
        assert!(k.key_matches(&m[..4], &k.key_of(&m[..4]).unwrap()));
        assert!(!k.key_matches(&m[..4], &[0, 0, 0, 0]));
        assert!(!CmacKey { secret: None }.key_matches(&m[..4], &[0; 4]));
    }

    #[test]
    fn a_secret_is_32_hex_digits_or_16_bytes_and_nothing_else() {
        assert_eq!(parse_secret(&[7u8; 16]), Some([7u8; 16]));
        assert_eq!(
            parse_secret(b"00112233445566778899aabbccddeeff"),
            Some([
                0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88, 0x99, 0xaa, 0xbb, 0xcc, 0xdd,
                0xee, 0xff
            ])
        );
        assert_eq!(parse_secret(b"0011"), None);
        assert_eq!(parse_secret(b"zz112233445566778899aabbccddeeff"), None);
    }
}
