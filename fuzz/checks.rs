//! What each fuzz target checks, on any input: shared by the fuzz targets
//! (`fuzz/fuzz_targets/*.rs`, nightly, libFuzzer) and by
//! `tests/fuzz_regressions.rs` (stable `cargo test`), which runs every input
//! kept in `tests/data/fuzz-regressions/TARGET/` and the seeds in
//! `fuzz/seeds/TARGET/`. A panic is a finding: a crash, or a property
//! below that does not hold.

use inertiad::candump::{LogReader, StampPrecision, format_record, parse_line, parse_screen_line};
use inertiad::codec::Database;
use inertiad::config::Config;
use inertiad::estimator::estimate::EstimateState;
use inertiad::estimator::vehicle_model::VehicleModel;
use inertiad::estimator::{Estimator, steady_state};
use inertiad::frame::{CanFrame, FrameKind};
use inertiad::gateway::{Gateway, MAX_CATCH_UP_UPDATES, Output};
use inertiad::logs::asc::AscWriter;
use inertiad::logs::{self, FrameSource, LogFormat};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use std::sync::OnceLock;

/// The candump log reader on any bytes: never a panic; the statistics add
/// up; every record it reads, written back with nanosecond stamps, reads
/// back as the same record (the writer and the reader agree, `_X` raw DLCs
/// included); the screen-output parser never panics either.
pub fn candump_reader(data: &[u8]) {
    let mut reader = LogReader::new(data);
    let mut records = 0u64;
    for item in reader.by_ref() {
        let Ok(record) = item else { continue };
        records += 1;
        let mut line = String::new();
        format_record(&mut line, &record, StampPrecision::Nanos);
        match parse_line(&line, record.line) {
            Ok(inertiad::candump::Line::Record(again)) => {
                assert_eq!(again, record, "written as {line:?}");
            }
            other => panic!("{record:?} written as {line:?} reads back as {other:?}"),
        }
    }
    let stats = *reader.stats();
    assert_eq!(stats.records, records);
    assert_eq!(
        stats.lines,
        stats.records + stats.errors + stats.skipped(),
        "{stats:?}"
    );
    for line in data.split(|&b| b == b'\n') {
        let _ = parse_screen_line(line);
    }
}

/// A DBC file's text after 64 payload bytes: loading never panics; every
/// message of a loaded file decodes a payload, and encodes what it decoded
/// (NaN, inactive, signals as 0) into a frame of its own identifier and
/// length that decodes again.
pub fn dbc(data: &[u8]) {
    let (payload, text) = data.split_at(data.len().min(64));
    let mut pool = [0u8; 64];
    pool[..payload.len()].copy_from_slice(payload);
    let text = String::from_utf8_lossy(text);
    let Ok(db) = Database::from_dbc_str(&text, "fuzz.dbc") else {
        return;
    };
    for message in db.messages().iter().take(64) {
        let size = message.size();
        let kind = if message.is_fd() {
            FrameKind::Fd {
                brs: false,
                esi: false,
            }
        } else {
            FrameKind::Classic
        };
        let Some(frame) = CanFrame::new(message.id(), message.is_extended(), &pool[..size], kind)
        else {
            continue;
        };
        let _ = db.decode_frame(&frame);
        let mut values = vec![0.0; message.signals().len()];
        if message.decode_into(frame.data(), &mut values).is_err() {
            continue;
        }
        for v in &mut values {
            if v.is_nan() {
                *v = 0.0;
            }
        }
        if let Ok((encoded, _)) = message.encode_frame(&values) {
            assert_eq!(encoded.id, message.id());
            assert_eq!(encoded.extended, message.is_extended());
            assert!(encoded.len() >= size.min(8), "{} bytes", encoded.len());
            let mut again = vec![0.0; message.signals().len()];
            message
                .decode_into(encoded.data(), &mut again)
                .expect("an encoded frame decodes");
        }
    }
}

