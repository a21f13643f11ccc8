//! The sans-IO gateway's API, driven directly: frames in, step to
//! `poll_timeout`, frames and estimates out; its unit table and its errors;
//! the bounds on time; messages with many signals.
//!
//! Frames are those of the reference vehicle standing with configuration D
//! (`inertiad static --disp 12.17 8.33 6.34 2.92`): `SUSP_Displacement` and
//! `IMU_Accel` every 10 ms, `VEH_Status` every 100 ms, encoded through the
//! codec's input map.

// Tests and benchmarks read and write their own files and print what they
// measure (clippy.toml keeps that out of the core); their casts are on small
// known values.
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_sign_loss,
    clippy::float_cmp
)]

use inertiad_can::codec::Database;
use inertiad_can::frame::CanFrame;
use inertiad_config::Config;
use inertiad_estimator::estimate::{Estimate, EstimateState, StateReason};
use inertiad_estimator::input::{InputRole, Sample, SensorReading, VehicleStatus};
use inertiad_gateway::mapping::{InputMap, MappingError, Rejection};
use inertiad_gateway::{Gateway, GatewayError, InputProtection, MAX_CATCH_UP_UPDATES, Output};
use inertiad_testkit::reference_dbs;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;
/// `VIPE_Mass` .. `VIPE_SeatSigma`, in broadcast order.
const VIPE_IDS: [u32; 7] = [0x6A0, 0x6A1, 0x6A2, 0x6A3, 0x6A4, 0x6A6, 0x6A7];
/// Frames an update.
const PER_UPDATE: usize = VIPE_IDS.len();
/// Configuration D at rest, mm.
const D_MM: [f64; 4] = [12.17, 8.33, 6.34, 2.92];

fn db(text: &str, name: &str) -> Database {
    Database::from_dbc_str(text, name).unwrap()
}

fn gateway_with(config: &Config, input: Database, output: Database) -> Gateway {
    Gateway::new(config, input, output, ChaCha8Rng::seed_from_u64(1)).unwrap()
}

fn gateway() -> Gateway {
    let (i, o) = reference_dbs();
    gateway_with(&Config::reference(), i, o)
}

/// The readings of the standing vehicle from `from` to `to` (ns after T0),
/// stamped; counters count from `from / 10 ms`.
fn standing(from: u64, to: u64) -> Vec<(u64, SensorReading)> {
    let mut out = Vec::new();
    let mut t = from;
    while t < to {
        let k = t / (10 * MS);
        out.push((
            T0 + t,
            SensorReading {
                sample: Sample::Suspension {
                    compression_m: D_MM.map(|v| v * 1e-3),
                },
                alive_counter: Some(k),
            },
        ));
        out.push((
            T0 + t + 3 * MS,
            SensorReading {
                sample: Sample::Acceleration {
                    specific_force_mps2: [0.0, 0.0, 9.806_65],
                },
                alive_counter: Some(k),
            },
        ));
        if t.is_multiple_of(100 * MS) {
            out.push((
                T0 + t + 7 * MS,
                SensorReading {
                    sample: Sample::VehicleStatus(VehicleStatus::new(0.0, false)),
                    alive_counter: Some(t / (100 * MS)),
                },
            ));
        }
        t += 10 * MS;
    }
    out
}

fn frames(map: &mut InputMap, readings: &[(u64, SensorReading)]) -> Vec<(u64, CanFrame)> {
    readings
        .iter()
        .map(|(t, r)| (*t, map.encode(r).unwrap().expect("mapped role").0))
        .collect()
}

fn reference_frames(from: u64, to: u64) -> Vec<(u64, CanFrame)> {
    let mut map = InputMap::new(&Config::reference(), reference_dbs().0).unwrap();
    frames(&mut map, &standing(from, to))
}

/// Every output the gateway has for `frames`, in order.
fn run(gw: &mut Gateway, frames: &[(u64, CanFrame)]) -> Vec<Output> {
    let mut out = Vec::new();
    for (t, f) in frames {
        gw.handle_frame(*t, f);
        while let Some(o) = gw.poll_output() {
            out.push(o);
        }
    }
    out
}

fn estimates(outputs: &[Output]) -> Vec<Estimate> {
    outputs
        .iter()
        .filter_map(|o| match o {
            Output::Estimate(e) => Some(e.clone()),
            Output::Frame(_) => None,
        })
        .collect()
}

