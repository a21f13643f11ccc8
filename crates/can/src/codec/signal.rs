//! Signals: how a signal's raw bits become a physical value and back
//! (integer or float, scaling, ranges, value descriptions). Where the bits
//! sit in the payload is [`Layout`]'s job (`layout.rs`).

use super::error::{DecodeError, EncodeError};
use super::layout::Layout;

/// Byte order of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ByteOrder {
    /// Intel, DBC `@1`: the start bit is the least significant bit.
    LittleEndian,
    /// Motorola, DBC `@0`: the start bit is the most significant bit.
    BigEndian,
}

/// How the raw bits of a signal are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ValueType {
    /// Unsigned integer (`+`).
    Unsigned,
    /// Two's complement integer (`-`).
    Signed,
    /// IEEE 754 binary32 (`SIG_VALTYPE_ … : 1`), size 32.
    Float32,
    /// IEEE 754 binary64 (`SIG_VALTYPE_ … : 2`), size 64.
    Float64,
}

/// A signal's role in multiplexing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Multiplex {
    /// Always present.
    Plain,
    /// The multiplexor switch (`M`): its raw value selects the multiplexed signals.
    Multiplexor,
    /// Present only when the multiplexor's raw value equals this (`mN`).
    Multiplexed(u64),
}

/// Where a signal sits in a message's multiplexing tree (cantools'
/// `multiplexer_signal`, resolved to an index at load).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum MuxParent {
    /// Present whenever the frame is decoded (plain signals, the top
    /// multiplexor).
    Root,
    /// Present when this multiplexor signal (index into the message's
    /// signals) is present and its selector is one of the signal's
    /// [`Signal::mux_ids`].
    Signal(usize),
    /// Multiplexed by a signal that is no multiplexor, or that the message
    /// lacks: never decoded, as in cantools.
    Unreachable,
}

/// A decoded physical value as cantools gives it: an exact integer when the
/// raw value is an integer and the factor and offset are integers (Python
/// integer arithmetic, any width: a 64-bit raw value times 3 needs 66 bits),
/// else a double.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// raw × factor + offset, exactly.
    Integer(i128),
    /// raw × factor + offset in double precision (or the raw float itself).
    Float(f64),
}

impl Value {
    /// The value as a double (an integer beyond 2^53 rounds to the nearest).
    #[must_use]
    pub fn to_f64(self) -> f64 {
        match self {
            Value::Integer(i) => i as f64,
            Value::Float(x) => x,
        }
    }
}

/// raw × factor + offset in exact integer arithmetic, for whole factors and
/// offsets beyond 2^63 ([`Signal::large_integer`]); [`std::fmt::Display`]
/// writes every digit, as Python prints its integers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LargeInteger {
    raw: i128,
    factor: f64,
    offset: f64,
}

impl LargeInteger {
    /// The exact value.
    #[must_use]
    pub fn to_bigint(&self) -> num_bigint::BigInt {
        use num_traits::FromPrimitive as _;
        // Whole finite doubles (checked at load) convert exactly.
        let whole = |x: f64| num_bigint::BigInt::from_f64(x).unwrap_or_default();
        num_bigint::BigInt::from(self.raw) * whole(self.factor) + whole(self.offset)
    }
}

impl std::fmt::Display for LargeInteger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.to_bigint())
    }
}

/// A raw (unscaled) signal value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RawValue {
    /// Unsigned integer.
    Unsigned(u64),
    /// Signed integer.
    Signed(i64),
    /// IEEE binary32.
    Float32(f32),
    /// IEEE binary64.
    Float64(f64),
}

