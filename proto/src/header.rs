//! The fixed 7-byte header that opens every message (layout in the crate docs).

use crate::error::DecodeError;
use crate::kind::MessageKind;

/// The four bytes every lookout message starts with: `b"LKT\0"` (`4C 4B 54 00`).
pub const MAGIC: [u8; 4] = *b"LKT\0";

/// The protocol version this build speaks. Bumped on any change to a message's bytes; peers
/// with different versions refuse each other's messages with
/// [`DecodeError::VersionMismatch`].
pub const PROTOCOL_VERSION: u16 = 5;

/// Length of the [`Header`] in bytes: 4 (magic) + 2 (version) + 1 (kind).
pub const HEADER_LEN: usize = 7;


/// The header of a message: magic, protocol version and kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Header {
    /// Always [`MAGIC`] in a header that parsed.
    pub magic: [u8; 4],
    /// The sender's protocol version; equal to [`PROTOCOL_VERSION`] in a header that parsed.
    pub protocol_version: u16,
    /// Which message follows.
    pub kind: MessageKind,
}

impl Header {
    /// The header this build writes in front of a message of `kind`.
    pub fn new(kind: MessageKind) -> Header {
        Header {
            magic: MAGIC,
            protocol_version: PROTOCOL_VERSION,
            kind,
        }
    }

    /// The 7 header bytes.
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let [m0, m1, m2, m3] = self.magic;
        let [v0, v1] = self.protocol_version.to_le_bytes();
        [m0, m1, m2, m3, v0, v1, self.kind.as_u8()]
    }

    /// Parses and checks the header at the start of `bytes`, in this order: magic (as far as
    /// `bytes` reaches), length, version, kind.
    pub(crate) fn parse(bytes: &[u8]) -> Result<Header, DecodeError> {
        let seen = bytes.len().min(MAGIC.len());
        if bytes[..seen] != MAGIC[..seen] {
            return Err(DecodeError::BadMagic);
        }
        let Some(&[m0, m1, m2, m3, v0, v1, kind]) = bytes.first_chunk::<HEADER_LEN>() else {
            return Err(DecodeError::Truncated);
        };
        let protocol_version = u16::from_le_bytes([v0, v1]);
        if protocol_version != PROTOCOL_VERSION {
            return Err(DecodeError::VersionMismatch {
                ours: PROTOCOL_VERSION,
                theirs: protocol_version,
            });
        }
        let kind = MessageKind::from_u8(kind).ok_or(DecodeError::UnknownKind(kind))?;
        Ok(Header {
            magic: [m0, m1, m2, m3],
            protocol_version,
            kind,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_bytes_are_magic_version_kind() {
        let bytes = Header::new(MessageKind::StepReply).to_bytes();
        let [v0, v1] = PROTOCOL_VERSION.to_le_bytes();
        assert_eq!(bytes, [0x4C, 0x4B, 0x54, 0x00, v0, v1, 0x05]);
        assert_eq!(Header::parse(&bytes), Ok(Header::new(MessageKind::StepReply)));
    }

    #[test]
    fn kind_bytes_round_trip_and_zero_is_unused() {
        for kind in MessageKind::ALL {
            assert_eq!(MessageKind::from_u8(kind.as_u8()), Some(kind));
        }
        assert_eq!(MessageKind::from_u8(0), None);
        assert_eq!(MessageKind::from_u8(11), None);
    }

    #[test]
    fn parse_checks_magic_before_length() {
        assert_eq!(Header::parse(b""), Err(DecodeError::Truncated));
        assert_eq!(Header::parse(b"LK"), Err(DecodeError::Truncated));
        assert_eq!(Header::parse(b"{\"a"), Err(DecodeError::BadMagic));
        assert_eq!(Header::parse(b"LKT\0\x01\x00"), Err(DecodeError::Truncated));
    }

    #[test]
    fn parse_reports_version_then_kind() {
        let [v0, v1] = PROTOCOL_VERSION.to_le_bytes();
        assert_eq!(
            Header::parse(&[b'L', b'K', b'T', 0, v0 + 1, v1, 5]),
            Err(DecodeError::VersionMismatch {
                ours: PROTOCOL_VERSION,
                theirs: PROTOCOL_VERSION + 1
            })
        );
        assert_eq!(
            Header::parse(&[b'L', b'K', b'T', 0, v0, v1, 11]),
            Err(DecodeError::UnknownKind(11))
        );
    }
}
