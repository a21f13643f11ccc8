//! What `inertiad monitor` knows about the `VIPE_*` broadcasts: the latest
//! value of every signal, and per message the frame rate, the alive-counter
//! gaps and the age of its last frame. Pure: frames and times come in, a
//! snapshot, a JSON line or the lines of the terminal view come out.
//!
//! Nothing here knows the messages: every message of the output DBC whose
//! name starts with `VIPE_` is decoded by its signal names, so a new message
//! (a `VIPE_Occupancy2` with more seats) appears without a code change. Some
//! names have a meaning: `EstimateState` is the state (its value-table name),
//! a signal `SigmaX` is the 1-sigma uncertainty of `X` and is shown beside
//! it, a signal whose name ends in `AliveCounter` is checked for gaps, and
//! the signals of a `VIPE_Occupancy*` message are seats, `Occupied<Name>`
//! their occupied flags, `HeightState` the height's state and `FuelMass` the
//! fuel's mass. Each message's E2E CRC is checked by the profile the output
//! contract gives it (`inertiad_gateway::protection`); a frame whose CRC
//! fails is counted and its values are not taken. With the key of
//! `[can.output_secoc]` ([`Tracker::set_secoc`]) each frame's SecOC
//! authenticator is verified first, as a receiver does; a frame that fails
//! is counted and not taken. The freshness of a trip starts at its first
//! update: a capture that starts later does not verify (8 of its bits are
//! sent).

use crate::codec::{Database, LengthPolicy, Message, SignalValue, Value};
use crate::frame::{CanFrame, FrameKind};
use inertiad_can::e2e::secoc::{FreshnessState, SecOc};
use inertiad_can::e2e::{CheckStatus, CounterState, Profile};
use std::collections::VecDeque;
use std::fmt::Write as _;

/// The prefix of the messages shown.
pub const PREFIX: &str = "VIPE_";
/// The frame rate is measured over this much of the latest frames, ns.
const RATE_WINDOW_NS: u64 = 5_000_000_000;

/// One tracked message.
#[derive(Debug, Clone)]
struct Track {
    /// Index into the database's messages.
    message: usize,
    /// Latest decoded value of each signal (indexed like the message's signals).
    values: Vec<Option<Value>>,
    /// Latest value-table name of each signal, where there is one.
    labels: Vec<Option<String>>,
    frames: u64,
    decode_errors: u64,
    first_ns: Option<u64>,
    last_ns: Option<u64>,
    /// Stamps of the frames within [`RATE_WINDOW_NS`] of the latest.
    recent: VecDeque<u64>,
    /// The alive counter: (signal index, modulus).
    alive: Option<(usize, u64)>,
    last_counter: Option<u64>,
    /// Frames whose counter was not the previous one plus one.
    counter_gaps: u64,
    /// Frames missing by the counters (a gap of 3 means 2 missing).
    counter_missing: u64,
    /// For each signal, its `Sigma…` signal (track, signal), if any.
    sigma_of: Vec<Option<(usize, usize)>>,
    /// Signals that are some other signal's sigma (shown beside it).
    is_sigma: Vec<bool>,
    /// The message's E2E profile, where its header is the contract's.
    profile: Option<Profile>,
    /// The bytes its E2E header protects (before SecOC's, on CAN FD).
    authentic: usize,
    /// Frames whose E2E CRC matched.
    crc_ok: u64,
    /// Frames whose E2E CRC did not match (their values are not taken).
    crc_errors: u64,
    /// The SecOC receiver, with a key.
    secoc: Option<(SecOc, FreshnessState)>,
    /// Frames whose authenticator verified.
    secoc_ok: u64,
    /// Frames that failed SecOC (their values are not taken).
    secoc_failed: u64,
    /// A classic message's layout: its cryptographic PDU follows it.
    crypto: Option<crate::gateway::output_secoc::OutputLayout>,
    /// The last authentic frame's bytes, awaiting its cryptographic PDU.
    held: Option<Vec<u8>>,
}

/// The state of the broadcasts as far as seen.
#[derive(Debug, Clone)]
pub struct Tracker {
    db: Database,
    tracks: Vec<Track>,
    /// Latest frame time of any kind, ns.
    latest_ns: Option<u64>,
    /// Frames seen that are not `VIPE_*` messages.
    other_frames: u64,
    /// Messages received since the last JSON line (indices into `tracks`).
    pending: Vec<bool>,
    /// Time of the first frame of the current cycle, ns.
    cycle_start_ns: Option<u64>,
    /// Time between the starts of the last two cycles, ns.
    cycle_interval_ns: Option<u64>,
    scratch: Vec<SignalValue>,
}

