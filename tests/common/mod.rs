//! Helpers shared by the integration tests.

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
#![allow(dead_code)] // each test crate uses its own share of them

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `inertiad ARGS`, run in the repository's root, to completion.
pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the binary runs")
}

/// A command's standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A command's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh, empty directory of this test crate's own under the system's
/// temporary directory (`inertiad-<crate>-<name>-<pid>`).
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "inertiad-{}-{name}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A path in the repository.
pub fn manifest(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The reference vehicle's input DBC text.
pub fn input_dbc_text() -> String {
    std::fs::read_to_string(manifest("dbc/reference_vehicle.dbc")).unwrap()
}

/// The daemon's output DBC text.
pub fn output_dbc_text() -> String {
    std::fs::read_to_string(manifest("dbc/inertiad.dbc")).unwrap()
}

/// `dbc` with message `message` (whose `BO_` line has id `id`) widened to
/// `total` signals: an 8-bit multiplexor at `mux_bit` and `total − existing
/// − 1` multiplexed 8-bit signals after it, one per multiplexor value, so
/// they fit the same 8 bytes without overlapping. None of them is a role's
/// signal, so decoding and encoding the roles must be unaffected.
pub fn widened(dbc: &str, id: u32, total: usize, mux_bit: u32, node: &str) -> String {
    let header = format!("BO_ {id} ");
    let start = dbc.find(&header).expect("the message is in the DBC");
    let block_end = dbc[start..].find("\n\n").map_or(dbc.len(), |i| start + i);
    let existing = dbc[start..block_end].matches(" SG_ ").count();
    let extra = total - existing - 1;
    let mut added = format!("\n SG_ WideMux M : {mux_bit}|8@1+ (1,0) [0|0] \"\" {node}");
    for k in 0..extra {
        added.push_str(&format!(
            "\n SG_ WideSig{k} m{k} : {}|8@1+ (1,0) [0|0] \"\" {node}",
            mux_bit + 8
        ));
    }
    format!("{}{}{}", &dbc[..block_end], added, &dbc[block_end..])
}

/// The reference input DBC with a 72-signal `VEH_Status` (0x300).
pub fn wide_input_dbc() -> String {
    widened(&input_dbc_text(), 768, 72, 24, "VIPE")
}

/// The output DBC with a 70-signal `VIPE_Mass` (0x6A0).
pub fn wide_output_dbc() -> String {
    widened(&output_dbc_text(), 1696, 70, 40, "CHASSIS")
}

/// The reference vehicle's input and output DBCs, parsed.
pub fn reference_dbs() -> (inertiad::codec::Database, inertiad::codec::Database) {
    let input = inertiad::codec::Database::from_dbc_str(
        include_str!("../../dbc/reference_vehicle.dbc"),
        "reference_vehicle.dbc",
    )
    .unwrap();
    let output = inertiad::codec::Database::from_dbc_str(
        include_str!("../../dbc/inertiad.dbc"),
        "inertiad.dbc",
    )
    .unwrap();
    (input, output)
}

/// The reference configuration without its door and belt signals: eqs.
/// (3)–(5) alone, as in the paper.
pub fn without_seat_signals() -> inertiad::config::Config {
    inertiad::config::Config::reference()
        .without_seat_signals()
        .unwrap()
}