/// A configuration file: loading never panics; a configuration it accepts
/// builds a vehicle model and an estimator, or says why not; a static
/// estimate of the reference vehicle at rest is never VALID with a
/// non-finite number.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = Config::from_toml_str(text, "fuzz.toml") else {
        return;
    };
    let _ = Estimator::new(&config.params(), ChaCha8Rng::seed_from_u64(1));
    let Ok(model) = VehicleModel::from_params(&config.params()) else {
        return;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(config.estimator.seed);
    // Configuration D at rest (docs/reference-vehicle.md), in m.
    let compression = [0.012_17, 0.008_33, 0.006_34, 0.002_92];
    if let Ok(e) = steady_state(&model, compression, [0.0, 0.0, 9.806_65], &mut rng)
        && e.state == EstimateState::Valid
    {
        assert!(
            e.vehicle_mass_kg.is_finite() && e.cog_x_m.is_finite() && e.cog_z_m.is_finite(),
            "VALID with {e:?}"
        );
    }
}

/// The reference vehicle's input and output DBCs, parsed.
fn reference_dbs() -> (Database, Database) {
    let input = Database::from_dbc_str(
        include_str!("../dbc/reference_vehicle.dbc"),
        "reference_vehicle.dbc",
    )
    .expect("the reference input DBC loads");
    let output = Database::from_dbc_str(include_str!("../dbc/inertiad.dbc"), "inertiad.dbc")
        .expect("the output DBC loads");
    (input, output)
}

fn reference_gateway() -> Gateway {
    static PROTOTYPE: OnceLock<Gateway> = OnceLock::new();
    PROTOTYPE
        .get_or_init(|| {
            let (input, output) = reference_dbs();
            Gateway::new(
                &Config::reference(),
                input,
                output,
                ChaCha8Rng::seed_from_u64(1),
            )
            .expect("the reference gateway builds")
        })
        .clone()
}

/// Take `n` bytes (fewer at the end of the input), as a little-endian
/// number.
fn take(data: &mut &[u8], n: usize) -> u64 {
    let (head, rest) = data.split_at(data.len().min(n));
    *data = rest;
    head.iter()
        .rev()
        .fold(0u64, |acc, &b| (acc << 8) | u64::from(b))
}

/// The reference gateway fed frames and timeouts at arbitrary stamps
/// (steps of 100 µs up to 6.5 s, of 10 ms up to 11 minutes, backwards,
/// and absolute u64 values): never a panic; what it publishes is in time order; one call
/// publishes at most the updates of `MAX_CATCH_UP_UPDATES` slots and one
/// more; every frame handed to it is counted; nothing VALID is non-finite.
pub fn gateway(data: &[u8]) {
    drive(reference_gateway(), data);
}

/// The reference gateway with its seat-belt message secured in Toyota's
/// SecOC layout and Toyota's synchronisation message on 0x0F (a fixed
/// key, trip 1), driven as [`gateway`]: besides its properties, no frame
/// the fuzzer makes is ever verified (it would have to forge a 28-bit
/// authenticator at a fresh value), whatever it sends on the secured
/// identifier or the synchronisation message's.
pub fn gateway_secoc(data: &[u8]) {
    let gw = drive(secured_gateway(), data);
    let c = gw.counters();
    assert_eq!(c.secoc_verified, 0, "a forged frame verified: {c:?}");
    assert_eq!(c.secoc_sync, 0, "a forged sync message verified: {c:?}");
}

fn secured_gateway() -> Gateway {
    static PROTOTYPE: OnceLock<Gateway> = OnceLock::new();
    PROTOTYPE
        .get_or_init(|| {
            let (input, output) = reference_dbs();
            let config = Config::reference()
                .modified(|c| {
                    if let Some(b) = c.can.seat_belts.as_mut() {
                        b.secoc = Some(inertiad::config::SecOcInputConfig::toyota());
                    }
                    c.can.secoc_sync = Some(inertiad::config::SecOcSyncConfig::toyota());
                })
                .expect("the secured configuration is valid");
            let mut gw = Gateway::new(&config, input, output, ChaCha8Rng::seed_from_u64(1))
                .expect("the secured gateway builds");
            let mut keys = inertiad::gateway::SecOcKeys::new(1);
            keys.insert("inertiad-secoc-key", *b"fuzz-secoc-key!!");
            gw.set_secoc_keys(&keys).expect("the key is given");
            gw
        })
        .clone()
}