#[test]
fn each_update_is_its_seven_frames_then_its_estimate_on_a_grid_from_the_first_frame() {
    let mut gw = gateway();
    assert_eq!(
        gw.poll_timeout(),
        None,
        "no schedule before the first frame"
    );
    let frames = reference_frames(0, 2 * S);
    gw.handle_frame(frames[0].0, &frames[0].1);
    assert_eq!(gw.poll_output(), None);
    assert_eq!(gw.poll_timeout(), Some(T0 + 100 * MS));
    let outputs = run(&mut gw, &frames[1..]);
    // Frames up to 1.997 s: updates at 0.1 .. 1.9 s.
    assert_eq!(outputs.len(), 19 * (PER_UPDATE + 1));
    let (out_db, mass) = {
        let d = reference_dbs().1;
        let m = d.message_by_name("VIPE_Mass").unwrap().clone();
        (d, m)
    };
    for (k, update) in outputs.chunks(PER_UPDATE + 1).enumerate() {
        let due = T0 + (k as u64 + 1) * 100 * MS;
        let Output::Estimate(e) = &update[PER_UPDATE] else {
            panic!("update {k} ends with its estimate");
        };
        assert_eq!(e.t_s, Some(due as f64 * 1e-9));
        let sent: Vec<_> = update[..PER_UPDATE]
            .iter()
            .map(|o| match o {
                Output::Frame(f) => *f,
                Output::Estimate(_) => panic!("frames first"),
            })
            .collect();
        assert!(sent.iter().all(|f| f.t_ns == due));
        let ids: Vec<u32> = sent.iter().map(|f| f.value.id).collect();
        assert_eq!(ids, VIPE_IDS);
        // VIPE_Mass carries the estimate at 0.1 kg, its state, and the update
        // count modulo 16 (the counter is 4 bits wide).
        let mut v = vec![0.0; mass.signals().len()];
        mass.decode_into(sent[0].value.data(), &mut v).unwrap();
        let get = |name| v[mass.signal_index(name).unwrap()];
        assert!((get("VehicleMass") - e.vehicle_mass_kg).abs() <= 0.05 + 1e-9);
        assert_eq!(get("EstimateState"), f64::from(e.state.code()));
        assert_eq!(get("HeightState"), f64::from(e.height_state.code()));
        assert_eq!(get("AliveCounter"), (k % 16) as f64);
        // No fuel point in the reference configuration: NotAvailable.
        assert_eq!(get("FuelMass"), 409.5);
        for f in &sent {
            // Every frame carries the same counter and a Profile 2 CRC
            // (checked against cantools in tests/e2e_cantools.rs).
            let m = out_db.message(f.value.id, false).unwrap();
            let profile = inertiad_gateway::protection::output_profile(m).unwrap();
            let mut state = inertiad_can::e2e::CounterState::default();
            assert_ne!(
                profile.check(Some(f.value.data()), &mut state),
                inertiad_can::e2e::CheckStatus::WrongCrc
            );
            assert_eq!(f.value.data()[1] & 0x0F, (k % 16) as u8);
            let mut bad = f.value.data().to_vec();
            bad[3] ^= 0x10;
            let mut fresh = inertiad_can::e2e::CounterState::default();
            assert_eq!(
                profile.check(Some(&bad), &mut fresh),
                inertiad_can::e2e::CheckStatus::WrongCrc
            );
        }
    }
    assert_eq!(gw.poll_timeout(), Some(T0 + 2 * S));
    // With no frame, the timeout runs the update.
    gw.handle_timeout(T0 + 2 * S);
    let next: Vec<_> = std::iter::from_fn(|| gw.poll_output()).collect();
    assert_eq!(next.len(), PER_UPDATE + 1);
    assert_eq!(gw.counters().transmitted, 20 * PER_UPDATE as u64);
}

