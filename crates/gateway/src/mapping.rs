//! The mapping between a vehicle's DBC and the estimator's roles: which
//! message and signals carry which input, in which unit, with which
//! calibration, and which output signal carries which estimate.
//!
//! Owns: [`InputMap`] (a frame to a role-named [`SensorReading`] or a counted
//! [`Rejection`], and a reading back to its frame, for the simulator) and
//! [`OutputMap`] (an [`Estimate`] to the output DBC's `VIPE_*` frames). Both
//! are resolved once against their DBC, with scratch buffers sized to each
//! message, so any message the codec loads works whatever its signal count.
//! Alive counters wrap at their signal's width. Supervision (what a rejected
//! frame or a frozen counter means) is the gateway's.
//!
//! Units: the input signals' DBC units are converted to SI here (mm, cm, m;
//! m/s², g; km/h, m/s, mph); the configuration's `scale` and `offset` then
//! map a sensor's own sign and zero to the contract's (docs/design.md
//! section 2): SI = DBC value × unit factor × scale + offset.

use crate::protection::output_profile;
use inertiad_can::codec::{Database, EncodeError, Message};
use inertiad_can::e2e::secoc::SecOcConfig;
use inertiad_can::e2e::{Profile, Verified};
use inertiad_can::frame::{CanFrame, FrameKind};
use inertiad_config::Config;
use inertiad_config::e2e::{E2eInputConfig, HeaderPlace};
use inertiad_config::secoc::SecOcInputConfig;
use inertiad_estimator::STANDARD_GRAVITY_MPS2;
use inertiad_estimator::allocation::PointKind;
use inertiad_estimator::estimate::{Estimate, PointNames};
use inertiad_estimator::input::{
    InputRole, PerInput, Sample, SensorReading, Switches, VehicleStatus,
};

/// The configuration's roles do not fit the DBC.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MappingError {
    /// A configured or contract message is not in the DBC.
    #[error("{dbc}: no message `{message}` (needed by {key})")]
    MissingMessage {
        /// DBC source name.
        dbc: String,
        /// Message name.
        message: String,
        /// The configuration key (or contract role) that names it.
        key: String,
    },
    /// A configured or contract signal is not in its message.
    #[error("{dbc}: message `{message}` has no signal `{signal}` (needed by {key})")]
    MissingSignal {
        /// DBC source name.
        dbc: String,
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
        /// The configuration key (or contract role) that names it.
        key: String,
    },
    /// A signal's unit cannot be converted to what the role needs.
    #[error(
        "{dbc}: signal `{signal}` has unit `{unit}`, which cannot be read as {expected} ({key})"
    )]
    Unit {
        /// DBC source name.
        dbc: String,
        /// Signal name.
        signal: String,
        /// The DBC unit.
        unit: String,
        /// What was expected.
        expected: &'static str,
        /// The configuration key that names the signal.
        key: String,
    },
    /// An alive counter that is not a plain unsigned integer signal.
    #[error(
        "{dbc}: alive counter `{signal}` must be an unsigned integer signal with factor 1 and offset 0 ({key})"
    )]
    AliveCounter {
        /// DBC source name.
        dbc: String,
        /// Signal name.
        signal: String,
        /// The configuration key that names it.
        key: String,
    },
    /// Two input roles read the same frame identifier.
    #[error("{dbc}: can.{first} and can.{second} both read message `{message}`")]
    SharedMessage {
        /// DBC source name.
        dbc: String,
        /// The message.
        message: String,
        /// The roles.
        first: InputRole,
        /// The roles.
        second: InputRole,
    },
    /// An output message's E2E header (`Crc`, `AliveCounter`) is not where
    /// its profile puts it.
    #[error("{dbc}: message `{message}`: {reason}")]
    E2eLayout {
        /// DBC source name.
        dbc: String,
        /// The message.
        message: String,
        /// What is wrong.
        reason: String,
    },
    /// An input message's SecOC layout does not fit its DBC message.
    #[error("{dbc}: message `{message}`: {reason} ({key})")]
    SecOcLayout {
        /// DBC source name.
        dbc: String,
        /// The message.
        message: String,
        /// What is wrong.
        reason: String,
        /// The configuration key.
        key: String,
    },
    /// More allocation points to broadcast than the occupancy messages hold.
    #[error(
        "{count} allocation points to broadcast (seats and luggage), the occupancy messages \
         VIPE_Occupancy and VIPE_Occupancy2 carry at most {most}"
    )]
    TooManyPoints {
        /// Points to broadcast.
        count: usize,
        /// What the messages carry.
        most: usize,
    },
}

/// Why a received frame carries no reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// No input uses its identifier.
    UnknownId,
    /// A remote frame on an input's identifier.
    Remote(InputRole),
    /// Shorter than its message.
    WrongLength(InputRole),
    /// A value that is not a finite number (a NaN float signal, or one not
    /// selected by its multiplexor).
    NotFinite(InputRole),
}

/// The physical kind of an input channel, for its unit conversion.
#[derive(Debug, Clone, Copy)]
enum Quantity {
    Length,
    Acceleration,
    Speed,
    /// A volume (the fuel level), L.
    Volume,
    /// A 0/1 switch: the DBC value as it is.
    Switch,
}