/// Feed `gw` the frames and timeouts `data` describes (see [`gateway`])
/// and check what it publishes; returns it.
#[expect(
    clippy::cast_possible_truncation,
    reason = "fuzz bytes cut to the widths they stand for: 4 bytes to a u32, 1 to a length, len % 9 to a DLC"
)]
fn drive(mut gw: Gateway, data: &[u8]) -> Gateway {
    const OUTPUTS_PER_UPDATE: u64 = 6;
    let ids = gw.input_ids();
    let mut data = data;
    let mut t: u64 = 1_700_000_000_000_000_000;
    let (mut fed, mut last_out_ns, mut last_estimate_s) = (0u64, 0u64, f64::NEG_INFINITY);
    // A budget of published outputs per input, checked between calls (one
    // call may still publish its whole bound): each update runs the
    // estimator, so without it most inputs would spend their time computing
    // the slots of long gaps rather than finding new paths.
    let mut budget: u64 = 12_000;
    while !data.is_empty() && budget > 0 {
        let op = take(&mut data, 1);
        t = match op & 3 {
            0 => t.saturating_add(take(&mut data, 2) * 100_000),
            // Gaps up to 11 minutes (6,553 slots, each computed): longer
            // ones come from absolute stamps, so most inputs stay fast.
            1 => t.saturating_add(take(&mut data, 2) * 10_000_000),
            2 => take(&mut data, 8),
            _ => t.saturating_sub(take(&mut data, 2) * 1_000_000),
        };
        if op & 4 != 0 {
            gw.handle_timeout(t);
        } else {
            let selector = (op >> 5) as usize;
            let (id, extended) = if selector < 5 && !ids.is_empty() {
                ids[selector % ids.len()]
            } else {
                let raw = take(&mut data, 4) as u32;
                (raw & 0x1FFF_FFFF, raw & 0x8000_0000 != 0)
            };
            let len = take(&mut data, 1) as usize;
            let mut payload = [0u8; 64];
            let n = data.len().min(len % 65);
            payload[..n].copy_from_slice(&data[..n]);
            data = &data[n..];
            let frame = match (op >> 3) & 3 {
                0 => CanFrame::new(id, extended, &payload[..len % 9], FrameKind::Classic),
                1 => CanFrame::new(id & 0x1FFF_FFFF, true, &payload[..8], FrameKind::Error),
                2 => CanFrame::remote(id, extended, (len % 9) as u8),
                _ => CanFrame::new(
                    id,
                    extended,
                    &payload[..[0, 8, 12, 16, 20, 24, 32, 48, 64][len % 9]],
                    FrameKind::Fd {
                        brs: len & 16 != 0,
                        esi: len & 32 != 0,
                    },
                ),
            };
            let Some(frame) = frame else { continue };
            gw.handle_frame(t, &frame);
            fed += 1;
        }
        let mut outputs = 0u64;
        while let Some(out) = gw.poll_output() {
            outputs += 1;
            budget = budget.saturating_sub(1);
            assert!(
                outputs <= (MAX_CATCH_UP_UPDATES + 1) * OUTPUTS_PER_UPDATE,
                "{outputs} outputs from one call"
            );
            match out {
                Output::Frame(f) => {
                    assert!(f.t_ns >= last_out_ns, "{} after {last_out_ns}", f.t_ns);
                    last_out_ns = f.t_ns;
                }
                Output::Estimate(e) => {
                    let t_s = e.t_s.expect("a gateway estimate has a time");
                    assert!(t_s >= last_estimate_s, "{t_s} after {last_estimate_s}");
                    last_estimate_s = t_s;
                    if e.state == EstimateState::Valid {
                        assert!(
                            e.vehicle_mass_kg.is_finite() && e.cog_x_m.is_finite(),
                            "VALID with {e:?}"
                        );
                    }
                }
            }
        }
    }
    assert_eq!(gw.counters().frames, fed);
    gw
}