/// The unit table: each DBC unit of a role is converted to SI by its exact
/// factor (mm 1e-3, cm 1e-2, m 1; g 9.80665 m/s²; km/h 1/3.6, m/s 1, mph
/// 0.44704 m/s), checked on one raw value each against the hand product
/// (1e-12 relative).
#[test]
fn dbc_units_are_converted_to_si_by_the_unit_table() {
    let cases: [(&str, &str, &str, f64); 8] = [
        ("SuspDispFL", "\"mm\"", "\"mm\"", 1e-3),
        ("SuspDispFL", "\"mm\"", "\"cm\"", 1e-2),
        ("SuspDispFL", "\"mm\"", "\"m\"", 1.0),
        ("AccelLong", "\"m/s^2\"", "\"g\"", 9.806_65),
        ("AccelLong", "\"m/s^2\"", "\"m/s2\"", 1.0),
        ("VehSpeed", "\"km/h\"", "\"km/h\"", 1.0 / 3.6),
        ("VehSpeed", "\"km/h\"", "\"m/s\"", 1.0),
        ("VehSpeed", "\"km/h\"", "\"mph\"", 0.447_04),
    ];
    let config = Config::reference();
    for (signal, from, to, factor) in cases {
        // Replace the unit on this signal's line only.
        let text: String = inertiad_testkit::input_dbc_text()
            .lines()
            .map(|l| {
                let line = if l.contains(&format!("SG_ {signal} ")) {
                    l.replace(from, to)
                } else {
                    l.to_owned()
                };
                line + "\n"
            })
            .collect();
        let input = db(&text, "units.dbc");
        let message = input
            .messages()
            .iter()
            .find(|m| m.signal(signal).is_some())
            .unwrap()
            .clone();
        let mut map = InputMap::new(&config, input).unwrap();
        // Every signal of the message at 1000 × its factor (DBC units).
        let values: Vec<f64> = message
            .signals()
            .iter()
            .map(|s| s.factor() * 1000.0)
            .collect();
        let (frame, _) = message.encode_frame(&values).unwrap();
        let reading = map.decode(&frame).unwrap();
        let dbc_value = message.signal(signal).unwrap().factor() * 1000.0;
        let si = match reading.sample {
            Sample::Suspension { compression_m } => compression_m[0],
            Sample::Acceleration {
                specific_force_mps2,
            } => specific_force_mps2[0],
            Sample::VehicleStatus(v) => v.speed_mps,
            Sample::SeatBelts(_) => unreachable!(),
        };
        let expected = dbc_value * factor;
        assert!(
            ((si - expected) / expected).abs() < 1e-12,
            "{signal} in {to}: {si} vs {expected}"
        );
    }
}

/// The configuration's scale and offset follow the unit conversion: a
/// sensor mounted upside down (scale −1) with a 2 mm zero offset reads
/// SI = −(DBC mm × 1e-3) + 0.002.
#[test]
fn scale_and_offset_map_a_sensors_sign_and_zero() {
    let config = Config::reference()
        .modified(|c| {
            c.can.suspension.scale[1] = -1.0;
            c.can.suspension.offset_m[1] = 0.002;
        })
        .unwrap();
    let mut map = InputMap::new(&config, reference_dbs().0).unwrap();
    let mut plain = InputMap::new(&Config::reference(), reference_dbs().0).unwrap();
    let (frame, _) = plain
        .encode(&SensorReading {
            sample: Sample::Suspension {
                compression_m: [0.010, 0.005, 0.0, 0.0],
            },
            alive_counter: Some(3),
        })
        .unwrap()
        .unwrap();
    let r = map.decode(&frame).unwrap();
    let Sample::Suspension { compression_m } = r.sample else {
        panic!()
    };
    assert!((compression_m[0] - 0.010).abs() < 1e-12);
    assert!((compression_m[1] - (-0.005 + 0.002)).abs() < 1e-12);
    assert_eq!(r.alive_counter, Some(3));
}

#[test]
fn frames_the_inputs_do_not_carry_are_rejected_and_counted() {
    let mut map = InputMap::new(&Config::reference(), reference_dbs().0).unwrap();
    let unknown = CanFrame::classic(0x123, false, &[0; 8]).unwrap();
    assert_eq!(map.decode(&unknown), Err(Rejection::UnknownId));
    let short = CanFrame::classic(0x200, false, &[0; 4]).unwrap();
    assert!(matches!(map.decode(&short), Err(Rejection::WrongLength(_))));
    let remote = CanFrame::remote(0x210, false, 8).unwrap();
    assert!(matches!(map.decode(&remote), Err(Rejection::Remote(_))));

    let mut gw = gateway();
    let error = CanFrame::new(0x4, false, &[0; 8], inertiad_can::frame::FrameKind::Error).unwrap();
    for f in [unknown, short, remote, error] {
        gw.handle_frame(T0, &f);
    }
    let c = gw.counters();
    assert_eq!(
        (
            c.frames,
            c.unknown_id,
            c.wrong_length,
            c.remote,
            c.error_frames,
            c.decoded
        ),
        (4, 1, 1, 1, 1, 0)
    );
}

fn gateway_error(input: &str, output: &str, config: &Config) -> String {
    match Gateway::new(
        config,
        db(input, "in.dbc"),
        db(output, "out.dbc"),
        ChaCha8Rng::seed_from_u64(1),
    ) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("the gateway should not build"),
    }
}

