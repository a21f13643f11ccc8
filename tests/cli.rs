//! The `inertiad` binary as a user runs it: exit codes, one-line errors,
//! JSON keys, determinism of replay and simulate, and the broadcast frames
//! checked by an independent decoder (cantools).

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

use inertiad_testkit::{DRIVE, bin, root, run, stderr, stdout, temp_dir};

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const TRUTH: &str = "tests/data/drives/d_three_adults_210kg.truth.json";

#[test]
fn check_config_good_and_bad() {
    let o = run(&["check-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["check-config", "--config", "config/inertiad.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));

    let dir = temp_dir("config");
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(root().join("config/inertiad.toml")).unwrap();
    std::fs::write(&bad, text.replacen("mass_kg = 1680.0", "mass_kg = 0.0", 1)).unwrap();
    let o = run(&["check-config", "--config", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(78), "EX_CONFIG");
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("bad.toml")
            && err.contains("vehicle.empty.mass_kg")
            && err.contains("positive"),
        "{err}"
    );

    let o = run(&["check-config", "--config", "/nonexistent/inertiad.toml"]);
    assert_eq!(o.status.code(), Some(78));
    assert!(stderr(&o).contains("/nonexistent/inertiad.toml"));
}

/// A copy of the reference configuration at `dir/config/inertiad.toml`
/// with its DBCs in `dir/dbc/` (so its `../dbc/` paths hold), the
/// configuration's text edited by `config_edits` and the input DBC's by
/// `dbc_edits` (each `(from, to)`, `from` required to be there).
fn reference_copy(
    name: &str,
    config_edits: &[(&str, &str)],
    dbc_edits: &[(&str, &str)],
) -> PathBuf {
    let dir = temp_dir(name);
    let edit = |mut text: String, edits: &[(&str, &str)]| {
        for (from, to) in edits {
            assert!(text.contains(from), "fixture text `{from}` not found");
            text = text.replacen(from, to, 1);
        }
        text
    };
    std::fs::create_dir_all(dir.join("config")).unwrap();
    std::fs::create_dir_all(dir.join("dbc")).unwrap();
    let config = dir.join("config/inertiad.toml");
    let read = |p: &str| std::fs::read_to_string(root().join(p)).unwrap();
    std::fs::write(&config, edit(read("config/inertiad.toml"), config_edits)).unwrap();
    std::fs::write(
        dir.join("dbc/reference_vehicle.dbc"),
        edit(read("dbc/reference_vehicle.dbc"), dbc_edits),
    )
    .unwrap();
    std::fs::write(dir.join("dbc/inertiad.dbc"), read("dbc/inertiad.dbc")).unwrap();
    config
}