/// The output module's decisions (`src/shell/atomic.rs`, `decide`) on any
/// answers of the file system: three bytes an output (kind, inode, name),
/// after a first byte giving how many of the inodes 0..8 are inputs. A plan
/// writes no input and no file twice, writes through only a device, never
/// into a directory; a refusal names the first output refused, and why
/// truly (the input it is, the earlier output it is, a directory).
pub fn outputs(data: &[u8]) {
    use inertiad::shell::atomic::{Found, Refusal, Way, decide};
    let Some((&n_inputs, rest)) = data.split_first() else {
        return;
    };
    let inputs: Vec<(u64, u64)> = (0..u64::from(n_inputs % 8)).map(|i| (1, i)).collect();
    let found: Vec<Found> = rest
        .chunks(3)
        .take(16)
        .map(|c| {
            let id = (1, u64::from(c.get(1).copied().unwrap_or(0) % 16));
            let name =
                std::path::PathBuf::from(format!("/d/{}", c.get(2).copied().unwrap_or(0) % 8));
            match c[0] % 5 {
                0 => Found::Stdout,
                1 => Found::Missing { name },
                2 => Found::Regular { id, name },
                3 => Found::Special { id },
                _ => Found::Directory,
            }
        })
        .collect();
    let id_of = |f: &Found| match f {
        Found::Regular { id, .. } | Found::Special { id } => Some(*id),
        _ => None,
    };
    match decide(&found, &inputs) {
        Ok(ways) => {
            assert_eq!(ways.len(), found.len());
            for (i, (f, w)) in found.iter().zip(&ways).enumerate() {
                assert!(
                    id_of(f).is_none_or(|id| !inputs.contains(&id)),
                    "{f:?} is an input"
                );
                let expected = match f {
                    Found::Stdout => Way::Stdout,
                    Found::Missing { .. } | Found::Regular { .. } => Way::Replace,
                    Found::Special { .. } => Way::Through,
                    Found::Directory => panic!("a directory planned: {found:?}"),
                };
                assert_eq!(*w, expected, "{f:?}");
                for g in &found[..i] {
                    assert!(
                        id_of(f).is_none() || id_of(f) != id_of(g),
                        "one file twice: {found:?}"
                    );
                    assert!(!(f == g && matches!(f, Found::Stdout | Found::Missing { .. })));
                }
            }
        }
        Err((i, why)) => {
            assert!(i < found.len());
            assert!(
                decide(&found[..i], &inputs).is_ok(),
                "not the first refused"
            );
            match why {
                Refusal::IsInput(k) => assert_eq!(id_of(&found[i]), Some(inputs[k])),
                Refusal::SameAs(j) => {
                    assert!(j < i);
                    let same = found[i] == found[j]
                        || id_of(&found[i]).is_some_and(|id| id_of(&found[j]) == Some(id));
                    assert!(same, "{:?} is not {:?}", found[i], found[j]);
                }
                Refusal::Directory => assert_eq!(found[i], Found::Directory),
            }
        }
    }
}

/// The state-file loader on any bytes (`@TAG@` standing for the reference
/// vehicle's tag, so that the estimate is reached): never a panic; an
/// estimate the gateway agrees to restore is finite, not FAULT, its payload
/// the vehicle mass less the empty one and inside the configured range, its
/// sigmas positive and finite.
pub fn state_file(data: &[u8]) {
    use inertiad::estimator::estimate::EstimateState;
    use inertiad::shell::daemon::persist::{self, Restore};
    let config = Config::reference();
    let hash = config.vehicle_hash();
    let text = String::from_utf8_lossy(data).replace("@TAG@", &persist::tag(hash));
    let Restore::Found(e, _) = persist::parse(text.into_bytes(), "fuzz.json", hash) else {
        return;
    };
    let mut gw = reference_gateway();
    if gw.restore(&e).is_err() {
        return;
    }
    assert_ne!(e.state, EstimateState::Fault);
    let p = config.params();
    let payload = e.vehicle_mass_kg - p.vehicle.empty.mass_kg;
    let s = &e.sigma;
    assert!(
        (p.estimator.state.payload_min_kg..=p.estimator.state.payload_max_kg).contains(&payload),
        "{e:?}"
    );
    assert!(
        (e.payload_mass_kg - payload).abs()
            <= 3.0 * (s.vehicle_mass * s.vehicle_mass + s.payload_mass * s.payload_mass).sqrt()
                + 1.0
    );
    for v in [
        s.vehicle_mass,
        s.payload_mass,
        s.cog_x,
        s.cog_y,
        s.cog_z,
        s.inertia_xx,
        s.inertia_yy,
        s.inertia_zz,
    ] {
        assert!(v.is_finite() && v > 0.0, "{e:?}");
    }
    for v in [e.inertia_xx_kgm2, e.inertia_yy_kgm2, e.inertia_zz_kgm2] {
        assert!(v.is_finite() && v > 0.0, "{e:?}");
    }
}