/// Each fault in the DBC against the roles is an error that names the DBC,
/// the message or signal, and the configuration key that asked for it.
#[test]
fn roles_that_do_not_fit_the_dbc_are_errors_naming_the_key() {
    let input = inertiad_testkit::input_dbc_text();
    let output = inertiad_testkit::output_dbc_text();
    let reference = Config::reference();
    let e = gateway_error(
        &input.replace("IMU_Accel", "IMU_Other"),
        &output,
        &reference,
    );
    assert!(
        e.contains("no message `IMU_Accel`") && e.contains("can.acceleration.message"),
        "{e}"
    );
    let e = gateway_error(
        &input.replace("SuspDispRR", "SuspDispXX"),
        &output,
        &reference,
    );
    assert!(
        e.contains("no signal `SuspDispRR`") && e.contains("can.suspension.signals[3]"),
        "{e}"
    );
    let e = gateway_error(
        &input.replace("[0|655.35] \"km/h\"", "[0|655.35] \"rpm\""),
        &output,
        &reference,
    );
    assert!(
        e.contains("unit `rpm`") && e.contains("a speed") && e.contains("speed_signal"),
        "{e}"
    );
    let e = gateway_error(
        &input.replace("SuspAliveCounter : 8|4@1+", "SuspAliveCounter : 8|4@1-"),
        &output,
        &reference,
    );
    assert!(e.contains("alive counter `SuspAliveCounter`"), "{e}");
    // An E2E header whose CRC is not where Profile 2 puts it.
    let e = gateway_error(
        &input.replace("ImuCrc : 0|8@1+", "ImuCrc : 0|8@1-"),
        &output,
        &reference,
    );
    assert!(
        e.contains("`ImuCrc`") && e.contains("can.acceleration.e2e"),
        "{e}"
    );
    let e = gateway_error(
        &input,
        &output.replace(
            "SG_ Crc : 0|8@1+ (1,0) [0|255] \"\" CHASSIS\n SG_ AliveCounter : 8|4",
            "SG_ Crc : 0|8@1+ (1,0) [0|255] \"\" CHASSIS\n SG_ AliveCounter : 8|3",
        ),
        &reference,
    );
    assert!(
        e.contains("VIPE_Mass") && e.contains("AliveCounter") && e.contains("E2E Profile 2"),
        "{e}"
    );
    let e = gateway_error(
        &input,
        &output.replace("VIPE_Cog", "VIPE_Other"),
        &reference,
    );
    assert!(e.contains("no message `VIPE_Cog`"), "{e}");
    // Input and output DBC swapped.
    let e = gateway_error(&output, &input, &reference);
    assert!(e.contains("no message `SUSP_Displacement`"), "{e}");
    // A per-door switch that is not in the message.
    let doors = reference
        .modified(|c| {
            c.can.vehicle_status.doors = vec![inertiad_config::DoorConfig {
                signal: "DoorOpenXX".into(),
                serves: vec!["driver".into()],
            }];
        })
        .unwrap();
    let e = gateway_error(&input, &output, &doors);
    assert!(
        e.contains("DoorOpenXX") && e.contains("doors[0].signal"),
        "{e}"
    );
    assert!(matches!(
        Gateway::new(
            &reference,
            db(&input.replace("IMU_Accel", "IMU_Other"), "in.dbc"),
            db(&output, "out.dbc"),
            ChaCha8Rng::seed_from_u64(1)
        ),
        Err(GatewayError::Mapping(MappingError::MissingMessage { .. }))
    ));
}

#[test]
fn stamps_near_the_end_of_time_neither_overflow_nor_panic() {
    let mut gw = gateway();
    let frames = reference_frames(0, S);
    let base = u64::MAX - 250 * MS - T0;
    let late: Vec<_> = frames.iter().map(|(t, f)| (t + base, *f)).collect();
    // Frames up to u64::MAX − 250 ms + 0.997 s would overflow; feed those
    // that fit.
    let fitting: Vec<_> = late
        .into_iter()
        .filter(|(t, _)| *t >= base + T0)
        .take_while(|(t, _)| *t < u64::MAX - 10 * MS)
        .collect();
    let outputs = run(&mut gw, &fitting);
    // Updates at +100 and +200 ms; the next instant is past u64::MAX.
    assert_eq!(estimates(&outputs).len(), 2);
    assert_eq!(gw.poll_timeout(), None);
    gw.handle_timeout(u64::MAX);
    assert_eq!(gw.poll_output(), None);
}

#[test]
fn frames_stamped_before_the_last_are_dropped_and_counted() {
    let mut gw = gateway();
    let mut frames = reference_frames(0, S);
    frames.reverse();
    let outputs = run(&mut gw, &frames);
    let c = gw.counters();
    assert_eq!(c.stamp_backwards, frames.len() as u64 - 1);
    // The one frame taken is its message's first: its E2E state machine
    // leaves INIT for VALID only with a second good frame.
    assert_eq!((c.decoded, c.e2e_not_valid), (0, 1));
    assert!(outputs.is_empty());
}