impl Quantity {
    /// The factor from the DBC unit to SI.
    fn si_factor(self, unit: &str) -> Option<f64> {
        let u = unit.trim();
        match self {
            Self::Length => match u {
                "mm" => Some(1e-3),
                "cm" => Some(1e-2),
                "m" => Some(1.0),
                _ => None,
            },
            Self::Acceleration => match u {
                "m/s^2" | "m/s2" | "m/s²" | "mps2" => Some(1.0),
                "g" => Some(STANDARD_GRAVITY_MPS2),
                _ => None,
            },
            Self::Speed => match u {
                "km/h" | "kph" | "kmh" => Some(1.0 / 3.6),
                "m/s" => Some(1.0),
                "mph" => Some(0.447_04),
                _ => None,
            },
            Self::Volume => match u {
                "l" | "L" | "litre" | "liter" => Some(1.0),
                _ => None,
            },
            Self::Switch => Some(1.0),
        }
    }

    fn expected(self) -> &'static str {
        match self {
            Self::Length => "a length (mm, cm, m)",
            Self::Acceleration => "an acceleration (m/s^2, g)",
            Self::Speed => "a speed (km/h, m/s, mph)",
            Self::Volume => "a volume (l)",
            Self::Switch => "a switch",
        }
    }
}

/// One signal of an input: SI = DBC value × `factor` + `offset`.
#[derive(Debug, Clone, Copy)]
struct Channel {
    signal: usize,
    factor: f64,
    offset: f64,
}

impl Channel {
    fn read(&self, values: &[f64]) -> f64 {
        values[self.signal] * self.factor + self.offset
    }

    fn write(&self, values: &mut [f64], si: f64) {
        values[self.signal] = (si - self.offset) / self.factor;
    }
}

/// What each role reads from its message.
#[derive(Debug, Clone)]
enum Layout {
    Suspension([Channel; 4]),
    Acceleration([Channel; 3]),
    VehicleStatus {
        speed: Channel,
        door_open: Option<Channel>,
        doors: Vec<Channel>,
        fuel_level: Option<Channel>,
        roof_rack: Option<Channel>,
        trailer: Option<Channel>,
    },
    SeatBelts(Vec<Channel>),
}

/// An alive counter: its signal and width.
#[derive(Debug, Clone, Copy)]
struct AliveSignal {
    signal: usize,
    bits: u8,
}

impl AliveSignal {
    /// The counter's largest value: it wraps to 0 after it.
    fn max(self) -> u64 {
        u64::MAX >> (64 - u32::from(self.bits))
    }
}

#[derive(Debug, Clone)]
struct MappedInput {
    role: InputRole,
    message: usize,
    /// The message's identifier and whether it is extended: a frame is
    /// matched to its input by these (a few compares) rather than looked
    /// up in the DBC, at every frame.
    id: u32,
    extended: bool,
    layout: Layout,
    alive: Option<AliveSignal>,
    /// The E2E profile, where configured (and `can.e2e` is on).
    e2e: Option<Profile>,
    /// The SecOC layout, where configured.
    secoc: Option<SecOcConfig>,
    /// One value per signal of the message.
    scratch: Vec<f64>,
}

/// The input roles resolved against the input DBC.
#[derive(Debug, Clone)]
pub struct InputMap {
    db: Database,
    inputs: Vec<MappedInput>,
    by_role: PerInput<Option<usize>>,
    /// Which map this is (one number per [`InputMap::new`], kept by its
    /// clones): a [`Decoded`] frame is used only by the map whose clone
    /// decoded it.
    identity: u64,
}

/// A received frame's input and reading, decoded by a clone of a gateway's
/// [`InputMap`] ([`Decoder`]) away from the gateway: in another thread, say,
/// while the gateway works on the frames before it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    identity: u64,
    id: u32,
    extended: bool,
    input: Option<usize>,
    reading: Result<SensorReading, Rejection>,
    /// The E2E check's stateless part, for a protected input's data frame
    /// that holds the protected length.
    e2e: Option<Verified>,
}

/// What [`InputMap::decoded`] gives a frame: its input, its reading, and
/// its E2E verification where it came decoded with one.
pub(crate) type Decoding = (
    Option<usize>,
    Result<SensorReading, Rejection>,
    Option<Verified>,
);

/// A gateway's frame decoding on its own ([`crate::Gateway::decoder`]): what
/// a frame's identifier, length and signals say is pure, so it can run in a
/// thread of its own; the checks that keep state (alive counters, E2E,
/// SecOC) and the estimator stay the gateway's.
#[derive(Debug, Clone)]
pub struct Decoder(pub(crate) InputMap);

impl Decoder {
    /// The frame's input and reading, as the gateway would decode them.
    pub fn decode(&mut self, frame: &CanFrame) -> Decoded {
        let input = self.0.input_of(frame);
        let e2e = input
            .and_then(|i| self.0.protection_at(i))
            .filter(|_| frame.kind != FrameKind::Remote)
            .and_then(|(_, profile, len)| Some(profile.verify(frame.data().get(..len)?)));
        Decoded {
            identity: self.0.identity,
            id: frame.id,
            extended: frame.extended,
            input,
            reading: self.0.decode_at(input, frame),
            e2e,
        }
    }
}

/// Numbers for [`InputMap::identity`].
static NEXT_MAP: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Finding messages and signals by name, with errors that say who asked.
struct Resolver<'a> {
    db: &'a Database,
}

impl<'a> Resolver<'a> {
    fn message(&self, name: &str, key: &str) -> Result<(usize, &'a Message), MappingError> {
        self.db
            .messages()
            .iter()
            .enumerate()
            .find(|(_, m)| m.name() == name)
            .ok_or_else(|| MappingError::MissingMessage {
                dbc: self.db.source_name().to_owned(),
                message: name.to_owned(),
                key: key.to_owned(),
            })
    }