/// The UDS server (crates/diagnostics) on a sequence of requests: a count
/// byte, then that many requests, each a length byte, a byte of addressing
/// (bit 0: functional) and time step (bits 1..: in 100 ms), then the
/// request; the rest of the bytes as a stored DTC store. Never a panic; every response is
/// the positive response of the request's service (SID + 0x40) or `7F SID
/// NRC` with an NRC of the server's; no response exceeds 4095 bytes; a
/// functional request gets none of the NRCs ISO 14229-1 7.5 suppresses;
/// a routine pending is answered by the fit's result; a DTC store the
/// loader accepts writes back the same bytes.
pub fn uds_request(data: &[u8]) {
    use inertiad::diagnostics::dtc::DtcStore;
    use inertiad::diagnostics::{
        Addressing, CalibrationFit, Identity, MAX_RESPONSE_LEN, Nrc, Server, Timing,
        VehicleCondition,
    };
    const NRCS: [u8; 15] = [
        0x11, 0x12, 0x13, 0x14, 0x21, 0x22, 0x24, 0x31, 0x33, 0x35, 0x36, 0x37, 0x78, 0x7E, 0x7F,
    ];
    let identity = Identity {
        spare_part_number: "IN-4711".into(),
        serial_number: "SN0001".into(),
        vin: Some("WVWZZZ1JZXW000001".into()),
        software_version: "0.1.0".into(),
    };
    // The key check opens every key whose first byte is 0x5A: the fuzzer
    // reaches the unlocked services.
    let mut server = Server::new(
        identity,
        Timing::default(),
        ChaCha8Rng::seed_from_u64(0),
        |_: &[u8], key: &[u8]| key.first() == Some(&0x5A),
    );
    server.set_vehicle_condition(VehicleCondition {
        standing: true,
        doors_closed: true,
    });
    let Some((&count, mut rest)) = data.split_first() else {
        return;
    };
    let mut t_ns = 0u64;
    let mut pending = false;
    for _ in 0..count {
        let [len, flags, tail @ ..] = rest else { break };
        let n = usize::from(*len).min(tail.len());
        let (request, after) = tail.split_at(n);
        rest = after;
        t_ns += u64::from(flags >> 1) * 100_000_000;
        let addressing = if flags & 1 == 1 {
            Addressing::Functional
        } else {
            Addressing::Physical
        };
        let out = server.handle(request, addressing, t_ns);
        let Some(response) = out.response else {
            continue;
        };
        assert!(response.len() <= MAX_RESPONSE_LEN);
        let sid = request[0];
        if response[0] == 0x7F {
            assert_eq!(response.len(), 3, "{request:02X?} -> {response:02X?}");
            assert_eq!(response[1], sid);
            assert!(NRCS.contains(&response[2]), "{response:02X?}");
            if addressing == Addressing::Functional {
                assert!(
                    ![0x11, 0x12, 0x31, 0x7E, 0x7F].contains(&response[2]),
                    "{request:02X?} -> {response:02X?}"
                );
            }
            if response[2] == Nrc::ResponsePending.code() {
                pending = true;
            }
        } else {
            assert_eq!(
                response[0],
                sid.wrapping_add(0x40),
                "{request:02X?} -> {response:02X?}"
            );
            if response.starts_with(&[0x71, 0x02, 0xF0, 0x00]) {
                pending = false; // stopped
            }
        }
        if pending && rest.len().is_multiple_of(2) {
            let fit = CalibrationFit {
                offsets_mm: [0.1, -0.1, 0.0, 1.0],
                sigmas_mm: [0.01; 4],
            };
            let done = server.calibration_finished(Ok(fit), t_ns);
            assert_eq!(
                done.response.as_ref().map(|r| r[..4].to_vec()),
                Some(vec![0x71, 0x01, 0xF0, 0x00])
            );
            pending = false;
        }
    }
    let _ = server.poll(t_ns.saturating_add(10_000_000_000));
    if let Ok(store) = DtcStore::from_bytes(rest) {
        let again = DtcStore::from_bytes(&store.to_bytes());
        assert_eq!(again.as_ref(), Ok(&store));
    }
}
/// Checks what the ASC and TRC readers share: the statistics add up, and
/// every record, written back by the format's writer (ASC with nanosecond
/// stamps, TRC to the microsecond, `exact`), reads back as the same frame
/// on the same interface at the same time (TRC: floored to the µs).
fn log_round_trip(data: &[u8], format: LogFormat, exact: bool) {
    let mut reader = logs::Reader::new(format, data);
    let records: Vec<_> = reader.by_ref().flatten().collect();
    let stats = reader.stats();
    assert_eq!(stats.records, records.len() as u64);
    assert_eq!(
        stats.lines,
        stats.records + stats.errors + stats.skipped(),
        "{stats:?}"
    );
    let out = if exact {
        let mut w = AscWriter::with_precision(Vec::new(), StampPrecision::Nanos);
        for r in &records {
            w.write_frame(r.t_ns, &r.interface, &r.frame).unwrap();
        }
        w.finish().unwrap()
    } else {
        let mut w = logs::Writer::new(format, Vec::new());
        for r in &records {
            w.write_frame(r.t_ns, &r.interface, &r.frame).unwrap();
        }
        w.finish().unwrap()
    };
    let again: Vec<_> = logs::Reader::new(format, out.as_slice())
        .map(|r| r.unwrap_or_else(|e| panic!("{e} in {:?}", String::from_utf8_lossy(&out))))
        .collect();
    assert_eq!(again.len(), records.len());
    for (a, r) in again.iter().zip(&records) {
        let t = if exact {
            r.t_ns
        } else {
            r.t_ns - r.t_ns % 1000
        };
        assert_eq!(
            (a.t_ns, a.frame, a.interface),
            (t, r.frame, r.interface),
            "{r:?}"
        );
    }
}

