//! Per-call time of each MAC over the message sizes of a session: 100,000 tags per size and
//! MAC, three rounds, printed as a markdown table of the per-round range.

use std::hint::black_box;
use std::time::Instant;

use aes_gcm::Aes256Gcm;
use chacha20poly1305::aead::{AeadInPlace, KeyInit};
use chacha20poly1305::ChaCha20Poly1305;
use hmac::{Hmac, Mac};

const CALLS: u32 = 100_000;
const ROUNDS: usize = 3;
const SIZES: [usize; 5] = [520, 1_100, 5_000, 6_375, 25_000];

/// Nanoseconds per call of `tag` (which returns the tag's first byte).
fn per_call_ns(mut tag: impl FnMut(u64) -> u8) -> f64 {
    let started = Instant::now();
    let mut sink = 0u8;
    for i in 0..u64::from(CALLS) {
        sink ^= tag(i);
    }
    black_box(sink);
    started.elapsed().as_nanos() as f64 / f64::from(CALLS)
}

/// A 96-bit nonce of the call's index (each key sees each nonce once).
fn nonce(i: u64) -> [u8; 12] {
    let mut bytes = [0u8; 12];
    bytes[..8].copy_from_slice(&i.to_le_bytes());
    bytes
}

fn main() {
    let key = [7u8; 32];
    let chacha = ChaCha20Poly1305::new(&key.into());
    let gcm = Aes256Gcm::new(&key.into());
    println!("| message | keyed BLAKE3 | HMAC-SHA256 | ChaCha20-Poly1305 (as a MAC) | AES-256-GCM (as a MAC) |");
    println!("|---|---:|---:|---:|---:|");
    for size in SIZES {
        let message = vec![3u8; size];
        let data = black_box(message.as_slice());
        let mut times: [Vec<f64>; 4] = Default::default();
        for _ in 0..ROUNDS {
            times[0].push(per_call_ns(|_| blake3::keyed_hash(&key, data).as_bytes()[0]));
            times[1].push(per_call_ns(|_| {
                let mut mac = <Hmac<sha2::Sha256> as Mac>::new_from_slice(&key).expect("any key length");
                mac.update(data);
                mac.finalize().into_bytes()[0]
            }));
            times[2].push(per_call_ns(|i| {
                chacha.encrypt_in_place_detached(&nonce(i).into(), data, &mut []).expect("in bounds")[0]
            }));
            times[3].push(per_call_ns(|i| {
                gcm.encrypt_in_place_detached(&nonce(i).into(), data, &mut []).expect("in bounds")[0]
            }));
        }
        let cells: Vec<String> = times
            .iter()
            .map(|t| {
                let (lo, hi) = t.iter().fold((f64::MAX, 0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                format!("{:.2}-{:.2} us", lo / 1e3, hi / 1e3)
            })
            .collect();
        println!("| {size} B | {} |", cells.join(" | "));
    }
}