    fn signal(&self, m: &Message, name: &str, key: &str) -> Result<usize, MappingError> {
        m.signal_index(name)
            .ok_or_else(|| MappingError::MissingSignal {
                dbc: self.db.source_name().to_owned(),
                message: m.name().to_owned(),
                signal: name.to_owned(),
                key: key.to_owned(),
            })
    }

    /// A channel of `quantity`, with the configuration's `scale` and `offset`
    /// applied after the unit conversion.
    fn channel(
        &self,
        m: &Message,
        name: &str,
        key: &str,
        quantity: Quantity,
        scale: f64,
        offset: f64,
    ) -> Result<Channel, MappingError> {
        let signal = self.signal(m, name, key)?;
        let unit = m.signals()[signal].unit();
        let factor = quantity.si_factor(unit).ok_or_else(|| MappingError::Unit {
            dbc: self.db.source_name().to_owned(),
            signal: name.to_owned(),
            unit: unit.to_owned(),
            expected: quantity.expected(),
            key: key.to_owned(),
        })?;
        Ok(Channel {
            signal,
            factor: factor * scale,
            offset,
        })
    }

    #[expect(
        clippy::float_cmp,
        reason = "an alive counter's factor and offset must be exactly 1 and 0"
    )]
    fn alive(&self, m: &Message, name: &str, key: &str) -> Result<AliveSignal, MappingError> {
        let signal = self.signal(m, name, key)?;
        let s = &m.signals()[signal];
        let plain = s.value_type() == inertiad_can::codec::ValueType::Unsigned
            && s.factor() == 1.0
            && s.offset() == 0.0
            && s.multiplex() != inertiad_can::codec::Multiplex::Multiplexor;
        if !plain {
            return Err(MappingError::AliveCounter {
                dbc: self.db.source_name().to_owned(),
                signal: name.to_owned(),
                key: key.to_owned(),
            });
        }
        Ok(AliveSignal {
            signal,
            bits: s.size(),
        })
    }
}

impl Resolver<'_> {
    /// An input's E2E profile, its header where the configured CRC and
    /// counter signals are (Intel, unsigned, factor 1, offset 0, the
    /// profile's widths).
    fn e2e(&self, m: &Message, e: &E2eInputConfig, key: &str) -> Result<Profile, MappingError> {
        let (crc_bits, counter_bits) = e.header_bits();
        let layout = |reason: String| MappingError::E2eLayout {
            dbc: self.db.source_name().to_owned(),
            message: m.name().to_owned(),
            reason: format!("{reason} ({key})"),
        };
        let mut start = [0u16; 2];
        for (k, (name, bits)) in [(&e.crc_signal, crc_bits), (&e.counter_signal, counter_bits)]
            .into_iter()
            .enumerate()
        {
            let s = &m.signals()[self.signal(m, name, key)?];
            #[expect(
                clippy::float_cmp,
                reason = "a header signal's factor and offset must be exactly 1 and 0"
            )]
            let plain = s.byte_order() == inertiad_can::codec::ByteOrder::LittleEndian
                && s.value_type() == inertiad_can::codec::ValueType::Unsigned
                && s.factor() == 1.0
                && s.offset() == 0.0
                && s.size() == bits;
            if !plain {
                return Err(layout(format!(
                    "signal `{name}` must be a {bits}-bit unsigned Intel signal with factor 1 \
                     and offset 0 for Profile {}",
                    e.profile
                )));
            }
            start[k] = s.start_bit();
        }
        let profile = e
            .profile(HeaderPlace {
                crc_start_bit: start[0],
                counter_start_bit: start[1],
            })
            .map_err(layout)?;
        if m.size() < profile.min_len() {
            return Err(layout(format!(
                "{} bytes are too few for the header",
                m.size()
            )));
        }
        Ok(profile)
    }
}

impl Resolver<'_> {
    /// An input's SecOC layout: the secured PDU fits the message, and the
    /// E2E header (checked over the authentic payload) lies within the
    /// payload.
    fn secoc(
        &self,
        m: &Message,
        s: &SecOcInputConfig,
        e2e: Option<Profile>,
        key: &str,
    ) -> Result<SecOcConfig, MappingError> {
        let layout = |field: &str, reason: String| MappingError::SecOcLayout {
            dbc: self.db.source_name().to_owned(),
            message: m.name().to_owned(),
            reason,
            key: format!("{key}.{field}"),
        };
        let config = s
            .secoc_config(m.id())
            .map_err(|(field, reason)| layout(field, reason))?;
        if config.secured_len() > m.size() {
            return Err(layout(
                "layout",
                format!(
                    "the secured PDU has {} bytes, the message {}",
                    config.secured_len(),
                    m.size()
                ),
            ));
        }
        if let Some(p) = e2e
            && p.min_len() > config.payload_len
        {
            return Err(layout(
                "payload_bytes",
                format!(
                    "the E2E header needs {} bytes of the authentic payload's {}",
                    p.min_len(),
                    config.payload_len
                ),
            ));
        }
        Ok(config)
    }
}