#[test]
fn an_input_gap_of_minutes_gets_every_update_degraded_one_at_a_time() {
    let mut gw = gateway();
    let before = reference_frames(0, 10 * S);
    run(&mut gw, &before);
    let updates_before = gw.counters().transmitted / PER_UPDATE as u64;
    // Ten minutes of silence, then the drive goes on.
    let after = reference_frames(610 * S, 611 * S);
    gw.handle_frame(after[0].0, &after[0].1);
    // Lazily: only the first update of the gap is computed so far.
    assert_eq!(
        gw.counters().transmitted / PER_UPDATE as u64,
        updates_before + 1
    );
    let mut gap = vec![];
    while let Some(o) = gw.poll_output() {
        if let Output::Estimate(e) = o {
            gap.push(e);
        }
    }
    // Updates at 10.0 .. 610.0 s: 6001, every one of them.
    assert_eq!(gap.len(), 6001);
    assert_eq!(gw.counters().updates_skipped, 0);
    assert!(
        gap[2..].iter().all(|e| (e.state, e.reason)
            == (EstimateState::Degraded, Some(StateReason::SuspensionStale))),
        "DEGRADED throughout the gap"
    );
}

#[test]
fn a_forward_jump_beyond_the_bound_is_a_clock_step_whose_updates_are_skipped() {
    let mut gw = gateway();
    run(&mut gw, &reference_frames(0, 5 * S));
    let before = gw.counters().transmitted / PER_UPDATE as u64;
    // Two hours later (a clock step): 72,000 slots, more than the bound.
    let after = reference_frames(7205 * S, 7210 * S);
    let outputs = run(&mut gw, &after);
    let c = gw.counters();
    // Slots at 5.0, 5.1, .. 7205.0 s (the last frame before was at 4.997 s).
    let expected_skipped = (7205 * S - 5 * S) / (100 * MS) + 1;
    assert!(expected_skipped > MAX_CATCH_UP_UPDATES);
    assert_eq!(c.updates_skipped, expected_skipped);
    // Only the updates after the step are computed.
    assert_eq!(
        c.transmitted / PER_UPDATE as u64 - before,
        estimates(&outputs).len() as u64
    );
    assert!(estimates(&outputs).len() <= 50);
}

/// An input message of 72 signals and a `VIPE_Mass` of 70: the roles decode
/// and encode as with the reference DBCs, and the extra signals stay 0.
#[test]
fn messages_with_many_signals_decode_and_encode_like_the_reference() {
    let config = Config::reference();
    let wide_in = db(&inertiad_testkit::wide_input_dbc(), "wide_in.dbc");
    let wide_out = db(&inertiad_testkit::wide_output_dbc(), "wide_out.dbc");
    assert_eq!(
        wide_in
            .message_by_name("SEAT_Belts")
            .unwrap()
            .signals()
            .len(),
        72
    );
    assert_eq!(
        wide_out
            .message_by_name("VIPE_Mass")
            .unwrap()
            .signals()
            .len(),
        70
    );
    let mut wide_map = InputMap::new(&config, wide_in.clone()).unwrap();
    let readings = standing(0, 3 * S);
    let wide_frames = frames(&mut wide_map, &readings);
    let mut gw = gateway_with(&config, wide_in, wide_out.clone());
    let wide = run(&mut gw, &wide_frames);
    let mut reference = gateway_with(
        &config,
        reference_dbs().0,
        db(&inertiad_testkit::output_fd_dbc_text(), "inertiad_fd.dbc"),
    );
    let plain = run(&mut reference, &reference_frames(0, 3 * S));
    assert_eq!(estimates(&wide), estimates(&plain));
    let mass = wide_out.message_by_name("VIPE_Mass").unwrap();
    for (w, p) in wide.iter().zip(&plain) {
        if let (Output::Frame(w), Output::Frame(p)) = (w, p)
            && w.value.id == 0x6A0
        {
            // The contract's 10 bytes as the reference sends them; the
            // multiplexor and its signals 0.
            assert_eq!(w.value.data()[..10], p.value.data()[..10]);
            let decoded = mass.decode(w.value.data()).unwrap();
            assert!(
                decoded
                    .iter()
                    .filter(|(n, _)| n.starts_with("Wide"))
                    .all(|(_, v)| *v == 0.0)
            );
        }
    }
}