impl Tracker {
    /// Tracks the `VIPE_*` messages of `db` (the configuration's output DBC).
    #[must_use]
    pub fn new(db: Database) -> Self {
        let mut tracks: Vec<Track> = db
            .messages()
            .iter()
            .enumerate()
            .filter(|(_, m)| m.name().starts_with(PREFIX))
            .map(|(i, m)| {
                let n = m.signals().len();
                let alive = m
                    .signals()
                    .iter()
                    .position(|s| s.name().ends_with("AliveCounter"))
                    .map(|k| (k, 1u64 << m.signals()[k].size().min(63)));
                Track {
                    message: i,
                    values: vec![None; n],
                    labels: vec![None; n],
                    frames: 0,
                    decode_errors: 0,
                    first_ns: None,
                    last_ns: None,
                    recent: VecDeque::new(),
                    alive,
                    last_counter: None,
                    counter_gaps: 0,
                    counter_missing: 0,
                    sigma_of: vec![None; n],
                    is_sigma: vec![false; n],
                    profile: inertiad_gateway::protection::output_profile(m).ok(),
                    authentic: inertiad_gateway::protection::authentic_len(m),
                    crc_ok: 0,
                    crc_errors: 0,
                    secoc: None,
                    secoc_ok: 0,
                    secoc_failed: 0,
                    crypto: None,
                    held: None,
                }
            })
            .collect();
        // `SigmaX` anywhere in the tracked messages is X's sigma.
        let names: Vec<Vec<String>> = tracks
            .iter()
            .map(|t| {
                db.messages()[t.message]
                    .signals()
                    .iter()
                    .map(|s| s.name().to_string())
                    .collect()
            })
            .collect();
        for (k, signals) in names.iter().enumerate() {
            for (j, name) in signals.iter().enumerate() {
                let sigma = format!("Sigma{name}");
                let found = names.iter().enumerate().find_map(|(k2, sig2)| {
                    sig2.iter().position(|n| *n == sigma).map(|j2| (k2, j2))
                });
                if let Some((k2, j2)) = found {
                    tracks[k].sigma_of[j] = Some((k2, j2));
                    tracks[k2].is_sigma[j2] = true;
                }
            }
        }
        let pending = vec![false; tracks.len()];
        Self {
            db,
            tracks,
            latest_ns: None,
            other_frames: 0,
            pending,
            cycle_start_ns: None,
            cycle_interval_ns: None,
            scratch: Vec::new(),
        }
    }

    /// The identifiers of the tracked messages, for kernel filters.
    #[must_use]
    pub fn ids(&self) -> Vec<(u32, bool)> {
        self.tracks
            .iter()
            .map(|t| {
                let m = &self.db.messages()[t.message];
                (m.id(), m.is_extended())
            })
            .collect()
    }

    /// The time of the latest frame, ns.
    #[must_use]
    pub fn latest_ns(&self) -> Option<u64> {
        self.latest_ns
    }

    /// Whether `frame`, seen at `t_ns`, starts a new broadcast cycle: its
    /// message came already in the current one (before the others did), or
    /// it comes half a cycle after the current one began (the daemon sends
    /// a cycle's frames in one go, so a cycle with a frame lost still ends
    /// in time). Ask before [`Tracker::frame`]; if so, emit the cycle and
    /// [`Tracker::start_cycle`].
    #[must_use]
    pub fn starts_cycle(&self, frame: &CanFrame, t_ns: u64) -> bool {
        let Some(k) = self.track_of(frame) else {
            return false;
        };
        let late = match (self.cycle_start_ns, self.cycle_interval_ns) {
            (Some(start), Some(interval)) => t_ns.saturating_sub(start) >= interval / 2,
            _ => false,
        };
        self.pending[k] || (late && self.has_pending())
    }

    fn track_of(&self, frame: &CanFrame) -> Option<usize> {
        let index = self.db.message_index(frame.id, frame.extended)?;
        self.tracks.iter().position(|t| t.message == index)
    }