impl InputMap {
    /// Resolve `config`'s `[can.*]` input roles against `db`.
    ///
    /// # Errors
    /// A message, signal or unit the roles need that the DBC does not have.
    pub fn new(config: &Config, db: Database) -> Result<Self, MappingError> {
        let r = Resolver { db: &db };
        let c = &config.can;
        let mut inputs: Vec<MappedInput> = Vec::new();
        let mut by_role = PerInput::default();
        for input in c.inputs() {
            let role = input.role;
            let (index, m) = r.message(input.message, &input.key("message"))?;
            if let Some(other) = inputs.iter().find(|i| i.message == index) {
                return Err(MappingError::SharedMessage {
                    dbc: db.source_name().to_owned(),
                    message: m.name().to_owned(),
                    first: other.role,
                    second: role,
                });
            }
            let key = |field: &str| input.key(field);
            let layout = match role {
                InputRole::Suspension => {
                    let s = &c.suspension;
                    let mut corners = [Channel {
                        signal: 0,
                        factor: 1.0,
                        offset: 0.0,
                    }; 4];
                    for (k, corner) in corners.iter_mut().enumerate() {
                        *corner = r.channel(
                            m,
                            &s.signals[k],
                            &key(&format!("signals[{k}]")),
                            Quantity::Length,
                            s.scale[k],
                            s.offset_m[k],
                        )?;
                    }
                    Layout::Suspension(corners)
                }
                InputRole::Acceleration => {
                    let a = &c.acceleration;
                    let mut axes = [Channel {
                        signal: 0,
                        factor: 1.0,
                        offset: 0.0,
                    }; 3];
                    for (k, axis) in axes.iter_mut().enumerate() {
                        *axis = r.channel(
                            m,
                            &a.signals[k],
                            &key(&format!("signals[{k}]")),
                            Quantity::Acceleration,
                            a.scale[k],
                            a.offset_mps2[k],
                        )?;
                    }
                    Layout::Acceleration(axes)
                }
                InputRole::VehicleStatus => {
                    let v = &c.vehicle_status;
                    let switch =
                        |name: &str, key: &str| r.channel(m, name, key, Quantity::Switch, 1.0, 0.0);
                    Layout::VehicleStatus {
                        speed: r.channel(
                            m,
                            &v.speed_signal,
                            &key("speed_signal"),
                            Quantity::Speed,
                            1.0,
                            0.0,
                        )?,
                        door_open: v
                            .door_signal
                            .as_deref()
                            .map(|s| switch(s, &key("door_signal")))
                            .transpose()?,
                        doors: v
                            .doors
                            .iter()
                            .enumerate()
                            .map(|(k, d)| switch(&d.signal, &key(&format!("doors[{k}].signal"))))
                            .collect::<Result<_, _>>()?,
                        fuel_level: v
                            .fuel_level_signal
                            .as_deref()
                            .map(|s| {
                                r.channel(
                                    m,
                                    s,
                                    &key("fuel_level_signal"),
                                    Quantity::Volume,
                                    1.0,
                                    0.0,
                                )
                            })
                            .transpose()?,
                        roof_rack: v
                            .roof_rack_signal
                            .as_deref()
                            .map(|s| switch(s, &key("roof_rack_signal")))
                            .transpose()?,
                        trailer: v
                            .trailer_signal
                            .as_deref()
                            .map(|s| switch(s, &key("trailer_signal")))
                            .transpose()?,
                    }
                }
                InputRole::SeatBelts => {
                    let belts = c.seat_belts.as_ref().map_or(&[][..], |b| &b.belts);
                    Layout::SeatBelts(
                        belts
                            .iter()
                            .enumerate()
                            .map(|(k, b)| {
                                r.channel(
                                    m,
                                    &b.signal,
                                    &key(&format!("belts[{k}].signal")),
                                    Quantity::Switch,
                                    1.0,
                                    0.0,
                                )
                            })
                            .collect::<Result<_, _>>()?,
                    )
                }
            };
            let alive = input
                .alive_counter
                .map(|a| r.alive(m, a, &key("alive_counter")))
                .transpose()?;
            let e2e = input.e2e.map(|e| r.e2e(m, e, &key("e2e"))).transpose()?;
            let secoc = input
                .secoc
                .map(|s| r.secoc(m, s, e2e, &key("secoc")))
                .transpose()?;
            by_role[role] = Some(inputs.len());
            inputs.push(MappedInput {
                role,
                message: index,
                id: m.id(),
                extended: m.is_extended(),
                layout,
                alive,
                e2e,
                secoc,
                scratch: vec![0.0; m.signals().len()],
            });
        }
        Ok(Self {
            db,
            inputs,
            by_role,
            identity: NEXT_MAP.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        })
    }

