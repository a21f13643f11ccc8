//! The AUTOSAR E2E CRCs and the SecOC secured PDU of `inertiad_can::e2e`
//! against cantools (`cantools.autosar`, tools/e2e_reference.py), on
//! seeded random frames: Profile 2 and Profile 5 CRCs of 2,000 frames each
//! (random lengths and data IDs), and 500 secured PDUs of random layouts,
//! keys and freshness values, cantools' authenticator being AES-128-CMAC
//! of the cryptography package; and 500 of Toyota's synchronisation
//! messages against opendbc's `build_sync_mac` written with that CMAC. No
//! mismatch is tolerated.
//!
//! Fails, saying what to install, when `python3`, cantools or cryptography
//! is missing: `tools/install-test-deps.sh` installs them.

#![allow(clippy::disallowed_methods, clippy::disallowed_macros)]

use inertiad_can::e2e::secoc::{FreshnessState, SecOc, SecOcConfig, Verified};
use inertiad_can::e2e::{CheckStatus, CounterState, Profile2, Profile5};
use inertiad_testkit::repo;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::io::Write as _;
use std::process::{Command, Stdio};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().fold(String::new(), |mut s, b| {
        write!(s, "{b:02x}").unwrap();
        s
    })
}

/// tools/e2e_reference.py's answers to `cases`, one a line.
fn reference(cases: &str) -> Vec<String> {
    let mut child = Command::new("python3")
        .arg("tools/e2e_reference.py")
        .current_dir(repo(""))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}); run tools/install-test-deps.sh"));
    // Written from a thread: a long list would fill the answer pipe while
    // this one still writes.
    let mut stdin = child.stdin.take().unwrap();
    let text = cases.to_owned();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "tools/e2e_reference.py failed (tools/install-test-deps.sh installs cantools and cryptography): {stderr}"
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

fn random_payload(rng: &mut ChaCha8Rng, len: usize) -> Vec<u8> {
    (0..len).map(|_| rng.random::<u8>()).collect()
}

/// The reference's answer to every line of `cases` is ours, to the letter;
/// the first five disagreements are shown with their case lines.
fn assert_agree<T: ToString>(ours: &[T], cases: &str) {
    let theirs = reference(cases);
    assert_eq!(theirs.len(), ours.len());
    let mismatches: Vec<_> = ours
        .iter()
        .map(ToString::to_string)
        .zip(&theirs)
        .zip(cases.lines())
        .filter(|((o, t), _)| o != *t)
        .collect();
    assert!(
        mismatches.is_empty(),
        "{} mismatches: {:?}",
        mismatches.len(),
        &mismatches[..mismatches.len().min(5)]
    );
}

#[test]
fn profile_2_crcs_match_cantools_on_2000_random_frames() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xE2E2);
    let mut cases = String::new();
    let mut ours = Vec::new();
    for _ in 0..2000 {
        let ids: [u8; 16] = std::array::from_fn(|_| rng.random());
        let profile = Profile2::new(ids);
        let len = rng.random_range(2..=64);
        let mut frame = random_payload(&mut rng, len);
        let counter = rng.random_range(0..=15u8);
        profile.protect(&mut frame, counter).unwrap();
        // cantools takes the data ID the counter picks from the list.
        writeln!(cases, "p2 {} {}", hex(&frame), ids[usize::from(counter)]).unwrap();
        ours.push(frame[0]);
        let mut state = CounterState::default();
        assert_ne!(
            profile.check(Some(&frame), &mut state),
            CheckStatus::WrongCrc
        );
    }
    assert_agree(&ours, &cases);
}

#[test]
fn profile_5_crcs_match_cantools_on_2000_random_frames() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xE2E5);
    let mut cases = String::new();
    let mut ours = Vec::new();
    for _ in 0..2000 {
        let profile = Profile5::new(rng.random());
        // cantools computes Profile 5 on 4 bytes or more.
        let len = rng.random_range(4..=64);
        let mut frame = random_payload(&mut rng, len);
        profile.protect(&mut frame, rng.random()).unwrap();
        writeln!(cases, "p5 {} {}", hex(&frame), profile.data_id).unwrap();
        ours.push(u16::from_le_bytes([frame[0], frame[1]]));
    }
    assert_agree(&ours, &cases);
}

