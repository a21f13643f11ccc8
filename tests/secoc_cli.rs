//! SecOC in the command-line tools: `check-config` refuses a secured input
//! whose key is missing (one line, exit 78) and accepts it with the key
//! from a file or the systemd credential; `replay --secoc-key` verifies the
//! secured frames and says how many failed; the key never appears in their
//! output.
//!
//! The configuration is the reference one with its seat-belt message in
//! Toyota's SecOC layout; the log is 3 s of the reference vehicle standing,
//! its belt frames secured here in trip 1 with the codec's `SecOc::protect`
//! (checked against cantools in tests/e2e_cantools.rs).

#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_possible_truncation
)]

use inertiad::codec::Database;
use inertiad::config::Config;
use inertiad::estimator::input::{Sample, SensorReading, Switches, VehicleStatus};
use inertiad::frame::CanFrame;
use inertiad::gateway::mapping::InputMap;
use inertiad_can::e2e::secoc::{SecOc, SecOcConfig, ToyotaFreshness};
use inertiad_testkit::{bin, repo, stderr, stdout, temp_dir};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const KEY_HEX: &str = "000102030405060708090a0b0c0d0e0f";
const KEY: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15];
const T0_S: u64 = 1_700_000_000;
const MS: u64 = 1_000_000;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The secured configuration in `dir`, its DBCs named by absolute path.
fn secured_config(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(repo("config/inertiad.toml"))
        .unwrap()
        .replace(
            "input_dbc = \"../dbc/reference_vehicle.dbc\"",
            &format!(
                "input_dbc = \"{}\"",
                repo("dbc/reference_vehicle.dbc").display()
            ),
        )
        .replace(
            "output_dbc = \"../dbc/inertiad.dbc\"",
            &format!("output_dbc = \"{}\"", repo("dbc/inertiad.dbc").display()),
        )
        + "\n[can.seat_belts.secoc]\nlayout = \"toyota\"\n";
    let path = dir.join("secured.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn candump_line(t_ns: u64, f: &CanFrame) -> String {
    let data = f.data().iter().fold(String::new(), |mut s, b| {
        write!(s, "{b:02X}").unwrap();
        s
    });
    format!(
        "({}.{:06}) can0 {:03X}#{data}\n",
        t_ns / 1_000_000_000,
        (t_ns % 1_000_000_000) / 1000,
        f.id
    )
}

/// 3 s of the standing vehicle, the belt frames secured in trip 1; the
/// belt frames whose index is in `forged` get a flipped authenticator bit.
/// Returns the log and its number of belt frames.
fn log(dir: &Path, config: &Path, forged: &[usize]) -> (PathBuf, usize) {
    let config = Config::from_toml_str(&std::fs::read_to_string(config).unwrap(), "t").unwrap();
    let text = std::fs::read_to_string(repo("dbc/reference_vehicle.dbc")).unwrap();
    let mut map = InputMap::new(
        &config,
        Database::from_dbc_str(&text, "reference_vehicle.dbc").unwrap(),
    )
    .unwrap();
    let secoc = SecOc::new(SecOcConfig::toyota(0x320), &KEY).unwrap();
    let mut out = String::new();
    let mut belts = 0;
    for k in 0..300u64 {
        let t = T0_S * 1_000_000_000 + k * 10 * MS;
        let mut readings = vec![
            Sample::Suspension {
                compression_m: [0.012_17, 0.008_33, 0.006_34, 0.002_92],
            },
            Sample::Acceleration {
                specific_force_mps2: [0.0, 0.0, 9.806_65],
            },
        ];
        if k % 10 == 0 {
            readings.push(Sample::VehicleStatus(VehicleStatus::new(0.0, false)));
            readings.push(Sample::SeatBelts(Switches::new(5)));
        }
        for (i, sample) in readings.into_iter().enumerate() {
            let slow = i >= 2;
            let count = if slow { k / 10 } else { k };
            let is_belts = matches!(sample, Sample::SeatBelts(_));
            let (mut frame, _) = map
                .encode(&SensorReading {
                    sample,
                    alive_counter: Some(count),
                })
                .unwrap()
                .unwrap();
            if is_belts {
                let mut data = frame.data().to_vec();
                let payload = data[..4].to_vec();
                let fv = ToyotaFreshness {
                    trip: 1,
                    reset: 0,
                    message: count as u8,
                };
                secoc.protect(&payload, fv.value(), &mut data).unwrap();
                if forged.contains(&belts) {
                    data[7] ^= 0x10;
                }
                belts += 1;
                frame = CanFrame::classic(frame.id, false, &data).unwrap();
            }
            out.push_str(&candump_line(t + i as u64 * MS, &frame));
        }
    }
    let path = dir.join(format!("standing-{}.log", forged.len()));
    std::fs::write(&path, out).unwrap();
    (path, belts)
}

fn key_file(dir: &Path, name: &str, content: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, content).unwrap();
    path
}