    /// The input DBC.
    #[must_use]
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// The configured roles.
    pub fn roles(&self) -> impl Iterator<Item = InputRole> + '_ {
        self.inputs.iter().map(|i| i.role)
    }

    /// Whether `role` is configured.
    #[must_use]
    pub fn has(&self, role: InputRole) -> bool {
        self.by_role[role].is_some()
    }

    /// The identifiers the inputs are read from (for kernel receive
    /// filters), as (id, extended), in role order.
    #[must_use]
    pub fn ids(&self) -> Vec<(u32, bool)> {
        self.inputs
            .iter()
            .map(|i| {
                let m = &self.db.messages()[i.message];
                (m.id(), m.is_extended())
            })
            .collect()
    }

    /// The largest value of `role`'s alive counter (it wraps to 0 after
    /// it), if the role has one.
    #[must_use]
    pub fn alive_counter_max(&self, role: InputRole) -> Option<u64> {
        let i = self.by_role[role]?;
        self.inputs[i].alive.map(AliveSignal::max)
    }

    /// The E2E profile of the input `frame` belongs to and the length it
    /// protects (its message's, or the authentic payload's when the message
    /// is secured with SecOC), where the input has one.
    #[must_use]
    pub fn protection(&self, frame: &CanFrame) -> Option<(InputRole, Profile, usize)> {
        self.protection_at(self.role_of(frame)?)
    }

    /// [`InputMap::protection`] of the input at `i` (from
    /// [`InputMap::input_of`]).
    pub(crate) fn protection_at(&self, i: usize) -> Option<(InputRole, Profile, usize)> {
        let input = &self.inputs[i];
        let profile = input.e2e?;
        Some((input.role, profile, self.protected_len(input)))
    }

    fn protected_len(&self, input: &MappedInput) -> usize {
        input.secoc.map_or_else(
            || self.db.messages()[input.message].size(),
            |s| s.payload_len,
        )
    }

    /// The SecOC layout of the input `frame` belongs to, where it has one.
    #[must_use]
    pub fn secured(&self, frame: &CanFrame) -> Option<(InputRole, SecOcConfig)> {
        self.secured_at(self.role_of(frame)?)
    }

    /// [`InputMap::secured`] of the input at `i` (from [`InputMap::input_of`]).
    pub(crate) fn secured_at(&self, i: usize) -> Option<(InputRole, SecOcConfig)> {
        let input = &self.inputs[i];
        Some((input.role, input.secoc?))
    }

    /// The SecOC layout of `role`, if it has one.
    #[must_use]
    pub fn secoc(&self, role: InputRole) -> Option<SecOcConfig> {
        self.inputs[self.by_role[role]?].secoc
    }

    /// The E2E profile of `role`, if it has one.
    #[must_use]
    pub fn profile(&self, role: InputRole) -> Option<Profile> {
        self.inputs[self.by_role[role]?].e2e
    }

    /// The input `frame` belongs to, as an index for the `*_at` methods:
    /// the gateway looks a frame up once for its SecOC and E2E checks and
    /// its decode.
    pub(crate) fn input_of(&self, frame: &CanFrame) -> Option<usize> {
        self.role_of(frame)
    }

    fn role_of(&self, frame: &CanFrame) -> Option<usize> {
        // The DBC's own lookup matches identifier and format exactly, and
        // no two inputs read one message: the same input.
        self.inputs
            .iter()
            .position(|i| i.id == frame.id && i.extended == frame.extended)
    }

    /// Decode one received data or remote frame (error frames are the
    /// caller's) into its reading.
    ///
    /// # Errors
    /// The [`Rejection`] saying why the frame carries no reading.
    pub fn decode(&mut self, frame: &CanFrame) -> Result<SensorReading, Rejection> {
        self.decode_at(self.role_of(frame), frame)
    }

    /// `frame`'s input and reading from `decoded` where this map's clone
    /// decoded that frame (the same identifier and format), else decoded
    /// here.
    pub(crate) fn decoded(&mut self, frame: &CanFrame, decoded: Option<&Decoded>) -> Decoding {
        match decoded {
            Some(d)
                if d.identity == self.identity
                    && d.id == frame.id
                    && d.extended == frame.extended =>
            {
                (d.input, d.reading, d.e2e)
            }
            _ => {
                let input = self.input_of(frame);
                (input, self.decode_at(input, frame), None)
            }
        }
    }

    /// [`InputMap::decode`] of a frame of the input at `input` (from
    /// [`InputMap::input_of`]; `None`: no input's).
    ///
    /// # Errors
    /// As [`InputMap::decode`].
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "an alive counter is an unsigned integer signal (checked when the map is built), so it decodes to a whole number in range"
    )]
    pub(crate) fn decode_at(
        &mut self,
        input: Option<usize>,
        frame: &CanFrame,
    ) -> Result<SensorReading, Rejection> {
        let Some(i) = input else {
            return Err(Rejection::UnknownId);
        };
        let input = &mut self.inputs[i];
        let role = input.role;
        if frame.kind == FrameKind::Remote {
            return Err(Rejection::Remote(role));
        }
        let message = &self.db.messages()[input.message];
        let v = &mut input.scratch;
        if message.decode_into(frame.data(), v).is_err() {
            return Err(Rejection::WrongLength(role));
        }
        let finite = |x: f64| {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(Rejection::NotFinite(role))
            }
        };
        let switch = |c: &Channel| finite(c.read(v)).map(|x| x >= 0.5);
        let sample = match &input.layout {
            Layout::Suspension(corners) => {
                let mut compression_m = [0.0; 4];
                for (out, c) in compression_m.iter_mut().zip(corners) {
                    *out = finite(c.read(v))?;
                }
                Sample::Suspension { compression_m }
            }
            Layout::Acceleration(axes) => {
                let mut specific_force_mps2 = [0.0; 3];
                for (out, c) in specific_force_mps2.iter_mut().zip(axes) {
                    *out = finite(c.read(v))?;
                }
                Sample::Acceleration {
                    specific_force_mps2,
                }
            }
            Layout::VehicleStatus {
                speed,
                door_open,
                doors,
                fuel_level,
                roof_rack,
                trailer,
            } => {
                let mut states = Switches::new(doors.len());
                for (k, c) in doors.iter().enumerate() {
                    states.set(k, switch(c)?);
                }
                Sample::VehicleStatus(VehicleStatus {
                    speed_mps: finite(speed.read(v))?,
                    door_open: match door_open {
                        Some(c) => switch(c)?,
                        None => states.any(),
                    },
                    doors: states,
                    fuel_level_l: fuel_level.as_ref().map(|c| finite(c.read(v))).transpose()?,
                    roof_rack_fitted: roof_rack.as_ref().map(switch).transpose()?,
                    trailer_connected: trailer.as_ref().map(switch).transpose()?,
                })
            }
            Layout::SeatBelts(belts) => {
                let mut states = Switches::new(belts.len());
                for (k, c) in belts.iter().enumerate() {
                    states.set(k, switch(c)?);
                }
                Sample::SeatBelts(states)
            }
        };
        let alive_counter = match input.alive {
            // Unsigned integer signals with factor 1 decode to whole numbers.
            Some(a) => Some(finite(v[a.signal])? as u64),
            None => None,
        };
        Ok(SensorReading {
            sample,
            alive_counter,
        })
    }

    /// Encode a reading into its frame: the inverse of [`InputMap::decode`]
    /// (SI → DBC unit, calibration undone, the alive count wrapped at the
    /// counter's width), quantised and range-checked by the DBC. Returns the
    /// frame and whether a value saturated. A reading whose role is not
    /// configured gives `None`; the switches beyond a sample's list are off.
    ///
    /// # Errors
    /// A value that is not a number.
    pub fn encode(
        &mut self,
        reading: &SensorReading,
    ) -> Result<Option<(CanFrame, bool)>, EncodeError> {
        let Some(i) = self.by_role[reading.sample.role()] else {
            return Ok(None);
        };
        let input = &mut self.inputs[i];
        let v = &mut input.scratch;
        v.fill(0.0);
        let bit = |on: bool| f64::from(u8::from(on));
        match (&input.layout, &reading.sample) {
            (Layout::Suspension(corners), Sample::Suspension { compression_m }) => {
                for (c, &x) in corners.iter().zip(compression_m) {
                    c.write(v, x);
                }
            }
            (
                Layout::Acceleration(axes),
                Sample::Acceleration {
                    specific_force_mps2,
                },
            ) => {
                for (c, &x) in axes.iter().zip(specific_force_mps2) {
                    c.write(v, x);
                }
            }
            (
                Layout::VehicleStatus {
                    speed,
                    door_open,
                    doors,
                    fuel_level,
                    roof_rack,
                    trailer,
                },
                Sample::VehicleStatus(s),
            ) => {
                speed.write(v, s.speed_mps);
                if let (Some(c), Some(l)) = (fuel_level, s.fuel_level_l) {
                    c.write(v, l);
                }
                if let (Some(c), Some(on)) = (roof_rack, s.roof_rack_fitted) {
                    c.write(v, bit(on));
                }
                if let (Some(c), Some(on)) = (trailer, s.trailer_connected) {
                    c.write(v, bit(on));
                }
                if let Some(c) = door_open {
                    c.write(v, bit(s.door_open));
                }
                for (k, c) in doors.iter().enumerate() {
                    c.write(v, bit(s.doors.is_on(k)));
                }
            }
            (Layout::SeatBelts(belts), Sample::SeatBelts(s)) => {
                for (k, c) in belts.iter().enumerate() {
                    c.write(v, bit(s.is_on(k)));
                }
            }
            _ => unreachable!("the layout is chosen by the sample's role"),
        }
        if let (Some(a), Some(count)) = (input.alive, reading.alive_counter) {
            v[a.signal] = (count & a.max()) as f64;
        }
        let message = &self.db.messages()[input.message];
        let (frame, report) = message.encode_frame(v)?;
        let frame = match (input.e2e, reading.alive_counter) {
            // A protected message's counter is the reading's count modulo
            // the profile's range (Profile 1 counts 0 to 14).
            (Some(profile), Some(count)) => {
                // The remainder is at most 255: it always fits.
                let counter = u8::try_from(count % (u64::from(profile.max_counter()) + 1))
                    .unwrap_or_default();
                let mut data = frame.data().to_vec();
                // A secured message's E2E protects its authentic payload;
                // the SecOC trailer is the sender's, left zero here.
                let len = input.secoc.map_or(message.size(), |s| s.payload_len);
                profile.protect(&mut data[..len], counter).map_err(|_| {
                    EncodeError::OutputTooSmall {
                        expected: profile.min_len(),
                        actual: len,
                    }
                })?;
                CanFrame::new(frame.id, frame.extended, &data, frame.kind)
                    .expect("the same length and kind as the frame encoded")
            }
            _ => frame,
        };
        Ok(Some((frame, report.is_saturated())))
    }
}