#[test]
fn secoc_pdus_match_cantools_apply_authenticator_on_500_random_layouts() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EC0C);
    let mut cases = String::new();
    let mut ours = Vec::new();
    for i in 0..500 {
        let config = if i == 0 {
            SecOcConfig::toyota(0x131)
        } else {
            let freshness_bits = rng.random_range(1..=64);
            SecOcConfig {
                data_id: rng.random(),
                // cantools (bitstruct) takes no empty payload.
                payload_len: rng.random_range(1..=16),
                freshness_bits,
                freshness_tx_bits: rng.random_range(1..=freshness_bits.min(32)),
                mac_bits: rng.random_range(1..=128),
                acceptance_window: 1,
            }
        };
        let key: [u8; 16] = rng.random();
        let payload = random_payload(&mut rng, config.payload_len);
        let freshness = rng.random::<u64>() >> (64 - config.freshness_bits);
        let secoc = SecOc::new(config, &key).unwrap();
        let mut pdu = vec![0u8; config.secured_len()];
        secoc.protect(&payload, freshness, &mut pdu).unwrap();
        writeln!(
            cases,
            "secoc {} {} {} {} {} {} {} {freshness}",
            config.data_id,
            config.payload_len,
            config.freshness_bits,
            config.freshness_tx_bits,
            config.mac_bits,
            hex(&key),
            // An empty payload as "-", so that the line keeps its fields.
            if payload.is_empty() {
                "-".to_owned()
            } else {
                hex(&payload)
            }
        )
        .unwrap();
        ours.push(hex(&pdu));
        // A receiver one value behind accepts it at that freshness.
        if let Some(before) = freshness.checked_sub(1) {
            let mut state = FreshnessState::after(before);
            assert_eq!(
                secoc.verify(&pdu, &mut state),
                Ok(Verified { freshness }),
                "{config:?}"
            );
        }
    }
    assert_agree(&ours, &cases);
}

/// Toyota's synchronisation message (`ToyotaSync`) against opendbc's
/// `build_sync_mac` written with the cryptography package's AES-CMAC and
/// the `SECOC_SYNCHRONIZATION` layout (tools/e2e_reference.py), on 500
/// seeded random keys, data IDs (the first Toyota's 0x0F) and trip and
/// reset counters; each frame is verified back to its counters.
#[test]
fn toyota_sync_messages_match_opendbcs_build_sync_mac_on_500_random_counters() {
    use inertiad_can::e2e::secoc::{SyncCounters, ToyotaSync};
    let mut rng = ChaCha8Rng::seed_from_u64(0x5F);
    let mut cases = String::new();
    let mut ours = Vec::new();
    for i in 0..500 {
        let data_id: u16 = if i == 0 { 0x0F } else { rng.random() };
        let key: [u8; 16] = rng.random();
        let counters = SyncCounters {
            trip: rng.random(),
            reset: rng.random_range(0..1 << 20),
        };
        let sync = ToyotaSync::new(data_id, &key);
        let frame = sync.frame(counters).unwrap();
        assert_eq!(sync.verify(&frame), Ok(counters));
        writeln!(
            cases,
            "sync {data_id} {} {} {}",
            hex(&key),
            counters.trip,
            counters.reset
        )
        .unwrap();
        ours.push(hex(&frame));
    }
    assert_agree(&ours, &cases);
}

/// `(id, data)` of every frame of a `candump -l` log (classic `#` and FD
/// `##F` lines).
fn log_frames(path: &std::path::Path) -> Vec<(u32, Vec<u8>)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let (id, rest) = l
                .split_whitespace()
                .nth(2)
                .unwrap()
                .split_once('#')
                .unwrap();
            let data = rest.strip_prefix('#').map_or(rest, |fd| &fd[1..]);
            let bytes = (0..data.len() / 2)
                .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).unwrap())
                .collect();
            (u32::from_str_radix(id, 16).unwrap(), bytes)
        })
        .collect()
}

