//! The sans-IO gateway: CAN frames in, `VIPE_*` frames and estimates out.
//!
//! Owns: frame-level supervision (unknown identifiers, wrong lengths, error
//! frames, alive counters, timestamps that run backwards) and the update
//! schedule (a fixed grid of `estimator.update_period_s` from the first
//! frame, each update computed from the frames received before its instant).
//! What a frame means is the codec's mapping ([`InputMap`], [`OutputMap`]);
//! the physics is the estimator's. It is the only thing the shells (daemon,
//! replay, validation) talk to, so a drive gives the same frames live and
//! offline.
//!
//! Driving it: [`Gateway::handle_frame`] for every received frame (time in
//! integer nanoseconds on the input's time base); [`Gateway::handle_timeout`]
//! when [`Gateway::poll_timeout`] is reached without frames; after either,
//! drain [`Gateway::poll_output`] until it returns `None`. Outputs come one
//! update at a time (its frames, then its estimate), and a frame that arrives
//! after due updates waits until they are drained, so however far apart two
//! stamps are, at most one update's outputs are held.
//!
//! Time is bounded: every step on a timestamp is overflow-checked; a frame
//! stamped before the last accepted one is dropped and counted; a forward
//! jump of more than [`MAX_CATCH_UP_UPDATES`] update periods is a clock step,
//! whose update slots are skipped and counted instead of computed.

// Unit tests read their fixtures, print diagnostics and compare exact
// floats on purpose; the library itself is linted without these allowances
// (the non-test build of `cargo clippy --all-targets`).
#![cfg_attr(
    test,
    allow(
        clippy::disallowed_methods,
        clippy::disallowed_macros,
        clippy::float_cmp,
        clippy::cast_lossless,
        clippy::cast_possible_truncation,
        clippy::cast_possible_wrap,
        clippy::cast_sign_loss,
        clippy::items_after_statements
    )
)]

mod diagnostic_ids;
pub mod mapping;
pub mod output_secoc;
pub mod protection;
mod sync;

use crate::mapping::{Decoded, Decoder, InputMap, MappingError, OutputMap, Rejection};
use inertiad_can::codec::Database;
use inertiad_can::e2e::secoc::{FreshnessState, SecOc, VerifyError};
use inertiad_can::e2e::{CheckStatus, CounterState, SmConfig, SmState, StateMachine};
use inertiad_can::frame::{CanFrame, FrameKind, Timestamped};
use inertiad_config::Config;
use inertiad_estimator::estimate::Estimate;
use inertiad_estimator::input::{InputRole, PerInput};
use inertiad_estimator::limits::Implausible;
use inertiad_estimator::{Estimator, EstimatorError};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// The most update slots a gap between two instants is caught up with, one
/// by one (an hour at the default 0.1 s period): an input gap of seconds to
/// minutes gets every slot computed and broadcast (DEGRADED), a longer jump
/// is a clock step, and its slots are skipped.
pub const MAX_CATCH_UP_UPDATES: u64 = 36_000;

/// The gateway cannot be built from its configuration and DBC files.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// The roles do not fit a DBC.
    #[error(transparent)]
    Mapping(#[from] MappingError),
    /// The estimator could not be built.
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
    /// A secured input's key was not given.
    #[error("{key}: no key `{name}` was given (the credential or the --secoc-key file)")]
    MissingSecOcKey {
        /// The configuration key that names the credential.
        key: String,
        /// The credential's name.
        name: String,
    },
    /// A UDS identifier is a message's the gateway reads or sends on the
    /// same interface.
    #[error(
        "{key}: 0x{id:X} on {interface} is message `{message}` of {dbc} already: \
         the tester's frames and the message's would be taken for each other"
    )]
    DiagnosticId {
        /// The configuration key of the identifier.
        key: &'static str,
        /// The identifier.
        id: u32,
        /// The interface the server and the message share.
        interface: String,
        /// The DBC's source name.
        dbc: String,
        /// The message.
        message: String,
    },
    /// `[can.output_secoc]` does not fit the output DBC.
    #[error("can.output_secoc: {0}")]
    OutputSecOc(String),
    /// The synchronisation message's identifier is an input message's.
    #[error("can.secoc_sync.id: {id:#x} is the identifier of an input message")]
    SyncIdTaken {
        /// The identifier.
        id: u32,
    },
}

/// An input message's protection at a moment: what its DTCs test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputProtection {
    /// Its frames fail their E2E checks: the alive counter or length, or
    /// the E2E state machine is INVALID.
    pub e2e_failed: bool,
    /// Its SecOC verification keeps failing; `None` for a message without
    /// SecOC.
    pub secoc_failed: Option<bool>,
}

/// The SecOC keys the shell read (by credential name) and the trip counter
/// the receivers' freshness starts from. `Debug` prints the names only.
#[derive(Clone, Default)]
pub struct SecOcKeys {
    keys: Vec<(String, [u8; 16])>,
    /// The trip counter (the daemon's, one more at each start).
    pub trip: u16,
    /// The synchronisation message's counters that a newer one must pass
    /// (the daemon's from the last one it took); `None`: the trip's start,
    /// `trip` with reset counter 0.
    pub sync_floor: Option<inertiad_can::e2e::secoc::SyncCounters>,
}

