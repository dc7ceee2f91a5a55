//! The wire contract of lookout: every message a learner and a worker exchange, their byte
//! encoding, the protocol version, and their Zenoh key expressions. This crate does not talk to
//! the network (it does not depend on `zenoh`); it only says what the bytes mean, so the Rust
//! worker, the Rust client and the Python learner all agree on one definition: the learner's
//! codec is this crate, compiled as the `lookout._wire` extension module (feature `python`,
//! module [`python`]; built by `proto/python`).
//!
//! # Layout
//!
//! The modules in layers, each using only those above it:
//!
//! - `kind`: [`MessageKind`], the header's byte 6.
//! - `error`: [`DecodeError`], what can go wrong reading bytes from the network,
//!   [`MAX_MESSAGE_BYTES`], and [`ErrorCode`], why a worker refused a request.
//! - `header`: the 7-byte [`Header`] (magic, [`PROTOCOL_VERSION`], kind).
//! - `codec`: [`encode`], [`encode_into`], [`decode`], [`peek_header`] and the [`Message`]
//!   trait.
//! - `seal`: the session's key exchange ([`Handshake`], [`KeyShare`]) and the seal every
//!   message on a session carries ([`SessionKey`]).
//! - `info`: presence messages, [`WorkerInfo`], [`LearnerInfo`] (with [`LearnerSession`]) and
//!   [`Goodbye`].
//! - `control`: control-plane requests, [`ControlRequest`] and its request structs.
//! - `reply`: control-plane replies, [`ControlReply`] and [`ErrorReply`].
//! - `spec`: [`EnvSpec`] (spaces of a session) and [`ObservationBatch`].
//! - `step`: the data plane, [`StepRequest`], [`StepReply`], [`EpisodeEnd`], [`StepError`].
//! - [`keyexpr`] (public): every key expression as a function, and [`validate_segment`].
//! - `text`: allocation-safe string decoding used by the message types.
//! - [`python`] (feature `python`): the messages as Python classes and the functions of the
//!   `lookout._wire` extension.
//!
//! # Example
//!
//! ```
//! use lookout_proto::{decode, encode, Capability, StepRequest};
//!
//! let capability = Capability([7; 16]); // what the session's Open returned
//! let request = StepRequest { session_id: 7, seq: 1, capability, actions: vec![0.5, -0.5] };
//! let bytes = encode(&request);
//! assert_eq!(&bytes[..4], b"LKT\0");
//! let back: StepRequest = decode(&bytes)?;
//! assert_eq!(back, request);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Wire format
//!
//! Every message is a 7-byte header followed by the body:
//!
//! | offset | size | field              | value                                         |
//! |--------|------|--------------------|-----------------------------------------------|
//! | 0      | 4    | magic              | `4C 4B 54 00` (`b"LKT\0"`, [`MAGIC`])          |
//! | 4      | 2    | `protocol_version` | `u16` little-endian, [`PROTOCOL_VERSION`] = 5 |
//! | 6      | 1    | `kind`             | `u8`, [`MessageKind`] (1 ..= 10, table below) |
//! | 7      | ...  | body               | the message, encoded as described next        |
//!
//! Kinds: 1 [`WorkerInfo`], 2 [`ControlRequest`], 3 [`ControlReply`], 4 [`StepRequest`],
//! 5 [`StepReply`], 6 [`StepError`], 7 [`Goodbye`], 10 [`LearnerInfo`]; 0 is never used. Kinds
//! 8 and 9 ([`MessageKind::NodeInput`], [`MessageKind::NodeOutput`]) carry the input and output
//! of a deployment node, messages another crate defines (`lookout-deploy`'s node messages) and
//! encodes with this crate's [`Message`] trait.
//!
//! The body is bincode 2 (serde) with fixed-width little-endian integers and no padding:
//! the fields of a struct in declaration order, each encoded as
//!
//! | type                    | bytes                                                     |
//! |-------------------------|-----------------------------------------------------------|
//! | `u8`, `bool`            | 1 (`bool` is 0 or 1, anything else is rejected)           |
//! | `u16` / `u32` / `u64`   | 2 / 4 / 8, little-endian                                  |
//! | `f32` / `f64`           | 4 / 8, IEEE 754 little-endian                             |
//! | `String`                | `u64` byte length, then UTF-8 bytes                       |
//! | `Vec<T>`                | `u64` element count, then the elements back to back       |
//! | `Option<T>`             | `u8` 0 (None) or 1 (Some) then `T`                        |
//! | `[T; N]`                | `N` elements, no length                                   |
//! | enum                    | `u32` variant index (declaration order from 0), then data |
//!
//! **Finding the arrays.** The hot-path messages put every fixed-size field first and every
//! array last, so a reader skips the fixed prefix once and then walks the arrays: at offset `o`
//! read the `u64` count `n`; the data is `n * size_of(T)` bytes at `o + 8` (hand that to
//! `numpy.frombuffer(payload, dtype, n, o + 8)`); the next array starts at `o + 8 + n * size`.
//! The first array's count is at offset 39 (data at 47) in a [`StepRequest`] (`actions`,
//! after the 16-byte [`Capability`]), at offset 23 (data at 31) in a `ControlReply::Reset`
//! (`obs`, after the reply's 4-byte variant index), and at offset 31 (data at 39) in a
//! [`StepReply`] (`rewards`).
//! [`EpisodeEnd`] is fixed-size (17 bytes), so `StepReply::episodes` is a packed numpy
//! structured array, and `StepReply::episode_metrics` a flat `f64` array (episodes x metrics). Offsets are not aligned to the element size; numpy reads unaligned data.
//!
//! **Sealed messages.** On an open session, every message but the `Open` request (every
//! [`StepRequest`], [`StepReply`] and [`StepError`], every [`ControlRequest`] but `Open` and
//! `Evaluate`, and the [`ControlReply`] to each, `Opened` included) travels sealed: the encoded
//! message, then a `u64` sequence number and a 16-byte tag ([`SEAL_LEN`] = 24 bytes; keyed
//! BLAKE3 under the session's key for that direction, over everything before the tag). The
//! arrays of a sealed message lie where they lie in the bare one. A step's sequence number is
//! its `seq`; control requests count from 1 on their own, and a reply carries its request's.
//!
//! Decoding is total: any byte string gives a message or a [`DecodeError`], never a panic, and
//! never allocates much more than the input's own size. `proto/golden/*.bin` hold one encoded
//! instance of every message (`proto/golden/README.md` lists their values): the contract's
//! test, in Rust and through the extension in Python.
#![deny(missing_docs)]

