//! Hostile input: whatever the bytes, decoding returns a message or a `DecodeError`, never
//! panics and never allocates much more than the input.

use lookout_proto::*;

use crate::alloc::largest_allocation;
use crate::samples::{self, reencode_as};

/// serde preallocates at most 1 MiB for a sequence before reading its elements; everything
/// else a decode allocates is bounded by the input. Nothing may come near a claimed length.
const ALLOCATION_BOUND: usize = 2 * 1024 * 1024;

/// xorshift64: a deterministic, dependency-free source of test cases.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
}

/// Decodes `bytes` as every kind; a success must re-encode to exactly `bytes` (the encoding is
/// canonical), so it is a real message and not a misreading.
fn decode_as_everything(bytes: &[u8]) {
    let _ = peek_header(bytes);
    for kind in MessageKind::ALL {
        if let Ok(again) = reencode_as(kind, bytes) {
            assert_eq!(again, bytes, "{kind} decoded from bytes it does not re-encode to");
        }
    }
}

#[test]
fn every_sample_round_trips() {
    for sample in samples::all() {
        assert!((sample.decodes_to_itself)(&sample.bytes), "{}", sample.name);
        assert_eq!(
            reencode_as(sample.kind, &sample.bytes).as_ref(),
            Ok(&sample.bytes),
            "{}",
            sample.name
        );
        assert_eq!(
            peek_header(&sample.bytes),
            Ok(Header::new(sample.kind)),
            "{}",
            sample.name
        );
    }
}

#[test]
fn every_truncation_is_reported_as_truncated() {
    for sample in samples::all() {
        for len in 0..sample.bytes.len() {
            let cut = &sample.bytes[..len];
            assert_eq!(
                reencode_as(sample.kind, cut),
                Err(DecodeError::Truncated),
                "{} cut to {len}",
                sample.name
            );
            decode_as_everything(cut);
        }
    }
}

#[test]
fn random_mutations_never_panic() {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let mut cases = 0;
    for sample in samples::all() {
        for _ in 0..2_000 {
            let mut bytes = sample.bytes.clone();
            match rng.below(6) {
                0 => {
                    for _ in 0..1 + rng.below(3) {
                        let at = rng.below(bytes.len());
                        bytes[at] ^= 1 << rng.below(8);
                    }
                }
                1 => {
                    let at = rng.below(bytes.len());
                    bytes[at] = rng.byte();
                }
                2 => {
                    // a plausible or absurd length somewhere in the body
                    let at = samples_body_offset(&mut rng, bytes.len(), 8);
                    let value = match rng.below(3) {
                        0 => rng.next(),
                        1 => rng.next() % 4096,
                        _ => u64::MAX - rng.next() % 16,
                    };
                    bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
                }
                3 => {
                    let at = rng.below(bytes.len() + 1);
                    let extra: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.byte()).collect();
                    bytes.splice(at..at, extra);
                }
                4 => {
                    let at = rng.below(bytes.len());
                    let end = (at + 1 + rng.below(16)).min(bytes.len());
                    bytes.drain(at..end);
                }
                _ => {
                    // a valid header followed by noise
                    bytes.truncate(HEADER_LEN);
                    bytes.extend((0..rng.below(256)).map(|_| rng.byte()));
                }
            }
            decode_as_everything(&bytes);
            cases += 1;
        }
    }
    assert!(cases >= 30_000);
}

/// An offset in the body where `width` bytes fit (the header if the body is too short).
fn samples_body_offset(rng: &mut XorShift, len: usize, width: usize) -> usize {
    let room = len.saturating_sub(HEADER_LEN + width);
    if room == 0 {
        0
    } else {
        HEADER_LEN + rng.below(room + 1)
    }
}