/// What an output signal carries.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Carried {
    VehicleMass,
    PayloadMass,
    EstimateState,
    HeightState,
    /// The fuel point's mass, or `not_available` (the signal's maximum)
    /// where the configuration has none.
    FuelMass {
        not_available: f64,
    },
    CogX,
    CogY,
    CogZ,
    InertiaXx,
    InertiaYy,
    InertiaZz,
    /// The mass at allocation point k.
    PointMass(usize),
    /// 1 where allocation point k holds at least [`OCCUPIED_KG`].
    PointOccupied(usize),
    /// The 1-sigma of allocation point k's mass.
    PointSigma(usize),
    SigmaVehicleMass,
    SigmaCogX,
    SigmaCogY,
    SigmaCogZ,
    SigmaInertiaXx,
    SigmaInertiaYy,
    SigmaInertiaZz,
}

/// A point is broadcast as occupied when the estimate puts at least this
/// mass on it (the occupancy signals' resolution): the allocation's empty
/// points are exactly 0.
pub const OCCUPIED_KG: f64 = 1.0;

impl Carried {
    fn value(self, e: &Estimate) -> f64 {
        let s = &e.sigma;
        let point = |masses: &inertiad_estimator::estimate::SeatMasses, k: usize| {
            masses.values().get(k).copied().unwrap_or(0.0)
        };
        match self {
            Self::VehicleMass => e.vehicle_mass_kg,
            Self::PayloadMass => e.payload_mass_kg,
            Self::EstimateState => f64::from(e.state.code()),
            Self::HeightState => f64::from(e.height_state.code()),
            Self::FuelMass { not_available } => e
                .seats
                .names()
                .index_of_kind(PointKind::Fuel)
                .map_or(not_available, |k| point(&e.seats, k)),
            Self::CogX => e.cog_x_m,
            Self::CogY => e.cog_y_m,
            Self::CogZ => e.cog_z_m,
            Self::InertiaXx => e.inertia_xx_kgm2,
            Self::InertiaYy => e.inertia_yy_kgm2,
            Self::InertiaZz => e.inertia_zz_kgm2,
            Self::PointMass(k) => point(&e.seats, k),
            Self::PointOccupied(k) => f64::from(u8::from(point(&e.seats, k) >= OCCUPIED_KG)),
            Self::PointSigma(k) => point(&s.seats, k),
            Self::SigmaVehicleMass => s.vehicle_mass,
            Self::SigmaCogX => s.cog_x,
            Self::SigmaCogY => s.cog_y,
            Self::SigmaCogZ => s.cog_z,
            Self::SigmaInertiaXx => s.inertia_xx,
            Self::SigmaInertiaYy => s.inertia_yy,
            Self::SigmaInertiaZz => s.inertia_zz,
        }
    }
}