impl std::fmt::Debug for SecOcKeys {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The keys are secrets: never printed.
        f.debug_struct("SecOcKeys")
            .field(
                "names",
                &self.keys.iter().map(|(n, _)| n).collect::<Vec<_>>(),
            )
            .field("trip", &self.trip)
            .field("sync_floor", &self.sync_floor)
            .finish()
    }
}

impl SecOcKeys {
    /// No keys yet, trip `trip`.
    #[must_use]
    pub fn new(trip: u16) -> Self {
        Self {
            keys: Vec::new(),
            trip,
            sync_floor: None,
        }
    }

    /// Add (or replace) the key of credential `name`.
    pub fn insert(&mut self, name: &str, key: [u8; 16]) {
        self.keys.retain(|(n, _)| n != name);
        self.keys.push((name.to_owned(), key));
    }

    /// The key of credential `name`.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<&[u8; 16]> {
        self.keys.iter().find(|(n, _)| n == name).map(|(_, k)| k)
    }
}

/// Frame-level counters, for logs and reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Frames handled.
    pub frames: u64,
    /// Frames decoded and fed to the estimator.
    pub decoded: u64,
    /// Frames with an identifier none of the inputs uses.
    pub unknown_id: u64,
    /// Input frames shorter than their message.
    pub wrong_length: u64,
    /// Remote frames on input identifiers.
    pub remote: u64,
    /// Error frames.
    pub error_frames: u64,
    /// Input frames whose values are not finite.
    pub decode_errors: u64,
    /// Frames whose alive counter did not advance.
    pub counter_frozen: u64,
    /// Frames whose alive counter skipped values (frames lost upstream).
    pub counter_jumps: u64,
    /// Frames stamped before the last accepted frame, dropped.
    pub stamp_backwards: u64,
    /// Update slots skipped over clock steps (forward jumps of more than
    /// [`MAX_CATCH_UP_UPDATES`] periods).
    pub updates_skipped: u64,
    /// Output signals saturated at their DBC range.
    pub encode_saturated: u64,
    /// Output frames produced.
    pub transmitted: u64,
    /// Protected input frames whose E2E CRC (or length) was wrong, dropped.
    pub e2e_crc: u64,
    /// Protected input frames with the last frame's counter, dropped.
    pub e2e_repeated: u64,
    /// Protected input frames whose counter jumped by more than the
    /// maximum delta, dropped.
    pub e2e_wrong_sequence: u64,
    /// Protected input messages that stopped: no frame for the staleness
    /// limit (`estimator.state.timeout_cycles` cycles), counted once a gap.
    pub e2e_timeout: u64,
    /// Protected input frames that passed their check but were dropped
    /// because their message's state machine was not VALID.
    pub e2e_not_valid: u64,
    /// Times a protected message's state machine went INVALID.
    pub e2e_invalid: u64,
    /// Secured input frames verified (authentic and fresh).
    pub secoc_verified: u64,
    /// Secured input frames whose SecOC authenticator did not match,
    /// dropped.
    pub secoc_mac: u64,
    /// Secured input frames whose freshness value lay outside the
    /// acceptance window, dropped.
    pub secoc_freshness: u64,
    /// Secured input frames whose authenticator matched an old freshness
    /// value (a replay), dropped.
    pub secoc_replayed: u64,
    /// Secured input frames shorter than the secured PDU, dropped.
    pub secoc_length: u64,
    /// Secured input frames dropped because no key was given for them.
    pub secoc_no_key: u64,
    /// Times a secured message's verification started failing (the
    /// estimate DEGRADED, `secoc_failed`).
    pub secoc_failing: u64,
    /// Synchronisation messages verified (`[can.secoc_sync]`).
    pub secoc_sync: u64,
    /// Synchronisation messages whose authenticator did not match (or
    /// too short, or no key), not used.
    pub secoc_sync_failed: u64,
    /// Verified synchronisation messages with counters older than the
    /// last ones (a replay), not used.
    pub secoc_sync_stale: u64,
}

impl Counters {
    /// Secured input frames that failed their SecOC verification, whatever
    /// the kind.
    #[must_use]
    pub fn secoc_failed(&self) -> u64 {
        self.secoc_mac
            + self.secoc_freshness
            + self.secoc_replayed
            + self.secoc_length
            + self.secoc_no_key
    }
}

impl std::ops::Add for Counters {
    type Output = Self;