/// Raw to physical, chosen at load exactly as cantools' conversion factory
/// chooses, so that results agree bit for bit: identity (factor 1, offset 0:
/// the raw value itself, keeping -0.0), exact integer arithmetic (integer
/// factor and offset on an integer signal: one rounding at the end, as Python
/// does with its big integers), or floating point `raw * factor + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Conversion {
    Identity,
    Integer {
        factor: i64,
        offset: i64,
    },
    Linear {
        factor: f64,
        offset: f64,
    },
    /// Integral factor and offset beyond [`EXACT_LIMIT`] on an integer
    /// signal: cantools' `LinearIntegerConversion` all the same, exact in
    /// Python's integers ([`Signal::large_integer`]); the double here.
    Large {
        factor: f64,
        offset: f64,
    },
}

/// Factors and offsets below this magnitude take the exact integer path:
/// they convert to `i64` exactly, and |raw| < 2^64 times |factor| < 2^63
/// plus |offset| < 2^63 stays below 2^127, inside `i128`. cantools takes
/// larger integral factors exactly too (Python integers have no bound):
/// those are [`Conversion::Large`], exact through [`Signal::large_integer`].
const EXACT_LIMIT: f64 = 9_223_372_036_854_775_808.0; // 2^63, exact in a double

impl Conversion {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::float_cmp,
        reason = "factor and offset are compared and converted only when exactly integral and within EXACT_LIMIT"
    )]
    pub(crate) fn new(factor: f64, offset: f64, value_type: ValueType) -> Self {
        let is_float = matches!(value_type, ValueType::Float32 | ValueType::Float64);
        let integral = |x: f64| x.fract() == 0.0 && x.abs() < EXACT_LIMIT;
        // Python's float.is_integer(): any finite whole double.
        let whole = |x: f64| x.is_finite() && x.fract() == 0.0;
        if factor == 1.0 && offset == 0.0 {
            Conversion::Identity
        } else if !is_float
            && whole(factor)
            && whole(offset)
            && !(integral(factor) && integral(offset))
        {
            Conversion::Large { factor, offset }
        } else if !is_float && integral(factor) && integral(offset) {
            // In range by the check above, so the casts are exact.
            Conversion::Integer {
                factor: factor as i64,
                offset: offset as i64,
            }
        } else {
            Conversion::Linear { factor, offset }
        }
    }
}

/// A signal's DBC `[min|max]`, in physical units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PhysicalRange {
    /// The minimum.
    pub min: f64,
    /// The maximum.
    pub max: f64,
}

/// A physical value packed into a signal's raw bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Packed {
    /// The raw bits (the low `size` bits).
    pub bits: u64,
    /// The value was outside the range or the raw type and was clamped.
    pub saturated: bool,
}

/// One signal of a message, with its precomputed layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub(crate) name: String,
    pub(crate) start_bit: u16,
    pub(crate) size: u8,
    pub(crate) byte_order: ByteOrder,
    pub(crate) value_type: ValueType,
    pub(crate) factor: f64,
    pub(crate) offset: f64,
    pub(crate) range: Option<PhysicalRange>,
    pub(crate) unit: String,
    pub(crate) comment: Option<String>,
    /// Sorted by raw value, unique.
    pub(crate) value_descriptions: Vec<(i64, String)>,
    pub(crate) multiplex: Multiplex,
    /// The multiplexor the signal depends on.
    pub(crate) mux_parent: MuxParent,
    /// The selector values that make it present (sorted, disjoint
    /// inclusive ranges; `mN` is `[N, N]`, `SG_MUL_VAL_` adds its ranges).
    pub(crate) mux_ids: Vec<(i128, i128)>,
    /// A multiplexor (`M` or `mNM`): its selector picks pages of signals.
    pub(crate) is_mux: bool,
    pub(crate) receivers: Vec<String>,
    pub(crate) layout: Layout,
    pub(crate) conversion: Conversion,
}