/// The ASC reader on any bytes: never a panic; the statistics add up;
/// every record read, written back with nanosecond stamps, reads back the same.
pub fn asc_reader(data: &[u8]) {
    log_round_trip(data, LogFormat::Asc, true);
}

/// The TRC reader on any bytes: never a panic; the statistics add up;
/// every record read, written back (version 2.1), reads back the same at
/// the same microsecond.
pub fn trc_reader(data: &[u8]) {
    log_round_trip(data, LogFormat::Trc, false);
}
/// The MF4 reader on any bytes (read as a seekable file): never a panic;
/// the statistics add up (lines = records + errors); every frame read,
/// written back, reads back as the same frame, at the same nanosecond when
/// the stamps lie within a day of each other (the writer's float64 offsets
/// hold nanoseconds that far), in time order (the writer keeps data, error
/// and remote frames apart, the reader merges them by time).
pub fn mf4_reader(data: &[u8]) {
    let mut reader = logs::Reader::seekable(LogFormat::Mf4, std::io::Cursor::new(data));
    let records: Vec<_> = reader.by_ref().flatten().collect();
    let stats = reader.stats();
    assert_eq!(stats.records, records.len() as u64);
    assert_eq!(stats.lines, stats.records + stats.errors, "{stats:?}");
    let mut w = logs::Writer::new(LogFormat::Mf4, Vec::new());
    for r in &records {
        w.write_frame(r.t_ns, &r.interface, &r.frame).unwrap();
    }
    let out = w.finish().unwrap();
    let again: Vec<_> = logs::Reader::seekable(LogFormat::Mf4, std::io::Cursor::new(&out))
        .map(|r| r.unwrap_or_else(|e| panic!("{e} reading back what the writer wrote")))
        .collect();
    assert_eq!(again.len(), records.len());
    let near = match (
        records.iter().map(|r| r.t_ns).min(),
        records.iter().map(|r| r.t_ns).max(),
    ) {
        (Some(lo), Some(hi)) => hi - lo < 86_400_000_000_000 && hi < u64::MAX / 2,
        _ => true,
    };
    let key = |t: u64, f: &CanFrame| (if near { t } else { 0 }, format!("{f:?}"));
    let mut a: Vec<_> = again.iter().map(|r| key(r.t_ns, &r.frame)).collect();
    let mut b: Vec<_> = records.iter().map(|r| key(r.t_ns, &r.frame)).collect();
    a.sort();
    b.sort();
    assert_eq!(a, b);
}