    /// The sum, counter by counter (a reloaded gateway's counters added to
    /// its predecessor's).
    fn add(self, b: Self) -> Self {
        Self {
            frames: self.frames + b.frames,
            decoded: self.decoded + b.decoded,
            unknown_id: self.unknown_id + b.unknown_id,
            wrong_length: self.wrong_length + b.wrong_length,
            remote: self.remote + b.remote,
            error_frames: self.error_frames + b.error_frames,
            decode_errors: self.decode_errors + b.decode_errors,
            counter_frozen: self.counter_frozen + b.counter_frozen,
            counter_jumps: self.counter_jumps + b.counter_jumps,
            stamp_backwards: self.stamp_backwards + b.stamp_backwards,
            updates_skipped: self.updates_skipped + b.updates_skipped,
            encode_saturated: self.encode_saturated + b.encode_saturated,
            transmitted: self.transmitted + b.transmitted,
            e2e_crc: self.e2e_crc + b.e2e_crc,
            e2e_repeated: self.e2e_repeated + b.e2e_repeated,
            e2e_wrong_sequence: self.e2e_wrong_sequence + b.e2e_wrong_sequence,
            e2e_timeout: self.e2e_timeout + b.e2e_timeout,
            e2e_not_valid: self.e2e_not_valid + b.e2e_not_valid,
            e2e_invalid: self.e2e_invalid + b.e2e_invalid,
            secoc_verified: self.secoc_verified + b.secoc_verified,
            secoc_mac: self.secoc_mac + b.secoc_mac,
            secoc_freshness: self.secoc_freshness + b.secoc_freshness,
            secoc_replayed: self.secoc_replayed + b.secoc_replayed,
            secoc_length: self.secoc_length + b.secoc_length,
            secoc_no_key: self.secoc_no_key + b.secoc_no_key,
            secoc_failing: self.secoc_failing + b.secoc_failing,
            secoc_sync: self.secoc_sync + b.secoc_sync,
            secoc_sync_failed: self.secoc_sync_failed + b.secoc_sync_failed,
            secoc_sync_stale: self.secoc_sync_stale + b.secoc_sync_stale,
        }
    }
}

/// One output of the gateway, in the order it must be acted on.
#[derive(Debug, Clone, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "one estimate an update through a short queue: boxing it would allocate at every update"
)]
pub enum Output {
    /// A frame to broadcast, stamped with its update's instant.
    Frame(Timestamped<CanFrame>),
    /// The estimate of an update, after that update's frames.
    Estimate(Estimate),
}

/// The alive-counter rule of one input (docs/design.md section 4): a counter
/// that does not advance marks its message invalid until it advances again;
/// one that skips values is counted (frames lost upstream) but accepted.
#[derive(Debug, Clone, Copy, Default)]
struct AliveCheck {
    last: Option<u64>,
}

/// What an alive counter says about its frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Alive {
    Advanced,
    Jumped,
    Frozen,
}

impl AliveCheck {
    fn check(&mut self, value: u64, max: u64) -> Alive {
        let verdict = match self.last {
            Some(last) if last == value => Alive::Frozen,
            Some(last) if value != if last >= max { 0 } else { last + 1 } => Alive::Jumped,
            _ => Alive::Advanced,
        };
        self.last = Some(value);
        verdict
    }
}

/// The E2E receiver of one protected input: the profile's counter state,
/// the E2E state machine, and when the last frame came.
#[derive(Debug, Clone)]
struct E2eGuard {
    counter: CounterState,
    sm: StateMachine,
    last_ns: Option<u64>,
    /// No frame for the staleness limit (a timeout counted).
    timed_out: bool,
    /// The staleness limit, ns.
    limit_ns: u64,
}

/// The SecOC receiver of one secured input: its key's CMAC, the freshness
/// memory, and a window of the last verdicts (the E2E state machine with
/// its default thresholds, fed OK for a verified frame and an error for a
/// failed one) that says whether verification keeps failing.
#[derive(Debug, Clone)]
struct SecOcGuard {
    secoc: SecOc,
    freshness: FreshnessState,
    verdicts: StateMachine,
    /// Failures in a row.
    run: u32,
    /// Failing before any frame verified (the state machine stays NODATA
    /// on errors alone): the wrong key, or a sender out of step.
    stuck: bool,
}

/// The window of SecOC verdicts: INVALID with more than 2 failures among the
/// last 8 frames, VALID again after 6 verified frames in a row (the E2E
/// state machine's defaults, docs/e2e.md).
const SECOC_WINDOW: SmConfig = inertiad_config::StateMachineConfig::DEFAULT.sm_config();

