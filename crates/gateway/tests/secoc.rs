//! SecOC on the gateway's inputs (docs/e2e.md): a secured message's frames
//! are verified before their E2E check and their decoding, with the key and
//! the trip counter the shell passes in; a frame that fails is not used and
//! is counted by kind.
//!
//! The vehicle is the reference one standing with configuration D
//! (`inertiad static --disp 12.17 8.33 6.34 2.92`), its suspension message
//! carried in a 16-byte CAN FD frame of a test-local DBC (the reference
//! DBC's 8 bytes, then a generic SecOC trailer: 8 bits of a 32-bit
//! freshness value and a 56-bit authenticator) and its seat-belt message in
//! Toyota's layout (the reference 8-byte frame: its first 4 bytes are the
//! authentic payload). The secured frames are made here with the codec's
//! `SecOc::protect`, whose PDUs tests/e2e_cantools.rs checks against
//! cantools' `apply_authenticator`.

#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_possible_truncation,
    clippy::float_cmp
)]

use inertiad_can::codec::Database;
use inertiad_can::e2e::secoc::{SecOc, SecOcConfig, ToyotaFreshness};
use inertiad_can::frame::CanFrame;
use inertiad_config::{Config, SecOcInputConfig, SecOcLayout};
use inertiad_estimator::estimate::{Estimate, EstimateState, StateReason};
use inertiad_estimator::input::{InputRole, Sample, SensorReading, Switches, VehicleStatus};
use inertiad_gateway::mapping::InputMap;
use inertiad_gateway::{Gateway, GatewayError, Output, SecOcKeys};
use inertiad_testkit::{input_dbc_text, output_dbc_text};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;
const D_MM: [f64; 4] = [12.17, 8.33, 6.34, 2.92];
const KEY: [u8; 16] = *b"inertiad-test-k1";
const SUSPENSION: u32 = 0x200;
const BELTS: u32 = 0x320;
const TRIP: u16 = 7;

/// The reference input DBC with the suspension message in a 16-byte CAN FD
/// frame: its 8 bytes as before, then 8 bytes of SecOC trailer.
fn secured_input_db() -> Database {
    let text = input_dbc_text()
        .replace(
            "BO_ 512 SUSP_Displacement: 8 CHASSIS",
            "BO_ 512 SUSP_Displacement: 16 CHASSIS",
        )
        .replace(
            "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;",
            "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;\nBA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"StandardCAN_FD\",\"ExtendedCAN_FD\";",
        )
        .replace(
            "BA_ \"GenMsgCycleTime\" BO_ 512 10;",
            "BA_ \"GenMsgCycleTime\" BO_ 512 10;\nBA_ \"VFrameFormat\" BO_ 512 14;",
        );
    Database::from_dbc_str(&text, "secured_vehicle.dbc").unwrap()
}

fn output_db() -> Database {
    Database::from_dbc_str(&output_dbc_text(), "inertiad.dbc").unwrap()
}

fn generic_secoc() -> SecOcInputConfig {
    SecOcInputConfig {
        layout: SecOcLayout::Generic,
        payload_bytes: Some(8),
        freshness_bits: Some(32),
        freshness_tx_bits: Some(8),
        mac_bits: Some(56),
        ..SecOcInputConfig::toyota()
    }
}

/// The reference configuration with the suspension secured (generic) and
/// the belts (Toyota).
fn secured_config() -> Config {
    Config::reference()
        .modified(|c| {
            c.can.suspension.secoc = Some(generic_secoc());
            c.can.seat_belts.as_mut().unwrap().secoc = Some(SecOcInputConfig::toyota());
        })
        .unwrap()
}

fn keys(trip: u16) -> SecOcKeys {
    let mut k = SecOcKeys::new(trip);
    k.insert("inertiad-secoc-key", KEY);
    k
}