impl Signal {
    /// A signal with the given layout and scaling and nothing else (no unit,
    /// comment, value descriptions; plain multiplexing). `None` when the layout
    /// does not fit in `message_bytes` or a float type has the wrong size.
    /// The loader adds the checks on factor and range.
    #[allow(clippy::too_many_arguments)] // mirrors one DBC `SG_` line
    pub(crate) fn basic(
        name: &str,
        start_bit: u64,
        size: u64,
        byte_order: ByteOrder,
        value_type: ValueType,
        factor: f64,
        offset: f64,
        range: Option<PhysicalRange>,
        message_bytes: u64,
    ) -> Option<Self> {
        let float_ok = match value_type {
            ValueType::Float32 => size == 32,
            ValueType::Float64 => size == 64,
            _ => true,
        };
        if !float_ok {
            return None;
        }
        let layout = Layout::new(start_bit, size, byte_order, message_bytes)?;
        Some(Self {
            name: name.to_string(),
            start_bit: u16::try_from(start_bit).ok()?,
            size: u8::try_from(size).ok()?,
            byte_order,
            value_type,
            factor,
            offset,
            range,
            unit: String::new(),
            comment: None,
            value_descriptions: Vec::new(),
            multiplex: Multiplex::Plain,
            mux_parent: MuxParent::Root,
            mux_ids: Vec::new(),
            is_mux: false,
            receivers: Vec::new(),
            layout,
            conversion: Conversion::new(factor, offset, value_type),
        })
    }

    /// Signal name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// DBC start bit (LSB for Intel, MSB for Motorola).
    #[must_use]
    pub fn start_bit(&self) -> u16 {
        self.start_bit
    }

    /// Size in bits, 1..=64.
    #[must_use]
    pub fn size(&self) -> u8 {
        self.size
    }

    /// Byte order.
    #[must_use]
    pub fn byte_order(&self) -> ByteOrder {
        self.byte_order
    }

    /// How the raw bits are read.
    #[must_use]
    pub fn value_type(&self) -> ValueType {
        self.value_type
    }

    /// Scale factor: physical = raw × factor + offset.
    #[must_use]
    pub fn factor(&self) -> f64 {
        self.factor
    }

    /// Offset: physical = raw × factor + offset.
    #[must_use]
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// DBC minimum; `None` when the DBC gives `[0|0]` (no range).
    #[must_use]
    pub fn minimum(&self) -> Option<f64> {
        self.range.map(|r| r.min)
    }

    /// DBC maximum; `None` when the DBC gives `[0|0]` (no range).
    #[must_use]
    pub fn maximum(&self) -> Option<f64> {
        self.range.map(|r| r.max)
    }

    /// Unit as written in the DBC.
    #[must_use]
    pub fn unit(&self) -> &str {
        &self.unit
    }

    /// The `CM_ SG_` comment, if any.
    #[must_use]
    pub fn comment(&self) -> Option<&str> {
        self.comment.as_deref()
    }

    /// Receiving nodes.
    #[must_use]
    pub fn receivers(&self) -> &[String] {
        &self.receivers
    }

    /// Value descriptions (`VAL_`), sorted by raw value.
    #[must_use]
    pub fn value_descriptions(&self) -> &[(i64, String)] {
        &self.value_descriptions
    }

    /// The description of a raw value, if the DBC gives one.
    #[must_use]
    pub fn value_description(&self, raw: i64) -> Option<&str> {
        self.value_descriptions
            .binary_search_by_key(&raw, |(v, _)| *v)
            .ok()
            .map(|i| self.value_descriptions[i].1.as_str())
    }