/// `frame` with its E2E CRC byte flipped (the rest untouched).
fn corrupted(frame: &CanFrame) -> CanFrame {
    let mut data = frame.data().to_vec();
    data[0] ^= 0x5A;
    CanFrame::classic(frame.id, false, &data).unwrap()
}

/// A frame whose E2E CRC is wrong is never used: a suspension frame of the
/// standing vehicle with a displacement changed after protection (a
/// corruption the CRC sees) moves nothing, and each is counted.
#[test]
fn input_frames_with_a_wrong_crc_are_counted_and_never_used() {
    let clean = reference_frames(0, 3 * S);
    let mut reference = gateway();
    let expected = estimates(&run(&mut reference, &clean));
    // Every 10th suspension frame replaced by one with 50 mm more
    // compression at the front left and its CRC left as it was.
    let mut map = InputMap::new(&Config::reference(), reference_dbs().0).unwrap();
    let mut bad = 0;
    let tampered: Vec<_> = clean
        .iter()
        .enumerate()
        .map(|(i, (t, f))| {
            if f.id != 0x200 || i % 10 != 0 {
                return (*t, *f);
            }
            let (forged, _) = map
                .encode(&SensorReading {
                    sample: Sample::Suspension {
                        compression_m: [0.062, 0.008, 0.006, 0.003],
                    },
                    alive_counter: Some(u64::from(f.data()[1] & 0x0F)),
                })
                .unwrap()
                .unwrap();
            let mut data = forged.data().to_vec();
            data[0] = f.data()[0];
            bad += 1;
            (*t, CanFrame::classic(f.id, false, &data).unwrap())
        })
        .collect();
    let mut gw = gateway();
    let got = estimates(&run(&mut gw, &tampered));
    let c = gw.counters();
    assert_eq!(c.e2e_crc, bad);
    assert!(bad >= 20, "{bad} tampered frames");
    // The tampered frames' counters are missing: the next frames are
    // OkSomeLost (delta 2), still used.
    assert_eq!(c.e2e_wrong_sequence, 0);
    assert_eq!(got.len(), expected.len());
    for (g, e) in got.iter().zip(&expected) {
        // One frame in ten missing from a 10 ms filter input: the mass
        // moves by no more than its quantisation, never by the 50 mm.
        assert!(
            (g.vehicle_mass_kg - e.vehicle_mass_kg).abs() < 1.0,
            "{} vs {}",
            g.vehicle_mass_kg,
            e.vehicle_mass_kg
        );
    }
}

/// A flood of frames with wrong CRCs on the suspension's identifier makes
/// its state machine INVALID: the estimate is DEGRADED with `e2e_failed`
/// and holds its last value; when the flood stops the state machine goes
/// VALID again and the estimate recovers through convergence (not straight
/// back to VALID).
#[test]
fn a_flood_of_bad_frames_degrades_with_e2e_failed_and_the_estimate_recovers() {
    let mut gw = gateway();
    let before = estimates(&run(&mut gw, &reference_frames(0, 40 * S)));
    let settled = before.last().unwrap().clone();
    assert_eq!(settled.state, EstimateState::Valid);
    let clean = InputProtection {
        e2e_failed: false,
        secoc_failed: None,
    };
    assert_eq!(gw.input_protection()[InputRole::Suspension], Some(clean));
    // 2 s of flood: three bad frames after every good suspension frame.
    let flood: Vec<_> = reference_frames(40 * S, 42 * S)
        .into_iter()
        .flat_map(|(t, f)| {
            let mut out = vec![(t, f)];
            if f.id == 0x200 {
                out.extend((1..4).map(|k| (t + k * MS / 2, corrupted(&f))));
            }
            out
        })
        .collect();
    let during = estimates(&run(&mut gw, &flood));
    let c = gw.counters();
    assert!(c.e2e_crc >= 600, "{} bad frames counted", c.e2e_crc);
    assert_eq!(c.e2e_invalid, 1);
    // What the suspension's E2E DTC (U1100-82) tests: failed, and only
    // for the suspension.
    let p = gw.input_protection();
    assert_eq!(p[InputRole::Suspension].map(|p| p.e2e_failed), Some(true));
    assert_eq!(p[InputRole::Acceleration], Some(clean));
    assert!(
        during[2..].iter().all(|e| e.state == EstimateState::Degraded
            && e.reason == Some(StateReason::E2eFailed)),
        "{:?}",
        during.iter().map(|e| (e.state, e.reason)).collect::<Vec<_>>()
    );
    for e in &during {
        assert!(
            (e.vehicle_mass_kg - settled.vehicle_mass_kg).abs() <= 3.0 * settled.sigma.vehicle_mass
        );
    }
    let after = estimates(&run(&mut gw, &reference_frames(42 * S, 80 * S)));
    assert_ne!(after[2].state, EstimateState::Valid, "not straight back");
    assert_ne!(after[2].reason, Some(StateReason::E2eFailed));
    assert_eq!(after.last().unwrap().state, EstimateState::Valid);
    assert_eq!(gw.input_protection()[InputRole::Suspension], Some(clean));
}

