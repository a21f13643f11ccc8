use super::*;
use crate::codec::layout::Layout;
use proptest::prelude::*;

fn sig(start: u64, size: u64, order: ByteOrder, vt: ValueType, bytes: u64) -> Signal {
    Signal::basic("S", start, size, order, vt, 1.0, 0.0, None, bytes).unwrap()
}

#[test]
fn intel_3_12_by_hand() {
    // SG_ S : 3|12@1+ ; value 0xABC = 1010_1011_1100b.
    // Intel: signal bit i sits at payload bit 3 + i.
    //   signal bits 0..=4  (11100b)  -> byte 0 bits 3..=7 -> byte 0 = 1110_0000b = 0xE0
    //   signal bits 5..=11 (1010101b) -> byte 1 bits 0..=6 -> byte 1 = 0101_0101b = 0x55
    let s = sig(3, 12, ByteOrder::LittleEndian, ValueType::Unsigned, 8);
    let data = [0xE0, 0x55, 0, 0, 0, 0, 0, 0];
    assert_eq!(s.decode_raw(&data), Ok(RawValue::Unsigned(0xABC)));
    let mut out = [0u8; 8];
    assert_eq!(s.encode_into(f64::from(0xABC), &mut out), Ok(false));
    assert_eq!(out, data);
    // Other bits are kept: bits 0..=2 of byte 0 and bit 7 of byte 1.
    let mut out = [0x07, 0x80, 0xFF, 0, 0, 0, 0, 0];
    s.encode_into(f64::from(0xABC), &mut out).unwrap();
    assert_eq!(out, [0xE7, 0xD5, 0xFF, 0, 0, 0, 0, 0]);
}

#[test]
fn motorola_3_12_by_hand() {
    // SG_ S : 3|12@0+ ; value 0xABC = 1010_1011_1100b.
    // Motorola: the start bit 3 is the MSB; walk down 3,2,1,0 in byte 0,
    // then 7..=0 of byte 1 (after bit 0 comes bit 7 of the next byte).
    //   signal bits 11..=8 (1010b)      -> byte 0 bits 3..=0 -> byte 0 = 0000_1010b = 0x0A
    //   signal bits 7..=0  (1011_1100b) -> byte 1 bits 7..=0 -> byte 1 = 1011_1100b = 0xBC
    let s = sig(3, 12, ByteOrder::BigEndian, ValueType::Unsigned, 8);
    let data = [0x0A, 0xBC, 0, 0, 0, 0, 0, 0];
    assert_eq!(s.decode_raw(&data), Ok(RawValue::Unsigned(0xABC)));
    let mut out = [0u8; 8];
    s.encode_into(f64::from(0xABC), &mut out).unwrap();
    assert_eq!(out, data);
    let bits: Vec<usize> = s.layout.bits().collect();
    let mut expected = vec![0, 1, 2, 3, 8, 9, 10, 11, 12, 13, 14, 15];
    expected.sort_unstable();
    let mut sorted = bits.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, expected);
}

#[test]
fn motorola_55_12_takes_byte6_then_high_nibble_of_byte7() {
    // 55|12@0+: MSB = byte 6 bit 7; byte 6 bits 7..=0, then byte 7 bits 7..=4.
    // bytes 6,7 = 0x12, 0x34 -> 0001_0010 0011 (low nibble 0x4 of byte 7 unused) = 0x123
    let s = sig(55, 12, ByteOrder::BigEndian, ValueType::Unsigned, 8);
    assert_eq!(
        s.decode_raw(&[0, 0, 0, 0, 0, 0, 0x12, 0x34]),
        Ok(RawValue::Unsigned(0x123))
    );
    // One byte too few.
    assert_eq!(
        s.decode_raw(&[0; 7]),
        Err(DecodeError::TooShort {
            expected: 8,
            actual: 7
        })
    );
}

#[test]
fn motorola_signed_across_three_bytes() {
    // 12|10@0- : MSB byte 1 bit 4; bits 4..=0 of byte 1 (5 bits), then
    // bits 7..=3 of byte 2 (5 bits). Value -3 = 11_1111_1101b (10 bits):
    //   high 5 bits 11111b -> byte 1 = 0001_1111b = 0x1F
    //   low  5 bits 11101b -> byte 2 = 1110_1000b = 0xE8
    let s = sig(12, 10, ByteOrder::BigEndian, ValueType::Signed, 3);
    assert_eq!(s.decode_raw(&[0, 0x1F, 0xE8]), Ok(RawValue::Signed(-3)));
    let mut out = [0u8; 3];
    s.encode_into(-3.0, &mut out).unwrap();
    assert_eq!(out, [0, 0x1F, 0xE8]);
}

