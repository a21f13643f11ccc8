//! SecOC on the broadcasts (`[can.output_secoc]`, docs/e2e.md): the bundled
//! drive replayed with the reference configuration's inputs and the CAN FD
//! output DBC, signed with a key; every `VIPE_*` frame checked by Python's
//! `cryptography` AES-CMAC (an implementation no one here wrote) with the
//! layout the DBC documents, and by `decode --json --secoc-key` and
//! `monitor --secoc-key`, which refuse a tampered frame and a replayed one.
//! On the classic output DBC each frame is followed by its cryptographic
//! PDU, checked the same way.

// Tests read and write their own files (clippy.toml keeps that out of the
// core).
#![allow(clippy::disallowed_methods)]

use inertiad_testkit::{DRIVE, python_script, root, run, temp_dir};
use std::path::{Path, PathBuf};

/// The key of the tests (RFC 4493's).
const KEY_HEX: &str = "2b7e151628aed2a6abf7158809cf4f3c";

/// The reference configuration with `output_dbc`, absolute DBC paths and
/// `[can.output_secoc]`, and the key file, in `dir`.
fn secured_config(dir: &Path, output_dbc: &str) -> (PathBuf, PathBuf) {
    let text = std::fs::read_to_string(root().join("config/inertiad.toml")).unwrap();
    let dbc = root().join("dbc");
    let text = text
        .replace(
            "output_dbc = \"../dbc/inertiad.dbc\"",
            &format!("output_dbc = \"../dbc/{output_dbc}\""),
        )
        .replace("\"../dbc/", &format!("\"{}/", dbc.display()));
    assert!(text.contains(output_dbc), "the output DBC line moved");
    let config = dir.join("secured.toml");
    std::fs::write(&config, format!("{text}\n[can.output_secoc]\n")).unwrap();
    let key = dir.join("key");
    std::fs::write(&key, KEY_HEX).unwrap();
    (config, key)
}

fn ok(o: &std::process::Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Replay the drive with SecOC on in trip `trip`; returns the
/// configuration, the key and the broadcasts' log.
fn signed_replay(dir: &Path, trip: u16) -> (PathBuf, PathBuf, PathBuf) {
    signed_replay_with(dir, trip, "inertiad_fd.dbc")
}

fn signed_replay_with(dir: &Path, trip: u16, dbc: &str) -> (PathBuf, PathBuf, PathBuf) {
    let (config, key) = secured_config(dir, dbc);
    let out = dir.join("out.log");
    let o = run(&[
        "replay",
        "--config",
        config.to_str().unwrap(),
        "--secoc-key",
        key.to_str().unwrap(),
        "--secoc-trip",
        &trip.to_string(),
        "-q",
        "-o",
        out.to_str().unwrap(),
        DRIVE,
    ]);
    ok(&o, "replay");
    (config, key, out)
}

#[test]
fn every_signed_broadcast_verifies_under_an_independent_aes_cmac_with_the_documented_layout() {
    let dir = temp_dir("output-secoc-cmac");
    // Trip 7: the trip counter the daemon keeps, handed in as replay's.
    let (_, _, out) = signed_replay(&dir, 7);
    // The layout of the DBC's message comments: bytes 0-11 authentic, byte
    // 12 the freshness value's last 8 bits, bytes 13-15 the CMAC's first
    // 24 bits over data ID (the identifier, 2 bytes big endian), bytes
    // 0-11 and the 48-bit freshness value: the trip above the update's
    // number (the k-th group of 7 frames).
    let script = r#"
import sys
from cryptography.hazmat.primitives.cmac import CMAC
from cryptography.hazmat.primitives.ciphers import algorithms
key = bytes.fromhex(sys.argv[2])
trip = int(sys.argv[3])
frames = mismatches = 0
for k, line in enumerate(open(sys.argv[1])):
    ident, data = line.split()[2].split('##', 1)
    ident, data = int(ident, 16), bytes.fromhex(data[1:])
    assert len(data) == 16, line
    update = k // 7
    freshness = (trip << 32) | update
    c = CMAC(algorithms.AES(key))
    c.update(ident.to_bytes(2, 'big') + data[:12] + freshness.to_bytes(6, 'big'))
    mac = c.finalize()
    frames += 1
    if data[12] != freshness & 0xFF or data[13:16] != mac[:3]:
        mismatches += 1
print(frames, mismatches)
"#;
    let said = python_script(
        script,
        &[out.to_str().unwrap(), KEY_HEX, "7"],
        "cryptography",
    );
    // 200 s at 10 Hz, 7 frames an update.
    assert_eq!(said.trim(), "14000 0", "frames, mismatches");
}

/// `decode --json --secoc-key` over `log`: (verified, failed with their
/// reasons) of the broadcasts.
fn decode_verdicts(config: &Path, key: &Path, log: &Path) -> (usize, Vec<String>) {
    decode_verdicts_with(config, key, log, "inertiad_fd.dbc")
}

fn decode_verdicts_with(config: &Path, key: &Path, log: &Path, dbc: &str) -> (usize, Vec<String>) {
    let o = run(&[
        "decode",
        "--config",
        config.to_str().unwrap(),
        "--json",
        "--secoc-key",
        key.to_str().unwrap(),
        "--dbc",
        root().join("dbc").join(dbc).to_str().unwrap(),
        log.to_str().unwrap(),
    ]);
    ok(&o, "decode");
    let mut verified = 0;
    let mut failed = Vec::new();
    for line in String::from_utf8(o.stdout).unwrap().lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let s = &v["secoc"];
        if s.is_null() {
            continue;
        }
        if s["verified"] == true {
            verified += 1;
        } else {
            failed.push(format!("{} {}", v["id"], s["error"]));
        }
    }
    (verified, failed)
}