/// The gateway state machine.
#[derive(Debug, Clone)]
pub struct Gateway {
    inputs: InputMap,
    outputs: OutputMap,
    estimator: Estimator,
    alive: PerInput<AliveCheck>,
    e2e: PerInput<Option<E2eGuard>>,
    /// The secured inputs' receivers; `None` for a secured input until its
    /// key is given ([`Gateway::set_secoc_keys`]).
    secoc: PerInput<Option<SecOcGuard>>,
    /// The secured inputs' first freshness value as a function of the trip
    /// counter, from the configuration.
    secoc_config: PerInput<Option<inertiad_config::SecOcInputConfig>>,
    /// Toyota's synchronisation message, if configured.
    sync: Option<sync::SyncReceiver>,
    /// SecOC on the broadcasts, if configured (`[can.output_secoc]`).
    output_secoc_config: Option<inertiad_config::SecOcOutputConfig>,
    /// Its sender, once the key is given; until then the broadcasts go
    /// out with zeros in SecOC's bytes.
    output_secoc: Option<output_secoc::OutputSecOc>,
    /// Stamp of the first accepted frame: the update grid's origin.
    epoch_ns: Option<u64>,
    /// Stamp of the last accepted frame.
    last_stamp_ns: Option<u64>,
    /// The next update instant; `None` before the first frame, or past the
    /// end of representable time.
    next_update_ns: Option<u64>,
    /// Updates are due up to this instant (the last frame's or timeout's).
    due_until_ns: u64,
    /// A frame that arrived while updates before it were due (and its
    /// decoding, if it came decoded).
    parked: Option<(u64, CanFrame, Option<Decoded>)>,
    period_ns: u64,
    updates: u64,
    queue: VecDeque<Output>,
    counters: Counters,
}