fn secured_gateway(trip: u16) -> Gateway {
    let mut gw = Gateway::new(
        &secured_config(),
        secured_input_db(),
        output_db(),
        ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    gw.set_secoc_keys(&keys(trip)).unwrap();
    gw
}

/// The standing vehicle's readings from `from` to `to` (ns after T0): the
/// suspension and accelerations every 10 ms, status and belts every 100 ms.
fn standing(from: u64, to: u64) -> Vec<(u64, SensorReading)> {
    let mut out = Vec::new();
    let mut t = from;
    while t < to {
        let k = t / (10 * MS);
        let reading = |sample| SensorReading {
            sample,
            alive_counter: Some(k),
        };
        out.push((
            T0 + t,
            reading(Sample::Suspension {
                compression_m: D_MM.map(|v| v * 1e-3),
            }),
        ));
        out.push((
            T0 + t + 3 * MS,
            reading(Sample::Acceleration {
                specific_force_mps2: [0.0, 0.0, 9.806_65],
            }),
        ));
        if t.is_multiple_of(100 * MS) {
            let slow = |sample| SensorReading {
                sample,
                alive_counter: Some(t / (100 * MS)),
            };
            out.push((
                T0 + t + 7 * MS,
                slow(Sample::VehicleStatus(VehicleStatus::new(0.0, false))),
            ));
            out.push((T0 + t + 8 * MS, slow(Sample::SeatBelts(Switches::new(5)))));
        }
        t += 10 * MS;
    }
    out
}

/// The senders of the two secured messages: each counts its freshness from
/// the trip's first value, one step a frame (Toyota's message counter
/// carrying into the reset counter).
struct Senders {
    suspension: SecOc,
    belts: SecOc,
    trip: u16,
    suspension_sent: u64,
    belts_sent: u64,
}

impl Senders {
    fn new(trip: u16) -> Self {
        Self {
            suspension: SecOc::new(generic_secoc().secoc_config(SUSPENSION).unwrap(), &KEY)
                .unwrap(),
            belts: SecOc::new(SecOcConfig::toyota(BELTS as u16), &KEY).unwrap(),
            trip,
            suspension_sent: 0,
            belts_sent: 0,
        }
    }

    /// `frame` with its SecOC trailer, when its message is secured.
    fn secure(&mut self, frame: &CanFrame) -> CanFrame {
        let (secoc, freshness) = match frame.id {
            SUSPENSION => {
                let c = generic_secoc();
                let first = c.first_freshness(self.suspension.config(), self.trip);
                self.suspension_sent += 1;
                (&self.suspension, first + self.suspension_sent - 1)
            }
            BELTS => {
                let k = self.belts_sent;
                self.belts_sent += 1;
                let fv = ToyotaFreshness {
                    trip: self.trip,
                    reset: (k / 256) as u32,
                    message: (k % 256) as u8,
                };
                (&self.belts, fv.value())
            }
            _ => return *frame,
        };
        let mut data = frame.data().to_vec();
        let len = secoc.config().payload_len;
        let payload = data[..len].to_vec();
        secoc.protect(&payload, freshness, &mut data).unwrap();
        CanFrame::new(frame.id, frame.extended, &data, frame.kind).unwrap()
    }
}

/// The standing vehicle's frames from `from` to `to`, secured by `senders`.
fn secured_frames(senders: &mut Senders, from: u64, to: u64) -> Vec<(u64, CanFrame)> {
    let mut map = InputMap::new(&secured_config(), secured_input_db()).unwrap();
    standing(from, to)
        .iter()
        .map(|(t, r)| {
            let (frame, _) = map.encode(r).unwrap().unwrap();
            (*t, senders.secure(&frame))
        })
        .collect()
}

fn run(gw: &mut Gateway, frames: &[(u64, CanFrame)]) -> Vec<Estimate> {
    let mut out = Vec::new();
    for (t, f) in frames {
        gw.handle_frame(*t, f);
        while let Some(o) = gw.poll_output() {
            if let Output::Estimate(e) = o {
                out.push(e);
            }
        }
    }
    out
}

/// The same vehicle without SecOC: the reference configuration and DBC.
fn unsecured_estimates(to: u64) -> (Vec<Estimate>, inertiad_gateway::Counters) {
    let (i, o) = inertiad_testkit::reference_dbs();
    let config = Config::reference();
    let mut map = InputMap::new(&config, i.clone()).unwrap();
    let frames: Vec<_> = standing(0, to)
        .iter()
        .map(|(t, r)| (*t, map.encode(r).unwrap().unwrap().0))
        .collect();
    let mut gw = Gateway::new(&config, i, o, ChaCha8Rng::seed_from_u64(1)).unwrap();
    (run(&mut gw, &frames), gw.counters())
}

/// Every genuine secured frame is verified and used: the estimates are, to
/// the bit, those of the same drive without SecOC.
#[test]
fn genuine_secured_frames_are_all_used_and_give_the_unsecured_estimates() {
    let mut senders = Senders::new(TRIP);
    // 40 s: the belts' message counter wraps into the reset counter once.
    let frames = secured_frames(&mut senders, 0, 40 * S);
    assert!(senders.belts_sent > 256);
    let mut gw = secured_gateway(TRIP);
    let got = run(&mut gw, &frames);
    let c = gw.counters();
    assert_eq!(c.secoc_failed(), 0, "{c:?}");
    let (expected, unsecured) = unsecured_estimates(40 * S);
    assert_eq!(c.decoded, unsecured.decoded);
    assert_eq!(got.len(), expected.len());
    for (g, e) in got.iter().zip(&expected) {
        assert_eq!((g.state, g.reason), (e.state, e.reason));
        assert_eq!(g.vehicle_mass_kg, e.vehicle_mass_kg);
    }
    assert_eq!(got.last().unwrap().state, EstimateState::Valid);
}

/// A seeded flood of forged frames on both secured identifiers, three
/// after every genuine suspension frame: random payloads with a correct
/// E2E header (so that only SecOC can tell), random freshness bits and
/// random authenticators. Not one is accepted (0 of N); the estimate stays
/// within 3 sigma of the settled one while the state is DEGRADED
/// (`secoc_failed`), and it is VALID again once the flood stops.
#[test]
fn a_seeded_flood_of_forged_frames_is_never_accepted() {
    let mut senders = Senders::new(TRIP);
    let mut gw = secured_gateway(TRIP);
    let before = run(&mut gw, &secured_frames(&mut senders, 0, 40 * S));
    let settled = before.last().unwrap().clone();
    assert_eq!(settled.state, EstimateState::Valid);
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let mut map = InputMap::new(&secured_config(), secured_input_db()).unwrap();
    let mut forged = 0u64;
    let mut flood = Vec::new();
    for (t, f) in secured_frames(&mut senders, 40 * S, 50 * S) {
        flood.push((t, f));
        if f.id != SUSPENSION {
            continue;
        }
        for k in 1..4u64 {
            // A large load, E2E-protected with the counter of the frame
            // before, then a random trailer (and for the belts, random
            // switches).
            let belts = k == 3;
            let sample = if belts {
                let mut s = Switches::new(5);
                for seat in 0..5 {
                    s.set(seat, rng.next_u32() & 1 == 1);
                }
                Sample::SeatBelts(s)
            } else {
                let mut c = [0.0; 4];
                for x in &mut c {
                    *x = f64::from(rng.next_u32() % 100_000) * 1e-6;
                }
                Sample::Suspension { compression_m: c }
            };
            let (frame, _) = map
                .encode(&SensorReading {
                    sample,
                    alive_counter: Some(u64::from(rng.next_u32() % 16)),
                })
                .unwrap()
                .unwrap();
            let mut data = frame.data().to_vec();
            let from = if belts { 4 } else { 8 };
            rng.fill_bytes(&mut data[from..]);
            forged += 1;
            flood.push((
                t + k * MS / 2,
                CanFrame::new(frame.id, false, &data, frame.kind).unwrap(),
            ));
        }
    }
    let decoded_before = gw.counters().decoded;
    let before_verified = gw.counters().secoc_verified;
    let genuine_secured = flood
        .iter()
        .filter(|(_, f)| [SUSPENSION, BELTS].contains(&f.id))
        .count() as u64
        - forged;
    let during = run(&mut gw, &flood);
    let c = gw.counters();
    let genuine = (flood.len() as u64) - forged;
    assert!(forged >= 2_900, "{forged} forged frames");
    assert_eq!(c.secoc_failed(), forged, "0 of {forged} accepted: {c:?}");
    assert_eq!(c.secoc_verified, before_verified + genuine_secured, "{c:?}");
    assert_eq!(c.decoded - decoded_before, genuine);
    assert_eq!(c.secoc_failing, 2, "both messages went failing once");
    // What their SecOC DTCs (U1100-83, U1103-83) test; the acceleration
    // has no SecOC, so its DTC's test is never completed.
    let p = gw.input_protection();
    assert_eq!(p[InputRole::Suspension].unwrap().secoc_failed, Some(true));
    assert_eq!(p[InputRole::SeatBelts].unwrap().secoc_failed, Some(true));
    assert_eq!(p[InputRole::Acceleration].unwrap().secoc_failed, None);
    assert_eq!(c.e2e_crc + c.e2e_wrong_sequence + c.e2e_repeated, 0);
    assert!(
        during[2..]
            .iter()
            .all(|e| e.state == EstimateState::Degraded
                && e.reason == Some(StateReason::SecOcFailed)),
        "{:?}",
        during
            .iter()
            .map(|e| (e.state, e.reason))
            .collect::<Vec<_>>()
    );
    for e in &during {
        assert!(
            (e.vehicle_mass_kg - settled.vehicle_mass_kg).abs() <= 3.0 * settled.sigma.vehicle_mass,
            "{} vs {} ± {}",
            e.vehicle_mass_kg,
            settled.vehicle_mass_kg,
            settled.sigma.vehicle_mass
        );
    }
    let after = run(&mut gw, &secured_frames(&mut senders, 50 * S, 60 * S));
    assert_eq!(after.last().unwrap().state, EstimateState::Valid);
}

/// A capture of the first 10 s played again later in the same trip is
/// rejected frame by frame (its freshness is old), and so is it in the next
/// trip by a restarted receiver; the genuine frames meanwhile are used.
#[test]
fn a_replayed_capture_is_rejected_in_its_trip_and_the_next() {
    let mut senders = Senders::new(TRIP);
    let capture = secured_frames(&mut senders, 0, 10 * S);
    let secured = capture
        .iter()
        .filter(|(_, f)| [SUSPENSION, BELTS].contains(&f.id))
        .count() as u64;
    let mut gw = secured_gateway(TRIP);
    run(&mut gw, &capture);
    let live = secured_frames(&mut senders, 10 * S, 20 * S);
    run(&mut gw, &live);
    assert_eq!(gw.counters().secoc_failed(), 0);
    // The last two frames of each secured message again, at once: their
    // authenticators match freshness values already accepted.
    let last: Vec<_> = [SUSPENSION, BELTS]
        .iter()
        .flat_map(|id| live.iter().filter(|(_, f)| f.id == *id).rev().take(2))
        .map(|(_, f)| (T0 + 20 * S, *f))
        .collect();
    run(&mut gw, &last);
    assert_eq!(gw.counters().secoc_replayed, 4, "{:?}", gw.counters());
    // The capture again, restamped after the live frames: too old to be
    // told from a forgery, none is used.
    let replayed: Vec<_> = capture.iter().map(|(t, f)| (t + 20 * S, *f)).collect();
    let decoded = gw.counters().decoded;
    run(&mut gw, &replayed);
    let c = gw.counters();
    assert_eq!(c.secoc_failed(), secured + 4, "{c:?}");
    // The unsecured frames are the E2E check's (their old counters cost a
    // frame or two).
    assert!(c.decoded - decoded <= replayed.len() as u64 - secured);
    // A receiver in the next trip.
    let mut next = secured_gateway(TRIP + 1);
    run(&mut next, &replayed);
    let c = next.counters();
    assert_eq!(c.secoc_failed(), secured, "{c:?}");
    // The next trip's own frames are fresh.
    let mut fresh = Senders::new(TRIP + 1);
    let frames = secured_frames(&mut fresh, 30 * S, 32 * S);
    let before = next.counters().decoded;
    run(&mut next, &frames);
    assert_eq!(next.counters().secoc_failed(), secured);
    assert!(next.counters().decoded - before >= frames.len() as u64 - 8);
}

/// The wrong key: every secured frame fails its authenticator; without a
/// key every secured frame is dropped; a key that is missing is an error
/// naming the input.
#[test]
fn without_the_right_key_no_secured_frame_is_used() {
    let frames = secured_frames(&mut Senders::new(TRIP), 0, 2 * S);
    let secured = frames
        .iter()
        .filter(|(_, f)| [SUSPENSION, BELTS].contains(&f.id))
        .count() as u64;
    let config = secured_config();
    let mut wrong = Gateway::new(
        &config,
        secured_input_db(),
        output_db(),
        ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    let mut k = SecOcKeys::new(TRIP);
    k.insert("inertiad-secoc-key", *b"not-the-right-k!");
    wrong.set_secoc_keys(&k).unwrap();
    run(&mut wrong, &frames);
    // Mismatches, and once the senders have left the receivers' window
    // behind, freshness values outside it.
    assert!(wrong.counters().secoc_mac >= 2);
    assert_eq!(wrong.counters().secoc_failed(), secured);
    let unsecured_decoded = frames.len() as u64 - secured;
    assert!(wrong.counters().decoded <= unsecured_decoded);
    let mut none = Gateway::new(
        &config,
        secured_input_db(),
        output_db(),
        ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    let err = none.set_secoc_keys(&SecOcKeys::new(TRIP)).unwrap_err();
    assert!(
        matches!(&err, GatewayError::MissingSecOcKey { key, name }
            if key == "can.suspension.secoc.key" && name == "inertiad-secoc-key"),
        "{err}"
    );
    run(&mut none, &frames);
    assert_eq!(none.counters().secoc_no_key, secured);
    assert_eq!(none.counters().decoded, wrong.counters().decoded);
    // The keys are never printed.
    assert!(!format!("{k:?}").contains("not-the-right"));
}

/// A secured PDU longer than its DBC message is refused when the map is
/// built, naming the message and the key.
#[test]
fn a_secured_pdu_that_does_not_fit_its_message_is_refused() {
    let config = Config::reference()
        .modified(|c| c.can.suspension.secoc = Some(generic_secoc()))
        .unwrap();
    let err = InputMap::new(&config, inertiad_testkit::reference_dbs().0).unwrap_err();
    assert_eq!(
        err.to_string(),
        "reference_vehicle.dbc: message `SUSP_Displacement`: the secured PDU has 16 bytes, \
         the message 8 (can.suspension.secoc.layout)"
    );
}

/// A receiver that never verifies a frame (the wrong key for the belts,
/// the other inputs unsecured and fine) says so: after 8 failures in a row
/// the estimate is DEGRADED with `secoc_failed`, not VALID on the other
/// inputs as if the belts were merely absent.
#[test]
fn a_secured_input_that_never_verifies_degrades_the_estimate() {
    let config = Config::reference()
        .modified(|c| c.can.seat_belts.as_mut().unwrap().secoc = Some(SecOcInputConfig::toyota()))
        .unwrap();
    let (i, o) = inertiad_testkit::reference_dbs();
    let mut map = InputMap::new(&config, i.clone()).unwrap();
    let belts = SecOc::new(SecOcConfig::toyota(BELTS as u16), b"the-senders-key!").unwrap();
    let mut k = 0u64;
    let frames: Vec<_> = standing(0, 40 * S)
        .iter()
        .map(|(t, r)| {
            let (mut f, _) = map.encode(r).unwrap().unwrap();
            if f.id == BELTS {
                let mut data = f.data().to_vec();
                let payload = data[..4].to_vec();
                let fv = ToyotaFreshness {
                    trip: TRIP,
                    reset: (k / 256) as u32,
                    message: (k % 256) as u8,
                };
                belts.protect(&payload, fv.value(), &mut data).unwrap();
                k += 1;
                f = CanFrame::classic(f.id, false, &data).unwrap();
            }
            (*t, f)
        })
        .collect();
    let mut gw = Gateway::new(&config, i, o, ChaCha8Rng::seed_from_u64(1)).unwrap();
    gw.set_secoc_keys(&keys(TRIP)).unwrap();
    let got = run(&mut gw, &frames);
    let c = gw.counters();
    assert_eq!((c.secoc_verified, c.secoc_failing), (0, 1), "{c:?}");
    let last = got.last().unwrap();
    assert_eq!(
        (last.state, last.reason),
        (EstimateState::Degraded, Some(StateReason::SecOcFailed))
    );
    // The same frames with the sender's key: VALID.
    let mut right = SecOcKeys::new(TRIP);
    right.insert("inertiad-secoc-key", *b"the-senders-key!");
    let (i, o) = inertiad_testkit::reference_dbs();
    let mut gw = Gateway::new(&config, i, o, ChaCha8Rng::seed_from_u64(1)).unwrap();
    gw.set_secoc_keys(&right).unwrap();
    let got = run(&mut gw, &frames);
    assert_eq!(gw.counters().secoc_failed(), 0);
    assert_eq!(got.last().unwrap().state, EstimateState::Valid);
}

/// Toyota's synchronisation messages for `(trip, reset)` pairs, made by
/// the codec's `ToyotaSync` (tests/e2e_cantools.rs checks them against
/// opendbc's `build_sync_mac` written with Python's cryptography).
fn sync_frames(key: &[u8; 16], counters: &[(u16, u32)]) -> Vec<[u8; 8]> {
    let sync = inertiad_can::e2e::secoc::ToyotaSync::new(0x0F, key);
    counters
        .iter()
        .map(|&(trip, reset)| {
            sync.frame(inertiad_can::e2e::secoc::SyncCounters { trip, reset })
                .unwrap()
        })
        .collect()
}

/// The belts' frames from `from` to `to` (ns after T0), secured in
/// Toyota's layout at trip and reset counters `(trip, reset)` from message
/// counter 0, as a sender does after a synchronisation message; the other
/// inputs as they are.
fn belts_at(config: &Config, from: u64, to: u64, trip: u16, reset: u32) -> Vec<(u64, CanFrame)> {
    let (i, _) = inertiad_testkit::reference_dbs();
    let mut map = InputMap::new(config, i).unwrap();
    let belts = SecOc::new(SecOcConfig::toyota(BELTS as u16), &KEY).unwrap();
    let mut k = 0u64;
    standing(from, to)
        .iter()
        .map(|(t, r)| {
            let (mut f, _) = map.encode(r).unwrap().unwrap();
            if f.id == BELTS {
                let mut data = f.data().to_vec();
                let payload = data[..4].to_vec();
                let fv = ToyotaFreshness {
                    trip,
                    reset,
                    message: (k % 256) as u8,
                };
                belts.protect(&payload, fv.value(), &mut data).unwrap();
                k += 1;
                f = CanFrame::classic(f.id, false, &data).unwrap();
            }
            (*t, f)
        })
        .collect()
}

/// The synchronisation message (`[can.secoc_sync]`, Toyota's layout on ID
/// 0x0F): a verified one moves the
/// Toyota-secured belts to its trip and reset counters, so the sender's
/// frames after its reset verify where, without it, every one is outside
/// the window; a new trip is learnt from the bus the same way. A forged
/// one (one bit flipped) and a replayed older one change nothing, and the
/// old counters' frames stay refused after it.
#[test]
fn a_verified_sync_message_moves_the_freshness_and_a_forged_or_replayed_one_does_not() {
    let config = Config::reference()
        .modified(|c| {
            c.can.seat_belts.as_mut().unwrap().secoc = Some(SecOcInputConfig::toyota());
            c.can.secoc_sync = Some(inertiad_config::SecOcSyncConfig::toyota());
        })
        .unwrap();
    let syncs = sync_frames(&KEY, &[(TRIP, 5), (TRIP + 2, 0)]);
    let sync = |t: u64, data: &[u8; 8]| (T0 + t, CanFrame::classic(0x0F, false, data).unwrap());
    let gateway = || {
        let (i, o) = inertiad_testkit::reference_dbs();
        let mut gw = Gateway::new(&config, i, o, ChaCha8Rng::seed_from_u64(1)).unwrap();
        gw.set_secoc_keys(&keys(TRIP)).unwrap();
        gw
    };
    let mut gw = gateway();
    assert!(gw.input_ids().contains(&(0x0F, false)), "the kernel filter");
    // The trip's start: the belts verify from (TRIP, 0, 0).
    run(&mut gw, &belts_at(&config, 0, 10 * S, TRIP, 0));
    let c = gw.counters();
    assert_eq!((c.secoc_verified, c.secoc_failed()), (100, 0), "{c:?}");
    // The sender resets: a sync message with reset counter 5, then its
    // frames from message counter 0.
    let after_reset = belts_at(&config, 10 * S, 20 * S, TRIP, 5);
    let mut control = gateway();
    run(&mut control, &belts_at(&config, 0, 10 * S, TRIP, 0));
    run(&mut control, &after_reset);
    let c = control.counters();
    assert_eq!(
        (c.secoc_verified, c.secoc_failed()),
        (100, 100),
        "without the sync message not one frame of the reset sender verifies: {c:?}"
    );
    run(&mut gw, &[sync(10 * S - MS, &syncs[0])]);
    let got = run(&mut gw, &after_reset);
    let c = gw.counters();
    assert_eq!(
        (c.secoc_sync, c.secoc_verified, c.secoc_failed()),
        (1, 200, 0),
        "{c:?}"
    );
    assert_eq!(got.last().unwrap().state, EstimateState::Valid);
    // The same message again (the sender repeats it) is verified and
    // changes nothing; a forged one is refused.
    let mut forged = syncs[1];
    forged[7] ^= 0x01;
    run(
        &mut gw,
        &[sync(20 * S, &syncs[0]), sync(20 * S + MS, &forged)],
    );
    let c = gw.counters();
    assert_eq!((c.secoc_sync, c.secoc_sync_failed), (2, 1), "{c:?}");
    // A new trip learnt from the bus: trip + 2 and its frames.
    run(&mut gw, &[sync(20 * S + 2 * MS, &syncs[1])]);
    run(&mut gw, &belts_at(&config, 21 * S, 30 * S, TRIP + 2, 0));
    let c = gw.counters();
    assert_eq!(
        (c.secoc_sync, c.secoc_verified, c.secoc_failed()),
        (3, 290, 0),
        "{c:?}"
    );
    // The old sync message replayed: stale, and the old trip's frames
    // stay refused.
    run(&mut gw, &[sync(30 * S, &syncs[0])]);
    run(&mut gw, &belts_at(&config, 31 * S, 33 * S, TRIP, 5));
    let c = gw.counters();
    assert_eq!(c.secoc_sync_stale, 1, "{c:?}");
    assert_eq!((c.secoc_verified, c.secoc_failed()), (290, 20), "{c:?}");
}
