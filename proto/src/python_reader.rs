//! The learner's lean step path (feature `python`): [`StepReplyReader`] opens a session's
//! sealed step reply, checks it against the session's envs and copies its rows straight into
//! the learner's batch arrays, in one call per reply: no numpy view per array, no Python loop
//! over envs, no check done twice.
//!
//! What it writes, for a session of K envs at rows `rows` of a batch of N envs: `obs[rows]`
//! (N x obs_dim `float32`), `maps[rows]` (N x map_len `uint8`, with maps), `rewards[rows]`
//! (N `float32`) and `flags[0, rows]` / `flags[1, rows]` (2 x N `uint8`, 0 or 1: terminated,
//! truncated; the learner views them as `bool`). A reply is written only once all of it has
//! been checked, so a faulty one leaves the arrays as they were.

use pyo3::buffer::{Element, PyBuffer};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::python::{decode_error, step_reply_view, PySessionKey, StepReplyView};
use crate::{DecodeError, EnvSpec, EpisodeEnd, SessionKey, StepReplyLayout};

/// Registers [`StepReplyReader`] on `module` (beside what [`crate::python::register`] registers).
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<StepReplyReader>()
}

/// Where a session's envs sit in the batch: the first row of a contiguous run (slot `k` at
/// `first + k`), or the row of each slot.
#[derive(FromPyObject)]
enum Rows {
    /// The row of slot 0.
    First(usize),
    /// The row of each slot, K of them.
    Each(PyBuffer<i64>),
}

/// One session's step replies read into the learner's batch arrays (see the module docs).
/// `Python`: `StepReplyReader(key, session_id, num_envs, spec)`.
#[pyclass(module = "lookout._wire", frozen)]
pub struct StepReplyReader {
    key: SessionKey,
    session_id: u64,
    num_envs: usize,
    obs_dim: usize,
    map_len: usize,
    metrics: usize,
}

/// Indices into [`StepReplyLayout::arrays`] (terminal maps, 6, are only viewed).
const REWARDS: usize = 0;
const TERMINATED: usize = 1;
const TRUNCATED: usize = 2;
const EPISODES: usize = 3;
const EPISODE_METRICS: usize = 4;
const TERMINAL_OBS: usize = 5;
const OBS: usize = 7;
const MAPS: usize = 8;

#[pymethods]
impl StepReplyReader {
    #[new]
    fn new(key: &PySessionKey, session_id: u64, num_envs: usize, spec: PyRef<'_, EnvSpec>) -> Self {
        StepReplyReader {
            key: key.key.clone(),
            session_id,
            num_envs,
            obs_dim: spec.spaces.obs_dim as usize,
            map_len: spec.spaces.map_len(),
            metrics: spec.metrics.len(),
        }
    }

    /// Reads the sealed step reply `payload` of step `seq` into the batch arrays at `rows`
    /// (an int, the first of K contiguous rows, or an int64 array of K rows).
    ///
    /// Returns `(step_time_us, fault, ended)`: the worker's stepping time; `None`, or why the
    /// reply, authentic, cannot be used (it does not decode, names another session or step,
    /// does not match the session's envs, or holds a NaN or infinite observation, reward or
    /// metric: its worker is faulty, and nothing was written); and `None`, or a
    /// `StepReplyView` of the reply when episodes ended in it (their rows, terminal
    /// observations and metrics). A payload that does not open with the session's key and
    /// `seq` (another peer's, or a replay) raises `Unauthenticated`.
    #[allow(clippy::too_many_arguments)]
    fn read_into(
        &self,
        payload: &Bound<'_, PyBytes>,
        seq: u64,
        rows: Rows,
        obs: PyBuffer<f32>,
        maps: Option<PyBuffer<u8>>,
        rewards: PyBuffer<f32>,
        flags: PyBuffer<u8>,
    ) -> PyResult<(u32, Option<String>, Option<StepReplyView>)> {
        let py = payload.py();
        let (message, sealed_seq) = self
            .key
            .open(payload.as_bytes())
            .map_err(|err| decode_error(py, err))?;
        if sealed_seq != seq {
            return Err(decode_error(py, DecodeError::Unauthenticated));
        }
        let layout = match StepReplyLayout::read(message) {
            Ok(layout) => layout,
            Err(err) => return Ok((0, Some(format!("its step reply does not decode: {err}")), None)),
        };
        if let Some(fault) = self.fault(&layout, message, seq) {
            return Ok((layout.step_time_us, Some(fault), None));
        }
        let batch = Batch::new(&obs, maps.as_ref(), &rewards, &flags, self)?;
        let rows = RowIndex::new(&rows, self.num_envs, batch.envs)?;
        batch.write(&layout, message, &rows, self);
        let ended = if layout.arrays[EPISODES].1 > 0 {
            Some(step_reply_view(payload, message.len())?)
        } else {
            None
        };
        Ok((layout.step_time_us, None, ended))
    }