/// The BLF reader on any bytes: never a panic; the statistics add up
/// (objects and bad parts = records + errors + skipped); every record read,
/// written back by the BLF writer (zlib containers small enough to split
/// objects), reads back as the same frame on the same interface at the
/// same nanosecond. The writer refuses a frame stamped before its first
/// frame's millisecond (a BLF stamp is not negative): those are left out.
pub fn blf_reader(data: &[u8]) {
    let mut reader = logs::Reader::new(LogFormat::Blf, data);
    let records: Vec<_> = reader.by_ref().flatten().collect();
    let stats = reader.stats();
    assert_eq!(stats.records, records.len() as u64);
    assert_eq!(
        stats.lines,
        stats.records + stats.errors + stats.skipped(),
        "{stats:?}"
    );
    let mut w = logs::blf::BlfWriter::new(Vec::new()).with_container_size(200);
    let mut kept = Vec::new();
    for r in &records {
        match w.write_frame(r.t_ns, &r.interface, &r.frame) {
            Ok(()) => kept.push(r),
            Err(e) if e.kind() == std::io::ErrorKind::InvalidInput => {}
            Err(e) => panic!("{e}"),
        }
    }
    let out = w.finish().unwrap();
    let again: Vec<_> = logs::Reader::new(LogFormat::Blf, out.as_slice())
        .map(|r| r.unwrap_or_else(|e| panic!("{e}")))
        .collect();
    assert_eq!(again.len(), kept.len());
    for (a, r) in again.iter().zip(kept) {
        assert_eq!(
            (a.t_ns, a.frame, a.interface),
            (r.t_ns, r.frame, r.interface),
            "{r:?}"
        );
    }
}

/// One E2E profile under test: its shortest payload, its protect with
/// counter 0 (whether it succeeded) and its check.
type E2eCase<'a> = (
    usize,
    &'a dyn Fn(&mut [u8]) -> bool,
    &'a dyn Fn(&[u8], &mut inertiad_can::e2e::CounterState) -> inertiad_can::e2e::CheckStatus,
);

