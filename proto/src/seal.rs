//! Session keys and message seals: what makes a session's messages unforgeable by a peer
//! that sees them, without any identity or access control.
//!
//! `Open` is an X25519 key exchange: the learner's [`OpenRequest`](crate::OpenRequest) carries
//! a fresh [`KeyShare`], the worker's [`OpenReply`](crate::OpenReply) carries another, and both
//! sides derive the same [`SessionKey`] (HKDF-SHA256 over the shared secret, salted, with both
//! shares in its info). No key crosses the wire, so a passive eavesdropper learns nothing it
//! can act with; the capability only names the session.
//!
//! Every later message of the session is *sealed*: the encoded message, then its sequence
//! number (`u64` little-endian), then a 16-byte tag, keyed BLAKE3 over everything before it
//! (header, body, sequence number) truncated to 16 bytes ([`SEAL_LEN`] = 24 bytes in all).
//! Each direction has its own key (learner to worker, worker to learner), so a message
//! reflected back to its sender fails, and a receiver that accepts each sequence number once
//! (the worker: strictly increasing; the learner: exactly the one it waits for) refuses a
//! replay. A message whose tag fails is [`DecodeError::Unauthenticated`].
//!
//! What this does not stop: an active man in the middle of `Open` itself (it answers with its
//! own share); that needs identities, TLS/QUIC and the access control (docs/security.md).

use hkdf::Hkdf;
use serde::{Deserialize, Serialize};
use sha2::Sha256;
use subtle::ConstantTimeEq;
use x25519_dalek::{PublicKey, StaticSecret};

use crate::error::DecodeError;

/// Bytes of the tag at the end of a sealed message.
pub const TAG_LEN: usize = 16;
/// Bytes a seal adds to a message: the sequence number (8) and the tag ([`TAG_LEN`]).
pub const SEAL_LEN: usize = 8 + TAG_LEN;

/// HKDF salt: names the protocol and its version, so keys of another use never match.
const SALT: &[u8] = b"lookout v5 session key";
/// HKDF info prefix of the learner-to-worker key.
const LEARNER_TO_WORKER: &[u8] = b"lookout v5 learner to worker";
/// HKDF info prefix of the worker-to-learner key.
const WORKER_TO_LEARNER: &[u8] = b"lookout v5 worker to learner";

/// One side's ephemeral X25519 public key, as `Open` carries it. Wire: 32 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct KeyShare(pub [u8; 32]);

impl KeyShare {
    /// Bytes on the wire.
    pub const LEN: usize = 32;
}

/// Why a handshake could not make a key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HandshakeError {
    /// The operating system gave no random bytes.
    #[error("no OS randomness for the session's key exchange: {0}")]
    NoRandomness(String),
    /// The peer's share is a low-order point: the shared secret would be known to anyone.
    #[error("the peer's key share is a low-order point (no shared secret): refused")]
    WeakShare,
}

/// One side's half of a session's key exchange: a fresh X25519 secret, for one session (a
/// learner may check several `Opened` replies with it, when a forger answers too).
pub struct Handshake {
    secret: StaticSecret,
    share: KeyShare,
}

impl Handshake {
    /// A fresh secret from the operating system's generator.
    pub fn new() -> Result<Handshake, HandshakeError> {
        let mut bytes = [0u8; 32];
        getrandom::fill(&mut bytes).map_err(|err| HandshakeError::NoRandomness(err.to_string()))?;
        Ok(Handshake::from_secret(bytes))
    }

    /// The handshake of a given secret (golden files and tests; never on a real session).
    pub fn from_secret(bytes: [u8; 32]) -> Handshake {
        let secret = StaticSecret::from(bytes);
        let share = KeyShare(PublicKey::from(&secret).to_bytes());
        Handshake { secret, share }
    }

    /// What this side sends.
    pub fn share(&self) -> KeyShare {
        self.share
    }

    /// The learner's key, from the worker's share in the `OpenReply`.
    pub fn learner_key(&self, worker: &KeyShare) -> Result<SessionKey, HandshakeError> {
        let (send, receive) = self.derive(worker, &self.share, worker)?;
        Ok(SessionKey { send, receive })
    }

    /// The worker's key, from the learner's share in the `OpenRequest`.
    pub fn worker_key(&self, learner: &KeyShare) -> Result<SessionKey, HandshakeError> {
        let (to_worker, to_learner) = self.derive(learner, learner, &self.share)?;
        Ok(SessionKey {
            send: to_learner,
            receive: to_worker,
        })
    }

    /// (learner-to-worker key, worker-to-learner key) of the exchange with `peer`'s share,
    /// where `learner` and `worker` are the two shares.
    fn derive(
        &self,
        peer: &KeyShare,
        learner: &KeyShare,
        worker: &KeyShare,
    ) -> Result<([u8; 32], [u8; 32]), HandshakeError> {
        let shared = self.secret.diffie_hellman(&PublicKey::from(peer.0));
        if !shared.was_contributory() {
            return Err(HandshakeError::WeakShare);
        }
        let hkdf = Hkdf::<Sha256>::new(Some(SALT), shared.as_bytes());
        let expand = |label: &[u8]| {
            let mut key = [0u8; 32];
            let info = [label, &learner.0, &worker.0];
            hkdf.expand_multi_info(&info, &mut key)
                .expect("32 bytes is a valid HKDF-SHA256 output length");
            key
        };
        Ok((expand(LEARNER_TO_WORKER), expand(WORKER_TO_LEARNER)))
    }
}