    fn __repr__(&self) -> String {
        format!(
            "StepReplyReader(session_id={}, num_envs={})",
            self.session_id, self.num_envs
        )
    }
}

impl StepReplyReader {
    /// Why an authentic reply of `layout` cannot be used, or `None`.
    fn fault(&self, layout: &StepReplyLayout, message: &[u8], seq: u64) -> Option<String> {
        let sid = self.session_id;
        if (layout.session_id, layout.seq) != (sid, seq) {
            return Some(format!(
                "its step reply for session {sid}, step {seq}, names session {}, step {}",
                layout.session_id, layout.seq
            ));
        }
        let (k, ended) = (self.num_envs, layout.arrays[EPISODES].1);
        let counts = layout.arrays.map(|(_, count)| count);
        let expected = [
            k,
            k,
            k,
            ended,
            ended * self.metrics,
            ended * self.obs_dim,
            ended * self.map_len,
            k * self.obs_dim,
            k * self.map_len,
        ];
        let slots_ok = episode_slots(layout, message).all(|slot| slot < k);
        if layout.num_envs as usize != k || counts != expected || !slots_ok {
            return Some(format!(
                "its step reply for session {sid} does not match the session's {k} envs"
            ));
        }
        let finite = [REWARDS, TERMINAL_OBS, OBS]
            .iter()
            .all(|&a| all_finite_f32(array_bytes(layout, message, a)))
            && all_finite_f64(array_bytes(layout, message, EPISODE_METRICS));
        (!finite).then(|| {
            format!("its step reply for session {sid} holds a NaN or infinite observation or reward")
        })
    }
}

/// The bytes of array `index` of the reply.
fn array_bytes<'a>(layout: &StepReplyLayout, message: &'a [u8], index: usize) -> &'a [u8] {
    let (offset, count) = layout.arrays[index];
    &message[offset..offset + count * StepReplyLayout::ELEMENT_BYTES[index]]
}

/// The slot of each ended episode.
fn episode_slots<'a>(layout: &StepReplyLayout, message: &'a [u8]) -> impl Iterator<Item = usize> + 'a {
    array_bytes(layout, message, EPISODES)
        .chunks_exact(EpisodeEnd::WIRE_LEN)
        .map(|row| u32::from_le_bytes(row[..4].try_into().expect("4 bytes")) as usize)
}

/// Whether every little-endian `f32` in `bytes` is finite.
fn all_finite_f32(bytes: &[u8]) -> bool {
    bytes.chunks_exact(4).all(|b| f32_of(b).is_finite())
}

/// Whether every little-endian `f64` in `bytes` is finite.
fn all_finite_f64(bytes: &[u8]) -> bool {
    bytes
        .chunks_exact(8)
        .all(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")).is_finite())
}

/// The learner's batch arrays as mutable slices, checked: sizes consistent, writable,
/// C-contiguous, aligned and not overlapping.
struct Batch<'a> {
    envs: usize,
    obs: &'a mut [f32],
    maps: Option<&'a mut [u8]>,
    rewards: &'a mut [f32],
    flags: &'a mut [u8],
}

impl<'a> Batch<'a> {
    fn new(
        obs: &'a PyBuffer<f32>,
        maps: Option<&'a PyBuffer<u8>>,
        rewards: &'a PyBuffer<f32>,
        flags: &'a PyBuffer<u8>,
        reader: &StepReplyReader,
    ) -> PyResult<Batch<'a>> {
        let envs = rewards.item_count();
        let sizes_ok = obs.item_count() == envs * reader.obs_dim
            && flags.item_count() == 2 * envs
            && match maps {
                Some(maps) => maps.item_count() == envs * reader.map_len,
                None => reader.map_len == 0,
            };
        if !sizes_ok {
            return Err(PyValueError::new_err(format!(
                "batch arrays of {envs} envs must be obs {envs} x {}, maps {envs} x {} (None without maps), flags 2 x {envs}",
                reader.obs_dim, reader.map_len
            )));
        }
        let mut spans = vec![span(obs), span(rewards), span(flags)];
        spans.extend(maps.map(span));
        spans.sort_unstable();
        if spans.windows(2).any(|pair| pair[0].1 > pair[1].0) {
            return Err(PyValueError::new_err("the batch arrays overlap"));
        }
        // SAFETY (each `writable` below): the buffers are held for 'a, so their memory is
        // neither moved nor freed; they do not overlap (checked above), so the slices alias
        // nothing; the GIL is held while they live and no Python code runs meanwhile.
        Ok(Batch {
            envs,
            obs: unsafe { writable(obs, "obs")? },
            maps: match maps {
                Some(maps) => Some(unsafe { writable(maps, "maps")? }),
                None => None,
            },
            rewards: unsafe { writable(rewards, "rewards")? },
            flags: unsafe { writable(flags, "flags")? },
        })
    }

    /// Copies the checked reply's rewards, flags, observations and maps to `rows`.
    fn write(self, layout: &StepReplyLayout, message: &[u8], rows: &RowIndex<'_>, reader: &StepReplyReader) {
        let (terminated, truncated) = self.flags.split_at_mut(self.envs);
        copy_rows(
            self.rewards,
            1,
            array_bytes(layout, message, REWARDS),
            rows,
            f32_of,
        );
        copy_rows(
            terminated,
            1,
            array_bytes(layout, message, TERMINATED),
            rows,
            bool_of,
        );
        copy_rows(
            truncated,
            1,
            array_bytes(layout, message, TRUNCATED),
            rows,
            bool_of,
        );
        copy_rows(
            self.obs,
            reader.obs_dim,
            array_bytes(layout, message, OBS),
            rows,
            f32_of,
        );
        if let Some(maps) = self.maps {
            copy_rows(
                maps,
                reader.map_len,
                array_bytes(layout, message, MAPS),
                rows,
                |b| b[0],
            );
        }
    }
}