/// `inertiad run --config FILE`, which must stop by itself within 20 s (a
/// configuration it accepts would start the daemon: that fails the test).
fn run_daemon_expecting_exit(config: &Path) -> Output {
    let mut child = bin()
        .args(["run", "--config", config.to_str().unwrap()])
        .current_dir(root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let deadline = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("`run` accepted {} and kept running", config.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// `check-config` rejects `config` with exit 78 and one line, the very line
/// (and status) with which `run` and `replay` reject it; returns the line.
fn rejected_as_run_rejects(config: &Path) -> String {
    let path = config.to_str().unwrap();
    let check = run(&["check-config", "--config", path]);
    let line = stderr(&check);
    assert_eq!(check.status.code(), Some(78), "EX_CONFIG: {line}");
    assert_eq!(line.lines().count(), 1, "one line: {line}");
    assert!(line.starts_with(&format!("inertiad: {path}:")), "{line}");
    let replay = run(&["replay", "-q", "--config", path, DRIVE]);
    assert_eq!(replay.status.code(), Some(78));
    assert_eq!(stderr(&replay), line, "replay's line");
    let daemon = run_daemon_expecting_exit(config);
    assert_eq!(daemon.status.code(), Some(78));
    assert_eq!(stderr(&daemon), line, "run's line");
    line
}

#[test]
fn check_config_loads_the_dbcs_and_accepts_what_run_accepts() {
    let config = reference_copy("check-good", &[], &[]);
    let o = run(&["check-config", "--config", config.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("ok (reference saloon; inputs ")
            && stdout(&o).contains("dbc/reference_vehicle.dbc, outputs "),
        "{}",
        stdout(&o)
    );
    // The UDS server as config/inertiad.toml's [diagnostics] sets it.
    assert!(
        stdout(&o).contains(
            "; diagnostics on can0 requests 0x7B0 functional 0x7DF responses 0x7B8, P2 50 ms, P2* 5000 ms)"
        ),
        "{}",
        stdout(&o)
    );
}

/// The reference copy with `config_edits` and `dbc_edits` is rejected by
/// `check-config` as `run` and `replay` reject it, with a line that holds
/// every one of `expected`.
fn check_config_rejects(
    name: &str,
    config_edits: &[(&str, &str)],
    dbc_edits: &[(&str, &str)],
    expected: &[&str],
) {
    let config = reference_copy(name, config_edits, dbc_edits);
    let line = rejected_as_run_rejects(&config);
    for part in expected {
        assert!(line.contains(part), "`{part}` not in {line}");
    }
}

#[test]
fn check_config_rejects_a_missing_dbc() {
    check_config_rejects(
        "check-missing-dbc",
        &[("\"../dbc/reference_vehicle.dbc\"", "\"../dbc/no_such.dbc\"")],
        &[],
        &[": can.input_dbc: ", "no_such.dbc: cannot read"],
    );
}

#[test]
fn check_config_rejects_a_directory_as_dbc() {
    check_config_rejects(
        "check-dir-dbc",
        &[("\"../dbc/inertiad.dbc\"", "\"../dbc\"")],
        &[],
        &[": can.output_dbc: ", "cannot read: Is a directory"],
    );
}

#[test]
fn check_config_rejects_a_signal_missing_from_the_dbc() {
    check_config_rejects(
        "check-signal",
        &[("\"SuspDispRR\"", "\"SuspDispRX\"")],
        &[],
        &[
            "reference_vehicle.dbc: message `SUSP_Displacement` has no signal `SuspDispRX` (needed by can.suspension.signals[3])",
        ],
    );
}

#[test]
fn check_config_rejects_a_uds_response_on_a_broadcasts_identifier() {
    check_config_rejects(
        "check-uds-clash",
        &[(
            "physical_response_id = 0x7B8",
            "physical_response_id = 0x6A0",
        )],
        &[],
        &[
            "diagnostics.physical_response_id: 0x6A0 on can0 is message `VIPE_Mass` of ",
            "inertiad.dbc already",
        ],
    );
}

#[test]
fn check_config_rejects_a_message_missing_from_the_dbc() {
    check_config_rejects(
        "check-message",
        &[("message = \"VEH_Status\"", "message = \"VEH_State\"")],
        &[],
        &["reference_vehicle.dbc: no message `VEH_State` (needed by can.vehicle_status.message)"],
    );
}

#[test]
fn check_config_rejects_an_alive_counter_missing_from_the_dbc() {
    check_config_rejects(
        "check-alive",
        &[("\"SuspAliveCounter\"", "\"SuspCounter\"")],
        &[],
        &[
            "message `SUSP_Displacement` has no signal `SuspCounter` (needed by can.suspension.alive_counter)",
        ],
    );
}

#[test]
fn check_config_rejects_a_signal_whose_unit_is_not_a_length() {
    check_config_rejects(
        "check-unit",
        &[],
        &[(
            "SuspDispFR : 25|13@1- (0.04,0) [-163.84|163.8] \"mm\"",
            "SuspDispFR : 25|13@1- (0.04,0) [-163.84|163.8] \"kg\"",
        )],
        &[
            "signal `SuspDispFR` has unit `kg`, which cannot be read as a length (mm, cm, m) (can.suspension.signals[1])",
        ],
    );
}

#[test]
fn check_config_rejects_input_and_output_dbcs_swapped() {
    check_config_rejects(
        "check-swapped",
        &[
            (
                "input_dbc = \"../dbc/reference_vehicle.dbc\"",
                "input_dbc = \"../dbc/inertiad.dbc\"",
            ),
            (
                "output_dbc = \"../dbc/inertiad.dbc\"",
                "output_dbc = \"../dbc/reference_vehicle.dbc\"",
            ),
        ],
        &[],
        &["inertiad.dbc: no message `SUSP_Displacement` (needed by can.suspension.message)"],
    );
}

#[test]
fn check_config_rejects_a_fixed_length_array_given_an_extra_value() {
    let config = reference_copy(
        "check-cog4",
        &[(
            "cog_m = [1.235, 0.004, 0.555]",
            "cog_m = [1.235, 0.004, 0.555, 0.9]",
        )],
        &[],
    );
    let line = rejected_as_run_rejects(&config);
    // The line of `cog_m`, column 9: the array.
    let at = std::fs::read_to_string(&config)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("cog_m"))
        .unwrap()
        + 1;
    let expected = format!(
        "inertiad.toml:{at}:9: vehicle.empty.cog_m: invalid length 4, expected an array of exactly 3 values"
    );
    assert!(line.contains(&expected), "{line}");
}

/// The packaged configuration names the installed DBC paths; `--dbc-dir`
/// checks it against the DBC files before they are installed there.
#[test]
fn check_config_reads_the_dbcs_by_name_from_dbc_dir() {
    let dir = temp_dir("check-dbc-dir");
    let packaged = dir.join("inertiad.toml");
    let text = std::fs::read_to_string(root().join("config/inertiad.toml"))
        .unwrap()
        .replace("\"../dbc/", "\"/usr/share/inertiad/dbc/");
    std::fs::write(&packaged, text).unwrap();
    let p = packaged.to_str().unwrap();
    let o = run(&["check-config", "--config", p, "--dbc-dir", "dbc"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("inputs dbc/reference_vehicle.dbc, outputs dbc/inertiad.dbc"),
        "{}",
        stdout(&o)
    );
    // Without it, the installed paths are read (absent here unless the
    // package is installed), and a folder without the files is refused.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = run(&[
        "check-config",
        "--config",
        p,
        "--dbc-dir",
        empty.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(78));
    assert!(
        stderr(&o).contains("can.input_dbc: ")
            && stderr(&o).contains("empty/reference_vehicle.dbc: cannot read"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_usage_exits_2() {
    assert_eq!(run(&["static", "--disp", "1", "2"]).status.code(), Some(2));
    assert_eq!(run(&["no-such-command"]).status.code(), Some(2));
}

/// The configuration's limits (docs/design.md 3.8) apply to `static` as to
/// the online estimator. By hand, at −80 mm every spring is at the first row
/// of its table (front 1900 N, rear 880 N): m = 2·(1900 + 880) N / g +
/// 184 kg unsprung = 751.0 kg, a payload of −929.0 kg, below −60 kg; at
/// +120 mm (24400 N, 24180 N) m = 10091.6 kg, a payload of 8411.6 kg, above
/// 900 kg; |f| = 1e300 is not within 3 m/s² of g.
#[test]
fn static_is_not_valid_beyond_the_configured_physical_limits() {
    let json = |args: &[&str]| {
        let mut all = vec!["static", "--json"];
        all.extend_from_slice(args);
        let o = run(&all);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str::<serde_json::Value>(stdout(&o).trim()).unwrap()
    };
    for (disp, payload_kg) in [("-80", -929.04), ("120", 8411.6)] {
        let v = json(&["--disp", disp, disp, disp, disp]);
        assert_eq!(v["state"], "DEGRADED", "{disp} mm: {v}");
        assert_eq!(v["reason"], "payload_implausible", "{disp} mm");
        let p = v["payload_mass"].as_f64().unwrap();
        assert!((p - payload_kg).abs() < 0.5, "{disp} mm: payload {p} kg");
    }
    let v = json(&[
        "--disp", "12.17", "8.33", "6.34", "2.92", "--accel", "1e300", "0", "9.81",
    ]);
    assert_eq!(v["state"], "DEGRADED", "{v}");
    assert_eq!(v["reason"], "specific_force_implausible");
    // The same compressions under gravity are a plausible load.
    let v = json(&["--disp", "12.17", "8.33", "6.34", "2.92"]);
    assert_eq!(v["state"], "VALID", "{v}");
}

/// The table names a reason as the JSON (and the journal, and the docs) do:
/// `displacement_out_of_range`, not the Rust name `DisplacementOutOfRange`.
#[test]
fn static_names_the_reason_as_the_json_does() {
    // 200 mm is past the end of every spring table of the reference vehicle.
    let disp = ["--disp", "200", "200", "200", "200"];
    let json = run(&[&["static", "--json"][..], &disp].concat());
    assert!(json.status.success(), "{}", stderr(&json));
    let v: serde_json::Value = serde_json::from_str(&stdout(&json)).unwrap();
    let reason = v["reason"].as_str().expect("a reason when not VALID");
    assert!(
        !reason.is_empty() && reason.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
        "{reason}"
    );
    let text = run(&[&["static"][..], &disp].concat());
    let state_line = stdout(&text)
        .lines()
        .find(|l| l.trim_start().starts_with("state"))
        .unwrap()
        .to_owned();
    assert_eq!(
        state_line.split_whitespace().collect::<Vec<_>>(),
        [
            "state",
            v["state"].as_str().unwrap(),
            &format!("({reason})")
        ],
        "{state_line}"
    );
}

/// docs/design.md section 5: the JSON keys of an estimate.
#[test]
fn static_json_has_the_contract_keys() {
    let o = run(&[
        "static", "--disp", "12.17", "8.33", "6.34", "2.92", "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    for key in [
        "state",
        "vehicle_mass",
        "payload_mass",
        "cog_x",
        "cog_y",
        "cog_z",
        "inertia_xx",
        "inertia_yy",
        "inertia_zz",
    ] {
        assert!(v[key].is_number() || v[key].is_string(), "{key} in {v}");
    }
    assert!(v.get("t").is_none(), "static has no time");
    for seat in [
        "driver",
        "front_passenger",
        "rear_left",
        "rear_center",
        "rear_right",
        "luggage",
    ] {
        assert!(v["seats"][seat].is_number(), "{seat}");
    }
    for key in [
        "vehicle_mass",
        "cog_x",
        "cog_y",
        "cog_z",
        "inertia_xx",
        "inertia_yy",
        "inertia_zz",
    ] {
        assert!(v["sigma"][key].as_f64().unwrap() > 0.0, "sigma {key}");
    }
    assert_eq!(v["state"], "VALID");
    // 210 kg aboard (see README): within the stated 1-sigma of 7 kg.
    assert!(
        (v["payload_mass"].as_f64().unwrap() - 210.0).abs() < 7.5,
        "{v}"
    );
}

/// Same log, same bytes: the broadcast log and the JSON lines, run after run.
#[test]
fn replay_is_bit_identical_and_counts_bad_lines() {
    let dir = temp_dir("replay");
    // A copy of the drive with garbage lines in it: counted, never fatal.
    let mut text = std::fs::read_to_string(root().join(DRIVE)).unwrap();
    text.insert_str(
        text.find('\n').unwrap() + 1,
        "this is not a candump line\n(123.x) can0 200#00\n",
    );
    let input = dir.join("drive.log");
    std::fs::write(&input, text).unwrap();
    let outs: Vec<(Vec<u8>, String)> = (0..2)
        .map(|i| {
            let out = dir.join(format!("out{i}.log"));
            let o = run(&[
                "replay",
                "--json",
                "-o",
                out.to_str().unwrap(),
                input.to_str().unwrap(),
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(stderr(&o).contains("2 bad lines"), "{}", stderr(&o));
            assert!(!dir.join(format!("out{i}.log.partial")).exists());
            (std::fs::read(&out).unwrap(), stdout(&o))
        })
        .collect();
    assert_eq!(outs[0], outs[1]);
    // 200 s at 10 Hz, seven VIPE messages each.
    assert_eq!(outs[0].1.lines().count(), 2000);
    assert_eq!(String::from_utf8_lossy(&outs[0].0).lines().count(), 14_000);
}

/// docs/design.md 3.8: after an input gap nothing is VALID until the
/// estimate has re-converged on samples received after it, by the cold
/// start's rule. The bundled drive with the suspension frames (0x200) cut
/// for 3 s from 60 s (longer than hold_time_s, 2 s): DEGRADED
/// (`suspension_stale`) while they are missing, CONVERGING
/// (`input_resumed`) from the first fresh frame at 63.0 s, VALID no sooner
/// than settle_time_s + hold_time_s = 5 s after it, and then with the mass
/// within the 1 % the validation asks of a converged estimate (docs/validation.md).
#[test]
fn replay_is_not_valid_after_an_input_gap_until_it_has_reconverged() {
    let dir = temp_dir("gap");
    let text = std::fs::read_to_string(root().join(DRIVE)).unwrap();
    let stamp = |line: &str| line[1..line.find(')').unwrap()].parse::<f64>().unwrap();
    let t0 = stamp(&text);
    let kept: String = text
        .lines()
        .filter(|l| {
            let t = stamp(l) - t0;
            !(l.contains(" 200#") && (60.0..63.0).contains(&t))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let input = dir.join("gap.log");
    std::fs::write(&input, kept).unwrap();
    let out = dir.join("out.log");
    let o = run(&[
        "replay",
        "--json",
        "-o",
        out.to_str().unwrap(),
        input.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join(TRUTH)).unwrap()).unwrap();
    let truth_mass = truth["vehicle_mass"].as_f64().unwrap();
    let es: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let t = |e: &serde_json::Value| e["t"].as_f64().unwrap() - t0;
    let at = |s: f64| {
        es.iter()
            .find(|e| (t(e) - s).abs() < 1e-6)
            .unwrap_or_else(|| panic!("an update at {s} s"))
    };
    assert_eq!(at(59.9)["state"], "VALID", "before the gap");
    for s in [60.2, 61.0, 62.9] {
        assert_eq!(at(s)["state"], "DEGRADED", "at {s} s");
        assert_eq!(at(s)["reason"], "suspension_stale", "at {s} s");
    }
    assert_eq!(at(63.1)["state"], "CONVERGING");
    assert_eq!(at(63.1)["reason"], "input_resumed");
    let first_valid = es
        .iter()
        .find(|e| t(e) > 63.0 && e["state"] == "VALID")
        .expect("VALID again later in the drive");
    assert!(
        t(first_valid) >= 63.0 + 5.0 - 1e-6,
        "VALID at {} s, before 5 s of fresh samples",
        t(first_valid)
    );
    let mass = first_valid["vehicle_mass"].as_f64().unwrap();
    let rel = (mass / truth_mass - 1.0) * 100.0;
    assert!(
        rel.abs() < 1.0,
        "first VALID after the gap at {} s: {mass:.1} kg, {rel:+.2} % of {truth_mass:.1} kg",
        t(first_valid)
    );
}

#[test]
fn replay_plot_and_truth_summary() {
    let dir = temp_dir("plot");
    let svg = dir.join("estimates.svg");
    let o = run(&[
        "replay",
        "--plot",
        svg.to_str().unwrap(),
        "--truth",
        TRUTH,
        DRIVE,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("against the truth") && out.contains("VALID"),
        "{out}"
    );
    assert!(
        !dir.join("estimates.svg.partial").exists(),
        "written atomically"
    );
    let svg = std::fs::read_to_string(svg).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("polyline"),
        "an SVG with lines"
    );
    // Every panel, the legend, the band, the truth, the states, the seats.
    for text in [
        "Vehicle mass",
        "Yaw moment of inertia Izz",
        "Masses at the seats",
        "estimate",
        "±1σ",
        "truth",
        "time (s)",
        "Estimate state",
        "INIT",
        "VALID",
        "rear left",
    ] {
        assert!(svg.contains(text), "no {text:?} in the plot");
    }
    assert!(svg.contains("<polygon"), "the 1-sigma band");
}

/// A truth of 1.7e308 kg (plotters loops forever on such an axis) and
/// non-finite values: the plot is drawn, around the estimates, in time.
#[test]
fn replay_plot_survives_absurd_truth_values() {
    let dir = temp_dir("absurd");
    let mut truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join(TRUTH)).unwrap()).unwrap();
    truth["vehicle_mass"] = serde_json::json!(1.7e308);
    truth["phases"][0]["vehicle_mass"] = serde_json::json!(1.7e308);
    truth["phases"][0]["cog_x"] = serde_json::json!(-1e300);
    truth["phases"][0]["seats"]["driver"] = serde_json::json!(1e200);
    let truth_path = dir.join("truth.json");
    std::fs::write(&truth_path, truth.to_string()).unwrap();
    let svg = dir.join("absurd.svg");
    let mut child = bin()
        .args(["replay", "--plot", svg.to_str().unwrap(), "--truth"])
        .arg(&truth_path)
        .arg(DRIVE)
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("replay --plot hangs on a truth of 1.7e308");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert!(status.success());
    let svg = std::fs::read_to_string(svg).unwrap();
    assert!(
        svg.contains("truth off scale: 1.7000e308 kg"),
        "named, not drawn"
    );
    assert!(svg.contains("truth off scale: -1.0000e300 m"));
}

/// The README's figure is what its documented commands make now.
#[test]
fn readme_figure_is_current() {
    let dir = temp_dir("figure");
    let log = dir.join("load-change.log");
    let truth = dir.join("load-change.truth.json");
    let o = run(&[
        "simulate",
        "--scenario",
        "tests/scenarios/load_change_mid_drive.toml",
        "-o",
        log.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = dir.join("replay-load-change.svg");
    let o = run(&[
        "replay",
        "--plot",
        svg.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(&svg).unwrap()
            == std::fs::read(root().join("docs/replay-load-change.svg")).unwrap(),
        "docs/replay-load-change.svg is stale: run the commands in README.md (section Plots)"
    );
}

/// The simulator is deterministic: the bundled drive is what its recipe makes.
#[test]
fn bundled_drive_is_reproducible() {
    let dir = temp_dir("simulate");
    let out = dir.join("d.log");
    let truth = dir.join("d.json");
    let o = run(&[
        "simulate",
        "--scenario",
        "tests/scenarios/d_three_adults_210kg.toml",
        "-o",
        out.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(root().join(DRIVE)).unwrap(),
        "log differs from the bundled one"
    );
    assert_eq!(
        std::fs::read_to_string(&truth).unwrap(),
        std::fs::read_to_string(root().join(TRUTH)).unwrap()
    );
}

/// The frames `replay` broadcasts, decoded by cantools (an independent DBC
/// implementation), carry the estimates of `--json` to within the DBC's
/// resolution (0.1 kg, 1 mm, 1 kg·m², half a step after rounding).
#[test]
fn broadcast_frames_decode_in_cantools_to_the_json_estimates() {
    let dir = temp_dir("cantools");
    let out = dir.join("vipe.log");
    let o = run(&["replay", "--json", "-o", out.to_str().unwrap(), DRIVE]);
    assert!(o.status.success(), "{}", stderr(&o));
    let last: serde_json::Value = serde_json::from_str(stdout(&o).lines().last().unwrap()).unwrap();
    let script = r#"
import sys, json, cantools
db = cantools.database.load_file(sys.argv[1], strict=True)
last = {}
for line in open(sys.argv[2]):
    stamp, iface, frame = line.split()
    ident, data = frame.split('#')
    msg = db.get_message_by_frame_id(int(ident, 16))
    last.update(msg.decode(bytes.fromhex(data), decode_choices=False))
print(json.dumps(last))
"#;
    let py = Command::new("python3")
        .args([
            "-c",
            script,
            root().join("dbc/inertiad.dbc").to_str().unwrap(),
            out.to_str().unwrap(),
        ])
        .output()
        .expect("python3 runs");
    assert!(
        py.status.success(),
        "cantools is needed (pip install cantools): {}",
        String::from_utf8_lossy(&py.stderr)
    );
    let dec: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    let pairs = [
        ("VehicleMass", "vehicle_mass", 0.05),
        ("PayloadMass", "payload_mass", 0.05),
        ("CogX", "cog_x", 0.0005),
        ("CogY", "cog_y", 0.0005),
        ("CogZ", "cog_z", 0.0005),
        ("InertiaXX", "inertia_xx", 0.5),
        ("InertiaYY", "inertia_yy", 0.5),
        ("InertiaZZ", "inertia_zz", 0.5),
    ];
    for (signal, key, tol) in pairs {
        let (a, b) = (dec[signal].as_f64().unwrap(), last[key].as_f64().unwrap());
        assert!(
            (a - b).abs() <= tol + 1e-9,
            "{signal}: cantools {a} vs JSON {b}"
        );
    }
    assert!(
        (dec["MassDriver"].as_f64().unwrap() - last["seats"]["driver"].as_f64().unwrap()).abs()
            <= 0.5 + 1e-9
    );
    assert_eq!(dec["EstimateState"].as_f64().unwrap(), 2.0, "VALID");
}

/// `decode --json` agrees with the frames' own bytes decoded by cantools.
#[test]
fn decode_json_matches_cantools() {
    let o = run(&[
        "decode",
        "--json",
        "--dbc",
        "dbc/reference_vehicle.dbc",
        DRIVE,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let first: serde_json::Value =
        serde_json::from_str(stdout(&o).lines().next().unwrap()).unwrap();
    let line = std::fs::read_to_string(root().join(DRIVE))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_owned();
    let script = r#"
import sys, json, cantools
db = cantools.database.load_file(sys.argv[1])
stamp, iface, frame = sys.argv[2].split()
ident, data = frame.split('#')
print(json.dumps(db.decode_message(int(ident, 16), bytes.fromhex(data), decode_choices=False)))
"#;
    let py = Command::new("python3")
        .args([
            "-c",
            script,
            root().join("dbc/reference_vehicle.dbc").to_str().unwrap(),
            &line,
        ])
        .output()
        .expect("python3 runs");
    assert!(
        py.status.success(),
        "cantools is needed: {}",
        String::from_utf8_lossy(&py.stderr)
    );
    let dec: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    for (k, v) in dec.as_object().unwrap() {
        let ours = first["signals"][k].as_f64().unwrap();
        assert!(
            (ours - v.as_f64().unwrap()).abs() < 1e-9,
            "{k}: {ours} vs {v}"
        );
    }
}

/// docs/validation.md is what `inertiad report` prints now
/// (tools/validation-md.sh, run here into a temporary file): the reference
/// vehicle boarded, its drives with and without seat signals, and the
/// seven-seat MPV; each report's header names the configuration and
/// scenarios it ran with.
#[test]
fn validation_doc_is_current() {
    let dir = temp_dir("validation_md");
    let out = dir.join("validation.md");
    let o = Command::new(root().join("tools/validation-md.sh"))
        .arg(env!("CARGO_BIN_EXE_inertiad"))
        .arg(&out)
        .current_dir(root())
        .output()
        .expect("the script runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let made = std::fs::read_to_string(&out).unwrap();
    for (title, command, dbc) in [
        (
            "# Validation of the reference saloon: ",
            "`inertiad report --config config/inertiad.toml --scenarios tests/scenarios/boarding`",
            "encoded through `dbc/reference_vehicle.dbc`",
        ),
        (
            "# Validation of the reference saloon: ",
            "`inertiad report --config config/inertiad.toml`",
            "encoded through `dbc/reference_vehicle.dbc`",
        ),
        (
            "# Validation of the reference saloon: estimated against true inertial parameters, without door and belt signals",
            "`inertiad report --config config/inertiad.toml --without-seat-signals`",
            "encoded through `dbc/reference_vehicle.dbc`",
        ),
        (
            "# Validation of the mpv7 seven-seat MPV: ",
            "`inertiad report --config config/mpv7.toml --scenarios tests/scenarios/mpv7`",
            "encoded through `dbc/mpv7_vehicle.dbc`",
        ),
    ] {
        assert!(
            made.contains(title) && made.contains(command) && made.contains(dbc),
            "{title} / {command}: {made}"
        );
    }
    let doc = std::fs::read_to_string(root().join("docs/validation.md")).unwrap();
    assert!(
        doc == made,
        "docs/validation.md is stale: run tools/validation-md.sh"
    );
}

/// A 72-signal input message (`VEH_Status`) and a 70-signal `VIPE_Mass`:
/// `simulate` writes the drive through the wide input DBC and `replay` reads
/// it and broadcasts through the wide output DBC, without a panic and with
/// the estimates of the reference DBCs (the extra signals carry no role).
#[test]
fn simulate_and_replay_handle_messages_with_many_signals() {
    let dir = temp_dir("wide");
    std::fs::write(dir.join("wide_in.dbc"), inertiad_testkit::wide_input_dbc()).unwrap();
    std::fs::write(
        dir.join("wide_out.dbc"),
        inertiad_testkit::wide_output_dbc(),
    )
    .unwrap();
    let text = std::fs::read_to_string(root().join("config/inertiad.toml")).unwrap();
    let wide = text
        .replace("\"../dbc/reference_vehicle.dbc\"", "\"wide_in.dbc\"")
        .replace("\"../dbc/inertiad.dbc\"", "\"wide_out.dbc\"");
    assert_ne!(wide, text);
    let wide_config = dir.join("wide.toml");
    std::fs::write(&wide_config, wide).unwrap();
    let scenario = dir.join("short.toml");
    std::fs::write(
        &scenario,
        "name = \"short\"\nseed = 3\nduration_s = 12.0\n[road]\nclass = \"B\"\n\
         [occupants.driver]\nmass_kg = 80.0\nstature_m = 1.8\nsex = \"male\"\n",
    )
    .unwrap();
    let mut outputs = Vec::new();
    for (name, config) in [
        ("wide", wide_config.to_str().unwrap()),
        ("reference", "config/inertiad.toml"),
    ] {
        let log = dir.join(format!("{name}.log"));
        let o = run(&[
            "simulate",
            "--config",
            config,
            "--scenario",
            scenario.to_str().unwrap(),
            "-o",
            log.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let sent = dir.join(format!("{name}.out.log"));
        let o = run(&[
            "replay",
            "--config",
            config,
            "--json",
            "-q",
            "-o",
            sent.to_str().unwrap(),
            log.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        // The drive samples 0 ..= 12.0 s: updates at 0.1 .. 12.0 s.
        assert_eq!(stdout(&o).lines().count(), 120, "{name}");
        outputs.push(stdout(&o));
    }
    assert_eq!(outputs[0], outputs[1]);
}

/// The reference configuration with a third row of two seats after the rear
/// seats (so seven seats, then the luggage: eight broadcast points).
fn seven_seat_config(output_dbc: &str) -> String {
    let text = std::fs::read_to_string(root().join("config/inertiad.toml")).unwrap();
    let third_row = "[allocation.third_row_left]\n\
        h_point_m = [3.050, 0.400, 0.620]\n\
        prior = [\n  { kind = \"normal\", label = \"adult\", weight = 0.15, mean_kg = 75.0, sigma_kg = 15.0, min_kg = 35.0, max_kg = 160.0 },\n  { kind = \"empty\", weight = 0.85 },\n]\n\n\
        [allocation.third_row_right]\n\
        h_point_m = [3.050, -0.400, 0.620]\n\
        prior = [\n  { kind = \"normal\", label = \"adult\", weight = 0.15, mean_kg = 75.0, sigma_kg = 15.0, min_kg = 35.0, max_kg = 160.0 },\n  { kind = \"empty\", weight = 0.85 },\n]\n\n";
    let at = text.find("# The luggage is a solid cuboid").unwrap();
    let out = format!("{}{third_row}{}", &text[..at], &text[at..]);
    out.replace(
        "\"../dbc/reference_vehicle.dbc\"",
        &format!("{:?}", root().join("dbc/reference_vehicle.dbc")),
    )
    .replace("\"../dbc/inertiad.dbc\"", &format!("{output_dbc:?}"))
}

/// A vehicle with seven seats is configuration only: its seats are named in
/// the JSON as the configuration names them, in its order; the first six
/// points go out in `VIPE_Occupancy`, the 7th and 8th in `VIPE_Occupancy2`
/// (checked by decoding the broadcast log with the same DBC: each within
/// the signal's 1 kg resolution of the JSON); with the reference output DBC,
/// which has no place for them, the configuration is refused.
#[test]
fn a_seven_seat_vehicle_broadcasts_its_seats_by_name() {
    let dir = temp_dir("seven-seats");
    let header = "SG_ Crc : 0|8@1+ (1,0) [0|255] \"\" CHASSIS\n \
                  SG_ AliveCounter : 8|4@1+ (1,0) [0|15] \"\" CHASSIS\n ";
    let dbc = inertiad_testkit::output_dbc_text()
        .replace(
            "SG_ MassLuggage : 52|12@1+ (1,0) [0|4095] \"kg\" CHASSIS",
            "SG_ MassThirdRowLeft : 52|8@1+ (1,0) [0|250] \"kg\" CHASSIS",
        )
        .replace("CM_ SG_ 1699 MassLuggage", "CM_ SG_ 1699 MassThirdRowLeft")
        .replace(
            "CM_ SG_ 1703 OccupiedLuggage",
            "CM_ SG_ 1703 OccupiedThirdRowLeft",
        )
        .replace(
            "CM_ SG_ 1703 SigmaMassLuggage",
            "CM_ SG_ 1703 SigmaMassThirdRowLeft",
        )
        .replace("OccupiedLuggage : 52|1", "OccupiedThirdRowLeft : 52|1")
        .replace("SigmaMassLuggage : 53|7", "SigmaMassThirdRowLeft : 53|7")
        .replace(
            "BO_ 1700 VIPE_Uncertainty",
            &format!(
                "BO_ 1701 VIPE_Occupancy2: 8 VIPE\n {header}\
                 SG_ MassThirdRowRight : 12|8@1+ (1,0) [0|250] \"kg\" CHASSIS\n \
                 SG_ MassLuggage : 20|12@1+ (1,0) [0|4095] \"kg\" CHASSIS\n\n\
                 BO_ 1704 VIPE_SeatSigma2: 8 VIPE\n {header}\
                 SG_ OccupiedThirdRowRight : 12|1@1+ (1,0) [0|1] \"\" CHASSIS\n \
                 SG_ SigmaMassThirdRowRight : 13|7@1+ (0.5,0) [0|63.5] \"kg\" CHASSIS\n \
                 SG_ OccupiedLuggage : 20|1@1+ (1,0) [0|1] \"\" CHASSIS\n \
                 SG_ SigmaMassLuggage : 21|7@1+ (0.5,0) [0|63.5] \"kg\" CHASSIS\n\n\
                 BO_ 1700 VIPE_Uncertainty"
            ),
        );
    let dbc_path = dir.join("seven_out.dbc");
    std::fs::write(&dbc_path, dbc).unwrap();
    let config = dir.join("seven.toml");
    std::fs::write(&config, seven_seat_config(dbc_path.to_str().unwrap())).unwrap();
    let refused = dir.join("refused.toml");
    let reference_out = root().join("dbc/inertiad.dbc");
    std::fs::write(&refused, seven_seat_config(reference_out.to_str().unwrap())).unwrap();

    let o = run(&["check-config", "--config", config.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["check-config", "--config", refused.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(78), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("no signal `MassThirdRowLeft`"),
        "{}",
        stderr(&o)
    );

    let scenario = dir.join("third-row.toml");
    std::fs::write(
        &scenario,
        "name = \"third row\"\nseed = 5\nduration_s = 30.0\n[road]\nclass = \"B\"\n\
         [occupants.driver]\nmass_kg = 80.0\nstature_m = 1.8\nsex = \"male\"\n\
         [occupants.third_row_right]\nmass_kg = 70.0\nstature_m = 1.75\nsex = \"female\"\n",
    )
    .unwrap();
    let log = dir.join("drive.log");
    let truth = dir.join("truth.json");
    let o = run(&[
        "simulate",
        "--config",
        config.to_str().unwrap(),
        "--scenario",
        scenario.to_str().unwrap(),
        "-o",
        log.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    assert!(truth["seats"].is_object(), "{truth}");
    let true_seats = &truth["seats"];
    let sent = dir.join("sent.log");
    let o = run(&[
        "replay",
        "--config",
        config.to_str().unwrap(),
        "--json",
        "-q",
        "-o",
        sent.to_str().unwrap(),
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let last: serde_json::Value = serde_json::from_str(stdout(&o).lines().last().unwrap()).unwrap();
    let seats = last["seats"].as_object().unwrap();
    let line = stdout(&o).lines().last().unwrap().to_owned();
    let names = keys_in_order(&line, "seats");
    let expected = [
        "driver",
        "front_passenger",
        "rear_left",
        "rear_center",
        "rear_right",
        "third_row_left",
        "third_row_right",
        "luggage",
    ];
    assert_eq!(names, expected);
    // The truth file (a serde_json map, keys sorted) names the same points.
    let mut true_names: Vec<&str> = true_seats
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    let mut sorted = expected.to_vec();
    sorted.sort_unstable();
    true_names.sort_unstable();
    assert_eq!(true_names, sorted);
    // The occupants are told apart: the third-row passenger is weighed
    // within 10 kg (the drive's accuracy at a seat, docs/validation.md).
    for seat in ["driver", "third_row_right"] {
        let (got, want) = (
            seats[seat].as_f64().unwrap(),
            true_seats[seat].as_f64().unwrap(),
        );
        assert!((got - want).abs() < 10.0, "{seat}: {got} vs {want}");
    }

    // The broadcast: the last VIPE_Occupancy and VIPE_Occupancy2 decode to
    // the last estimate's seats.
    let o = run(&[
        "decode",
        "--dbc",
        dbc_path.to_str().unwrap(),
        "--json",
        sent.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut latest = std::collections::BTreeMap::new();
    for line in stdout(&o).lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if let Some(m) = v["message"].as_str() {
            latest.insert(m.to_owned(), v["signals"].clone());
        }
    }
    for (message, signal, seat) in [
        ("VIPE_Occupancy", "MassDriver", "driver"),
        ("VIPE_Occupancy", "MassThirdRowLeft", "third_row_left"),
        ("VIPE_Occupancy2", "MassThirdRowRight", "third_row_right"),
        ("VIPE_Occupancy2", "MassLuggage", "luggage"),
    ] {
        let sent = latest[message][signal].as_f64().unwrap();
        let json = seats[seat].as_f64().unwrap().clamp(0.0, 250.0);
        assert!((sent - json).abs() <= 0.5, "{signal}: {sent} vs {json}");
    }
}

/// The keys of the first object `"field": {...}` in JSON text, in the order
/// written (serde_json's map sorts them; the order is the contract here).
/// The object's values must be numbers.
fn keys_in_order(json: &str, field: &str) -> Vec<String> {
    let at = json
        .find(&format!("\"{field}\""))
        .expect("the field is there");
    let open = at + json[at..].find('{').unwrap();
    let close = open + json[open..].find('}').unwrap();
    json[open + 1..close]
        .split(',')
        .map(|kv| {
            kv.split(':')
                .next()
                .unwrap()
                .trim()
                .trim_matches('"')
                .to_owned()
        })
        .collect()
}

/// `static` on the seven-seat MPV: the spring tables at the empty car's
/// compressions weigh it as by hand, (2·(4700 − 0.4·28) + 2·(4300 + 0.4·38)) N
/// / 9.80665 + 4·(55 + 52)/2 kg = 18008 / 9.80665 + 214 = 2050.3 kg (within
/// 0.1 kg), and the seats' column is as wide as the longest configured
/// name, every value right-aligned in one column.
#[test]
fn static_on_the_mpv_weighs_it_and_aligns_its_seat_names() {
    let o = run(&[
        "static",
        "--config",
        "config/mpv7.toml",
        "--disp",
        "-0.4",
        "-0.4",
        "0.4",
        "0.4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mass: f64 = text
        .lines()
        .find(|l| l.trim_start().starts_with("vehicle mass"))
        .and_then(|l| l.split_whitespace().nth(2))
        .unwrap()
        .parse()
        .unwrap();
    assert!((mass - 2050.3).abs() < 0.1, "{mass}");
    let rows: Vec<&str> = text
        .lines()
        .skip_while(|l| l.trim() != "seats")
        .skip(1)
        .collect();
    assert_eq!(rows.len(), 8, "{text}");
    assert!(
        rows[3].trim_start().starts_with("second row center"),
        "{text}"
    );
    let kg_at: Vec<usize> = rows.iter().map(|r| r.find(" kg").unwrap()).collect();
    assert!(kg_at.iter().all(|&k| k == kg_at[0]), "{text}");
}