#[test]
fn huge_length_prefixes_are_refused_without_allocating() {
    let huge = [
        u64::MAX,
        u64::MAX / 2,
        1 << 40,
        MAX_MESSAGE_BYTES as u64 + 1,
        MAX_MESSAGE_BYTES as u64 - 1,
        1 << 24,
    ];
    for sample in samples::all() {
        for at in HEADER_LEN..=sample.bytes.len().saturating_sub(8) {
            for value in huge {
                let mut bytes = sample.bytes.clone();
                bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
                let (result, largest) = largest_allocation(|| reencode_as(sample.kind, &bytes).err());
                assert!(
                    largest < ALLOCATION_BOUND,
                    "{}: length {value} at offset {at} made the decoder allocate {largest} bytes ({result:?})",
                    sample.name
                );
            }
        }
    }
}

#[test]
fn a_huge_length_prefix_is_too_large_or_truncated() {
    let goodbye = encode(&Goodbye {
        worker_id: "w-0".into(),
        reason: "x".into(),
    });
    let step = encode(&StepRequest {
        session_id: 1,
        seq: 1,
        capability: Capability([1; 16]),
        actions: vec![1.0; 4],
    });
    // (bytes, offset of a length prefix)
    for (bytes, at) in [(goodbye, HEADER_LEN), (step, 39)] {
        for (value, want) in [
            (u64::MAX, [DecodeError::TooLarge, DecodeError::Truncated]),
            (
                MAX_MESSAGE_BYTES as u64 + 1,
                [DecodeError::TooLarge, DecodeError::Truncated],
            ),
            (1 << 20, [DecodeError::Truncated, DecodeError::Truncated]),
        ] {
            let mut bytes = bytes.clone();
            bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
            let kind = peek_header(&bytes).unwrap().kind;
            let err = reencode_as(kind, &bytes).unwrap_err();
            assert!(want.contains(&err), "{kind}, length {value}: {err:?}");
        }
    }
    // A string length beyond the limit is refused before it is compared with the input.
    let mut bytes = encode(&Goodbye {
        worker_id: "w-0".into(),
        reason: "x".into(),
    });
    bytes[HEADER_LEN..HEADER_LEN + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert_eq!(decode::<Goodbye>(&bytes), Err(DecodeError::TooLarge));
}

#[test]
fn version_mismatch_names_both_versions() {
    for sample in samples::all() {
        for theirs in [0u16, PROTOCOL_VERSION - 1, PROTOCOL_VERSION + 1, 0xFFFF] {
            let mut bytes = sample.bytes.clone();
            bytes[4..6].copy_from_slice(&theirs.to_le_bytes());
            let err = reencode_as(sample.kind, &bytes).unwrap_err();
            assert_eq!(
                err,
                DecodeError::VersionMismatch {
                    ours: PROTOCOL_VERSION,
                    theirs
                },
                "{}",
                sample.name
            );
            let text = err.to_string();
            assert!(
                text.contains(&format!(
                    "this peer speaks v{PROTOCOL_VERSION}, the message is v{theirs}"
                )),
                "{text}"
            );
        }
    }
}

#[test]
fn wrong_kind_is_reported() {
    for sample in samples::all() {
        for expected in MessageKind::ALL.into_iter().filter(|&k| k != sample.kind) {
            assert_eq!(
                reencode_as(expected, &sample.bytes),
                Err(DecodeError::WrongKind {
                    expected,
                    found: sample.kind
                }),
                "{} decoded as {expected}",
                sample.name
            );
        }
    }
}

/// A header of this build's version with kind byte `kind`.
fn header(kind: u8) -> Vec<u8> {
    [b"LKT\0".as_slice(), &PROTOCOL_VERSION.to_le_bytes(), &[kind]].concat()
}

#[test]
fn foreign_and_damaged_headers_are_named() {
    assert_eq!(peek_header(b"{\"seq\": 1}"), Err(DecodeError::BadMagic));
    assert_eq!(
        decode::<StepReply>(b"LKT\x01\x02\x00\x05"),
        Err(DecodeError::BadMagic)
    );
    assert_eq!(
        decode::<StepReply>(&header(0)),
        Err(DecodeError::UnknownKind(0))
    );
    assert_eq!(
        decode::<StepReply>(&header(0xFF)),
        Err(DecodeError::UnknownKind(255))
    );
}

#[test]
fn trailing_bytes_are_counted() {
    for sample in samples::all() {
        let mut bytes = sample.bytes.clone();
        bytes.extend_from_slice(&[0; 3]);
        assert_eq!(
            reencode_as(sample.kind, &bytes),
            Err(DecodeError::TrailingBytes { extra: 3 }),
            "{}",
            sample.name
        );
    }
}

#[test]
fn bad_enum_bool_and_utf8_are_malformed() {
    // ControlRequest variant index 7 does not exist.
    let bytes = [header(2).as_slice(), &[7, 0, 0, 0]].concat();
    assert!(matches!(
        decode::<ControlRequest>(&bytes),
        Err(DecodeError::Malformed(_))
    ));
    // Goodbye with a worker id that is not UTF-8.
    let bytes = [
        header(7).as_slice(),
        &[1, 0, 0, 0, 0, 0, 0, 0, 0xFF],
        &[0; 8],
    ]
    .concat();
    assert!(matches!(
        decode::<Goodbye>(&bytes),
        Err(DecodeError::Malformed(_))
    ));
    // EpisodeEnd.worker_lost = 2 is not a bool.
    let mut reply = samples::all()
        .into_iter()
        .find(|s| s.name == "step_reply")
        .unwrap()
        .bytes;
    let worker_lost = 31 + (8 + 12) + (8 + 3) + (8 + 3) + 8 + EpisodeEnd::WIRE_LEN - 1;
    assert_eq!(reply[worker_lost], 0);
    reply[worker_lost] = 2;
    assert!(matches!(
        decode::<StepReply>(&reply),
        Err(DecodeError::Malformed(_))
    ));
}

/// Reads the spans of a layout back as the decoded arrays' lengths and values.
fn layout_matches(layout: &StepReplyLayout, reply: &StepReply) -> bool {
    let counts = [
        reply.rewards.len(),
        reply.terminated.len(),
        reply.truncated.len(),
        reply.episodes.len(),
        reply.episode_metrics.len(),
        reply.terminal_obs.len(),
        reply.terminal_maps.len(),
        reply.obs.len(),
        reply.maps.len(),
    ];
    layout.arrays.iter().map(|&(_, n)| n).eq(counts)
        && (
            layout.session_id,
            layout.seq,
            layout.num_envs,
            layout.step_time_us,
        ) == (reply.session_id, reply.seq, reply.num_envs, reply.step_time_us)
}

#[test]
fn the_step_reply_layout_accepts_what_decode_accepts() {
    let mut rng = XorShift(0xD1B5_4A32_D192_ED03);
    let replies: Vec<_> = samples::all()
        .into_iter()
        .filter(|s| s.kind == MessageKind::StepReply)
        .collect();
    assert!(!replies.is_empty());
    let mut agreed = 0;
    for sample in replies {
        // (bytes, whether they are a cut-off valid reply)
        let mut cases = vec![(sample.bytes.clone(), false)];
        cases.extend((0..sample.bytes.len()).map(|len| (sample.bytes[..len].to_vec(), true)));
        for _ in 0..5_000 {
            let mut bytes = sample.bytes.clone();
            let at = rng.below(bytes.len());
            match rng.below(4) {
                0 => bytes[at] ^= 1 << rng.below(8),
                1 => bytes[at] = rng.byte(),
                2 => {
                    let at = samples_body_offset(&mut rng, bytes.len(), 8);
                    let value = [rng.next() % 64, rng.next(), u64::MAX - rng.next() % 16][rng.below(3)];
                    bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
                }
                _ => bytes.extend((0..1 + rng.below(8)).map(|_| rng.byte())),
            }
            cases.push((bytes, false));
        }
        for (bytes, cut) in cases {
            match (StepReplyLayout::read(&bytes), decode::<StepReply>(&bytes)) {
                (Ok(layout), Ok(reply)) => assert!(layout_matches(&layout, &reply), "{bytes:?}"),
                (Err(a), Err(b)) if cut => {
                    assert_eq!((a, b), (DecodeError::Truncated, DecodeError::Truncated))
                }
                (Err(_), Err(_)) => {}
                (layout, decoded) => panic!("layout {layout:?} but decode {decoded:?} for {bytes:?}"),
            }
            agreed += 1;
        }
    }
    assert!(agreed > 5_000);
}