    /// The description of a decoded physical value: the label of the raw
    /// value it encodes to.
    #[must_use]
    #[expect(
        clippy::cast_possible_truncation,
        reason = "the raw value is rounded and checked to lie within i64 first"
    )]
    pub fn label(&self, physical: f64) -> Option<&str> {
        if self.value_descriptions.is_empty() || physical.is_nan() {
            return None;
        }
        let raw = self.unrounded_raw(physical).round_ties_even();
        // Outside i64 no description can match.
        if raw.abs() < 9.2e18 {
            self.value_description(raw as i64)
        } else {
            None
        }
    }

    /// Multiplexing role. With extended multiplexing (`SG_MUL_VAL_`, `mNM`)
    /// a multiplexor at any level is [`Multiplex::Multiplexor`] and a
    /// signal under one is [`Multiplex::Multiplexed`] with its lowest
    /// selector; [`Signal::multiplexor_values`] gives them all.
    #[must_use]
    pub fn multiplex(&self) -> Multiplex {
        self.multiplex
    }

    /// The selector values of its multiplexor that make the signal present,
    /// as inclusive ranges, ascending (empty for a signal that is not
    /// multiplexed).
    #[must_use]
    pub fn multiplexor_values(&self) -> &[(i128, i128)] {
        if matches!(self.mux_parent, MuxParent::Root) {
            &[]
        } else {
            &self.mux_ids
        }
    }

    /// cantools' selector of this multiplexor in its raw bits
    /// (`Message._get_mux_number`, cantools 45): with `choices` and a value
    /// description for the raw value, the raw value that description's
    /// name maps back to; else the *scaled* value, truncated towards zero
    /// as Python's `int()` does (so a multiplexor with factor 2 and raw 1
    /// selects page 2). A float beyond `i128` saturates.
    #[must_use]
    #[expect(
        clippy::cast_possible_truncation,
        reason = "int() of a float: truncation towards zero, saturating beyond i128"
    )]
    pub(crate) fn selector_value(&self, bits: u64, choices: bool) -> i128 {
        if choices && let Some(label) = self.choice(self.raw_from_bits(bits)) {
            // cantools inverts the table by name: the last value of that name.
            if let Some((v, _)) = self
                .value_descriptions
                .iter()
                .rev()
                .find(|(_, l)| l == label)
            {
                return i128::from(*v);
            }
        }
        match self.value_from_bits(bits) {
            Value::Integer(v) => v,
            Value::Float(x) => x.trunc() as i128,
        }
    }

    /// Whether the signal is present for a multiplexor raw value
    /// (`None`: the message is not multiplexed, or its selector is negative).
    #[must_use]
    #[inline]
    pub fn is_active(&self, selector: Option<u64>) -> bool {
        match self.multiplex {
            Multiplex::Multiplexed(k) => selector == Some(k),
            _ => true,
        }
    }

    /// The signal's first bit in cantools' sequential numbering: the start
    /// bit of an Intel signal, the MSB's network-order position (byte × 8 +
    /// 7 − bit) of a Motorola one. Signals sorted by it are in cantools'
    /// order.
    #[must_use]
    pub fn first_bit(&self) -> u16 {
        match self.byte_order {
            ByteOrder::LittleEndian => self.start_bit,
            ByteOrder::BigEndian => 8 * (self.start_bit / 8) + (7 - self.start_bit % 8),
        }
    }

    /// Payload bytes the signal needs (one past its last byte).
    #[must_use]
    pub fn bytes_needed(&self) -> usize {
        self.layout.end()
    }

    /// Decodes the raw value from a payload.
    ///
    /// # Errors
    /// [`DecodeError::TooShort`] when `data` ends before the signal does.
    pub fn decode_raw(&self, data: &[u8]) -> Result<RawValue, DecodeError> {
        self.check_len(data)?;
        Ok(self.raw_from_bits(self.layout.extract(data)))
    }

    /// Decodes the physical value from a payload.
    ///
    /// # Errors
    /// [`DecodeError::TooShort`] when `data` ends before the signal does.
    pub fn decode(&self, data: &[u8]) -> Result<f64, DecodeError> {
        self.check_len(data)?;
        Ok(self.physical_from_bits(self.layout.extract(data)))
    }

    /// Writes the physical value into the signal's bits of `data`, leaving
    /// other bits alone. Returns whether the value saturated (see
    /// [`Signal::to_raw`]).
    ///
    /// # Errors
    /// [`EncodeError::NotANumber`] for NaN, [`EncodeError::OutputTooSmall`]
    /// when `data` ends before the signal does.
    pub fn encode_into(&self, value: f64, data: &mut [u8]) -> Result<bool, EncodeError> {
        if data.len() < self.layout.end() {
            return Err(EncodeError::OutputTooSmall {
                expected: self.layout.end(),
                actual: data.len(),
            });
        }
        let Packed { bits, saturated } = self.bits_from_physical(value)?;
        self.layout.insert(data, bits);
        Ok(saturated)
    }

    /// The raw value a physical value encodes to, and whether it saturated.
    ///
    /// As cantools: raw = (value − offset) / factor, rounded half to even for
    /// integer signals. Unlike cantools (which raises), out-of-range values
    /// saturate: a value outside the DBC `[min|max]` (when given, with
    /// cantools' tolerance of 1e-6 × |factor|, and unless the raw value has a
    /// value description) is replaced by the bound it passed; a raw value
    /// outside the signal's type (bit width, or the finite binary32 range)
    /// is replaced by the nearest representable one.
    ///
    /// # Errors
    /// [`EncodeError::NotANumber`] for NaN.
    pub fn to_raw(&self, value: f64) -> Result<(RawValue, bool), EncodeError> {
        let Packed { bits, saturated } = self.bits_from_physical(value)?;
        Ok((self.raw_from_bits(bits), saturated))
    }

    fn check_len(&self, data: &[u8]) -> Result<(), DecodeError> {
        if data.len() < self.layout.end() {
            Err(DecodeError::TooShort {
                expected: self.layout.end(),
                actual: data.len(),
            })
        } else {
            Ok(())
        }
    }

    #[inline]
    #[expect(
        clippy::cast_possible_truncation,
        reason = "a float32 signal is exactly 32 bits (checked at load)"
    )]
    pub(crate) fn raw_from_bits(&self, bits: u64) -> RawValue {
        match self.value_type {
            ValueType::Unsigned => RawValue::Unsigned(bits),
            ValueType::Signed => RawValue::Signed(sign_extend(bits, self.size)),
            ValueType::Float32 => RawValue::Float32(f32::from_bits(bits as u32)),
            ValueType::Float64 => RawValue::Float64(f64::from_bits(bits)),
        }
    }

    /// Raw bits (as extracted) to the physical value.
    #[inline]
    #[expect(
        clippy::cast_possible_truncation,
        reason = "a float32 signal is exactly 32 bits (checked at load)"
    )]
    pub(crate) fn physical_from_bits(&self, bits: u64) -> f64 {
        match self.value_type {
            ValueType::Unsigned => self.scale_int(i128::from(bits), bits as f64),
            ValueType::Signed => {
                let raw = sign_extend(bits, self.size);
                self.scale_int(i128::from(raw), raw as f64)
            }
            ValueType::Float32 => self.scale_float(f64::from(f32::from_bits(bits as u32))),
            ValueType::Float64 => self.scale_float(f64::from_bits(bits)),
        }
    }

    /// Raw bits (as extracted) to the physical value, exact for integral
    /// conversions (see [`Value`]).
    #[inline]
    pub(crate) fn value_from_bits(&self, bits: u64) -> Value {
        let int = |raw: i128| match self.conversion {
            Conversion::Identity => Value::Integer(raw),
            // In range of i128 by EXACT_LIMIT.
            Conversion::Integer { factor, offset } => {
                Value::Integer(raw * i128::from(factor) + i128::from(offset))
            }
            Conversion::Linear { factor, offset } | Conversion::Large { factor, offset } => {
                Value::Float(raw as f64 * factor + offset)
            }
        };
        match self.value_type {
            ValueType::Unsigned => int(i128::from(bits)),
            ValueType::Signed => int(i128::from(sign_extend(bits, self.size))),
            ValueType::Float32 | ValueType::Float64 => Value::Float(self.physical_from_bits(bits)),
        }
    }

    /// Decodes the physical value from a payload, exact for integral
    /// conversions (see [`Value`]).
    ///
    /// # Errors
    /// [`DecodeError::TooShort`] when `data` ends before the signal does.
    pub fn decode_value(&self, data: &[u8]) -> Result<Value, DecodeError> {
        self.check_len(data)?;
        Ok(self.value_from_bits(self.layout.extract(data)))
    }

    /// The exact physical value of a raw integer when the factor and offset
    /// are whole numbers too large for the `i128` path ([`Value::Integer`]):
    /// 1e308 × 3 is the integer cantools prints with all its 309 digits (it
    /// computes with Python integers), where a double overflows to `inf`.
    /// `None` for every other signal (their [`Value`] is already exact).
    #[must_use]
    pub fn large_integer(&self, raw: RawValue) -> Option<LargeInteger> {
        let Conversion::Large { factor, offset } = self.conversion else {
            return None;
        };
        let raw = match raw {
            RawValue::Unsigned(u) => i128::from(u),
            RawValue::Signed(i) => i128::from(i),
            RawValue::Float32(_) | RawValue::Float64(_) => return None,
        };
        Some(LargeInteger {
            raw,
            factor,
            offset,
        })
    }

    /// The value description of a raw value, looked up as cantools does:
    /// by the raw value, a float one truncated towards zero; none for a
    /// NaN or infinite float.
    #[must_use]
    pub fn choice(&self, raw: RawValue) -> Option<&str> {
        if self.value_descriptions.is_empty() {
            return None;
        }
        let key = match raw {
            RawValue::Unsigned(u) => i64::try_from(u).ok()?,
            RawValue::Signed(i) => i,
            RawValue::Float32(x) => float_key(f64::from(x))?,
            RawValue::Float64(x) => float_key(x)?,
        };
        self.value_description(key)
    }

    /// The physical value of an integer raw value, given both exactly
    /// (`raw`) and as the double it rounds to (`raw_f64`, converted from the
    /// 64-bit integer: the same rounding as from `raw`, without the slower
    /// 128-bit conversion, which only the exact integer path needs).
    #[inline]
    fn scale_int(&self, raw: i128, raw_f64: f64) -> f64 {
        match self.conversion {
            Conversion::Identity => raw_f64,
            // |raw| < 2^64 and |factor|, |offset| < 2^63: no overflow.
            Conversion::Integer { factor, offset } => {
                (raw * i128::from(factor) + i128::from(offset)) as f64
            }
            Conversion::Linear { factor, offset } | Conversion::Large { factor, offset } => {
                raw_f64 * factor + offset
            }
        }
    }

    #[inline]
    fn scale_float(&self, raw: f64) -> f64 {
        match self.conversion {
            Conversion::Identity => raw,
            Conversion::Integer { factor, offset } => raw * factor as f64 + offset as f64,
            Conversion::Linear { factor, offset } | Conversion::Large { factor, offset } => {
                raw * factor + offset
            }
        }
    }

    /// (value − offset) / factor, as cantools computes it before rounding.
    #[inline]
    fn unrounded_raw(&self, value: f64) -> f64 {
        match self.conversion {
            Conversion::Identity => value,
            Conversion::Integer { factor, offset } => (value - offset as f64) / factor as f64,
            Conversion::Linear { factor, offset } | Conversion::Large { factor, offset } => {
                (value - offset) / factor
            }
        }
    }

    /// Physical value to raw bits, clamped where it does not fit.
    #[inline]
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "each raw value is clamped to the signal's range before its cast; the f32 cast rounds on purpose, as cantools does"
    )]
    pub(crate) fn bits_from_physical(&self, value: f64) -> Result<Packed, EncodeError> {
        if value.is_nan() {
            return Err(EncodeError::NotANumber {
                signal: self.name.clone(),
            });
        }
        let mut value = value;
        let mut saturated = false;
        if let Some(PhysicalRange { min, max }) = self.range {
            // cantools skips the range check for raw values that have a
            // description (e.g. 0xFF "SNA" above the physical maximum).
            if !self.raw_has_description(self.unrounded_raw(value)) {
                let tolerance = self.factor.abs() * 1e-6;
                if value < min - tolerance {
                    value = min;
                    saturated = true;
                } else if value > max + tolerance {
                    value = max;
                    saturated = true;
                }
            }
        }
        let raw = self.unrounded_raw(value);
        let (bits, raw_saturated) = match self.value_type {
            ValueType::Unsigned => {
                let r = round_half_even(raw);
                // 2^size as f64 is exact; `as u64` saturates and is exact in range.
                let limit = power_of_two(self.size);
                if r < 0.0 {
                    (0, true)
                } else if r >= limit {
                    (self.layout.mask(), true)
                } else {
                    (r as u64, false)
                }
            }
            ValueType::Signed => {
                let r = round_half_even(raw);
                let half = power_of_two(self.size - 1);
                let (min_i, max_i) = signed_bounds(self.size);
                let clamped = if r < -half {
                    (min_i, true)
                } else if r >= half {
                    (max_i, true)
                } else {
                    (r as i64, false)
                };
                ((clamped.0 as u64) & self.layout.mask(), clamped.1)
            }
            ValueType::Float32 => {
                let x = raw as f32;
                if x.is_infinite() && raw.is_finite() {
                    (u64::from(f32::MAX.copysign(x).to_bits()), true)
                } else {
                    (u64::from(x.to_bits()), false)
                }
            }
            ValueType::Float64 => {
                if raw.is_infinite() && value.is_finite() {
                    (f64::MAX.copysign(raw).to_bits(), true)
                } else {
                    (raw.to_bits(), false)
                }
            }
        };
        Ok(Packed {
            bits,
            saturated: saturated || raw_saturated,
        })
    }

    #[expect(
        clippy::cast_possible_truncation,
        reason = "the raw value is integral and checked to lie within i64 first"
    )]
    fn raw_has_description(&self, raw: f64) -> bool {
        if self.value_descriptions.is_empty() {
            return false;
        }
        let r = match self.value_type {
            ValueType::Unsigned | ValueType::Signed => raw.round_ties_even(),
            ValueType::Float32 | ValueType::Float64 => raw,
        };
        r.fract() == 0.0 && r.abs() < 9.2e18 && self.value_description(r as i64).is_some()
    }
}