/// The AUTOSAR E2E profiles, state machine and SecOC
/// (`crates/can/src/e2e/`) on any bytes, the first 16 choosing the
/// configurations, the rest a payload: checking any payload never panics;
/// a payload each profile protects with counter 0 checks `Ok` in a fresh
/// receiver, and with one bit flipped after the header is a `WrongCrc`; the
/// state machine's counts stay within its window, and it is VALID only
/// with counts some state's thresholds allow; a SecOC PDU verifies at its
/// freshness value one past the receiver's, and is never accepted again at
/// that value or an older one; no PDU is accepted outside the window.
pub fn e2e(data: &[u8]) {
    use inertiad_can::e2e::secoc::{FreshnessState, SecOc, SecOcConfig};
    use inertiad_can::e2e::{
        CheckStatus, CounterState, DataIdMode, Profile1, Profile2, Profile5, SmConfig, SmState,
        StateMachine,
    };
    let mut head = [0u8; 16];
    let (h, payload) = data.split_at(data.len().min(16));
    head[..h.len()].copy_from_slice(h);
    let flip = usize::from(head[15]);
    // Profile 1, 2 (with Profile 22's offset) and 5.
    let mode = [
        DataIdMode::Both,
        DataIdMode::Alt,
        DataIdMode::Low,
        DataIdMode::Nibble,
    ][usize::from(head[0] % 4)];
    let mut p1 = Profile1::new(u16::from_le_bytes([head[1], head[2]]), mode);
    p1.max_delta_counter = head[3] % 14 + 1;
    let mut p2 = Profile2::new(std::array::from_fn(|i| head[i % 8] ^ head[8 + i % 8]));
    p2.offset = usize::from(head[4] % 8);
    p2.max_delta_counter = head[3] % 15 + 1;
    let mut p5 = Profile5::new(u16::from_le_bytes([head[5], head[6]]));
    p5.offset = usize::from(head[7] % 8);
    p5.max_delta_counter = head[3].max(1);
    let cases: [E2eCase; 3] = [
        (p1.min_len(), &|f| p1.protect(f, 0).is_ok(), &|f, s| {
            p1.check(Some(f), s)
        }),
        (p2.min_len(), &|f| p2.protect(f, 0).is_ok(), &|f, s| {
            p2.check(Some(f), s)
        }),
        (p5.min_len(), &|f| p5.protect(f, 0).is_ok(), &|f, s| {
            p5.check(Some(f), s)
        }),
    ];
    for (i, (min_len, protect, check)) in cases.into_iter().enumerate() {
        let mut state = CounterState::default();
        let _ = check(payload, &mut state);
        let mut frame = payload.to_vec();
        if !protect(&mut frame) {
            assert!(
                frame.len() < min_len,
                "profile {i} refused {} bytes",
                frame.len()
            );
            continue;
        }
        assert_eq!(
            check(&frame, &mut CounterState::default()),
            CheckStatus::Ok,
            "profile {i}"
        );
        if frame.len() > min_len {
            let bit = flip % (8 * (frame.len() - min_len));
            frame[min_len + bit / 8] ^= 1 << (bit % 8);
            assert_eq!(
                check(&frame, &mut CounterState::default()),
                CheckStatus::WrongCrc,
                "profile {i}, bit {bit} flipped"
            );
        }
    }
    // The state machine, fed statuses from the payload.
    let sm_config = SmConfig {
        window_size: head[8] % 16 + 1,
        min_ok_state_init: head[9] % 4,
        max_error_state_init: head[10] % 4,
        min_ok_state_valid: head[9] % 3,
        max_error_state_valid: head[10] % 5,
        min_ok_state_invalid: head[11] % 5,
        max_error_state_invalid: head[12] % 3,
    };
    if let Ok(mut sm) = StateMachine::new(sm_config) {
        let c = sm_config;
        for &b in payload {
            let status = [
                CheckStatus::Ok,
                CheckStatus::Repeated,
                CheckStatus::OkSomeLost,
                CheckStatus::WrongSequence,
                CheckStatus::WrongCrc,
                CheckStatus::WrongLength,
                CheckStatus::NoNewData,
            ][usize::from(b % 7)];
            let state = sm.check(status);
            assert!(sm.ok_count() + sm.error_count() <= c.window_size);
            if state == SmState::Valid {
                let allowed = [
                    (c.min_ok_state_init, c.max_error_state_init),
                    (c.min_ok_state_valid, c.max_error_state_valid),
                    (c.min_ok_state_invalid, c.max_error_state_invalid),
                ];
                assert!(
                    allowed
                        .iter()
                        .any(|&(ok, err)| sm.ok_count() >= ok && sm.error_count() <= err),
                    "VALID with {} OKs and {} errors under {c:?}",
                    sm.ok_count(),
                    sm.error_count()
                );
            }
        }
    }
    // SecOC: a layout from the head, the payload cut to its length.
    let freshness_bits = u32::from(head[13] % 64) + 1;
    let config = SecOcConfig {
        data_id: u16::from_le_bytes([head[1], head[2]]),
        payload_len: usize::from(head[14] % 17).min(payload.len()),
        freshness_bits,
        freshness_tx_bits: u32::from(head[12]) % (freshness_bits + 1),
        mac_bits: u32::from(head[11] % 128) + 1,
        acceptance_window: u64::from(head[10]) + 1,
    };
    let secoc = SecOc::new(config, &head).expect("a valid layout");
    let rest = &payload[config.payload_len..];
    let latest = take(&mut &rest[..rest.len().min(8)], 8) >> (64 - freshness_bits);
    let mut state = FreshnessState::after(latest);
    if let Ok(v) = secoc.verify(payload, &mut state) {
        assert!(v.freshness > latest && v.freshness - latest <= config.acceptance_window);
        assert_eq!(state.latest_accepted(), Some(v.freshness));
    }
    // Toyota's synchronisation message: what verifies is what a sender
    // of those counters writes.
    let sync = inertiad_can::e2e::secoc::ToyotaSync::new(config.data_id, &head);
    if let Ok(counters) = sync.verify(payload) {
        assert_eq!(
            sync.frame(counters).as_ref().map(|f| &f[..]),
            Ok(&payload[..8])
        );
    }
    let mut pdu = vec![0u8; config.secured_len()];
    let fv = latest;
    secoc
        .protect(&payload[..config.payload_len], fv, &mut pdu)
        .expect("the payload and freshness fit");
    if let Some(before) = fv.checked_sub(1) {
        let mut state = FreshnessState::after(before);
        assert_eq!(secoc.verify(&pdu, &mut state).map(|v| v.freshness), Ok(fv));
        if let Ok(again) = secoc.verify(&pdu, &mut state) {
            // Only a chance match of a short authenticator, at a newer value.
            assert!(
                again.freshness > fv,
                "{fv:#x} accepted twice under {config:?}"
            );
        }
    }
}
