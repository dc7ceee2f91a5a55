//! Encoding and decoding: header + bincode body (fixed-width little-endian integers).

use serde::{de::DeserializeOwned, Serialize};

use crate::error::{DecodeError, MAX_MESSAGE_BYTES};
use crate::header::{Header, HEADER_LEN};
use crate::kind::MessageKind;


/// The bincode configuration of the body: fixed-width little-endian integers, size-limited.
fn wire_config() -> impl bincode::config::Config {
    bincode::config::standard()
        .with_fixed_int_encoding()
        .with_little_endian()
        .with_limit::<MAX_MESSAGE_BYTES>()
}

/// A top-level message: something that travels on its own, behind a [`Header`].
///
/// Implemented by this crate's messages, [`WorkerInfo`](crate::WorkerInfo),
/// [`ControlRequest`](crate::ControlRequest), [`ControlReply`](crate::ControlReply),
/// [`StepRequest`](crate::StepRequest), [`StepReply`](crate::StepReply),
/// [`StepError`](crate::StepError), [`Goodbye`](crate::Goodbye) and
/// [`LearnerInfo`](crate::LearnerInfo), each with its own kind. Another crate's message
/// implements it with one of the kinds kept for it, [`MessageKind::NodeInput`] or
/// [`MessageKind::NodeOutput`] (as `lookout-deploy`'s node messages do), and then encodes and
/// decodes with [`encode`] and [`decode`] like any other: one kind, one type, so a payload of
/// another kind is a [`DecodeError::WrongKind`].
pub trait Message: Serialize + DeserializeOwned {
    /// The kind byte this message carries in its header.
    const KIND: MessageKind;
}

macro_rules! messages {
    ($($ty:ident),* $(,)?) => {$(
        impl Message for crate::$ty {
            const KIND: MessageKind = MessageKind::$ty;
        }
    )*};
}
messages!(
    WorkerInfo,
    ControlRequest,
    ControlReply,
    StepRequest,
    StepReply,
    StepError,
    Goodbye,
    LearnerInfo
);

/// Encodes `message` (header + body) into a new buffer. On the hot path prefer
/// [`encode_into`], which reuses one.
///
/// A message longer than [`MAX_MESSAGE_BYTES`] encodes, but its receiver refuses it with
/// [`DecodeError::TooLarge`].
pub fn encode<M: Message>(message: &M) -> Vec<u8> {
    let mut buf = Vec::new();
    encode_into(message, &mut buf);
    buf
}

/// Encodes `message` into `buf`, replacing its contents and keeping its allocation.
pub fn encode_into<M: Message>(message: &M, buf: &mut Vec<u8>) {
    buf.clear();
    buf.extend_from_slice(&Header::new(M::KIND).to_bytes());
    // Writing to a Vec cannot fail, and every sequence in these types has a known length (the
    // only other failure bincode has), so an error here is a bug in this crate.
    bincode::serde::encode_into_std_write(message, buf, wire_config())
        .expect("lookout messages always encode: all sequences have known lengths");
}

/// Reads and checks the header of `bytes` without decoding the body: a worker uses it to
/// route a payload, or to name the problem in an error reply.
///
/// Checks, in this order: size ([`DecodeError::TooLarge`]), magic ([`DecodeError::BadMagic`],
/// as far as the bytes reach), length ([`DecodeError::Truncated`]), version
/// ([`DecodeError::VersionMismatch`]) and kind ([`DecodeError::UnknownKind`]).
pub fn peek_header(bytes: &[u8]) -> Result<Header, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLarge);
    }
    Header::parse(bytes)
}

/// Decodes one complete message of type `M` from `bytes`.
///
/// Never panics: any input gives a message or a [`DecodeError`]. Besides the
/// [`peek_header`] checks, the kind must be `M`'s ([`DecodeError::WrongKind`]), the body must
/// be valid ([`DecodeError::Malformed`], [`DecodeError::Truncated`]) and must fill the input
/// exactly ([`DecodeError::TrailingBytes`]).
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    let (message, used) = decode_prefix(bytes)?;
    match bytes.len() - used {
        0 => Ok(message),
        extra => Err(DecodeError::TrailingBytes { extra }),
    }
}

/// Decodes the message `bytes` start with, with its length (header and body): what follows
/// is a seal (module `seal`) the caller checks. The checks of [`decode`] but the last.
pub fn decode_prefix<M: Message>(bytes: &[u8]) -> Result<(M, usize), DecodeError> {
    let header = peek_header(bytes)?;
    if header.kind != M::KIND {
        return Err(DecodeError::WrongKind {
            expected: M::KIND,
            found: header.kind,
        });
    }
    let body = bytes.get(HEADER_LEN..).ok_or(DecodeError::Truncated)?;
    let (message, used) =
        bincode::serde::decode_from_slice::<M, _>(body, wire_config()).map_err(DecodeError::from_bincode)?;
    Ok((message, HEADER_LEN + used))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControlReply, Goodbye, StepRequest, PROTOCOL_VERSION};

    fn goodbye() -> Goodbye {
        Goodbye {
            worker_id: "w".into(),
            reason: "bye".into(),
        }
    }

    #[test]
    fn body_follows_the_header() {
        let bytes = encode(&goodbye());
        assert_eq!(&bytes[..4], b"LKT\0");
        assert_eq!(&bytes[4..HEADER_LEN], &[PROTOCOL_VERSION.to_le_bytes()[0], 0, 7]);
        // u64 length + "w", u64 length + "bye"
        assert_eq!(&bytes[HEADER_LEN..], b"\x01\0\0\0\0\0\0\0w\x03\0\0\0\0\0\0\0bye");
        assert_eq!(decode::<Goodbye>(&bytes), Ok(goodbye()));
    }

    #[test]
    fn encode_into_replaces_the_buffer_contents() {
        let mut buf = b"stale bytes that must go".to_vec();
        encode_into(&goodbye(), &mut buf);
        assert_eq!(buf, encode(&goodbye()));
    }

    #[test]
    fn decode_checks_kind_and_trailing_bytes() {
        let mut bytes = encode(&goodbye());
        assert_eq!(
            decode::<StepRequest>(&bytes),
            Err(DecodeError::WrongKind {
                expected: MessageKind::StepRequest,
                found: MessageKind::Goodbye
            })
        );
        bytes.extend_from_slice(&[0, 0]);
        assert_eq!(
            decode::<Goodbye>(&bytes),
            Err(DecodeError::TrailingBytes { extra: 2 })
        );
    }

    #[test]
    fn oversized_input_is_refused_before_parsing() {
        let bytes = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert_eq!(peek_header(&bytes), Err(DecodeError::TooLarge));
        assert_eq!(decode::<ControlReply>(&bytes), Err(DecodeError::TooLarge));
    }
}