/// Python's `int(x)` of a float as a table key (truncation towards zero).
#[expect(
    clippy::cast_possible_truncation,
    reason = "a whole number within the range of i64, checked first"
)]
fn float_key(x: f64) -> Option<i64> {
    let t = x.trunc();
    // [-2^63, 2^63): bounds a double holds exactly.
    let limit = 9_223_372_036_854_775_808.0; // 2^63
    (t.is_finite() && (-limit..limit).contains(&t)).then_some(t as i64)
}

#[inline]
#[expect(
    clippy::cast_possible_wrap,
    reason = "two's complement: reinterpreting the shifted bits as signed is the point"
)]
fn sign_extend(bits: u64, size: u8) -> i64 {
    let unused = 64 - u32::from(size);
    ((bits << unused) as i64) >> unused
}

/// `x.round_ties_even()`, bit for bit (the sign of a zero too), without the
/// library call that the baseline x86-64 target makes of it: below 2^52 a
/// double's sum with 2^52 is an integer (its unit in the last place is 1),
/// rounded half to even by the hardware's default rounding; from 2^52 on
/// (and for infinities and NaN) `x` is already its own rounding.
#[inline]
pub(crate) fn round_half_even(x: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let a = x.abs();
    if a < TWO_52 {
        ((a + TWO_52) - TWO_52).copysign(x)
    } else {
        x
    }
}

/// 2^`exponent` exactly (`exponent` at most 64, a signal's size): the
/// double with that biased exponent and a zero mantissa, as `ldexp(1, e)`
/// gives it, without the library call.
#[inline]
fn power_of_two(exponent: u8) -> f64 {
    f64::from_bits((1023 + u64::from(exponent)) << 52)
}

fn signed_bounds(size: u8) -> (i64, i64) {
    let unused = 64 - u32::from(size);
    (i64::MIN >> unused, i64::MAX >> unused)
}

#[cfg(test)]
mod tests;
