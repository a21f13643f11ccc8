//! The CAN section (DBCs, interface names, input messages, door and belt
//! switches, scaling) and the daemon's (state file).

use super::{Check, fail, within_as};
use crate::UncheckedConfig;
use inertiad_can::candump::IfName;
use inertiad_estimator::STANDARD_GRAVITY_MPS2;
use inertiad_estimator::input::{InputRole, MAX_SWITCHES};

impl UncheckedConfig {
    /// `[can]` and its input messages.
    pub(super) fn validate_can(&self) -> Check {
        let c = &self.can;
        for (k, v) in [
            ("can.input_dbc", &c.input_dbc),
            ("can.output_dbc", &c.output_dbc),
        ] {
            if v.is_empty() {
                return fail(k, "must not be empty");
            }
        }
        if c.input_interfaces.is_empty() {
            return fail(
                "can.input_interfaces",
                "must list at least one interface name",
            );
        }
        // A name the kernel cannot have would be retried for ever: Linux
        // takes 1 to 15 bytes (IFNAMSIZ − 1), no whitespace, no '/' or ':'
        // (an alias separator), not "." or ".." (net/core/dev.c,
        // dev_valid_name).
        let interfaces = c
            .input_interfaces
            .iter()
            .enumerate()
            .map(|(i, n)| (format!("can.input_interfaces[{i}]"), n))
            .chain([("can.output_interface".to_owned(), &c.output_interface)]);
        for (k, name) in interfaces {
            if let Err(e) = IfName::new(name) {
                return fail(k, format!("`{name}` is not an interface name: {e}"));
            }
            if name.len() > 15 || name.contains(['/', ':']) || name == "." || name == ".." {
                return fail(
                    k,
                    format!(
                        "`{name}` is not a Linux interface name (1 to 15 bytes, no '/' or ':', not . or ..)"
                    ),
                );
            }
        }
        if let Some(sync) = &c.secoc_sync {
            if let Err((field, reason)) = sync.check() {
                return fail(format!("can.secoc_sync.{field}"), reason);
            }
            if !c.inputs().any(|i| {
                i.secoc
                    .is_some_and(|s| s.layout == crate::SecOcLayout::Toyota)
            }) {
                return fail(
                    "can.secoc_sync",
                    "no input is secured in Toyota's layout (`[can.<role>.secoc] layout = \"toyota\"`): nothing to synchronise",
                );
            }
        }
        if let Some(out) = &c.output_secoc
            && let Err((field, reason)) = out.check()
        {
            return fail(format!("can.output_secoc.{field}"), reason);
        }
        for input in c.inputs() {
            if input.message.is_empty() {
                return fail(input.key("message"), "must not be empty");
            }
            if input.alive_counter.is_some_and(str::is_empty) {
                return fail(input.key("alive_counter"), "must not be empty");
            }
            if let Some(e2e) = input.e2e
                && let Err((field, reason)) = e2e.check()
            {
                return fail(input.key(&format!("e2e.{field}")), reason);
            }
            if let Some(secoc) = input.secoc
                && let Err((field, reason)) = secoc.check()
            {
                return fail(input.key(&format!("secoc.{field}")), reason);
            }
            // Chassis signals are sent every 0.5 ms to 1 s; status and belts
            // up to 10 s.
            let slowest = match input.role {
                InputRole::Suspension | InputRole::Acceleration => 1.0,
                InputRole::VehicleStatus | InputRole::SeatBelts => 10.0,
            };
            within_as(
                &input.key("cycle_s"),
                input.cycle_s,
                0.0005,
                slowest,
                "a CAN message's cycle time",
            )?;
        }
        let v = &c.vehicle_status;
        if v.speed_signal.is_empty() {
            return fail("can.vehicle_status.speed_signal", "must not be empty");
        }
        if v.door_signal.as_deref().is_some_and(str::is_empty) {
            return fail("can.vehicle_status.door_signal", "must not be empty");
        }
        for (key, signal) in [
            ("fuel_level_signal", &v.fuel_level_signal),
            ("roof_rack_signal", &v.roof_rack_signal),
            ("trailer_signal", &v.trailer_signal),
        ] {
            if signal.as_deref().is_some_and(str::is_empty) {
                return fail(format!("can.vehicle_status.{key}"), "must not be empty");
            }
        }
        if v.door_signal.is_none() && v.doors.is_empty() {
            return fail(
                "can.vehicle_status.door_signal",
                "is needed when no per-door switches (doors) are configured: \
                 a load may change while a door is open",
            );
        }
        let points = self.allocation.point_names();
        for (i, door) in v.doors.iter().enumerate() {
            let key = format!("can.vehicle_status.doors[{i}]");
            if door.signal.is_empty() {
                return fail(format!("{key}.signal"), "must not be empty");
            }
            if door.serves.is_empty() {
                return fail(
                    format!("{key}.serves"),
                    "must name the allocation points reached through the door",
                );
            }
            for point in &door.serves {
                if !points.contains(&point.as_str()) {
                    return fail(
                        format!("{key}.serves"),
                        format!(
                            "`{point}` is not an allocation point (one of {})",
                            points.join(", ")
                        ),
                    );
                }
            }
        }
        if v.doors.len() > MAX_SWITCHES {
            return fail(
                "can.vehicle_status.doors",
                format!("at most {MAX_SWITCHES} doors"),
            );
        }
        if let Some(b) = &c.seat_belts {
            let seats = self.allocation.seat_names();
            if b.belts.is_empty() || b.belts.len() > MAX_SWITCHES {
                return fail(
                    "can.seat_belts.belts",
                    format!("must list 1 to {MAX_SWITCHES} belts"),
                );
            }
            for (i, belt) in b.belts.iter().enumerate() {
                let key = format!("can.seat_belts.belts[{i}]");
                if belt.signal.is_empty() {
                    return fail(format!("{key}.signal"), "must not be empty");
                }
                if !seats.contains(&belt.seat.as_str()) {
                    return fail(
                        format!("{key}.seat"),
                        format!(
                            "`{}` is not a seat (one of {})",
                            belt.seat,
                            seats.join(", ")
                        ),
                    );
                }
                if b.belts[..i].iter().any(|o| o.seat == belt.seat) {
                    return fail(
                        format!("{key}.seat"),
                        format!("`{}` has a belt already", belt.seat),
                    );
                }
            }
        }
        // The DBC's unit converts to SI; scale only flips a sign or trims a
        // gain, so a factor beyond 10 is a unit error.
        let scaled = |key: String, s: f64| {
            if s.is_finite() && (0.1..=10.0).contains(&s.abs()) {
                Ok(())
            } else {
                fail(
                    key,
                    format!(
                        "must be a factor of magnitude 0.1 to 10 (a sign or a gain; the DBC's unit \
                         converts to SI), got {s}"
                    ),
                )
            }
        };
        for i in 0..4 {
            scaled(format!("can.suspension.scale[{i}]"), c.suspension.scale[i])?;
            within_as(
                &format!("can.suspension.offset_m[{i}]"),
                c.suspension.offset_m[i],
                -0.5,
                0.5,
                "a wheel's travel, in m",
            )?;
        }
        for i in 0..3 {
            scaled(
                format!("can.acceleration.scale[{i}]"),
                c.acceleration.scale[i],
            )?;
            within_as(
                &format!("can.acceleration.offset_mps2[{i}]"),
                c.acceleration.offset_mps2[i],
                -2.0 * STANDARD_GRAVITY_MPS2,
                2.0 * STANDARD_GRAVITY_MPS2,
                "within 2 g",
            )?;
        }
        Ok(())
    }