    /// Verify the broadcasts' SecOC (`config`, `key`) from the first update
    /// of trip `trip` on.
    ///
    /// # Errors
    /// The output DBC does not fit `config` (a classic one, signals
    /// elsewhere).
    pub fn set_secoc(
        &mut self,
        config: &crate::config::SecOcOutputConfig,
        key: &[u8; 16],
        trip: u16,
    ) -> Result<(), String> {
        let layouts = crate::gateway::output_secoc::output_layouts(&self.db, config)?;
        let first = crate::config::SecOcOutputConfig::freshness(trip, 0);
        for t in &mut self.tracks {
            let id = self.db.messages()[t.message].id();
            if let Some(l) = layouts.iter().find(|l| l.id == id) {
                let s = SecOc::new(l.config, key).map_err(|e| e.to_string())?;
                t.secoc = Some((s, FreshnessState::expecting(first)));
                t.crypto = l.crypto_id.map(|_| *l);
            }
        }
        Ok(())
    }

    /// Takes in one frame seen at `t_ns`; a tracked message counts as
    /// received in the current cycle.
    pub fn frame(&mut self, t_ns: u64, frame: &CanFrame) -> FrameResult {
        self.latest_ns = Some(self.latest_ns.map_or(t_ns, |l| l.max(t_ns)));
        if matches!(frame.kind, FrameKind::Remote | FrameKind::Error) {
            self.other_frames += 1;
            return FrameResult::Other;
        }
        if !frame.extended
            && let Some(t) = self
                .tracks
                .iter_mut()
                .find(|t| t.crypto.is_some_and(|l| l.crypto_id == Some(frame.id)))
        {
            // A classic message's cryptographic PDU: verifies the authentic
            // frame before it (its values were taken when it came).
            let (Some(l), Some((s, state))) = (t.crypto, t.secoc.as_mut()) else {
                return FrameResult::Other;
            };
            let ok = t.held.take().is_some_and(|authentic| {
                l.secured_pdu(&authentic, frame.data())
                    .is_ok_and(|pdu| s.verify(&pdu, state).is_ok())
            });
            if ok {
                t.secoc_ok += 1;
                return FrameResult::Decoded;
            }
            t.secoc_failed += 1;
            return FrameResult::Bad;
        }
        let Some(k) = self.track_of(frame) else {
            self.other_frames += 1;
            return FrameResult::Other;
        };
        if !self.has_pending() {
            if let Some(prev) = self.cycle_start_ns {
                self.cycle_interval_ns = Some(t_ns.saturating_sub(prev)).filter(|&i| i > 0);
            }
            self.cycle_start_ns = Some(t_ns);
        }
        self.pending[k] = true;
        let message = &self.db.messages()[self.tracks[k].message];
        let track = &mut self.tracks[k];
        track.frames += 1;
        track.first_ns.get_or_insert(t_ns);
        track.last_ns = Some(t_ns);
        track.recent.push_back(t_ns);
        while track
            .recent
            .front()
            .is_some_and(|&t| t + RATE_WINDOW_NS < t_ns)
        {
            track.recent.pop_front();
        }
        if track.crypto.is_some() {
            track.held = Some(frame.data().to_vec());
        } else if let Some((s, state)) = track.secoc.as_mut() {
            if s.verify(frame.data(), state).is_err() {
                track.secoc_failed += 1;
                return FrameResult::Bad;
            }
            track.secoc_ok += 1;
        }
        if let Some(profile) = track.profile {
            // The counter is judged below, over every frame: only the CRC here.
            let data = frame.data();
            let status = profile.check(
                Some(&data[..track.authentic.min(data.len())]),
                &mut CounterState::default(),
            );
            if matches!(status, CheckStatus::WrongCrc | CheckStatus::WrongLength) {
                track.crc_errors += 1;
                return FrameResult::Bad;
            }
            track.crc_ok += 1;
        }
        // Frames of the message's length only, as the daemon sends them.
        if message
            .decode_values(frame.data(), LengthPolicy::EXACT, &mut self.scratch)
            .is_err()
        {
            track.decode_errors += 1;
            return FrameResult::Bad;
        }
        for v in &self.scratch {
            let signal = &message.signals()[v.index];
            track.values[v.index] = Some(v.value);
            track.labels[v.index] = signal.choice(v.raw).map(str::to_string);
            if track.alive.is_some_and(|(a, _)| a == v.index) {
                let (_, modulus) = track.alive.unwrap_or((0, 16));
                if let Value::Integer(c) = v.value {
                    let c = u64::try_from(c).unwrap_or(0) % modulus;
                    if let Some(prev) = track.last_counter {
                        let step = (c + modulus - prev) % modulus;
                        if step != 1 {
                            track.counter_gaps += 1;
                            track.counter_missing += (step + modulus - 1) % modulus;
                        }
                    }
                    track.last_counter = Some(c);
                }
            }
        }
        FrameResult::Decoded
    }