/// A session's keys on one side: one to seal what it sends, one to open what it receives.
/// Its `Debug` shows nothing of them.
#[derive(Clone)]
pub struct SessionKey {
    send: [u8; 32],
    receive: [u8; 32],
}

impl std::fmt::Debug for SessionKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SessionKey(..)")
    }
}

impl SessionKey {
    /// Seals the encoded message in `buf` in place: appends `seq` and the tag.
    pub fn seal(&self, buf: &mut Vec<u8>, seq: u64) {
        buf.extend_from_slice(&seq.to_le_bytes());
        let tag = tag(&self.send, buf);
        buf.extend_from_slice(&tag);
    }

    /// `message` sealed with `seq`, in a new buffer.
    pub fn sealed(&self, message: &[u8], seq: u64) -> Vec<u8> {
        let mut buf = Vec::with_capacity(message.len() + SEAL_LEN);
        buf.extend_from_slice(message);
        self.seal(&mut buf, seq);
        buf
    }

    /// The message inside `payload` and the sequence number it was sealed with, when its tag
    /// is the peer's under this session's key; else [`DecodeError::Unauthenticated`]. The
    /// caller checks the sequence number (it is authentic, not necessarily new).
    pub fn open<'a>(&self, payload: &'a [u8]) -> Result<(&'a [u8], u64), DecodeError> {
        let split = payload
            .len()
            .checked_sub(TAG_LEN)
            .ok_or(DecodeError::Unauthenticated)?;
        let (signed, got) = payload.split_at(split);
        let message_len = signed.len().checked_sub(8).ok_or(DecodeError::Unauthenticated)?;
        if !bool::from(tag(&self.receive, signed).ct_eq(got)) {
            return Err(DecodeError::Unauthenticated);
        }
        let seq = u64::from_le_bytes(signed[message_len..].try_into().expect("8 bytes"));
        Ok((&signed[..message_len], seq))
    }
}

/// Keyed BLAKE3 of `bytes` under `key`, truncated to [`TAG_LEN`].
fn tag(key: &[u8; 32], bytes: &[u8]) -> [u8; TAG_LEN] {
    let hash = blake3::keyed_hash(key, bytes);
    let mut out = [0u8; TAG_LEN];
    out.copy_from_slice(&hash.as_bytes()[..TAG_LEN]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> (SessionKey, SessionKey) {
        let (learner, worker) = (Handshake::from_secret([1; 32]), Handshake::from_secret([2; 32]));
        let (learner_share, worker_share) = (learner.share(), worker.share());
        (
            learner.learner_key(&worker_share).unwrap(),
            worker.worker_key(&learner_share).unwrap(),
        )
    }

    #[test]
    fn both_sides_derive_the_same_keys_and_a_sealed_message_opens() {
        let (learner, worker) = pair();
        let sealed = learner.sealed(b"LKT\0step", 7);
        assert_eq!(sealed.len(), 8 + SEAL_LEN);
        assert_eq!(worker.open(&sealed), Ok((&b"LKT\0step"[..], 7)));
        let reply = worker.sealed(b"reply", 7);
        assert_eq!(learner.open(&reply), Ok((&b"reply"[..], 7)));
    }

    #[test]
    fn a_wrong_key_fails() {
        let (learner, _) = pair();
        let other = Handshake::from_secret([3; 32])
            .worker_key(&Handshake::from_secret([1; 32]).share())
            .unwrap();
        assert_eq!(
            other.open(&learner.sealed(b"m", 1)),
            Err(DecodeError::Unauthenticated)
        );
    }

    #[test]
    fn every_flipped_bit_fails() {
        let (learner, worker) = pair();
        let sealed = learner.sealed(b"LKT\0abc", 3);
        for bit in 0..sealed.len() * 8 {
            let mut bad = sealed.clone();
            bad[bit / 8] ^= 1 << (bit % 8);
            assert_eq!(worker.open(&bad), Err(DecodeError::Unauthenticated), "bit {bit}");
        }
    }

    #[test]
    fn a_changed_seq_fails_and_a_replay_is_visible_by_its_seq() {
        let (learner, worker) = pair();
        let sealed = learner.sealed(b"m", 4);
        let mut moved = sealed.clone();
        moved[1..9].copy_from_slice(&5u64.to_le_bytes());
        assert_eq!(worker.open(&moved), Err(DecodeError::Unauthenticated));
        // A replay opens with the seq it was sealed with, which the receiver has seen already.
        assert_eq!(worker.open(&sealed).map(|(_, seq)| seq), Ok(4));
    }

    #[test]
    fn a_reflected_message_fails() {
        let (learner, worker) = pair();
        assert_eq!(
            learner.open(&learner.sealed(b"m", 1)),
            Err(DecodeError::Unauthenticated)
        );
        assert_eq!(
            worker.open(&worker.sealed(b"m", 1)),
            Err(DecodeError::Unauthenticated)
        );
    }

    #[test]
    fn short_or_unsealed_payloads_fail() {
        let (_, worker) = pair();
        for len in [0, 1, TAG_LEN, SEAL_LEN - 1] {
            assert_eq!(
                worker.open(&vec![0; len]),
                Err(DecodeError::Unauthenticated),
                "{len} bytes"
            );
        }
    }

    #[test]
    fn a_low_order_share_is_refused() {
        let worker = Handshake::from_secret([2; 32]);
        assert_eq!(
            worker.worker_key(&KeyShare([0; 32])).unwrap_err(),
            HandshakeError::WeakShare
        );
    }

    #[test]
    fn keys_never_show_in_logs() {
        assert_eq!(format!("{:?}", pair().0), "SessionKey(..)");
    }
}