impl Gateway {
    /// A gateway for `config`, reading with `input_db`, writing with
    /// `output_db`, drawing Monte Carlo samples from `rng`.
    ///
    /// # Errors
    /// The roles do not fit a DBC, or the estimator cannot be built.
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "the update period is validated to lie within [1 ms, 10 s]"
    )]
    pub fn new(
        config: &Config,
        input_db: Database,
        output_db: Database,
        rng: ChaCha8Rng,
    ) -> Result<Self, GatewayError> {
        let estimator = Estimator::new(&config.params(), rng)?;
        let inputs = InputMap::new(config, input_db)?;
        let outputs = OutputMap::new(output_db, estimator.model().point_names())?;
        diagnostic_ids::check(config, &inputs, &outputs)?;
        let e2e = PerInput::from_fn(|role| {
            let input = config.can.input(role)?;
            let e = input.e2e?;
            inputs.profile(role)?;
            // Checked with the configuration.
            let sm = StateMachine::new(e.state_machine.sm_config()).ok()?;
            let limit_s = config.estimator.state.timeout_cycles * input.cycle_s;
            Some(E2eGuard {
                counter: CounterState::default(),
                sm,
                last_ns: None,
                timed_out: false,
                limit_ns: (limit_s * 1e9).round() as u64,
            })
        });
        let sync = config.can.secoc_sync.as_ref().map(sync::SyncReceiver::new);
        if let Some(s) = &sync
            && inputs.ids().contains(&(s.id(), false))
        {
            return Err(GatewayError::SyncIdTaken { id: s.id() });
        }
        let output_secoc_config = config.can.output_secoc.clone();
        if let Some(c) = &output_secoc_config {
            let layouts = output_secoc::output_layouts(outputs.database(), c)
                .map_err(GatewayError::OutputSecOc)?;
            // A classic message's cryptographic PDU must not share its
            // identifier with an input, the sync message or UDS.
            let uds = config
                .diagnostics
                .as_ref()
                .filter(|d| !d.extended_ids)
                .map_or(Vec::new(), |d| {
                    vec![
                        ("diagnostics.physical_request_id", d.physical_request_id),
                        ("diagnostics.physical_response_id", d.physical_response_id),
                        ("diagnostics.functional_request_id", d.functional_request_id),
                    ]
                });
            let ids = inputs.ids();
            for (l, crypto) in layouts.iter().filter_map(|l| Some((l, l.crypto_id?))) {
                let taken = if ids.contains(&(crypto, false)) {
                    Some("an input message's".to_owned())
                } else if sync.as_ref().is_some_and(|s| s.id() == crypto) {
                    Some("can.secoc_sync.id".to_owned())
                } else {
                    uds.iter()
                        .find(|(_, id)| *id == crypto)
                        .map(|(key, _)| (*key).to_owned())
                };
                if let Some(what) = taken {
                    return Err(GatewayError::OutputSecOc(format!(
                        "the cryptographic PDU of {:#x} on {crypto:#x} (crypto_id_offset) \
                         is {what}",
                        l.id
                    )));
                }
            }
        }
        Ok(Self {
            inputs,
            outputs,
            estimator,
            alive: PerInput::default(),
            e2e,
            secoc: PerInput::default(),
            secoc_config: PerInput::from_fn(|role| config.can.input(role)?.secoc.cloned()),
            sync,
            output_secoc_config,
            output_secoc: None,
            epoch_ns: None,
            last_stamp_ns: None,
            next_update_ns: None,
            due_until_ns: 0,
            parked: None,
            // Validated to lie within [1 ms, 10 s].
            period_ns: (config.estimator.update_period_s * 1e9).round() as u64,
            updates: 0,
            queue: VecDeque::new(),
            counters: Counters::default(),
        })
    }

    /// Each configured input's protection now (`None` for a role the
    /// configuration does not read): what the shell's DTCs report.
    #[must_use]
    pub fn input_protection(&self) -> PerInput<Option<InputProtection>> {
        PerInput::from_fn(|role| {
            self.inputs.has(role).then(|| InputProtection {
                e2e_failed: !self.estimator.input_valid(role) || self.estimator.e2e_failed(role),
                secoc_failed: self.secoc_config[role]
                    .as_ref()
                    .map(|_| self.estimator.secoc_failed(role)),
            })
        })
    }

    /// The identifiers the gateway reads (for kernel receive filters), as
    /// (id, extended).
    #[must_use]
    pub fn input_ids(&self) -> Vec<(u32, bool)> {
        let mut ids = self.inputs.ids();
        ids.extend(self.sync.as_ref().map(|s| (s.id(), false)));
        ids
    }

    /// Give the secured inputs their keys (by credential name) and start
    /// their freshness at `keys.trip`'s first value. Until then a secured
    /// input's frames are dropped (`secoc_no_key`).
    ///
    /// # Errors
    /// [`GatewayError::MissingSecOcKey`] naming the first secured input
    /// whose key is missing; no input is changed then.
    pub fn set_secoc_keys(&mut self, keys: &SecOcKeys) -> Result<(), GatewayError> {
        let mut guards: PerInput<Option<SecOcGuard>> = PerInput::default();
        for role in InputRole::ALL {
            let (Some(c), Some(layout)) = (&self.secoc_config[role], self.inputs.secoc(role))
            else {
                continue;
            };
            let key = keys
                .get(&c.key)
                .ok_or_else(|| GatewayError::MissingSecOcKey {
                    key: format!("can.{}.secoc.key", role.name()),
                    name: c.key.clone(),
                })?;
            // Checked when the map was built.
            let Ok(secoc) = SecOc::new(layout, key) else {
                continue;
            };
            let Ok(verdicts) = StateMachine::new(SECOC_WINDOW) else {
                continue;
            };
            guards[role] = Some(SecOcGuard {
                secoc,
                freshness: FreshnessState::expecting(c.first_freshness(&layout, keys.trip)),
                verdicts,
                run: 0,
                stuck: false,
            });
        }
        let output = match &self.output_secoc_config {
            Some(c) => {
                let key = keys
                    .get(&c.key)
                    .ok_or_else(|| GatewayError::MissingSecOcKey {
                        key: "can.output_secoc.key".to_owned(),
                        name: c.key.clone(),
                    })?;
                Some(
                    output_secoc::OutputSecOc::new(self.outputs.database(), c, key, keys.trip)
                        .map_err(GatewayError::OutputSecOc)?,
                )
            }
            None => None,
        };
        if let Some(s) = self.sync.as_mut() {
            s.set_key(keys)?;
        }
        self.secoc = guards;
        self.output_secoc = output;
        Ok(())
    }

    /// A verified synchronisation message's newer counters: the inputs
    /// secured in Toyota's layout expect their trip and reset counters
    /// with message counter 0 next, unless one has already accepted a
    /// value at or beyond that.
    fn resync(&mut self, counters: inertiad_can::e2e::secoc::SyncCounters) {
        let first = inertiad_can::e2e::secoc::ToyotaFreshness {
            trip: counters.trip,
            reset: counters.reset,
            message: 0,
        }
        .value();
        for role in InputRole::ALL {
            let toyota = self.secoc_config[role]
                .as_ref()
                .is_some_and(|c| c.layout == inertiad_config::SecOcLayout::Toyota);
            if let (true, Some(g)) = (toyota, self.secoc[role].as_mut())
                && g.freshness.latest_accepted().is_none_or(|l| l < first)
            {
                g.freshness = FreshnessState::expecting(first);
            }
        }
    }

    /// Carry the secured inputs' freshness over from `old` (a reloaded
    /// configuration's predecessor) where the layout and key name are the
    /// same: a receiver that started afresh mid-trip would find the sender
    /// beyond its window.
    pub fn carry_freshness(&mut self, old: &Gateway) {
        for role in InputRole::ALL {
            if let (Some(new), Some(prev)) = (self.secoc[role].as_mut(), old.secoc[role].as_ref())
                && new.secoc.config() == prev.secoc.config()
                && self.secoc_config[role].as_ref().map(|c| &c.key)
                    == old.secoc_config[role].as_ref().map(|c| &c.key)
            {
                new.freshness = prev.freshness;
            }
        }
        if let (Some(new), Some(prev)) = (self.sync.as_mut(), old.sync.as_ref()) {
            new.carry(prev);
        }
    }

    /// The counters of the newest synchronisation message taken (at first
    /// the floor it must pass), when one is configured and keyed: the
    /// daemon keeps them in its state directory.
    #[must_use]
    pub fn secoc_sync_counters(&self) -> Option<inertiad_can::e2e::secoc::SyncCounters> {
        self.sync.as_ref().and_then(sync::SyncReceiver::latest)
    }

    /// Frame counters so far.
    #[must_use]
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Start from a persisted estimate (see [`Estimator::restore`]).
    ///
    /// # Errors
    /// The estimate is implausible for this configuration; it is not used.
    pub fn restore(&mut self, estimate: &Estimate) -> Result<(), Implausible> {
        self.estimator.restore(estimate)
    }

    /// Start from a persisted boarding ledger (see [`Estimator::restore_ledger`]).
    pub fn restore_ledger(&mut self, ledger: inertiad_estimator::seat_evidence::ledger::Ledger) {
        self.estimator.restore_ledger(ledger);
    }

    /// An input link went down or away: frames may have been lost, so each
    /// filtered input restarts its convergence with its next sample
    /// ([`Estimator::interrupt`]).
    pub fn interrupt_inputs(&mut self) {
        self.estimator.interrupt();
    }

    /// The estimator (for state and load-change counts).
    #[must_use]
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    fn seconds(&self, t_ns: u64) -> f64 {
        let epoch = self.epoch_ns.unwrap_or(t_ns);
        // Integer difference first: keeps full precision for epoch-based stamps.
        t_ns.saturating_sub(epoch) as f64 * 1e-9
    }

    /// Feed one received frame stamped `t_ns`. Drain [`Gateway::poll_output`]
    /// before the next call: a frame that finds earlier outputs undrained
    /// makes the gateway catch up in one go, holding every output meanwhile.
    pub fn handle_frame(&mut self, t_ns: u64, frame: &CanFrame) {
        self.handle_frame_decoded(t_ns, frame, None);
    }

    /// The gateway's frame decoding, to decode frames apart from it (see
    /// [`Gateway::handle_frame_decoded`]).
    #[must_use]
    pub fn decoder(&self) -> Decoder {
        Decoder(self.inputs.clone())
    }

    /// [`Gateway::handle_frame`] of a frame that `decoded` (this gateway's
    /// [`Decoder`]'s decoding of this very frame) has decoded already: the
    /// same outputs, without decoding it again. A decoding from another
    /// gateway's decoder, or of a frame with another identifier, is not
    /// used.
    pub fn handle_frame_decoded(&mut self, t_ns: u64, frame: &CanFrame, decoded: Option<&Decoded>) {
        self.counters.frames += 1;
        if self.last_stamp_ns.is_some_and(|last| t_ns < last) {
            self.counters.stamp_backwards += 1;
            return;
        }
        // The caller did not drain: catch up in one go.
        while self.parked.is_some() {
            self.step();
        }
        self.last_stamp_ns = Some(t_ns);
        if self.epoch_ns.is_none() {
            self.epoch_ns = Some(t_ns);
            self.next_update_ns = t_ns.checked_add(self.period_ns);
        }
        self.advance_to(t_ns);
        if self.queue.is_empty() && self.next_update_ns.is_none_or(|n| n > t_ns) {
            // No update due before it and no output undrained: `step` would
            // take the parked frame first, so it is processed at once,
            // without the copy into `parked` and out again.
            self.process(t_ns, frame, decoded);
            self.pump();
            return;
        }
        self.parked = Some((t_ns, *frame, decoded.copied()));
        self.pump();
    }

    /// Run every update due at or before `now_ns` (as they are drained).
    pub fn handle_timeout(&mut self, now_ns: u64) {
        self.advance_to(now_ns);
        self.pump();
    }

    /// Whether the first frame has come (the update grid has its origin).
    #[must_use]
    pub fn started(&self) -> bool {
        self.epoch_ns.is_some()
    }

    /// Before the first frame, one update at `now_ns` on the caller's own
    /// timer, so that receivers hear the estimator from start-up (INIT,
    /// waiting for inputs, or CONVERGING with a restored estimate) instead
    /// of silence. It counts as a broadcast (the alive counter advances),
    /// changes nothing in the estimator, and does not fix the grid: that
    /// still starts with the first frame. Nothing happens once it has.
    pub fn handle_idle(&mut self, now_ns: u64) {
        if self.started() || self.parked.is_some() {
            return;
        }
        self.update(now_ns);
        // `update` schedules the next instant; before the first frame there
        // is none.
        self.next_update_ns = None;
    }

    /// When the next update is due, if the gateway has started.
    #[must_use]
    pub fn poll_timeout(&self) -> Option<u64> {
        self.next_update_ns
    }

    /// The next output: an update's frames, then its estimate; `None` when
    /// nothing is due.
    pub fn poll_output(&mut self) -> Option<Output> {
        if self.queue.is_empty() {
            self.pump();
        }
        self.queue.pop_front()
    }

    /// Make updates due up to `t_ns`; a jump of more than
    /// [`MAX_CATCH_UP_UPDATES`] periods is a clock step, skipped.
    fn advance_to(&mut self, t_ns: u64) {
        self.due_until_ns = self.due_until_ns.max(t_ns);
        let Some(next) = self.next_update_ns.filter(|&n| n <= self.due_until_ns) else {
            return;
        };
        let due = (self.due_until_ns - next) / self.period_ns + 1;
        if due > MAX_CATCH_UP_UPDATES {
            self.counters.updates_skipped += due;
            self.next_update_ns = due
                .checked_mul(self.period_ns)
                .and_then(|d| next.checked_add(d));
        }
    }

    /// Produce outputs until some are queued or nothing is due.
    fn pump(&mut self) {
        while self.queue.is_empty() && self.step() {}
    }

    /// One unit of work: the next due update, or, once none is due before
    /// it, the parked frame. False when there is nothing to do.
    fn step(&mut self) -> bool {
        let limit = self
            .parked
            .as_ref()
            .map_or(self.due_until_ns, |(t, _, _)| *t);
        match self.next_update_ns {
            Some(due) if due <= limit => self.update(due),
            _ => match self.parked.take() {
                Some((t, frame, decoded)) => self.process(t, &frame, decoded.as_ref()),
                None => return false,
            },
        }
        true
    }

    fn update(&mut self, due: u64) {
        self.e2e_timeouts(due);
        let mut estimate = self.estimator.update(self.seconds(due));
        // Published on the input's own time base (docs/design.md 5).
        estimate.t_s = Some(due as f64 * 1e-9);
        let mut broadcast = self.outputs.encode(&estimate, self.updates);
        if let Some(s) = &self.output_secoc {
            s.sign(&mut broadcast, self.updates);
        }
        self.updates += 1;
        self.counters.encode_saturated += broadcast.saturated + broadcast.failed;
        self.counters.transmitted += broadcast.frames.len() as u64;
        self.queue.extend(
            broadcast
                .frames
                .into_iter()
                .map(|value| Output::Frame(Timestamped { t_ns: due, value })),
        );
        self.queue.push_back(Output::Estimate(estimate));
        self.next_update_ns = due.checked_add(self.period_ns);
    }

    /// A protected message without a frame for its staleness limit: one
    /// timeout counted, and a cycle without data for its state machine.
    fn e2e_timeouts(&mut self, now_ns: u64) {
        for role in InputRole::ALL {
            let Some(g) = self.e2e[role].as_mut() else {
                continue;
            };
            let late = g
                .last_ns
                .is_some_and(|last| now_ns.saturating_sub(last) > g.limit_ns);
            if late && !g.timed_out {
                g.timed_out = true;
                self.counters.e2e_timeout += 1;
                g.sm.check(CheckStatus::NoNewData);
            }
        }
    }

    /// The E2E check of a protected input frame (docs/e2e.md): true when
    /// its data may be used (its check passed and its message's state
    /// machine is VALID). Failures are counted by kind; while the state
    /// machine is INVALID the estimate is DEGRADED (`e2e_failed`).
    fn e2e_passes(
        &mut self,
        input: Option<usize>,
        verified: Option<inertiad_can::e2e::Verified>,
        t_ns: u64,
        frame: &CanFrame,
    ) -> bool {
        let Some((role, profile, len)) = input.and_then(|i| self.inputs.protection_at(i)) else {
            return true;
        };
        if frame.kind == FrameKind::Remote {
            // Counted by the decoder as a remote frame.
            return true;
        }
        let t_s = self.seconds(t_ns);
        let Some(g) = self.e2e[role].as_mut() else {
            return true;
        };
        let data = frame.data();
        if data.len() < len {
            // Counted by the decoder as a wrong length; an error for the
            // state machine.
            g.sm.check(CheckStatus::WrongLength);
            return true;
        }
        let first = g.counter.last_counter().is_none();
        // Verified already where the frame came decoded (by this input's
        // profile, over the same bytes).
        let mut status = match verified {
            Some(v) => profile.judge(v, &mut g.counter),
            None => profile.check(Some(&data[..len]), &mut g.counter),
        };
        if first && status == CheckStatus::WrongSequence {
            // The first frame of a stream can carry any counter: nothing was
            // lost that the receiver had a right to see.
            status = CheckStatus::Ok;
        }
        g.last_ns = Some(t_ns);
        g.timed_out = false;
        let c = &mut self.counters;
        match status {
            CheckStatus::WrongCrc | CheckStatus::WrongLength => c.e2e_crc += 1,
            CheckStatus::Repeated => c.e2e_repeated += 1,
            CheckStatus::WrongSequence => c.e2e_wrong_sequence += 1,
            CheckStatus::Ok | CheckStatus::OkSomeLost | CheckStatus::NoNewData => {}
        }
        let before = g.sm.state();
        let state = g.sm.check(status);
        if state == SmState::Invalid && before != SmState::Invalid {
            c.e2e_invalid += 1;
        }
        match state {
            SmState::Invalid => self.estimator.set_e2e_failed(t_s, role, true),
            SmState::Valid => self.estimator.set_e2e_failed(t_s, role, false),
            SmState::NoData | SmState::Init => {}
        }
        if status.is_ok() && state != SmState::Valid {
            c.e2e_not_valid += 1;
        }
        status.is_ok() && state == SmState::Valid
    }

    /// The SecOC verification of a secured input frame (docs/e2e.md): true
    /// when it is authentic and fresh (or the input is not secured). A
    /// failure is counted by kind; while failures keep coming (more than 2
    /// in the last 8 frames, or 8 in a row before any verified, until 6
    /// verified in a row) the estimate is DEGRADED (`secoc_failed`).
    fn secoc_passes(&mut self, input: Option<usize>, frame: &CanFrame) -> bool {
        let Some((role, _)) = input.and_then(|i| self.inputs.secured_at(i)) else {
            return true;
        };
        if frame.kind == FrameKind::Remote {
            // Counted by the decoder as a remote frame.
            return true;
        }
        let c = &mut self.counters;
        let Some(g) = self.secoc[role].as_mut() else {
            c.secoc_no_key += 1;
            return false;
        };
        let verdict = g.secoc.verify(frame.data(), &mut g.freshness);
        match verdict {
            Ok(_) => c.secoc_verified += 1,
            Err(VerifyError::MacMismatch) => c.secoc_mac += 1,
            Err(VerifyError::OutsideWindow) => c.secoc_freshness += 1,
            Err(VerifyError::Replayed { .. }) => c.secoc_replayed += 1,
            Err(VerifyError::TooShort { .. }) => c.secoc_length += 1,
        }
        g.run = if verdict.is_ok() { 0 } else { g.run + 1 };
        let before = g.verdicts.state();
        let state = g.verdicts.check(if verdict.is_ok() {
            CheckStatus::Ok
        } else {
            CheckStatus::WrongCrc
        });
        // Failing from the start: as many failures in a row as the window
        // holds, before the state machine ever left NODATA or INIT.
        let from_start = matches!(state, SmState::NoData | SmState::Init)
            && g.run >= u32::from(SECOC_WINDOW.window_size);
        match state {
            SmState::Invalid if before != SmState::Invalid && !g.stuck => {
                c.secoc_failing += 1;
                self.estimator.set_secoc_failed(role, true);
            }
            SmState::NoData | SmState::Init if from_start && !g.stuck => {
                g.stuck = true;
                c.secoc_failing += 1;
                self.estimator.set_secoc_failed(role, true);
            }
            SmState::Valid => {
                g.stuck = false;
                self.estimator.set_secoc_failed(role, false);
            }
            _ => {}
        }
        verdict.is_ok()
    }

    /// Supervise and decode one frame, and feed its sample to the estimator.
    fn process(&mut self, t_ns: u64, frame: &CanFrame, decoded: Option<&Decoded>) {
        if frame.kind == FrameKind::Error {
            self.counters.error_frames += 1;
            return;
        }
        if let Some(s) = self.sync.as_mut()
            && s.matches(frame)
        {
            if let Some(counters) = s.receive(frame, &mut self.counters) {
                self.resync(counters);
            }
            return;
        }
        // One lookup of the frame's input for the checks and the decode
        // (the decode is pure: done before the checks, used after them).
        let (input, reading, verified) = self.inputs.decoded(frame, decoded);
        // SecOC before E2E: a forged frame must not move the E2E counter.
        if !self.secoc_passes(input, frame) || !self.e2e_passes(input, verified, t_ns, frame) {
            return;
        }
        let reading = match reading {
            Ok(r) => r,
            Err(rejection) => {
                let c = &mut self.counters;
                match rejection {
                    Rejection::UnknownId => c.unknown_id += 1,
                    Rejection::Remote(_) => c.remote += 1,
                    Rejection::WrongLength(_) => c.wrong_length += 1,
                    Rejection::NotFinite(_) => c.decode_errors += 1,
                }
                return;
            }
        };
        let t_s = self.seconds(t_ns);
        let role: InputRole = reading.sample.role();
        // A protected message's counter is the E2E check's.
        if let (Some(value), Some(max), None) = (
            reading.alive_counter,
            self.inputs.alive_counter_max(role),
            self.inputs.profile(role),
        ) {
            match self.alive[role].check(value, max) {
                Alive::Frozen => {
                    self.counters.counter_frozen += 1;
                    self.estimator.handle_invalid_frame(t_s, role);
                    return;
                }
                Alive::Jumped => self.counters.counter_jumps += 1,
                Alive::Advanced => {}
            }
            self.estimator.set_input_valid(role, true);
        }
        self.counters.decoded += 1;
        self.estimator.handle_sample(t_s, reading.sample);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alive_counter_wraps_at_its_width() {
        let mut a = AliveCheck::default();
        let max = 15;
        assert_eq!(a.check(14, max), Alive::Advanced);
        assert_eq!(a.check(15, max), Alive::Advanced);
        assert_eq!(a.check(0, max), Alive::Advanced);
        assert_eq!(a.check(0, max), Alive::Frozen);
        assert_eq!(a.check(3, max), Alive::Jumped);
        // An 8-bit counter does not wrap at 16.
        let mut b = AliveCheck::default();
        assert_eq!(b.check(15, 255), Alive::Advanced);
        assert_eq!(b.check(16, 255), Alive::Advanced);
        assert_eq!(b.check(0, 255), Alive::Jumped);
        // A 64-bit counter wraps at u64::MAX.
        let mut c = AliveCheck::default();
        assert_eq!(c.check(u64::MAX, u64::MAX), Alive::Advanced);
        assert_eq!(c.check(0, u64::MAX), Alive::Advanced);
    }
}