    /// Whether every tracked message came in the current cycle (then emit
    /// it and [`Tracker::start_cycle`]).
    #[must_use]
    pub fn cycle_complete(&self) -> bool {
        // A classic message's cryptographic PDU, which follows it, too.
        self.pending.iter().all(|&p| p) && self.tracks.iter().all(|t| t.held.is_none())
    }

    /// Whether any message came since the last cycle was emitted.
    #[must_use]
    pub fn has_pending(&self) -> bool {
        self.pending.iter().any(|&p| p)
    }

    /// Starts a new cycle (after a JSON line was written).
    pub fn start_cycle(&mut self) {
        self.pending.iter_mut().for_each(|p| *p = false);
    }

    fn message(&self, t: &Track) -> &Message {
        &self.db.messages()[t.message]
    }

    /// Frames per second of a track: its frames in the rate window up to
    /// `now_ns`, over the window (or the time since its first frame, when
    /// shorter), so that the rate falls when the frames stop.
    fn rate_hz(t: &Track, now_ns: Option<u64>) -> Option<f64> {
        let now = now_ns.or(t.last_ns)?;
        let span = RATE_WINDOW_NS.min(now.saturating_sub(t.first_ns?));
        let count = t
            .recent
            .iter()
            .filter(|&&x| x + RATE_WINDOW_NS > now)
            .count();
        (span > 0).then(|| count as f64 / (span as f64 * 1e-9))
    }

    /// The state: `EstimateState`'s value-table name (or number).
    fn state(&self) -> Option<String> {
        self.label_of("EstimateState")
    }

    /// A signal's latest value-table name (or number), in whichever message.
    fn label_of(&self, signal: &str) -> Option<String> {
        self.tracks.iter().find_map(|t| {
            let k = self.message(t).signal_index(signal)?;
            t.labels[k]
                .clone()
                .or_else(|| t.values[k].map(|v| number(v, 0)))
        })
    }

    /// The fuel's mass, kg: `None` before a frame and where `FuelMass` is
    /// NotAvailable.
    fn fuel_mass(&self) -> Option<f64> {
        self.tracks.iter().find_map(|t| {
            let k = self.message(t).signal_index("FuelMass")?;
            if t.labels[k].is_some() {
                return None;
            }
            match t.values[k]? {
                Value::Integer(i) => Some(i as f64),
                Value::Float(x) => Some(x),
            }
        })
    }