/// The output messages and signals of the CAN contract 2.0 (docs/design.md
/// section 4) before the occupancy messages, in broadcast order. The E2E
/// header (`Crc`, `AliveCounter`) of every message is the protection's
/// ([`crate::protection`]). `FuelMass` is resolved separately (its
/// not-available value is its signal's maximum).
const CONTRACT_HEAD: [(&str, &[(&str, Carried)]); 3] = [
    (
        "VIPE_Mass",
        &[
            ("VehicleMass", Carried::VehicleMass),
            ("PayloadMass", Carried::PayloadMass),
            ("EstimateState", Carried::EstimateState),
            ("HeightState", Carried::HeightState),
        ],
    ),
    (
        "VIPE_Cog",
        &[
            ("CogX", Carried::CogX),
            ("CogY", Carried::CogY),
            ("CogZ", Carried::CogZ),
        ],
    ),
    (
        "VIPE_Inertia",
        &[
            ("InertiaXX", Carried::InertiaXx),
            ("InertiaYY", Carried::InertiaYy),
            ("InertiaZZ", Carried::InertiaZz),
        ],
    ),
];

/// After the occupancy messages; then the seat sigma messages.
const CONTRACT_TAIL: [(&str, &[(&str, Carried)]); 2] = [
    (
        "VIPE_Uncertainty",
        &[
            ("SigmaVehicleMass", Carried::SigmaVehicleMass),
            ("SigmaCogX", Carried::SigmaCogX),
            ("SigmaCogY", Carried::SigmaCogY),
            ("SigmaCogZ", Carried::SigmaCogZ),
        ],
    ),
    (
        "VIPE_UncertaintyInertia",
        &[
            ("SigmaInertiaXX", Carried::SigmaInertiaXx),
            ("SigmaInertiaYY", Carried::SigmaInertiaYy),
            ("SigmaInertiaZZ", Carried::SigmaInertiaZz),
        ],
    ),
];

/// The occupancy messages, each carrying up to [`POINTS_PER_OCCUPANCY`]
/// allocation points in allocation order as `Mass<Name>` (the point's name
/// in PascalCase: `rear_center` → `MassRearCenter`). The second is needed
/// only by a vehicle with more than six broadcast points.
const OCCUPANCY_MESSAGES: [&str; 2] = ["VIPE_Occupancy", "VIPE_Occupancy2"];

/// The seat sigma messages, one for each occupancy message, with the same
/// points as `Occupied<Name>` and `SigmaMass<Name>`.
const SEAT_SIGMA_MESSAGES: [&str; 2] = ["VIPE_SeatSigma", "VIPE_SeatSigma2"];

/// Points per occupancy message (six masses after the E2E header in eight
/// bytes, as the reference output DBC lays them out).
pub const POINTS_PER_OCCUPANCY: usize = 6;

/// The fuel point is not among the occupancy messages' points: its mass is
/// `VIPE_Mass`'s `FuelMass`, and `VIPE_Occupancy` carries what the
/// passengers and the luggage weigh (a roof or hitch load is in the mass,
/// the COG and the moments, not in the occupancy messages).
fn broadcast_points(names: &PointNames) -> impl Iterator<Item = (usize, &str)> {
    names
        .iter()
        .zip(names.kinds())
        .enumerate()
        .filter(|&(_, (_, kind))| matches!(kind, PointKind::Seat | PointKind::Luggage))
        .map(|(i, (n, _))| (i, n))
}