/// `monitor --json --secoc-key` of `log`: each of `messages`' (verified,
/// failed) SecOC counts in its last line.
fn monitor_secoc(config: &Path, key: &Path, log: &Path, messages: [&str; 3]) -> [(u64, u64); 3] {
    let o = run(&[
        "monitor",
        "--config",
        config.to_str().unwrap(),
        "--json",
        "--secoc-key",
        key.to_str().unwrap(),
        log.to_str().unwrap(),
    ]);
    ok(&o, "monitor");
    let text = String::from_utf8(o.stdout).unwrap();
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    messages.map(|m| {
        let s = &last["messages"][m]["secoc"];
        (
            s["verified"].as_u64().unwrap(),
            s["failed"].as_u64().unwrap(),
        )
    })
}

#[test]
fn decode_and_monitor_verify_the_signed_broadcasts_and_refuse_a_tampered_and_a_replayed_frame() {
    let dir = temp_dir("output-secoc-decode");
    let (config, key, out) = signed_replay(&dir, 1);
    let (verified, failed) = decode_verdicts(&config, &key, &out);
    assert_eq!((verified, failed.len()), (14_000, 0), "{failed:?}");
    // Frame 10 (update 1's VIPE_Occupancy, 0x6A3) with one payload bit
    // flipped, and update 2's first frame sent again after update 3's.
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines: Vec<String> = text.lines().take(28).map(str::to_owned).collect();
    let (head, data) = lines[10].rsplit_once("##").unwrap();
    let mut bytes = data.to_owned();
    // `1` (the flags), then byte 5's high digit.
    let at = 1 + 2 * 5;
    let d = u8::from_str_radix(&bytes[at..=at], 16).unwrap() ^ 0x8;
    bytes.replace_range(at..=at, &format!("{d:X}"));
    lines[10] = format!("{head}##{bytes}");
    let replayed = lines[14].clone();
    lines.push(replayed);
    let tampered = dir.join("tampered.log");
    std::fs::write(&tampered, lines.join("\n") + "\n").unwrap();
    let (verified, failed) = decode_verdicts(&config, &key, &tampered);
    assert_eq!(verified, 27);
    assert_eq!(failed, ["1699 \"mac\"", "1696 \"replayed\""]);
    // `monitor --secoc-key` counts the same per message: 4 updates, the
    // tampered VIPE_Occupancy and the replayed VIPE_Mass refused.
    let secoc_of = |log: &Path| {
        monitor_secoc(
            &config,
            &key,
            log,
            ["VIPE_Mass", "VIPE_Occupancy", "VIPE_Cog"],
        )
    };
    assert_eq!(secoc_of(&tampered), [(4, 1), (3, 1), (4, 0)]);
    assert_eq!(secoc_of(&out), [(2000, 0); 3]);
}