    /// One JSON object (no line break): `t` (s, latest frame), `source`,
    /// `state`, `values` (every signal's latest value by name), `labels`,
    /// `sigma` (the `SigmaX` of each `X`), `seats` (the `VIPE_Occupancy*`
    /// signals), and per message its counters in `messages`: `id`,
    /// `frames`, `rate_hz`, `age_s` (from `now_ns`), `counter_gaps`,
    /// `counter_missing`, `decode_errors`; `other_frames` counts the
    /// frames of other IDs.
    #[must_use]
    pub fn json(&self, source: &str, now_ns: Option<u64>) -> String {
        let mut values = serde_json::Map::new();
        let mut labels = serde_json::Map::new();
        let mut sigma = serde_json::Map::new();
        let mut seats = serde_json::Map::new();
        let mut occupied = serde_json::Map::new();
        let mut messages = serde_json::Map::new();
        for t in &self.tracks {
            let m = self.message(t);
            let is_seats = m.name().starts_with("VIPE_Occupancy");
            for (k, s) in m.signals().iter().enumerate() {
                let Some(v) = t.values[k] else { continue };
                let json = json_value(v);
                values.insert(s.name().to_string(), json.clone());
                if let Some(l) = &t.labels[k] {
                    labels.insert(s.name().to_string(), l.clone().into());
                }
                // The E2E header and SecOC's fields are not seats.
                let header = matches!(
                    s.name(),
                    inertiad_gateway::protection::CRC_SIGNAL
                        | inertiad_gateway::protection::COUNTER_SIGNAL
                        | inertiad_gateway::protection::SECOC_FRESHNESS_SIGNAL
                        | inertiad_gateway::protection::SECOC_MAC_SIGNAL
                );
                if is_seats && !t.is_sigma[k] && !header {
                    seats.insert(s.name().to_string(), json);
                } else if let Some(point) = s.name().strip_prefix("Occupied") {
                    occupied.insert(
                        format!("Mass{point}"),
                        matches!(v, Value::Integer(1)).into(),
                    );
                }
                if let Some(sv) = t.sigma_of[k].and_then(|(k2, j2)| self.tracks[k2].values[j2]) {
                    sigma.insert(s.name().to_string(), json_value(sv));
                }
            }
            let age = match (now_ns, t.last_ns) {
                (Some(now), Some(last)) => {
                    serde_json::json!((now.saturating_sub(last)) as f64 * 1e-9)
                }
                _ => serde_json::Value::Null,
            };
            messages.insert(
                m.name().to_string(),
                serde_json::json!({
                    "id": m.id(),
                    "frames": t.frames,
                    "rate_hz": Self::rate_hz(t, now_ns),
                    "age_s": age,
                    "counter_gaps": t.counter_gaps,
                    "counter_missing": t.counter_missing,
                    "decode_errors": t.decode_errors,
                    "e2e": t.profile.map(|p| serde_json::json!({
                        "profile": profile_number(p),
                        "crc_ok": t.crc_ok,
                        "crc_errors": t.crc_errors,
                    })),
                }),
            );
            if t.secoc.is_some()
                && let Some(o) = messages
                    .get_mut(m.name())
                    .and_then(serde_json::Value::as_object_mut)
            {
                o.insert(
                    "secoc".into(),
                    serde_json::json!({"verified": t.secoc_ok, "failed": t.secoc_failed}),
                );
            }
        }
        serde_json::json!({
            "t": self.latest_ns.map(|t| t as f64 * 1e-9),
            "source": source,
            "state": self.state(),
            "height_state": self.label_of("HeightState"),
            "fuel_mass": self.fuel_mass(),
            "values": values,
            "labels": labels,
            "sigma": sigma,
            "seats": seats,
            "occupied": occupied,
            "messages": messages,
            "other_frames": self.other_frames,
        })
        .to_string()
    }

