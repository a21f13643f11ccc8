//! The UDS server's identifiers against the messages the gateway reads and
//! broadcasts on the same interface: a clash is refused when the gateway is
//! built, naming the key, the identifier and the message.

use inertiad_config::{Config, UncheckedConfig};
use inertiad_gateway::{Gateway, GatewayError};
use inertiad_testkit::reference_dbs;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// The gateway of the reference configuration changed by `edit` (which
/// the configuration's own checks accept: the clash is the gateway's to
/// see, with the DBCs).
fn build(edit: impl FnOnce(&mut UncheckedConfig)) -> Result<Gateway, GatewayError> {
    let config = Config::reference()
        .modified(edit)
        .expect("a valid configuration");
    let (input, output) = reference_dbs();
    Gateway::new(&config, input, output, ChaCha8Rng::seed_from_u64(1))
}

fn refusal(edit: impl FnOnce(&mut UncheckedConfig)) -> String {
    match build(edit) {
        Ok(_) => panic!("the gateway was built"),
        Err(e) => e.to_string(),
    }
}

/// The reference input DBC's identifier of `message`.
fn input_id(message: &str) -> u32 {
    reference_dbs()
        .0
        .message_by_name(message)
        .unwrap_or_else(|| panic!("no {message}"))
        .id()
}

#[test]
fn the_reference_servers_identifiers_clash_with_nothing() {
    assert!(build(|_| {}).is_ok());
}

#[test]
fn a_response_on_a_broadcasts_identifier_is_refused_naming_the_message() {
    let e = refusal(|c| c.diagnostics.as_mut().unwrap().physical_response_id = 0x6A0);
    assert_eq!(
        e,
        "diagnostics.physical_response_id: 0x6A0 on can0 is message `VIPE_Mass` of \
         inertiad.dbc already: the tester's frames and the message's would be taken \
         for each other"
    );
}

#[test]
fn a_request_on_an_inputs_identifier_is_refused() {
    let id = input_id("SUSP_Displacement");
    let e = refusal(|c| c.diagnostics.as_mut().unwrap().functional_request_id = id);
    assert!(
        e.starts_with(&format!(
            "diagnostics.functional_request_id: 0x{id:X} on can0 is message `SUSP_Displacement`"
        )),
        "{e}"
    );
}

#[test]
fn the_same_identifier_on_another_interface_or_width_is_another_identifier() {
    let id = input_id("SUSP_Displacement");
    assert!(
        build(|c| {
            let d = c.diagnostics.as_mut().unwrap();
            d.interface = "can1".to_owned();
            d.physical_request_id = id;
            d.physical_response_id = 0x6A0;
        })
        .is_ok()
    );
    assert!(
        build(|c| {
            let d = c.diagnostics.as_mut().unwrap();
            d.extended_ids = true;
            d.physical_request_id = id;
            d.physical_response_id = 0x6A0;
        })
        .is_ok()
    );
}

#[test]
fn a_disabled_server_clashes_with_nothing() {
    assert!(
        build(|c| {
            let d = c.diagnostics.as_mut().unwrap();
            d.enabled = false;
            d.physical_response_id = 0x6A0;
        })
        .is_ok()
    );
}
