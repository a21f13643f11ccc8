//! Where a signal's bits sit in the payload ([`Layout`]): reading and
//! writing them, independent of what the bits mean.
//!
//! Bit numbering follows the DBC convention (and cantools): bit `b` is bit
//! `b % 8` of byte `b / 8`, bit 0 being the byte's least significant bit.
//! An Intel (`@1`) signal's start bit is its LSB and it grows upwards; a
//! Motorola (`@0`) signal's start bit is its MSB and it continues to the next
//! lower bit, from bit 0 of a byte to bit 7 of the next byte ("sawtooth").
//! Both are reduced at load time to "read these bytes as one integer
//! (little- or big-endian), shift right, mask", so that decoding needs no
//! per-bit work.

use super::signal::ByteOrder;

/// Where a signal's bits are: a run of bytes read as one integer, shifted and
/// masked. Precomputed at load so the hot path is a few integer operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layout {
    /// First payload byte the signal touches.
    first: u8,
    /// Bytes touched, 1..=9 (a 64-bit signal not aligned to a byte spans 9).
    len: u8,
    /// Right shift from the assembled word to the signal's LSB.
    shift: u8,
    /// Bytes assembled most significant first (Motorola) or last (Intel).
    big_endian: bool,
    /// The low `size` bits.
    mask: u64,
}

impl Layout {
    /// The layout of a signal, or `None` when it does not fit in
    /// `message_bytes` bytes (or its size is not 1..=64).
    pub(crate) fn new(
        start_bit: u64,
        size: u64,
        order: ByteOrder,
        message_bytes: u64,
    ) -> Option<Self> {
        if !(1..=64).contains(&size) || message_bytes > 64 {
            return None;
        }
        let total_bits = message_bytes * 8;
        if start_bit >= total_bits {
            return None;
        }
        // Both orders become a contiguous run [lo, lo + size) in a numbering
        // that increases in the direction the signal grows.
        let (first, last, shift, big_endian) = match order {
            ByteOrder::LittleEndian => {
                let end = start_bit + size; // one past the MSB
                if end > total_bits {
                    return None;
                }
                (start_bit / 8, (end - 1) / 8, start_bit % 8, false)
            }
            ByteOrder::BigEndian => {
                // Network (MSB-first) position of the start bit, as cantools'
                // `start_bit()` helper computes it.
                let msb = 8 * (start_bit / 8) + (7 - start_bit % 8);
                let end = msb + size;
                if end > total_bits {
                    return None;
                }
                let first = msb / 8;
                let last = (end - 1) / 8;
                let len = last - first + 1;
                (first, last, 8 * len - (msb % 8) - size, true)
            }
        };
        let mask = if size == 64 {
            u64::MAX
        } else {
            (1u64 << size) - 1
        };
        Some(Self {
            first: u8::try_from(first).ok()?,
            len: u8::try_from(last - first + 1).ok()?,
            shift: u8::try_from(shift).ok()?,
            big_endian,
            mask,
        })
    }

    /// One past the last payload byte the signal touches.
    #[inline]
    pub(crate) fn end(&self) -> usize {
        usize::from(self.first) + usize::from(self.len)
    }

    /// The low `size` bits set: the raw values the signal can hold.
    #[inline]
    pub(crate) fn mask(&self) -> u64 {
        self.mask
    }