    /// The terminal view as lines (no escape codes): a header, the state,
    /// then each message with its counters and its signals, a value with
    /// its sigma beside it.
    #[must_use]
    pub fn lines(&self, source: &str, now_ns: Option<u64>, status: &str) -> Vec<String> {
        let mut out = Vec::new();
        out.push(format!(
            "inertiad monitor: {source} ({}){}",
            self.db.source_name(),
            if status.is_empty() {
                String::new()
            } else {
                format!("  [{status}]")
            }
        ));
        let state_age = self
            .tracks
            .iter()
            .find(|t| self.message(t).signal_index("EstimateState").is_some())
            .and_then(|t| Some(now_ns?.saturating_sub(t.last_ns?) as f64 * 1e-9));
        out.push(format!(
            "state: {}{}{}",
            self.state().unwrap_or_else(|| "(no estimate yet)".into()),
            self.label_of("HeightState")
                .map_or(String::new(), |h| format!(", height and inertia: {h}")),
            state_age.map_or(String::new(), |a| format!("   ({a:.1} s ago)"))
        ));
        out.push(String::new());
        for t in &self.tracks {
            let m = self.message(t);
            let mut head = format!("{} 0x{:X}", m.name(), m.id());
            let _ = write!(head, "   {} frames", t.frames);
            if let Some(r) = Self::rate_hz(t, now_ns) {
                let _ = write!(head, ", {r:.1}/s");
            }
            if let (Some(now), Some(last)) = (now_ns, t.last_ns) {
                let _ = write!(
                    head,
                    ", age {:.2} s",
                    now.saturating_sub(last) as f64 * 1e-9
                );
            }
            if t.alive.is_some() {
                let _ = write!(
                    head,
                    ", counter gaps {} ({} missing)",
                    t.counter_gaps, t.counter_missing
                );
            }
            if let Some(p) = t.profile {
                let _ = write!(
                    head,
                    ", E2E P{} CRC ok {}/{}",
                    profile_number(p),
                    t.crc_ok,
                    t.crc_ok + t.crc_errors
                );
            }
            if t.decode_errors > 0 {
                let _ = write!(head, ", {} bad frames", t.decode_errors);
            }
            if t.is_sigma.iter().all(|&x| x) {
                head.push_str("   (sigmas, shown beside their values)");
            }
            out.push(head);
            for (k, s) in m.signals().iter().enumerate() {
                // The E2E header is summed up in the message's line; SecOC's
                // fields are no reading.
                let header = (t.profile.is_some()
                    && matches!(
                        s.name(),
                        inertiad_gateway::protection::CRC_SIGNAL
                            | inertiad_gateway::protection::COUNTER_SIGNAL
                    ))
                    || matches!(
                        s.name(),
                        inertiad_gateway::protection::SECOC_FRESHNESS_SIGNAL
                            | inertiad_gateway::protection::SECOC_MAC_SIGNAL
                    );
                if t.is_sigma[k] || header {
                    continue;
                }
                let decimals = decimals_of(s.factor());
                let value = match (&t.labels[k], t.values[k]) {
                    (Some(l), _) => l.clone(),
                    (None, Some(v)) => format!("{} {}", number(v, decimals), s.unit()),
                    (None, None) => "-".into(),
                };
                let mut row = format!("  {:<22}{:>16}", s.name(), value.trim_end());
                if let Some((k2, j2)) = t.sigma_of[k] {
                    let sd = &self.message(&self.tracks[k2]).signals()[j2];
                    if let Some(sv) = self.tracks[k2].values[j2] {
                        let _ = write!(
                            row,
                            "  ± {} {}",
                            number(sv, decimals_of(sd.factor())),
                            sd.unit()
                        );
                    }
                }
                out.push(row.trim_end().to_string());
            }
        }
        if self.other_frames > 0 {
            out.push(String::new());
            out.push(format!("{} frames of other IDs", self.other_frames));
        }
        out
    }
}

/// What [`Tracker::frame`] did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameResult {
    /// A tracked message, decoded.
    Decoded,
    /// A tracked message that could not be decoded (wrong length).
    Bad,
    /// Another identifier, a remote or an error frame.
    Other,
}

/// The profile's number as the DBC comments name it.
fn profile_number(p: Profile) -> u8 {
    match p {
        Profile::P1(_) => 1,
        Profile::P2(_) => 2,
        Profile::P5(_) => 5,
    }
}

fn json_value(v: Value) -> serde_json::Value {
    match v {
        Value::Integer(i) => {
            i64::try_from(i).map_or_else(|_| serde_json::json!(i as f64), Into::into)
        }
        Value::Float(x) if x.is_finite() => serde_json::json!(x),
        Value::Float(x) if x.is_nan() => "NaN".into(),
        Value::Float(x) => (if x > 0.0 { "Infinity" } else { "-Infinity" }).into(),
    }
}

/// Decimals that show a signal's resolution (factor 0.001: 3).
#[expect(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "the ceiling of -log10 of a factor below 1 is a small positive whole number"
)]
fn decimals_of(factor: f64) -> usize {
    let f = factor.abs();
    if !(f.is_finite() && f > 0.0) || f >= 1.0 {
        return 0;
    }
    ((-f.log10()).ceil() as usize).min(9)
}