/// (first byte, one past the last) of a buffer's memory.
fn span<T: Element>(buffer: &PyBuffer<T>) -> (usize, usize) {
    let start = buffer.buf_ptr() as usize;
    (start, start + buffer.len_bytes())
}

/// `buffer` as a mutable slice, when it is writable, C-contiguous and aligned.
///
/// # Safety
/// The caller makes sure no other reference to the buffer's memory exists while the slice
/// lives, and that no Python code runs meanwhile (which could change or resize it).
unsafe fn writable<'a, T: Element>(buffer: &'a PyBuffer<T>, what: &str) -> PyResult<&'a mut [T]> {
    let slice = buffer
        .as_slice_ptr()
        .filter(|ptr| !buffer.readonly() && ptr.cast::<T>().as_ptr().is_aligned())
        .ok_or_else(|| {
            PyValueError::new_err(format!("{what} must be a writable, aligned, C-contiguous array"))
        })?;
    Ok(unsafe { &mut *slice.as_ptr() })
}

/// Where slot `k`'s row is, checked against the batch.
enum RowIndex<'a> {
    First(usize),
    Each(&'a [i64]),
}

impl<'a> RowIndex<'a> {
    fn new(rows: &'a Rows, slots: usize, envs: usize) -> PyResult<RowIndex<'a>> {
        let index = match rows {
            Rows::First(first) if first.checked_add(slots).is_some_and(|end| end <= envs) => {
                RowIndex::First(*first)
            }
            Rows::Each(each) => {
                // SAFETY: read-only view of a held, C-contiguous buffer while the GIL is held.
                let rows = each.as_slice_ptr().map(|ptr| unsafe { &*ptr.as_ptr() });
                match rows {
                    Some(rows)
                        if rows.len() == slots && rows.iter().all(|&r| (0..envs as i64).contains(&r)) =>
                    {
                        RowIndex::Each(rows)
                    }
                    _ => {
                        return Err(PyValueError::new_err(format!(
                            "rows must be {slots} row indices below {envs}"
                        )))
                    }
                }
            }
            Rows::First(first) => {
                return Err(PyValueError::new_err(format!(
                    "rows {first}..{} are outside the batch of {envs}",
                    first.saturating_add(slots)
                )))
            }
        };
        Ok(index)
    }

    fn row(&self, slot: usize) -> usize {
        match self {
            RowIndex::First(first) => first + slot,
            RowIndex::Each(rows) => rows[slot] as usize,
        }
    }
}

fn f32_of(bytes: &[u8]) -> f32 {
    f32::from_le_bytes(bytes.try_into().expect("4 bytes"))
}

/// A wire flag as the 0 or 1 a numpy `bool` holds.
fn bool_of(bytes: &[u8]) -> u8 {
    u8::from(bytes[0] != 0)
}

/// Copies `source` (K rows of `width` elements, each `size_of::<T>()` bytes, read by `read`)
/// to the rows `rows` of `out` (rows of `width` elements).
fn copy_rows<T: Copy>(out: &mut [T], width: usize, source: &[u8], rows: &RowIndex<'_>, read: fn(&[u8]) -> T) {
    let size = std::mem::size_of::<T>();
    if width == 0 {
        return;
    }
    match rows {
        RowIndex::First(first) => {
            let out = &mut out[first * width..first * width + source.len() / size];
            for (value, bytes) in out.iter_mut().zip(source.chunks_exact(size)) {
                *value = read(bytes);
            }
        }
        RowIndex::Each(_) => {
            for (slot, row) in source.chunks_exact(width * size).enumerate() {
                let at = rows.row(slot) * width;
                for (value, bytes) in out[at..at + width].iter_mut().zip(row.chunks_exact(size)) {
                    *value = read(bytes);
                }
            }
        }
    }
}