    /// The signal's raw bits. `data` must hold at least [`Layout::end`] bytes
    /// (callers check once per message).
    #[inline]
    #[expect(
        clippy::cast_possible_truncation,
        reason = "the shifted word is masked to the signal's at most 64 bits"
    )]
    pub(crate) fn extract(&self, data: &[u8]) -> u64 {
        let first = usize::from(self.first);
        if let Some(word) = data.get(first..first + 8)
            && self.len <= 8
        {
            // Eight bytes read as one word (one load, not a loop over the
            // signal's bytes): the signal's `len` bytes are its low bytes
            // (Intel) or its high ones (Motorola), the rest are shifted or
            // masked away.
            let word: [u8; 8] = word.try_into().unwrap_or_default();
            let word = if self.big_endian {
                u64::from_be_bytes(word) >> (8 * (8 - u32::from(self.len)))
            } else {
                u64::from_le_bytes(word)
            };
            return (word >> self.shift) & self.mask;
        }
        let bytes = &data[first..self.end()];
        let word = if self.len <= 8 {
            u128::from(assemble_u64(bytes, self.big_endian))
        } else {
            assemble_u128(bytes, self.big_endian)
        };
        ((word >> self.shift) as u64) & self.mask
    }

    /// Writes `raw` (its low `size` bits) into the signal's bits, leaving all
    /// other bits of `data` as they were. `data` must hold [`Layout::end`] bytes.
    #[inline]
    #[expect(
        clippy::cast_possible_truncation,
        reason = "each step takes one byte of the word on purpose"
    )]
    pub(crate) fn insert(&self, data: &mut [u8], raw: u64) {
        let first = usize::from(self.first);
        if let Some(bytes) = data.get_mut(first..first + 8)
            && self.len <= 8
        {
            // As `extract`: the eight bytes from the first as one word, the
            // signal's bits replaced, the word stored back.
            let at = if self.big_endian {
                8 * (8 - u32::from(self.len))
            } else {
                0
            };
            let word_mask = (self.mask << self.shift) << at;
            let value = ((raw & self.mask) << self.shift) << at;
            let old: [u8; 8] = (&*bytes).try_into().unwrap_or_default();
            let new = if self.big_endian {
                ((u64::from_be_bytes(old) & !word_mask) | value).to_be_bytes()
            } else {
                ((u64::from_le_bytes(old) & !word_mask) | value).to_le_bytes()
            };
            bytes.copy_from_slice(&new);
            return;
        }
        let len = usize::from(self.len);
        let word_mask = u128::from(self.mask) << self.shift;
        let word = u128::from(raw & self.mask) << self.shift;
        let bytes = &mut data[usize::from(self.first)..self.end()];
        for (i, byte) in bytes.iter_mut().enumerate() {
            let byte_shift = if self.big_endian {
                8 * (len - 1 - i)
            } else {
                8 * i
            };
            let m = (word_mask >> byte_shift) as u8;
            let v = (word >> byte_shift) as u8;
            *byte = (*byte & !m) | v;
        }
    }

    /// The payload bits (DBC numbering, `byte * 8 + bit`) the signal occupies.
    pub(crate) fn bits(&self) -> impl Iterator<Item = usize> + '_ {
        let len = usize::from(self.len);
        (0..len * 8).filter_map(move |word_bit| {
            let in_signal = word_bit >= usize::from(self.shift)
                && word_bit - usize::from(self.shift) < self.mask.count_ones() as usize;
            if !in_signal {
                return None;
            }
            let byte_in_run = if self.big_endian {
                len - 1 - word_bit / 8
            } else {
                word_bit / 8
            };
            Some((usize::from(self.first) + byte_in_run) * 8 + word_bit % 8)
        })
    }
}

#[inline]
fn assemble_u64(bytes: &[u8], big_endian: bool) -> u64 {
    if big_endian {
        bytes.iter().fold(0, |w, &b| (w << 8) | u64::from(b))
    } else {
        bytes.iter().rev().fold(0, |w, &b| (w << 8) | u64::from(b))
    }
}

#[inline]
fn assemble_u128(bytes: &[u8], big_endian: bool) -> u128 {
    if big_endian {
        bytes.iter().fold(0, |w, &b| (w << 8) | u128::from(b))
    } else {
        bytes.iter().rev().fold(0, |w, &b| (w << 8) | u128::from(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn layout_rejects_what_does_not_fit() {
        assert!(Layout::new(60, 5, ByteOrder::LittleEndian, 8).is_none());
        assert!(Layout::new(59, 5, ByteOrder::LittleEndian, 8).is_some());
        // Motorola 3|5 ends at byte 0 bit 7? No: 3,2,1,0 then byte 1 bit 7.
        assert!(Layout::new(3, 5, ByteOrder::BigEndian, 1).is_none());
        assert!(Layout::new(3, 4, ByteOrder::BigEndian, 1).is_some());
        assert!(Layout::new(0, 0, ByteOrder::LittleEndian, 8).is_none());
        assert!(Layout::new(0, 65, ByteOrder::LittleEndian, 9).is_none());
        assert!(Layout::new(64, 1, ByteOrder::BigEndian, 8).is_none());
    }

    fn order() -> impl Strategy<Value = ByteOrder> {
        prop_oneof![Just(ByteOrder::LittleEndian), Just(ByteOrder::BigEndian)]
    }

    proptest! {
        #[test]
        fn raw_bits_round_trip_and_leave_other_bits(
            size in 1u64..=64,
            start in 0u64..512,
            order in order(),
            bits in any::<u64>(),
            fill in any::<u8>(),
        ) {
            if let Some(layout) = Layout::new(start, size, order, 64) {
                let mut data = [fill; 64];
                layout.insert(&mut data, bits);
                let mask = if size == 64 { u64::MAX } else { (1 << size) - 1 };
                prop_assert_eq!(layout.extract(&data), bits & mask);
                // A payload that ends where the signal does (read and written
                // byte by byte unless the signal spans eight bytes) holds the
                // same bits as the longer one (read and written as one word).
                let mut short = data[..layout.end()].to_vec();
                prop_assert_eq!(layout.extract(&short), bits & mask);
                layout.insert(&mut short, !bits);
                prop_assert_eq!(layout.extract(&short), !bits & mask);
                let mut long = data;
                long[..layout.end()].copy_from_slice(&short);
                prop_assert_eq!(layout.extract(&long), !bits & mask);
                layout.insert(&mut long, bits);
                prop_assert_eq!(&long[..], &data[..]);
                let owned: Vec<usize> = layout.bits().collect();
                prop_assert_eq!(owned.len() as u64, size);
                for bit in 0..512 {
                    if !owned.contains(&bit) {
                        prop_assert_eq!((data[bit / 8] >> (bit % 8)) & 1, (fill >> (bit % 8)) & 1);
                    }
                }
            }
        }
    }
}
