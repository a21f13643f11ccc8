//! `inertiad check-config`: load everything `run` loads (the configuration,
//! its DBCs, every signal role and unit, the gateway) and stop there, so that
//! a file it passes is one `run` and `replay` accept, and a file it rejects
//! gets the line `run` would print, with the same exit status (78).

use super::ShellError;
use super::load::{self, LoadedConfig};
use std::path::Path;

/// Check `config` (default as for the other tools); with `dbc_dir`, read the
/// DBCs by file name from that folder (a configuration naming installed
/// paths, checked before installation). The secured inputs' keys must be
/// there as `run` reads them (`secoc_key`, else the credentials), and fit
/// the gateway.
pub fn run(
    config: Option<&Path>,
    dbc_dir: Option<&Path>,
    secoc_key: Option<&Path>,
) -> Result<(), ShellError> {
    let loaded = load::config_or_default(config)?;
    let mut line = check(&loaded, dbc_dir)?;
    if load::has_secoc(&loaded.config) {
        let source = match secoc_key {
            Some(p) => load::SecOcKeySource::File(p),
            None => load::SecOcKeySource::Credentials,
        };
        // Read as `run` reads them; the line names the messages, never a key.
        load::secoc_keys(&loaded.config, source)?;
        let secured: Vec<String> = loaded
            .config
            .can
            .inputs()
            .filter(|i| i.secoc.is_some())
            .map(|i| i.message.to_owned())
            .chain(
                loaded
                    .config
                    .can
                    .output_secoc
                    .as_ref()
                    .map(|_| "the broadcasts (VIPE_*)".to_owned()),
            )
            .collect();
        if let Some(head) = line.strip_suffix(")\n") {
            line = format!("{head}; SecOC on {} with its key)\n", secured.join(", "));
        }
    }
    super::print_stdout(&line)
}

/// The check of a loaded configuration, what [`run`] does once the file is
/// read (and what `calibrate -o` runs on the text it writes, as if it lay
/// at its destination): its DBCs, resolved as `run` resolves them, and the
/// gateway built from them. Returns the report line.
pub fn check(loaded: &LoadedConfig, dbc_dir: Option<&Path>) -> Result<String, ShellError> {
    let source = loaded.source_name();
    let (input_db, output_db) = load::dbcs_in(loaded, dbc_dir)?;
    let (input_name, mut output_name) = (
        input_db.source_name().to_owned(),
        output_db.source_name().to_owned(),
    );
    // On classic frames SecOC adds the cryptographic PDUs' identifiers.
    if let Some(c) = &loaded.config.can.output_secoc
        && output_db
            .messages()
            .iter()
            .any(|m| m.name().starts_with("VIPE_") && !m.is_fd())
    {
        output_name = format!(
            "{output_name} with SecOC cryptographic PDUs on ID + {:#x}",
            c.crypto_id_offset
        );
    }
    load::gateway(&loaded.config, &source, input_db, output_db)?;
    Ok(format!(
        "{source}: ok ({}; inputs {input_name}, outputs {output_name}; {})\n",
        loaded.config.vehicle.name,
        diagnostics_summary(loaded.config.diagnostics.as_ref())
    ))
}

/// What `[diagnostics]` serves, for the report line.
fn diagnostics_summary(d: Option<&crate::config::DiagnosticsConfig>) -> String {
    match d {
        Some(d) if d.enabled => format!(
            "diagnostics on {} requests 0x{:X} functional 0x{:X} responses 0x{:X}, P2 {} ms, P2* {} ms",
            d.interface,
            d.physical_request_id,
            d.functional_request_id,
            d.physical_response_id,
            d.p2_ms,
            d.p2_star_ms
        ),
        _ => "diagnostics off".to_owned(),
    }
}