fn number(v: Value, decimals: usize) -> String {
    match v {
        Value::Integer(i) => i.to_string(),
        Value::Float(x) => format!("{x:.decimals$}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db(text: &str) -> Database {
        Database::from_dbc_str(text, "t.dbc").unwrap()
    }

    fn inertiad_dbc() -> Database {
        db(include_str!("../../../dbc/inertiad.dbc"))
    }

    /// The frame of `values`, protected as the gateway protects it where
    /// the message has the contract's E2E header (the counter from
    /// `AliveCounter`, else 0).
    fn frame(db: &Database, name: &str, values: &[(&str, f64)]) -> CanFrame {
        let m = db.message_by_name(name).unwrap();
        // Every signal, 0 where `values` does not say.
        let all: Vec<(&str, f64)> = m
            .signals()
            .iter()
            .map(|s| {
                let v = values.iter().find(|(n, _)| *n == s.name());
                (s.name(), v.map_or(0.0, |(_, x)| *x))
            })
            .collect();
        let (mut bytes, _) = m.encode(&all).unwrap();
        if let Ok(p) = inertiad_gateway::protection::output_profile(m) {
            let counter = values
                .iter()
                .find(|(n, _)| *n == "AliveCounter")
                .map_or(0, |(_, c)| *c as u8);
            p.protect(&mut bytes, counter).unwrap();
        }
        CanFrame::classic(m.id(), m.is_extended(), &bytes).unwrap()
    }

    fn mass(db: &Database, kg: f64, counter: u8) -> CanFrame {
        frame(
            db,
            "VIPE_Mass",
            &[
                ("VehicleMass", kg),
                ("PayloadMass", kg - 1680.0),
                ("EstimateState", 2.0),
                ("HeightState", 1.0),
                ("FuelMass", 35.2),
                ("AliveCounter", f64::from(counter)),
            ],
        )
    }

    #[test]
    fn latest_values_rates_counter_gaps_and_age() {
        let d = inertiad_dbc();
        let mut t = Tracker::new(d.clone());
        assert_eq!(t.ids().len(), 7);
        let sigma = frame(
            &d,
            "VIPE_Uncertainty",
            &[
                ("SigmaVehicleMass", 7.5),
                ("SigmaCogX", 0.004),
                ("SigmaCogY", 0.003),
                ("SigmaCogZ", 0.002),
            ],
        );
        let seats = frame(
            &d,
            "VIPE_Occupancy",
            &[("MassDriver", 69.0), ("MassRearLeft", 0.0)],
        );
        let seat_sigma = frame(
            &d,
            "VIPE_SeatSigma",
            &[("OccupiedDriver", 1.0), ("SigmaMassDriver", 9.5)],
        );
        // 10 Hz for 2 s, counters 0..=15 then 0.., with frames 5 and 6 lost.
        let mut counter = 0u8;
        for i in 0..20u64 {
            let t_ns = 1_000_000_000 + i * 100_000_000;
            if i == 5 || i == 6 {
                counter = (counter + 1) % 16;
                continue;
            }
            t.frame(t_ns, &mass(&d, 1887.4, counter));
            t.frame(t_ns + 1_000_000, &sigma);
            counter = (counter + 1) % 16;
        }
        t.frame(3_000_000_000, &seats);
        t.frame(3_000_000_000, &seat_sigma);
        // A frame whose CRC fails is counted and its values are not taken.
        let mut forged = mass(&d, 2500.0, 8);
        let mut data = forged.data().to_vec();
        data[0] ^= 0xFF;
        forged = CanFrame::classic(forged.id, false, &data).unwrap();
        assert_eq!(t.frame(2_950_000_000, &forged), FrameResult::Bad);
        let v: serde_json::Value =
            serde_json::from_str(&t.json("vcan0", Some(3_000_000_000))).unwrap();
        assert_eq!(v["state"], "VALID");
        assert_eq!(v["labels"]["EstimateState"], "VALID");
        assert!((v["values"]["VehicleMass"].as_f64().unwrap() - 1887.4).abs() < 0.05 + 1e-9);
        assert_eq!(v["sigma"]["VehicleMass"].as_f64(), Some(7.5));
        assert_eq!(v["height_state"], "CONVERGING");
        assert!((v["fuel_mass"].as_f64().unwrap() - 35.2).abs() < 0.05 + 1e-9);
        assert_eq!(v["seats"]["MassDriver"], 69);
        assert_eq!(v["sigma"]["MassDriver"].as_f64(), Some(9.5));
        assert_eq!(v["occupied"]["MassDriver"], true);
        assert_eq!(v["occupied"]["MassRearLeft"], false);
        let m = &v["messages"]["VIPE_Mass"];
        assert_eq!(m["frames"], 19);
        assert_eq!(m["e2e"]["profile"], 2);
        assert_eq!(
            (m["e2e"]["crc_ok"].as_u64(), m["e2e"]["crc_errors"].as_u64()),
            (Some(18), Some(1))
        );
        // One gap (counter 4 -> 7), two frames missing by the counter.
        assert_eq!(
            (m["counter_gaps"].as_u64(), m["counter_missing"].as_u64()),
            (Some(1), Some(2))
        );
        // 19 frames (the forged one too) in the 2 s since the first (two of
        // 20 lost, one forged): 9.5 per second.
        assert!((m["rate_hz"].as_f64().unwrap() - 9.5).abs() < 1e-9);
        // Last frame at 2.95 s; now 3.0 s: 0.05 s old.
        assert!((m["age_s"].as_f64().unwrap() - 0.05).abs() < 1e-9);
        let lines = t.lines("vcan0", Some(3_000_000_000), "");
        let text = lines.join("\n");
        assert!(
            text.contains("state: VALID, height and inertia: CONVERGING"),
            "{text}"
        );
        assert!(text.contains("E2E P2 CRC ok 18/19"), "{text}");
        assert!(
            text.contains("VehicleMass") && text.contains("1887.4 kg  ± 7.5 kg"),
            "{text}"
        );
        assert!(text.contains("counter gaps 1 (2 missing)"), "{text}");
        assert!(
            !text.contains("SigmaVehicleMass"),
            "sigmas beside their values: {text}"
        );
    }

    #[test]
    fn cycles_end_when_every_message_came_or_one_comes_again() {
        let d = inertiad_dbc();
        let mut t = Tracker::new(d.clone());
        let names = [
            "VIPE_Mass",
            "VIPE_Cog",
            "VIPE_Inertia",
            "VIPE_Occupancy",
            "VIPE_Uncertainty",
            "VIPE_UncertaintyInertia",
            "VIPE_SeatSigma",
        ];
        let frames: Vec<CanFrame> = names.iter().map(|n| frame(&d, n, &[])).collect();
        for (i, f) in frames.iter().enumerate() {
            assert!(!t.starts_cycle(f, 1));
            assert_eq!(t.frame(1, f), FrameResult::Decoded);
            assert_eq!(t.cycle_complete(), i == 6, "complete after the seventh");
        }
        t.start_cycle();
        assert!(!t.has_pending());
        t.frame(100_000_001, &frames[0]);
        // VIPE_Mass again before the others: a new cycle.
        assert!(t.starts_cycle(&frames[0], 100_000_002));
        assert!(!t.starts_cycle(&frames[1], 100_000_002));
        // VIPE_Cog half a cycle (100 ms) after VIPE_Mass: a new cycle too.
        assert!(t.starts_cycle(&frames[1], 150_000_001));
        let other = CanFrame::classic(0x123, false, &[1]).unwrap();
        assert_eq!(t.frame(4, &other), FrameResult::Other);
        assert_eq!(t.other_frames, 1);
        let short = CanFrame::classic(frames[1].id, false, &[0; 3]).unwrap();
        assert_eq!(t.frame(5, &short), FrameResult::Bad);
    }

    /// A message the code has never heard of shows up by its signal names.
    #[test]
    fn a_new_vipe_message_appears_without_code_changes() {
        let text = format!(
            "{}\nBO_ 1701 VIPE_Occupancy2: 8 VIPE\n SG_ MassThirdRowLeft : 0|8@1+ (1,0) [0|250] \"kg\" CHASSIS\n \
             SG_ SigmaMassThirdRowLeft : 8|8@1+ (0.5,0) [0|100] \"kg\" CHASSIS\n\
             BO_ 1710 OTHER_Thing: 8 VIPE\n SG_ Foo : 0|8@1+ (1,0) [0|0] \"\" CHASSIS\n",
            include_str!("../../../dbc/inertiad.dbc")
                .split("\nCM_ ")
                .next()
                .unwrap()
        );
        let d = db(&text);
        let mut t = Tracker::new(d.clone());
        assert_eq!(t.ids().len(), 8, "VIPE_* only");
        t.frame(
            1,
            &frame(
                &d,
                "VIPE_Occupancy2",
                &[("MassThirdRowLeft", 31.0), ("SigmaMassThirdRowLeft", 4.5)],
            ),
        );
        let v: serde_json::Value = serde_json::from_str(&t.json("log", None)).unwrap();
        assert_eq!(v["seats"]["MassThirdRowLeft"], 31);
        assert_eq!(v["sigma"]["MassThirdRowLeft"], 4.5);
        assert!(v["seats"].get("SigmaMassThirdRowLeft").is_none());
        let text = t.lines("log", None, "").join("\n");
        assert!(
            text.contains("VIPE_Occupancy2 0x6A5") && text.contains("31 kg  ± 4.5 kg"),
            "{text}"
        );
    }
}
