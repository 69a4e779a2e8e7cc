//! A short fixed-size name (drink, container) that can cross shared memory.

use iceoryx2::prelude::*;

/// Capacity in bytes of a [`FixedName`].
pub const NAME_CAPACITY: usize = 31;

/// A UTF-8 name of at most [`NAME_CAPACITY`] bytes, zero padded.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("pour::FixedName")]
pub struct FixedName {
    len: u8,
    bytes: [u8; NAME_CAPACITY],
}

impl FixedName {
    /// The empty name.
    pub const EMPTY: FixedName = FixedName {
        len: 0,
        bytes: [0; NAME_CAPACITY],
    };

    /// A name from `text`; `None` when it is longer than [`NAME_CAPACITY`].
    pub fn new(text: &str) -> Option<FixedName> {
        let src = text.as_bytes();
        if src.len() > NAME_CAPACITY {
            return None;
        }
        let mut bytes = [0; NAME_CAPACITY];
        bytes[..src.len()].copy_from_slice(src);
        Some(FixedName {
            len: src.len() as u8,
            bytes,
        })
    }

    /// The name as text; `None` when the bytes (from another process) are not
    /// valid UTF-8 or the length is out of range.
    pub fn as_str(&self) -> Option<&str> {
        let len = usize::from(self.len);
        if len > NAME_CAPACITY {
            return None;
        }
        std::str::from_utf8(&self.bytes[..len]).ok()
    }
}

impl Default for FixedName {
    fn default() -> Self {
        FixedName::EMPTY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_name_round_trip_works() {
        let name = FixedName::new("mtn-dew").unwrap();
        assert_eq!(name.as_str(), Some("mtn-dew"));
    }

    #[test]
    fn fixed_name_too_long_fails() {
        assert!(FixedName::new(&"x".repeat(NAME_CAPACITY + 1)).is_none());
    }

    #[test]
    fn fixed_name_corrupt_length_fails() {
        let mut name = FixedName::new("coke").unwrap();
        name.len = 200;
        assert!(name.as_str().is_none());
    }
}