#[test]
fn every_classic_broadcast_and_its_cryptographic_pdu_verify_under_an_independent_aes_cmac_decode_and_monitor()
 {
    let dir = temp_dir("output-secoc-classic-cmac");
    let (config, key, out) = signed_replay_with(&dir, 1, "inertiad.dbc");
    // docs/e2e.md's classic layout: each 8-byte VIPE frame unchanged, then
    // on its identifier + 0x10 byte 0 the identifier's low byte, byte 1
    // the freshness value's last 8 bits, bytes 2-4 the CMAC's first 24
    // bits over data ID (2 bytes), the 8 authentic bytes and the 48-bit
    // freshness value, bytes 5-7 zero.
    let script = r#"
import sys
from cryptography.hazmat.primitives.cmac import CMAC
from cryptography.hazmat.primitives.ciphers import algorithms
key = bytes.fromhex(sys.argv[2])
trip = int(sys.argv[3])
frames = [l.split('#', 1) for l in open(sys.argv[1]).read().split() if '#' in l]
pairs = mismatches = 0
for k in range(0, len(frames), 2):
    (ai, ad), (ci, cd) = frames[k], frames[k + 1]
    ai, ci, ad, cd = int(ai, 16), int(ci, 16), bytes.fromhex(ad), bytes.fromhex(cd)
    assert len(ad) == 8 and len(cd) == 8 and ci == ai + 0x10, (ai, ci)
    update = k // 14
    freshness = (trip << 32) | update
    c = CMAC(algorithms.AES(key))
    c.update(ai.to_bytes(2, 'big') + ad + freshness.to_bytes(6, 'big'))
    mac = c.finalize()
    pairs += 1
    if cd != bytes([ai & 0xFF, freshness & 0xFF]) + mac[:3] + bytes(3):
        mismatches += 1
print(pairs, mismatches)
"#;
    let said = python_script(
        script,
        &[out.to_str().unwrap(), KEY_HEX, "1"],
        "cryptography",
    );
    // 200 s at 10 Hz, 7 pairs an update.
    assert_eq!(said.trim(), "14000 0", "pairs, mismatches");
    let (verified, failed) = decode_verdicts_with(&config, &key, &out, "inertiad.dbc");
    assert_eq!((verified, failed.len()), (14_000, 0), "{failed:?}");
    // Update 0's VIPE_Cog (line 2) with one authentic bit flipped: its
    // cryptographic PDU (0x6B1, line 3) refused, the others verify.
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines: Vec<String> = text.lines().take(28).map(str::to_owned).collect();
    let (head, data) = lines[2].rsplit_once('#').unwrap();
    let d = u8::from_str_radix(&data[9..10], 16).unwrap() ^ 0x1;
    lines[2] = format!("{head}#{}{d:X}{}", &data[..9], &data[10..]);
    let tampered = dir.join("tampered.log");
    std::fs::write(&tampered, lines.join("\n") + "\n").unwrap();
    let (verified, failed) = decode_verdicts_with(&config, &key, &tampered, "inertiad.dbc");
    assert_eq!((verified, failed), (13, vec!["1713 \"mac\"".to_owned()]));
    // `monitor --secoc-key` counts each pair in its message: 2 updates,
    // the tampered VIPE_Cog refused; the whole replay verified.
    let secoc_of = |log: &Path| {
        monitor_secoc(
            &config,
            &key,
            log,
            ["VIPE_Mass", "VIPE_Cog", "VIPE_SeatSigma"],
        )
    };
    assert_eq!(secoc_of(&tampered), [(2, 0), (1, 1), (2, 0)]);
    assert_eq!(secoc_of(&out), [(2000, 0); 3]);
}

#[test]
fn check_config_accepts_secoc_on_a_classic_output_dbc_and_refuses_a_clashing_companion_id() {
    let dir = temp_dir("output-secoc-classic");
    let (config, key) = secured_config(&dir, "inertiad.dbc");
    let o = run(&[
        "check-config",
        "--config",
        config.to_str().unwrap(),
        "--secoc-key",
        key.to_str().unwrap(),
    ]);
    ok(&o, "check-config classic");
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("inertiad.dbc with SecOC cryptographic PDUs on ID + 0x10; diagnostics")
            && String::from_utf8_lossy(&o.stdout)
                .contains("SecOC on the broadcasts (VIPE_*) with its key"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // 0x6A0 + 0x118 = 0x7B8, the UDS responses' identifier.
    let text = std::fs::read_to_string(&config).unwrap();
    let clash = dir.join("clash.toml");
    std::fs::write(&clash, format!("{text}crypto_id_offset = 0x118\n")).unwrap();
    let o = run(&[
        "check-config",
        "--config",
        clash.to_str().unwrap(),
        "--secoc-key",
        key.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(78), "{err}");
    assert!(
        err.contains("can.output_secoc") && err.contains("diagnostics.physical_response_id"),
        "{err}"
    );
    // The FD DBC passes, with the key, and says the broadcasts are secured.
    let (config, key) = secured_config(&dir, "inertiad_fd.dbc");
    let o = run(&[
        "check-config",
        "--config",
        config.to_str().unwrap(),
        "--secoc-key",
        key.to_str().unwrap(),
    ]);
    ok(&o, "check-config");
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("SecOC on the broadcasts (VIPE_*) with its key"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // Without the key: refused, naming the key's place.
    let o = run(&["check-config", "--config", config.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(78));
    assert!(String::from_utf8_lossy(&o.stderr).contains("can.output_secoc.key"));
}