    /// `[daemon]`.
    pub(super) fn validate_daemon(&self) -> Check {
        // The daemon writes its state at most once a second (flash wear), and
        // at least once a day so a restart finds a recent estimate.
        within_as(
            "daemon.persist_period_s",
            self.daemon.persist_period_s,
            1.0,
            86_400.0,
            "once a second to once a day",
        )?;
        if self.daemon.state_directory.is_empty() {
            return fail("daemon.state_directory", "must not be empty");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::refused;
    use toml_edit::value;

    #[test]
    fn an_interface_alias_is_refused_at_the_output_interface() {
        let (key, reason) = refused(|doc| doc["can"]["output_interface"] = value("can0:1"));
        assert_eq!(key, "can.output_interface");
        assert_eq!(
            reason,
            "`can0:1` is not a Linux interface name (1 to 15 bytes, no '/' or ':', not . or ..)"
        );
    }

    #[test]
    fn a_door_serving_an_unknown_point_is_refused() {
        let (key, reason) = refused(|doc| {
            doc["can"]["vehicle_status"]["doors"][0]["serves"][0] = value("boot");
        });
        assert_eq!(key, "can.vehicle_status.doors[0].serves");
        assert!(
            reason.starts_with("`boot` is not an allocation point (one of driver, "),
            "{reason}"
        );
    }

    #[test]
    fn a_secoc_section_is_checked_with_its_role_and_field_in_the_key() {
        use super::super::testing::refusal;
        let secured = |doc: &mut toml_edit::DocumentMut| {
            doc["can"]["seat_belts"]["secoc"] = toml_edit::table();
            doc["can"]["seat_belts"]["secoc"]["layout"] = value("toyota");
        };
        assert_eq!(refusal(secured), None);
        let (key, reason) = refused(|doc| {
            secured(doc);
            doc["can"]["seat_belts"]["secoc"]["key"] = value("/etc/inertiad/secoc-key");
        });
        assert_eq!(key, "can.seat_belts.secoc.key");
        assert!(reason.contains("not a credential name"), "{reason}");
        let (key, reason) = refused(|doc| {
            secured(doc);
            doc["can"]["seat_belts"]["secoc"]["layout"] = value("generic");
            doc["can"]["seat_belts"]["secoc"]["payload_bytes"] = value(4);
            doc["can"]["seat_belts"]["secoc"]["freshness_bits"] = value(32);
            doc["can"]["seat_belts"]["secoc"]["freshness_tx_bits"] = value(8);
        });
        assert_eq!(key, "can.seat_belts.secoc.mac_bits");
        assert_eq!(reason, "the generic layout needs it");
    }

    #[test]
    fn a_sync_message_needs_a_toyota_secured_input_and_a_standard_id() {
        use super::super::testing::refusal;
        let sync = |doc: &mut toml_edit::DocumentMut| {
            doc["can"]["secoc_sync"] = toml_edit::table();
        };
        let (key, reason) = refused(sync);
        assert_eq!(key, "can.secoc_sync");
        assert!(
            reason.contains("no input is secured in Toyota's layout"),
            "{reason}"
        );
        let secured = |doc: &mut toml_edit::DocumentMut| {
            sync(doc);
            doc["can"]["seat_belts"]["secoc"] = toml_edit::table();
            doc["can"]["seat_belts"]["secoc"]["layout"] = value("toyota");
        };
        assert_eq!(refusal(secured), None);
        let (key, reason) = refused(|doc| {
            secured(doc);
            doc["can"]["secoc_sync"]["id"] = value(0x800);
        });
        assert_eq!(key, "can.secoc_sync.id");
        assert_eq!(reason, "0x800 is not a standard (11-bit) identifier");
        let (key, _) = refused(|doc| {
            secured(doc);
            doc["can"]["secoc_sync"]["key"] = value("a/b");
        });
        assert_eq!(key, "can.secoc_sync.key");
    }

    #[test]
    fn a_suspension_scale_of_a_unit_error_is_refused() {
        // mm read as m: a factor of 1000.
        let (key, _) = refused(|doc| doc["can"]["suspension"]["scale"][2] = value(1000.0));
        assert_eq!(key, "can.suspension.scale[2]");
    }

    #[test]
    fn persisting_more_than_once_a_second_is_refused() {
        let (key, reason) = refused(|doc| doc["daemon"]["persist_period_s"] = value(0.5));
        assert_eq!(key, "daemon.persist_period_s");
        assert_eq!(
            reason,
            "must be within [1, 86400] (once a second to once a day), got 0.5"
        );
    }
}