/// cantools' case and our CRC for one frame: Profile 2 (CRC in byte 0, the
/// data ID the counter picks) or Profile 5 (CRC little endian in bytes 0-1,
/// over the first `len` bytes).
fn crc_case(
    cases: &mut String,
    ours: &mut Vec<u32>,
    data: &[u8],
    p2_ids: Option<[u8; 16]>,
    p5_id: u16,
    len: usize,
) {
    match p2_ids {
        Some(ids) => {
            let id = ids[usize::from(data[1] & 0x0F)];
            writeln!(cases, "p2 {} {id}", hex(&data[..len])).unwrap();
            ours.push(u32::from(data[0]));
        }
        None => {
            writeln!(cases, "p5 {} {p5_id}", hex(&data[..len])).unwrap();
            ours.push(u32::from(u16::from_le_bytes([data[0], data[1]])));
        }
    }
}

/// Every frame the simulator wrote into the bundled drive (the reference
/// vehicle's inputs, Profile 2 with the configuration's data ID lists) and
/// every `VIPE_*` frame a replay of it broadcasts (Profile 2, the output
/// contract's lists), and the same for the CAN FD configuration's drive
/// and broadcasts (Profile 5): cantools computes the CRC each frame
/// carries. Not one differs.
#[test]
fn every_simulated_and_broadcast_frame_carries_the_crc_cantools_computes() {
    use inertiad::config::Config;
    use inertiad::gateway::protection::output_data_ids;
    use inertiad_testkit::{DRIVE, run, temp_dir};
    let dir = temp_dir("broadcast-crcs");
    let fd_log = dir.join("fd.log");
    let o = run(&[
        "simulate",
        "--config",
        "config/inertiad-fd.toml",
        "--scenario",
        "tests/scenarios/d_three_adults_210kg.toml",
        "-o",
        fd_log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut cases = String::new();
    let mut ours = Vec::new();
    let mut counts = [0usize; 4];
    for (k, (config, log)) in [
        ("config/inertiad.toml", repo(DRIVE)),
        ("config/inertiad-fd.toml", fd_log),
    ]
    .into_iter()
    .enumerate()
    {
        let text = std::fs::read_to_string(repo(config)).unwrap();
        let c = Config::from_toml_str(&text, config).unwrap();
        let fd = k == 1;
        // The inputs: each message's configured data ID(s).
        let ids = |message: &str| {
            c.can.inputs().find(|i| i.message == message).map(|i| {
                let e = i.e2e.unwrap();
                (
                    e.data_ids
                        .as_ref()
                        .map(|v| <[u8; 16]>::try_from(v.as_slice()).unwrap()),
                    e.data_id.unwrap_or(0),
                )
            })
        };
        let input_db = inertiad::codec::Database::from_dbc_str(
            &std::fs::read_to_string(repo(&format!("config/{}", c.can.input_dbc))).unwrap(),
            "in",
        )
        .unwrap();
        for (id, data) in log_frames(&log) {
            let m = input_db.message(id, false).unwrap();
            let (p2, p5) = ids(m.name()).expect("every input is protected");
            crc_case(&mut cases, &mut ours, &data, p2, p5, m.size());
            counts[2 * k] += 1;
        }
        // The broadcasts of a replay of that drive.
        let out = dir.join(format!("out{k}.log"));
        let o = run(&[
            "replay",
            "--config",
            config,
            "-q",
            "-o",
            out.to_str().unwrap(),
            log.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for (id, data) in log_frames(&out) {
            let p2 = (!fd).then(|| output_data_ids(id));
            let p5 = u16::try_from(id).unwrap();
            // On CAN FD the E2E header covers bytes 0-11 (the DBC's message
            // comments); bytes 12-15 are SecOC's, 0 with SecOC off.
            let len = if fd {
                assert_eq!((data.len(), &data[12..]), (16, &[0u8; 4][..]), "{id:#x}");
                12
            } else {
                data.len()
            };
            crc_case(&mut cases, &mut ours, &data, p2, p5, len);
            counts[2 * k + 1] += 1;
        }
    }
    // 200 s of inputs (~44,000 frames) and 2,000 updates of 7 frames, twice.
    assert!(counts[0] > 40_000 && counts[2] > 40_000, "{counts:?}");
    assert_eq!((counts[1], counts[3]), (14_000, 14_000));
    assert_agree(&ours, &cases);
}

/// Seat-belt frames secured by cantools' `apply_authenticator` in Toyota's
/// layout (an independent sender: its PDU layout and the cryptography
/// package's AES-CMAC), 600 frames of trip 3 with the message counter
/// carrying into the reset counter, fed to a gateway whose seat-belt input
/// is secured: every one is verified, none fails; the same frames with a
/// flipped authenticator bit all fail.
#[test]
fn frames_secured_by_cantools_are_accepted_by_the_gateway() {
    use inertiad::config::{Config, SecOcInputConfig};
    use inertiad::estimator::input::{Sample, SensorReading, Switches};
    use inertiad::frame::CanFrame;
    use inertiad::gateway::mapping::InputMap;
    use inertiad::gateway::{Gateway, SecOcKeys};
    use inertiad_can::e2e::secoc::ToyotaFreshness;

    let config = Config::reference()
        .modified(|c| c.can.seat_belts.as_mut().unwrap().secoc = Some(SecOcInputConfig::toyota()))
        .unwrap();
    let (input, output) = inertiad_testkit::reference_dbs();
    let mut map = InputMap::new(&config, input.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0x70_7A);
    let key: [u8; 16] = rng.random();
    let trip = 3u16;
    let mut cases = String::new();
    let mut plain = Vec::new();
    for k in 0..600u64 {
        let mut belts = Switches::new(5);
        for seat in 0..5 {
            belts.set(seat, rng.random::<bool>());
        }
        let (frame, _) = map
            .encode(&SensorReading {
                sample: Sample::SeatBelts(belts),
                alive_counter: Some(k),
            })
            .unwrap()
            .unwrap();
        let fv = ToyotaFreshness {
            trip,
            reset: u32::try_from(k / 256).unwrap(),
            message: u8::try_from(k % 256).unwrap(),
        };
        writeln!(
            cases,
            "secoc {} 4 46 4 28 {} {} {}",
            0x320,
            hex(&key),
            hex(&frame.data()[..4]),
            fv.value()
        )
        .unwrap();
        plain.push(frame);
    }
    let pdus = reference(&cases);
    assert_eq!(pdus.len(), plain.len());
    let frames: Vec<CanFrame> = pdus
        .iter()
        .map(|h| {
            let bytes: Vec<u8> = (0..h.len() / 2)
                .map(|i| u8::from_str_radix(&h[2 * i..2 * i + 2], 16).unwrap())
                .collect();
            CanFrame::classic(0x320, false, &bytes).unwrap()
        })
        .collect();
    let run = |frames: &[CanFrame]| {
        let mut gw = Gateway::new(
            &config,
            input.clone(),
            output.clone(),
            ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap();
        let mut keys = SecOcKeys::new(trip);
        keys.insert("inertiad-secoc-key", key);
        gw.set_secoc_keys(&keys).unwrap();
        for (k, f) in frames.iter().enumerate() {
            gw.handle_frame(1_700_000_000_000_000_000 + k as u64 * 100_000_000, f);
            while gw.poll_output().is_some() {}
        }
        gw.counters()
    };
    let c = run(&frames);
    assert_eq!(c.secoc_failed(), 0, "{c:?}");
    // All verified: each is used once its E2E state machine is VALID.
    assert_eq!(c.decoded + c.e2e_not_valid, 600, "{c:?}");
    let flipped: Vec<CanFrame> = frames
        .iter()
        .map(|f| {
            let mut d = f.data().to_vec();
            d[7] ^= 0x01;
            CanFrame::classic(f.id, false, &d).unwrap()
        })
        .collect();
    let c = run(&flipped);
    assert_eq!(c.secoc_failed(), 600, "{c:?}");
    assert_eq!(c.decoded, 0);
}