#[test]
fn check_config_refuses_a_secured_input_without_its_key_and_accepts_it_with_one() {
    let dir = temp_dir("secoc-check");
    let config = secured_config(&dir);
    let o = bin()
        .args(["check-config", "--config", s(&config)])
        .env_remove("CREDENTIALS_DIRECTORY")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(78), "{}", stdout(&o));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("can.seat_belts.secoc.key") && err.contains("`inertiad-secoc-key` is missing"),
        "{err}"
    );
    // The unit's fallback credential: no key installed.
    let creds = dir.join("credentials");
    std::fs::create_dir_all(&creds).unwrap();
    key_file(&creds, "inertiad-secoc-key", "none\n");
    let o = bin()
        .args(["check-config", "--config", s(&config)])
        .env("CREDENTIALS_DIRECTORY", &creds)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(78));
    assert!(stderr(&o).contains("no key installed"), "{}", stderr(&o));
    // The credential, then a file.
    key_file(&creds, "inertiad-secoc-key", &format!("{KEY_HEX}\n"));
    let o = bin()
        .args(["check-config", "--config", s(&config)])
        .env("CREDENTIALS_DIRECTORY", &creds)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("SecOC on SEAT_Belts with its key"),
        "{}",
        stdout(&o)
    );
    let file = key_file(&dir, "raw.key", "");
    std::fs::write(&file, KEY).unwrap();
    let o = bin()
        .args([
            "check-config",
            "--config",
            s(&config),
            "--secoc-key",
            s(&file),
        ])
        .env_remove("CREDENTIALS_DIRECTORY")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains(KEY_HEX));
    // A file that is not a key.
    let bad = key_file(&dir, "bad.key", "0123");
    let o = bin()
        .args([
            "check-config",
            "--config",
            s(&config),
            "--secoc-key",
            s(&bad),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(78));
    assert!(
        stderr(&o).contains("must hold 32 hexadecimal digits or 16 bytes"),
        "{}",
        stderr(&o)
    );
}