#[test]
fn sixty_four_bits_at_odd_offset_spans_nine_bytes() {
    let s = sig(3, 64, ByteOrder::LittleEndian, ValueType::Unsigned, 9);
    assert_eq!(s.bytes_needed(), 9);
    let mut out = [0u8; 9];
    s.encode_into(u64::MAX as f64, &mut out).unwrap(); // saturates to 2^64 - 1
    assert_eq!(out, [0xF8, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x07]);
    assert_eq!(s.decode_raw(&out), Ok(RawValue::Unsigned(u64::MAX)));
    let m = sig(4, 64, ByteOrder::BigEndian, ValueType::Signed, 9);
    let mut out = [0u8; 9];
    m.layout.insert(&mut out, 0x8000_0000_0000_0001);
    assert_eq!(out, [0x10, 0, 0, 0, 0, 0, 0, 0, 0x20]);
    assert_eq!(m.decode_raw(&out), Ok(RawValue::Signed(i64::MIN + 1)));
}

#[test]
fn floats_and_scaling() {
    let f = Signal::basic(
        "F",
        0,
        32,
        ByteOrder::LittleEndian,
        ValueType::Float32,
        1.0,
        0.0,
        None,
        8,
    )
    .unwrap();
    // 1.5f32 = 0x3FC00000, little-endian bytes 00 00 C0 3F.
    assert_eq!(f.decode(&[0, 0, 0xC0, 0x3F]), Ok(1.5));
    let (raw, sat) = f.to_raw(1e39).unwrap();
    assert_eq!((raw, sat), (RawValue::Float32(f32::MAX), true));
    assert_eq!(
        f.to_raw(f64::INFINITY).unwrap(),
        (RawValue::Float32(f32::INFINITY), false)
    );
    assert!(matches!(
        f.to_raw(f64::NAN),
        Err(EncodeError::NotANumber { .. })
    ));
    // Negative zero survives an identity conversion, as in cantools.
    assert!(f.decode(&[0, 0, 0, 0x80]).unwrap().is_sign_negative());

    let d = Signal::basic(
        "D",
        7,
        64,
        ByteOrder::BigEndian,
        ValueType::Float64,
        2.0,
        -1.0,
        None,
        8,
    )
    .unwrap();
    let mut out = [0u8; 8];
    d.encode_into(5.0, &mut out).unwrap(); // raw 3.0
    assert_eq!(out, 3.0f64.to_be_bytes());
    assert_eq!(d.decode(&out), Ok(5.0));
}

#[test]
fn rounding_is_half_to_even_and_range_saturates() {
    // Scale 0.5, offset 10 (cantools' example): 11.25 -> raw 2.5 -> 2,
    // 11.75 -> 3.5 -> 4, 12.25 -> 4.5 -> 4.
    let s = Signal::basic(
        "S",
        0,
        8,
        ByteOrder::LittleEndian,
        ValueType::Unsigned,
        0.5,
        10.0,
        Some(PhysicalRange {
            min: 10.0,
            max: 100.0,
        }),
        1,
    )
    .unwrap();
    let raw = |v| s.to_raw(v).unwrap();
    assert_eq!(raw(11.25), (RawValue::Unsigned(2), false));
    assert_eq!(raw(11.75), (RawValue::Unsigned(4), false));
    assert_eq!(raw(12.25), (RawValue::Unsigned(4), false));
    assert_eq!(raw(9.0), (RawValue::Unsigned(0), true));
    assert_eq!(raw(1000.0), (RawValue::Unsigned(180), true));
    assert_eq!(raw(f64::INFINITY), (RawValue::Unsigned(180), true));
    // Within cantools' tolerance of 1e-6 * factor: accepted, not saturated.
    assert_eq!(raw(100.000_000_1), (RawValue::Unsigned(180), false));
    // Raw range narrower than [min|max]: saturates at the raw limit.
    let n = Signal::basic(
        "N",
        0,
        4,
        ByteOrder::LittleEndian,
        ValueType::Signed,
        -1.0,
        0.0,
        Some(PhysicalRange {
            min: -100.0,
            max: 100.0,
        }),
        1,
    )
    .unwrap();
    assert_eq!(n.to_raw(50.0).unwrap(), (RawValue::Signed(-8), true));
    assert_eq!(n.to_raw(-50.0).unwrap(), (RawValue::Signed(7), true));
    assert_eq!(n.to_raw(-7.0).unwrap(), (RawValue::Signed(7), false));
}