mod codec;
mod control;
mod error;
mod header;
mod info;
mod kind;
pub mod keyexpr;
mod reply;
mod seal;
mod spec;
mod step;
mod text;

#[cfg(feature = "python")]
pub mod python;
#[cfg(feature = "python")]
pub mod python_reader;

pub use crate::{
    codec::{decode, decode_prefix, encode, encode_into, peek_header, Message},
    control::{
        Capability, CloseRequest, ControlRequest, EvaluateRequest, GetAttrRequest, OpenRequest,
        RenderRequest, ResetRequest, SetAttrRequest, MAX_EVALUATE_GAMES,
    },
    error::{DecodeError, ErrorCode, MAX_MESSAGE_BYTES},
    header::{Header, HEADER_LEN, MAGIC, PROTOCOL_VERSION},
    kind::MessageKind,
    info::{Goodbye, LearnerInfo, LearnerSession, WorkerInfo},
    keyexpr::{validate_segment, KeyError},
    reply::{
        AttrReply, ControlReply, ErrorReply, EvaluateReply, GameResult, OpenReply, RenderReply,
    },
    seal::{Handshake, HandshakeError, KeyShare, SessionKey, SEAL_LEN, TAG_LEN},
    spec::{Better, EnvSpec, MetricSpec, ObsPart, ObservationBatch, Spaces},
    step::{
        check_actions, peek_step_seq, ActionError, EpisodeEnd, StepError, StepReply,
        StepReplyLayout, StepRequest, STEP_SEQ_OFFSET,
    },
};