/// `[can.secoc_sync]` (docs/e2e.md): its identifier must not be an input
/// message's, and its key credential is read like the inputs' (one of its
/// own is needed when it names another).
#[test]
fn check_config_checks_the_sync_messages_identifier_and_key() {
    let dir = temp_dir("secoc-check-sync");
    let base = std::fs::read_to_string(secured_config(&dir)).unwrap();
    let config = dir.join("sync.toml");
    let creds = dir.join("credentials");
    std::fs::create_dir_all(&creds).unwrap();
    key_file(&creds, "inertiad-secoc-key", &format!("{KEY_HEX}\n"));
    let check = |sync: &str| {
        std::fs::write(&config, format!("{base}\n[can.secoc_sync]\n{sync}")).unwrap();
        bin()
            .args(["check-config", "--config", s(&config)])
            .env("CREDENTIALS_DIRECTORY", &creds)
            .output()
            .unwrap()
    };
    let o = check("id = 0x200\n");
    assert_eq!(o.status.code(), Some(78), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("can.secoc_sync.id: 0x200 is the identifier of an input message"),
        "{}",
        stderr(&o)
    );
    let o = check("key = \"toyota-sync-key\"\n");
    assert_eq!(o.status.code(), Some(78));
    assert!(
        stderr(&o).contains("can.secoc_sync.key") && stderr(&o).contains("`toyota-sync-key`"),
        "{}",
        stderr(&o)
    );
    key_file(&creds, "toyota-sync-key", &format!("{KEY_HEX}\n"));
    let o = check("key = \"toyota-sync-key\"\n");
    assert!(o.status.success(), "{}", stderr(&o));
    let o = check("");
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn replay_with_the_key_verifies_the_secured_frames_and_counts_the_forged_ones() {
    let dir = temp_dir("secoc-replay");
    let config = secured_config(&dir);
    let key = key_file(&dir, "secoc.key", KEY_HEX);
    let summary = |log: &Path, key: Option<&Path>| {
        let mut args = vec!["replay", "--quiet", "--config", s(&config)];
        if let Some(k) = key {
            args.extend(["--secoc-key", s(k)]);
        }
        args.push(s(log));
        let o = bin().args(&args).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    let (clean, belts) = log(&dir, &config, &[]);
    assert_eq!(belts, 30);
    let err = summary(&clean, Some(&key));
    assert!(!err.contains("SecOC"), "{err}");
    // Five forged authenticators: five failures, the rest verified.
    let (forged, _) = log(&dir, &config, &[3, 9, 10, 20, 29]);
    let err = summary(&forged, Some(&key));
    assert!(
        err.contains(
            "replay: SecOC: 5 secured input frames failed verification and were not used \
             (5 wrong authenticator, 0 freshness outside the window, 0 replayed, 0 too short, \
             0 without a key"
        ),
        "{err}"
    );
    // Without the key no belt frame is used.
    let err = summary(&clean, None);
    assert!(
        err.contains("replay: SecOC: 30 secured input frames failed verification"),
        "{err}"
    );
    assert!(err.contains("30 without a key"), "{err}");
    // The wrong trip: the freshness values lie far behind the window.
    let o = bin()
        .args([
            "replay",
            "--quiet",
            "--config",
            s(&config),
            "--secoc-key",
            s(&key),
            "--secoc-trip",
            "2",
            s(&clean),
        ])
        .output()
        .unwrap();
    assert!(
        stderr(&o).contains("replay: SecOC: 30 secured input frames failed verification"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains(KEY_HEX));
}

/// `decode --json --config FILE --secoc-key FILE`: every frame of a
/// configured input carries its verdicts: the belt frames their SecOC one
/// (the five forged ones `"verified":false` with `"error":"mac"`, no E2E
/// verdict after it, as the gateway checks none), the others their E2E
/// one with the counter the log was written with (k mod 16).
#[test]
fn decode_json_gives_each_frame_its_e2e_and_secoc_verdict() {
    let dir = temp_dir("secoc-decode");
    let config = secured_config(&dir);
    let key = key_file(&dir, "secoc.key", KEY_HEX);
    let forged_at = [3, 9, 10, 20, 29];
    let (log, _) = log(&dir, &config, &forged_at);
    let dbc = repo("dbc/reference_vehicle.dbc");
    let o = bin()
        .args([
            "decode",
            "--json",
            "--dbc",
            s(&dbc),
            "--config",
            s(&config),
            "--secoc-key",
            s(&key),
            s(&log),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("SecOC: 5 of 30 secured frames failed verification"),
        "{}",
        stderr(&o)
    );
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 300 * 2 + 30 * 2);
    let mut belts = 0;
    let mut suspension = 0u64;
    for v in &lines {
        match v["id"].as_u64().unwrap() {
            0x320 => {
                let forged = forged_at.contains(&belts);
                assert_eq!(v["secoc"]["verified"], !forged, "{v}");
                if forged {
                    assert_eq!(v["secoc"]["error"], "mac");
                    assert!(v.get("e2e").is_none(), "{v}");
                } else {
                    let message = (belts as u64) << 2;
                    assert_eq!(v["secoc"]["freshness"], (1u64 << 30) | message, "{v}");
                    assert_eq!(v["e2e"]["crc_ok"], true, "{v}");
                }
                belts += 1;
            }
            0x200 => {
                assert_eq!(v["e2e"]["profile"], 2);
                assert_eq!(v["e2e"]["crc_ok"], true);
                assert_eq!(v["e2e"]["counter"], suspension % 16, "{v}");
                assert!(v.get("secoc").is_none());
                suspension += 1;
            }
            _ => assert_eq!(v["e2e"]["crc_ok"], true, "{v}"),
        }
    }
    assert_eq!((belts, suspension), (30, 300));
}