#[test]
fn value_descriptions_skip_the_range_check() {
    let mut s = Signal::basic(
        "S",
        0,
        8,
        ByteOrder::LittleEndian,
        ValueType::Unsigned,
        1.0,
        0.0,
        Some(PhysicalRange {
            min: 0.0,
            max: 100.0,
        }),
        1,
    )
    .unwrap();
    s.value_descriptions = vec![(0, "Zero".into()), (255, "SNA".into())];
    assert_eq!(s.to_raw(255.0).unwrap(), (RawValue::Unsigned(255), false));
    assert_eq!(s.to_raw(254.0).unwrap(), (RawValue::Unsigned(100), true));
    assert_eq!(s.label(255.0), Some("SNA"));
    assert_eq!(s.label(1.0), None);
    assert_eq!(s.value_description(0), Some("Zero"));
}

#[test]
fn integer_conversion_is_exact_for_large_raw_values() {
    let s = Signal::basic(
        "S",
        0,
        64,
        ByteOrder::LittleEndian,
        ValueType::Unsigned,
        3.0,
        -7.0,
        None,
        8,
    )
    .unwrap();
    assert!(matches!(s.conversion, Conversion::Integer { .. }));
    let raw = (1u64 << 60) + 1;
    let exact = i128::from(raw) * 3 - 7;
    assert_eq!(s.physical_from_bits(raw), exact as f64);
}

fn order() -> impl Strategy<Value = ByteOrder> {
    prop_oneof![Just(ByteOrder::LittleEndian), Just(ByteOrder::BigEndian)]
}

proptest! {
    #[test]
    fn integer_round_trip_within_quantisation(
        size in 1u64..=64,
        start_frac in 0.0f64..1.0,
        order in order(),
        signed in any::<bool>(),
        factor_exp in -4i32..3,
        negative in any::<bool>(),
        offset in -1000.0f64..1000.0,
        frac in 0.0f64..1.0,
    ) {
        let bytes = 16u64;
        let vt = if signed { ValueType::Signed } else { ValueType::Unsigned };
        // Pick a start bit that fits for this order and size.
        let fitting: Vec<u64> = (0..bytes * 8)
            .filter(|&b| Layout::new(b, size, order, bytes).is_some())
            .collect();
        let start = fitting[((fitting.len() - 1) as f64 * start_frac) as usize];
        let factor = libm::pow(10.0, f64::from(factor_exp)) * if negative { -1.0 } else { 1.0 };
        let s = Signal::basic("S", start, size, order, vt, factor, offset, None, bytes).unwrap();
        // A physical value inside the raw range (kept to 2^52 for f64 exactness).
        let span = libm::ldexp(1.0, size.min(52) as i32) - 1.0;
        let raw_lo = if signed { -(span / 2.0).floor() } else { 0.0 };
        let raw = raw_lo + (span / if signed { 2.0 } else { 1.0 } * frac).floor();
        let value = raw * factor + offset;
        let mut data = [0xA5u8; 16];
        let saturated = s.encode_into(value, &mut data).unwrap();
        prop_assert!(!saturated);
        let back = s.decode(&data).unwrap();
        let tol = factor.abs() / 2.0 + value.abs() * 1e-12;
        prop_assert!((back - value).abs() <= tol, "{value} -> {back}");
    }

    #[test]
    fn floats_round_trip_exactly(x in any::<f32>(), y in any::<f64>(), order in order()) {
        prop_assume!(!x.is_nan() && !y.is_nan());
        let start = if order == ByteOrder::BigEndian { 7 } else { 0 };
        let f = Signal::basic("F", start, 32, order, ValueType::Float32, 1.0, 0.0, None, 8).unwrap();
        let mut data = [0u8; 8];
        f.encode_into(f64::from(x), &mut data).unwrap();
        prop_assert_eq!(f.decode(&data).unwrap().to_bits(), f64::from(x).to_bits());
        let d = Signal::basic("D", start, 64, order, ValueType::Float64, 1.0, 0.0, None, 8).unwrap();
        d.encode_into(y, &mut data).unwrap();
        prop_assert_eq!(d.decode(&data).unwrap().to_bits(), y.to_bits());
    }
}