/// `can.e2e = false` reads frames recorded without protection: every frame
/// with a zero CRC byte is used.
#[test]
fn with_e2e_off_frames_without_protection_are_used() {
    let off = Config::reference().modified(|c| c.can.e2e = false).unwrap();
    let mut map = InputMap::new(&off, reference_dbs().0).unwrap();
    let readings = standing(0, 2 * S);
    let frames = frames(&mut map, &readings);
    assert!(frames.iter().all(|(_, f)| f.data()[0] == 0));
    let mut gw = gateway_with(&off, reference_dbs().0, reference_dbs().1);
    run(&mut gw, &frames);
    let c = gw.counters();
    assert_eq!(c.decoded, frames.len() as u64);
    assert_eq!(c.e2e_crc + c.e2e_not_valid, 0);
    // The same frames with E2E on: none is used. (A zero byte is the right
    // CRC-8 of about one frame in 256; such a stray match is one OK, and the
    // state machine needs two in its window.)
    let mut on = gateway();
    run(&mut on, &frames);
    assert_eq!(on.counters().decoded, 0);
    assert!(on.counters().e2e_crc * 100 >= frames.len() as u64 * 97);
}

/// A seeded flood of random 8-byte frames on the four input identifiers,
/// three after every genuine frame for 5 s: every random frame whose CRC is
/// wrong (judged frame by frame with a fresh receiver) is counted as a CRC
/// failure, the flood makes the messages' state machines INVALID (fewer
/// frames decoded than in the clean drive, not more), and the estimate
/// stays within 3 of its sigmas of the clean drive's at every VALID update.
#[test]
fn a_random_flood_on_the_input_ids_is_counted_and_the_estimate_stays_within_3_sigma() {
    use inertiad_can::e2e::{CheckStatus, CounterState};
    use rand_chacha::rand_core::Rng;
    let clean = reference_frames(0, 60 * S);
    let mut reference = gateway();
    let expected = estimates(&run(&mut reference, &clean));
    let map = InputMap::new(&Config::reference(), reference_dbs().0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0xF100D);
    let ids = [0x200, 0x210, 0x300, 0x320];
    let (mut random, mut wrong_crc) = (0u64, 0u64);
    let flooded: Vec<_> = clean
        .iter()
        .flat_map(|&(t, f)| {
            let mut out = vec![(t, f)];
            if (30 * S..35 * S).contains(&(t - T0)) {
                for k in 0..3 {
                    let mut data = [0u8; 8];
                    rng.fill_bytes(&mut data);
                    let id = ids[(rng.next_u32() % 4) as usize];
                    let frame = CanFrame::classic(id, false, &data).unwrap();
                    let (_, profile, _) = map.protection(&frame).unwrap();
                    if profile.check(Some(&data), &mut CounterState::default())
                        == CheckStatus::WrongCrc
                    {
                        wrong_crc += 1;
                    }
                    random += 1;
                    out.push((t + (k + 1) * 100_000, frame));
                }
            }
            out
        })
        .collect();
    let mut gw = gateway();
    let got = estimates(&run(&mut gw, &flooded));
    let c = gw.counters();
    assert!(random > 3000, "{random} random frames");
    // A CRC-8 passes about one random frame in 256.
    assert!(
        wrong_crc < random && wrong_crc * 256 > random * 250,
        "{wrong_crc} of {random}"
    );
    assert_eq!(c.e2e_crc, wrong_crc, "every wrong CRC counted");
    // Decoded: the genuine frames but those dropped while their message's
    // state machine was not VALID (a random frame that passes its CRC is
    // judged by its counter, and the flood keeps the machines INVALID).
    assert!(c.decoded < reference.counters().decoded);
    assert!(c.e2e_invalid >= 1);
    assert_eq!(got.len(), expected.len());
    let mut worst = 0.0f64;
    for (g, e) in got.iter().zip(&expected) {
        let s = e.sigma.vehicle_mass.max(1e-9);
        let z = (g.vehicle_mass_kg - e.vehicle_mass_kg).abs() / s;
        worst = worst.max(z);
        if e.state == EstimateState::Valid {
            assert!(
                z <= 3.0,
                "{} vs {} (sigma {s})",
                g.vehicle_mass_kg,
                e.vehicle_mass_kg
            );
            let zc = (g.cog_x_m - e.cog_x_m).abs() / e.sigma.cog_x.max(1e-9);
            assert!(zc <= 3.0, "COG x {} vs {}", g.cog_x_m, e.cog_x_m);
        }
    }
    eprintln!("flood: {random} random frames, {wrong_crc} wrong CRCs, worst {worst:.2} sigma");
}

