//! The UDS server's identifiers against the frames the gateway reads and
//! sends: a tester's request on an identifier an input uses would be
//! decoded as a sensor frame (and a sensor frame taken for a request), and a
//! response on a broadcast's identifier would reach a chassis controller as
//! an estimate. Each is refused when the gateway is built, with the message
//! it collides with, so that `check-config` says it before the car does.

use crate::GatewayError;
use crate::mapping::{InputMap, OutputMap};
use inertiad_config::Config;

/// Refuse a `[diagnostics]` identifier that an input message uses on an
/// interface the gateway reads from, or a broadcast uses on the output
/// interface, when the server is on that interface. Identifiers of another
/// width (11-bit against 29-bit) are other identifiers.
pub(crate) fn check(
    config: &Config,
    inputs: &InputMap,
    outputs: &OutputMap,
) -> Result<(), GatewayError> {
    let Some(d) = config.diagnostics.as_ref().filter(|d| d.enabled) else {
        return Ok(());
    };
    let read_ids = inputs.ids();
    let mut buses = Vec::new();
    if config.can.input_interfaces.contains(&d.interface) {
        let db = inputs.database();
        let read = db
            .messages()
            .iter()
            .filter(|m| read_ids.contains(&(m.id(), m.is_extended())));
        buses.push((db.source_name(), read.collect::<Vec<_>>()));
    }
    if config.can.output_interface == d.interface {
        let db = outputs.database();
        buses.push((db.source_name(), db.messages().iter().collect()));
    }
    let ids = [
        ("diagnostics.physical_request_id", d.physical_request_id),
        ("diagnostics.physical_response_id", d.physical_response_id),
        ("diagnostics.functional_request_id", d.functional_request_id),
    ];
    for (key, id) in ids {
        for (dbc, messages) in &buses {
            if let Some(m) = messages
                .iter()
                .find(|m| m.id() == id && m.is_extended() == d.extended_ids)
            {
                return Err(GatewayError::DiagnosticId {
                    key,
                    id,
                    interface: d.interface.clone(),
                    dbc: (*dbc).to_owned(),
                    message: m.name().to_owned(),
                });
            }
        }
    }
    Ok(())
}