/// `front_passenger` → `FrontPassenger`.
#[must_use]
pub fn pascal_case(name: &str) -> String {
    name.split('_')
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// The whole output contract for these allocation points, in broadcast
/// order: (message, [(signal, what it carries)]).
fn output_contract(names: &PointNames) -> Vec<(&'static str, Vec<(String, Carried)>)> {
    let fixed = |list: &[(&'static str, &[(&str, Carried)])]| {
        list.iter()
            .map(|&(m, sigs)| {
                let sigs = sigs.iter().map(|&(s, c)| (s.to_owned(), c)).collect();
                (m, sigs)
            })
            .collect::<Vec<_>>()
    };
    let mut contract = fixed(&CONTRACT_HEAD);
    let points: Vec<_> = broadcast_points(names).collect();
    for (message, chunk) in OCCUPANCY_MESSAGES
        .iter()
        .zip(points.chunks(POINTS_PER_OCCUPANCY))
    {
        let sigs = chunk
            .iter()
            .map(|&(k, n)| (format!("Mass{}", pascal_case(n)), Carried::PointMass(k)))
            .collect();
        contract.push((*message, sigs));
    }
    contract.extend(fixed(&CONTRACT_TAIL));
    for (message, chunk) in SEAT_SIGMA_MESSAGES
        .iter()
        .zip(points.chunks(POINTS_PER_OCCUPANCY))
    {
        let sigs = chunk
            .iter()
            .flat_map(|&(k, n)| {
                let n = pascal_case(n);
                [
                    (format!("Occupied{n}"), Carried::PointOccupied(k)),
                    (format!("SigmaMass{n}"), Carried::PointSigma(k)),
                ]
            })
            .collect();
        contract.push((*message, sigs));
    }
    contract
}

#[derive(Debug, Clone)]
struct MappedOutput {
    message: usize,
    /// (signal index, what it carries).
    slots: Vec<(usize, Carried)>,
    /// The message's E2E protection.
    profile: Profile,
    /// The bytes the E2E header protects ([`crate::protection::authentic_len`]).
    authentic: usize,
    /// One value per signal of the message; signals the contract does not
    /// name stay 0.
    scratch: Vec<f64>,
}

/// An encoded broadcast: its frames, in contract order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Broadcast {
    /// The frames.
    pub frames: Vec<CanFrame>,
    /// Output signals saturated at their DBC range.
    pub saturated: u64,
    /// Messages that could not be encoded (a value that is not a number).
    pub failed: u64,
}

/// The contract's outputs resolved against the output DBC.
#[derive(Debug, Clone)]
pub struct OutputMap {
    db: Database,
    outputs: Vec<MappedOutput>,
}

impl OutputMap {
    /// Resolve the contract's `VIPE_*` messages and signals against `db`,
    /// with one `Mass<Name>` signal for each allocation point of `points`
    /// (but fuel) in the occupancy messages and its `Occupied<Name>` and
    /// `SigmaMass<Name>` in the seat sigma messages, and every message's
    /// E2E header.
    ///
    /// # Errors
    /// A contract message or signal that the DBC does not have, more points
    /// than the occupancy messages carry, or an E2E header that is not
    /// where its profile puts it.
    pub fn new(db: Database, points: &PointNames) -> Result<Self, MappingError> {
        let broadcast = broadcast_points(points).count();
        let most = OCCUPANCY_MESSAGES.len() * POINTS_PER_OCCUPANCY;
        if broadcast > most {
            return Err(MappingError::TooManyPoints {
                count: broadcast,
                most,
            });
        }
        let r = Resolver { db: &db };
        let mut outputs = Vec::new();
        for (name, mut signals) in output_contract(points) {
            let key = format!("the output contract ({name})");
            let (message, m) = r.message(name, &key)?;
            if name == "VIPE_Mass" {
                let fuel = r.signal(m, "FuelMass", &key)?;
                let not_available = m.signals()[fuel].maximum().unwrap_or(0.0);
                signals.push(("FuelMass".to_owned(), Carried::FuelMass { not_available }));
            }
            let profile = output_profile(m).map_err(|reason| MappingError::E2eLayout {
                dbc: db.source_name().to_owned(),
                message: name.to_owned(),
                reason,
            })?;
            let mut slots = Vec::with_capacity(signals.len());
            for (signal, carried) in signals {
                slots.push((r.signal(m, &signal, &key)?, carried));
            }
            outputs.push(MappedOutput {
                message,
                slots,
                profile,
                authentic: crate::protection::authentic_len(m),
                scratch: vec![0.0; m.signals().len()],
            });
        }
        Ok(Self { db, outputs })
    }

    /// The output DBC.
    #[must_use]
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// Encode `estimate` as the `update`-th broadcast, each frame protected
    /// by its profile with the counter `update` wrapped at the profile's
    /// range (the same in every message of the update).
    pub fn encode(&mut self, estimate: &Estimate, update: u64) -> Broadcast {
        let mut out = Broadcast::default();
        let mut buf = [0u8; inertiad_can::frame::CANFD_MAX_LEN];
        for o in &mut self.outputs {
            for &(signal, carried) in &o.slots {
                o.scratch[signal] = carried.value(estimate);
            }
            let m = &self.db.messages()[o.message];
            let span = u64::from(o.profile.max_counter()) + 1;
            #[expect(
                clippy::cast_possible_truncation,
                reason = "the remainder is below the counter's range, at most 256"
            )]
            let counter = (update % span) as u8;
            buf.fill(0);
            let encoded = m.encode_into(&o.scratch, &mut buf).ok().and_then(|report| {
                o.profile.protect(&mut buf[..o.authentic], counter).ok()?;
                let kind = if m.is_fd() {
                    FrameKind::Fd {
                        brs: m.brs(),
                        esi: false,
                    }
                } else {
                    FrameKind::Classic
                };
                let frame = CanFrame::new(m.id(), m.is_extended(), &buf[..m.frame_len()], kind)?;
                Some((frame, report))
            });
            match encoded {
                Some((frame, report)) => {
                    out.saturated += report.saturated.len() as u64;
                    out.frames.push(frame);
                }
                None => out.failed += 1,
            }
        }
        out
    }
}