/// The fuel gauge (`FuelLevel`, 0.1 L in bits 40–49 of `VEH_Status`)
/// goes out and comes back in litres, to its 0.05 L quantisation: 42.37 L
/// is raw 424 (bits 40.. of the frame, read here by hand), 42.4 L back.
#[test]
fn the_fuel_level_travels_in_litres() {
    let mut map = InputMap::new(&Config::reference(), reference_dbs().0).unwrap();
    let mut status = VehicleStatus::new(0.0, false);
    status.fuel_level_l = Some(42.37);
    let (frame, saturated) = map
        .encode(&SensorReading {
            sample: Sample::VehicleStatus(status),
            alive_counter: Some(0),
        })
        .unwrap()
        .unwrap();
    assert!(!saturated);
    let d = frame.data();
    let raw = u32::from(d[5]) | (u32::from(d[6] & 0x03) << 8);
    assert_eq!(raw, 424);
    let r = map.decode(&frame).unwrap();
    let Sample::VehicleStatus(v) = r.sample else {
        panic!()
    };
    assert!((v.fuel_level_l.unwrap() - 42.4).abs() < 1e-9, "{v:?}");
    assert_eq!(v.roof_rack_fitted, None);
}

/// Frames decoded apart from the gateway by its decoder give the same
/// outputs as frames it decodes itself, including frames it rejects (an
/// unknown identifier, a short frame, a wrong CRC); a decoding made by
/// another gateway's decoder, or of another frame, is not taken for this
/// one's: the gateway decodes the frame itself.
#[test]
fn frames_decoded_by_the_gateways_decoder_give_the_same_outputs() {
    let mut frames = reference_frames(0, 3 * S);
    frames.insert(
        40,
        (
            frames[39].0,
            CanFrame::classic(0x7FF, false, &[1, 2]).unwrap(),
        ),
    );
    frames.insert(
        80,
        (
            frames[79].0,
            CanFrame::classic(0x200, false, &[1, 2]).unwrap(),
        ),
    );
    let at = frames[120].0;
    frames.insert(120, (at, corrupted(&frames[120].1)));
    let mut reference = gateway();
    let expected = run(&mut reference, &frames);
    assert!(expected.len() > 20 * (PER_UPDATE + 1), "{}", expected.len());

    let run_decoded = |gw: &mut Gateway, decoded: &[inertiad_gateway::mapping::Decoded]| {
        let mut out = Vec::new();
        for ((t, f), d) in frames.iter().zip(decoded) {
            gw.handle_frame_decoded(*t, f, Some(d));
            while let Some(o) = gw.poll_output() {
                out.push(o);
            }
        }
        out
    };
    let mut gw = gateway();
    let mut decoder = gw.decoder();
    let own: Vec<_> = frames.iter().map(|(_, f)| decoder.decode(f)).collect();
    assert_eq!(run_decoded(&mut gw, &own), expected);
    assert_eq!(gw.counters(), reference.counters());
    assert_eq!(gw.counters().unknown_id, 1);
    assert_eq!(gw.counters().wrong_length, 1);
    assert_eq!(gw.counters().e2e_crc, 1);

    // Another gateway's decoder, whose DBC gives the displacements in cm
    // (ten times as much compression): its decodings are not used.
    let in_cm = inertiad_testkit::input_dbc_text().replace("\"mm\"", "\"cm\"");
    let mut other = gateway_with(
        &Config::reference(),
        db(&in_cm, "cm.dbc"),
        reference_dbs().1,
    )
    .decoder();
    let foreign: Vec<_> = frames.iter().map(|(_, f)| other.decode(f)).collect();
    assert_ne!(foreign, own);
    let mut gw = gateway();
    assert_eq!(run_decoded(&mut gw, &foreign), expected);
    // Nor is this decoder's decoding of another identifier's frame.
    let shifted: Vec<_> = own
        .iter()
        .cycle()
        .skip(1)
        .take(own.len())
        .copied()
        .collect();
    let mut gw = gateway();
    assert_eq!(run_decoded(&mut gw, &shifted), expected);
}