/// A whole factor too large for `i128` (1e308 is an integer as a double)
/// gives Python's exact integer, as cantools prints it: the expected digits
/// are `int(1e308) * 3 + int(1e20)` in Python 3.
#[test]
fn a_huge_whole_factor_gives_the_exact_integer_python_computes() {
    let mut s = Signal::basic(
        "H",
        0,
        8,
        ByteOrder::LittleEndian,
        ValueType::Unsigned,
        1e308,
        1e20,
        None,
        1,
    )
    .unwrap();
    s.conversion = Conversion::new(1e308, 1e20, ValueType::Unsigned);
    let exact = s.large_integer(RawValue::Unsigned(3)).unwrap();
    assert_eq!(
        exact.to_string(),
        "300000000000000003293719088832136625221476929031935539010432048709472756214734474611489986935484066697183749009163517546834770851229420264984921027594438138093814993508799081557092469098765677130015153398495003535280692878638835532884273587360122374368351910515353245315875408679623619819024657146290669355008"
    );
    // The double overflows; small whole factors stay on the i128 path.
    assert_eq!(s.decode_value(&[3]).unwrap(), Value::Float(f64::INFINITY));
    let small = sig(0, 8, ByteOrder::LittleEndian, ValueType::Unsigned, 1);
    assert!(small.large_integer(RawValue::Unsigned(3)).is_none());
    // A fractional offset is floating point in cantools too: no exact value.
    let mut f = s.clone();
    f.conversion = Conversion::new(1e308, 0.5, ValueType::Unsigned);
    assert!(f.large_integer(RawValue::Unsigned(3)).is_none());
}

/// The hand-written rounding is the standard library's `round_ties_even`,
/// bit for bit: at the halves (ties to the even neighbour), around zero
/// (the sign of a zero kept), at and beyond 2^52 (already integral), and
/// for infinities and NaN.
#[test]
fn round_half_even_is_the_standard_rounding_bit_for_bit() {
    let two_52 = 4_503_599_627_370_496.0_f64;
    let cases = [
        0.0,
        -0.0,
        0.5,
        -0.5,
        1.5,
        2.5,
        -2.5,
        0.499_999_999_999_999_94,
        -0.3,
        2.0_f64.powi(52) - 0.5,
        two_52,
        two_52 + 1.0,
        -(two_52 - 1.5),
        1e300,
        f64::MIN_POSITIVE,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for x in cases {
        assert_eq!(
            super::round_half_even(x).to_bits(),
            x.round_ties_even().to_bits(),
            "{x:e}"
        );
    }
    assert!(super::round_half_even(f64::NAN).is_nan());
}

/// 2^e from its bits is `2f64.powi(e)` (exact for these exponents) for
/// every signal size.
#[test]
fn powers_of_two_from_their_bits_are_exact() {
    for e in 0..=64u8 {
        assert_eq!(super::power_of_two(e), 2f64.powi(i32::from(e)), "2^{e}");
    }
}

proptest! {
    #[test]
    fn round_half_even_agrees_with_the_standard_library(bits in any::<u64>(), scale in 0i32..60) {
        // Values of every magnitude up to 2^60, halves included.
        let x = f64::from_bits(bits);
        let y = if x.is_finite() { (x % 1.0) * 2f64.powi(scale) } else { x };
        for v in [x, y, y.trunc() + 0.5, -(y.trunc() + 0.5)] {
            if !v.is_nan() {
                prop_assert_eq!(super::round_half_even(v).to_bits(), v.round_ties_even().to_bits());
            }
        }
    }

    /// An integer signal's physical value through the 64-bit conversion is
    /// the one through the exact 128-bit integer (the same rounding to a
    /// double), for any raw bits, either sign, any size.
    #[test]
    fn the_64_bit_raw_conversion_rounds_as_the_128_bit_one(
        bits in any::<u64>(),
        size in 1u8..=64,
        factor in -1e3f64..1e3,
        offset in -1e6f64..1e6,
    ) {
        for vt in [ValueType::Unsigned, ValueType::Signed] {
            let mut s = Signal::basic("S", 0, u64::from(size), ByteOrder::LittleEndian, vt, factor, offset, None, 8).unwrap();
            let raw = bits & s.layout.mask();
            let exact = match vt {
                ValueType::Signed => i128::from(sign_extend(raw, size)),
                _ => i128::from(raw),
            };
            prop_assert_eq!(s.physical_from_bits(raw).to_bits(), (exact as f64 * factor + offset).to_bits());
            s.conversion = Conversion::Identity;
            prop_assert_eq!(s.physical_from_bits(raw).to_bits(), (exact as f64).to_bits());
        }
    }
}
