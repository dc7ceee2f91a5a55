//! The wire in Python (feature `python`): what the `lookout._wire` extension module
//! (`proto/python`) registers, so the learner encodes and decodes with this crate instead of a
//! second codec.
//!
//! - Every message struct of this crate is a Python class of the same name and fields
//!   (`#[pyclass]` on the struct itself: frozen, compared by value, constructed from its fields
//!   in order or by keyword). Fieldless enums ([`ErrorCode`], [`MessageKind`])
//!   are Python enums; a [`Capability`] is 16 `bytes`; the unit replies `ControlReply::Closed`
//!   and `ControlReply::AttrSet` are the classes [`Closed`] and [`AttrSet`].
//! - [`encode`] takes any message (a request or reply struct stands for its enum variant) and
//!   [`decode`] gives one back, checking the kind when asked to.
//! - The hot path: [`decode_step_reply`] views a [`StepReply`]'s arrays in the received bytes
//!   (numpy, no copy) by its [`StepReplyLayout`]; [`StepRequestEncoder`] writes a session's
//!   step requests, sealed; [`StepReplyReader`](crate::python_reader::StepReplyReader)
//!   (module `python_reader`) reads a session's sealed step replies straight into the
//!   learner's batch arrays.
//! - The session keys: [`PyHandshake`] (`Handshake`) is one side of an `Open`'s key exchange,
//!   [`PySessionKey`] (`SessionKey`) seals what a side sends and opens what it receives
//!   (module `seal`); a [`KeyShare`] is 32 `bytes`.
//! - A [`DecodeError`] is raised as the exception class of `lookout.wire.errors` named after
//!   its variant, with this crate's message.

use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::pybacked::PyBackedBytes;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyList};
use pyo3::IntoPyObjectExt;

use crate::{
    AttrReply, Better, Capability, Handshake, KeyShare, SessionKey, CloseRequest, ControlReply, ControlRequest, DecodeError, EnvSpec,
    EpisodeEnd, ErrorCode, ErrorReply, EvaluateReply, EvaluateRequest, GameResult, GetAttrRequest, Goodbye,
    LearnerInfo, LearnerSession, Message, MessageKind, MetricSpec, ObsPart, ObservationBatch, OpenReply,
    OpenRequest, RenderReply, RenderRequest, ResetRequest, SetAttrRequest, Spaces, StepError, StepReply,
    StepReplyLayout, StepRequest, WorkerInfo, HEADER_LEN, MAGIC, MAX_EVALUATE_GAMES, MAX_MESSAGE_BYTES,
    PROTOCOL_VERSION, STEP_SEQ_OFFSET,
};

/// `ControlReply::Closed` in Python: the session is closed and its slots are free.
#[pyclass(module = "lookout._wire", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct Closed;

/// `ControlReply::AttrSet` in Python: the attribute was written.
#[pyclass(module = "lookout._wire", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct AttrSet;

#[pymethods]
impl Closed {
    #[new]
    fn new() -> Self {
        Closed
    }

    fn __repr__(&self) -> &'static str {
        "Closed()"
    }
}

#[pymethods]
impl AttrSet {
    #[new]
    fn new() -> Self {
        AttrSet
    }

    fn __repr__(&self) -> &'static str {
        "AttrSet()"
    }
}

#[pymethods]
impl ErrorCode {
    /// The code's name, e.g. `"UnknownSession"`.
    #[getter(name)]
    fn py_name(&self) -> &'static str {
        self.name()
    }
}

#[pymethods]
impl Better {
    /// `"Higher"`, `"Lower"` or `"Neither"`.
    #[getter(name)]
    fn py_name(&self) -> &'static str {
        self.name()
    }
}

#[pymethods]
impl MessageKind {
    /// The kind's name, e.g. `"StepReply"`.
    #[getter(name)]
    fn py_name(&self) -> &'static str {
        self.name()
    }

    /// The header byte.
    #[getter]
    fn value(&self) -> u8 {
        self.as_u8()
    }
}

macro_rules! reprs {
    ($($ty:ident),* $(,)?) => {$(
        #[pymethods]
        impl $ty {
            fn __repr__(&self) -> String {
                format!("{self:?}")
            }
        }
    )*};
}
reprs!(
    WorkerInfo,
    LearnerInfo,
    LearnerSession,
    Goodbye,
    ObsPart,
    OpenRequest,
    ResetRequest,
    CloseRequest,
    GetAttrRequest,
    SetAttrRequest,
    RenderRequest,
    EvaluateRequest,
    OpenReply,
    AttrReply,
    ErrorReply,
    EvaluateReply,
    MetricSpec,
    EpisodeEnd,
    StepError,
);

#[pymethods]
impl Spaces {
    /// Bytes of one env's map observation, 0 without maps.
    #[getter(map_len)]
    fn py_map_len(&self) -> usize {
        self.map_len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Spaces(obs_dim={}, action_dim={}, map_shape={:?}, action_low={}, action_high={})",
            self.obs_dim, self.action_dim, self.map_shape, self.action_low, self.action_high
        )
    }
}

/// The spaces' fields read through the spec, as Python callers always have (`spec.obs_dim` is
/// `spec.spaces.obs_dim`).
#[pymethods]
impl EnvSpec {
    #[getter]
    fn obs_dim(&self) -> u32 {
        self.spaces.obs_dim
    }

    #[getter]
    fn obs_parts(&self) -> Vec<ObsPart> {
        self.spaces.obs_parts.clone()
    }

    #[getter]
    fn map_shape(&self) -> Option<[u32; 3]> {
        self.spaces.map_shape
    }

    #[getter]
    fn action_dim(&self) -> u32 {
        self.spaces.action_dim
    }

    #[getter]
    fn action_low(&self) -> f32 {
        self.spaces.action_low
    }

    #[getter]
    fn action_high(&self) -> f32 {
        self.spaces.action_high
    }

    #[getter]
    fn map_len(&self) -> usize {
        self.spaces.map_len()
    }

    fn __repr__(&self) -> String {
        format!(
            "EnvSpec(preset={:?}, profile={:?}, spaces={}, episode_steps={}, dt_s={})",
            self.preset,
            self.profile,
            self.spaces.__repr__(),
            self.episode_steps,
            self.dt_s
        )
    }
}

/// `values` as a new read-only numpy array of `dtype` (`"<f4"`, `"<u4"`, `"<f8"`): one copy
/// into bytes, which the array views, so a long array costs its own size and not a Python
/// object per value.
fn numpy_of<'py, T: Copy, const N: usize>(
    py: Python<'py>,
    values: &[T],
    to_le: fn(T) -> [u8; N],
    dtype: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let bytes = PyBytes::new_with(py, values.len() * N, |buf| {
        for (chunk, &v) in buf.chunks_exact_mut(N).zip(values) {
            chunk.copy_from_slice(&to_le(v));
        }
        Ok(())
    })?;
    array_maker(py)?.frombuffer.bind(py).call1((bytes, dtype))
}

// These two keep their arrays out of `get_all` (a list of Python numbers per access would cost
// a hostile reply's size several times over): each field has its getter here.
#[pymethods]
impl GameResult {
    #[getter]
    fn game(&self) -> u64 {
        self.game
    }

    #[getter]
    fn episode_return(&self) -> f64 {
        self.episode_return
    }

    #[getter]
    fn length(&self) -> u32 {
        self.length
    }

    /// The game's metric values, float64, one per entry of its reply's `metrics` (a read-only
    /// numpy array).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        numpy_of(py, &self.metrics, f64::to_le_bytes, "<f8")
    }

    #[getter]
    fn field_coverage(&self) -> f64 {
        self.field_coverage
    }

    /// Steps each cell spent in view, `coverage_rows x coverage_cols` uint32, row-major (a
    /// read-only numpy array; empty when coverage was not counted).
    #[getter]
    fn coverage_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        numpy_of(py, &self.coverage_counts, u32::to_le_bytes, "<u4")
    }

    fn __repr__(&self) -> String {
        format!(
            "GameResult(game={}, episode_return={}, length={}, metrics=<{} values>, field_coverage={}, coverage_counts=<{} counts>)",
            self.game,
            self.episode_return,
            self.length,
            self.metrics.len(),
            self.field_coverage,
            self.coverage_counts.len()
        )
    }
}

// The arrays of these are long: their repr names the sizes, not the values.
#[pymethods]
impl ObservationBatch {
    #[getter]
    fn session_id(&self) -> u64 {
        self.session_id
    }

    #[getter]
    fn num_envs(&self) -> u32 {
        self.num_envs
    }

    /// Observations, `num_envs x obs_dim` float32, row-major (a read-only numpy array).
    #[getter]
    fn obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        numpy_of(py, &self.obs, f32::to_le_bytes, "<f4")
    }

    /// Map observations, `num_envs x channels x rows x cols` bytes, row-major.
    #[getter]
    fn maps<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.maps)
    }

    fn __repr__(&self) -> String {
        format!(
            "ObservationBatch(session_id={}, num_envs={}, obs=<{} floats>, maps=<{} bytes>)",
            self.session_id,
            self.num_envs,
            self.obs.len(),
            self.maps.len()
        )
    }
}

#[pymethods]
impl RenderReply {
    fn __repr__(&self) -> String {
        format!(
            "RenderReply(width_px={}, height_px={}, frames=<{} bytes>)",
            self.width_px,
            self.height_px,
            self.frames.len()
        )
    }
}

#[pymethods]
impl StepRequest {
    fn __repr__(&self) -> String {
        format!(
            "StepRequest(session_id={}, seq={}, actions=<{} floats>)",
            self.session_id,
            self.seq,
            self.actions.len()
        )
    }
}

#[pymethods]
impl StepReply {
    fn __repr__(&self) -> String {
        format!(
            "StepReply(session_id={}, seq={}, num_envs={}, episodes={})",
            self.session_id,
            self.seq,
            self.num_envs,
            self.episodes.len()
        )
    }
}

impl<'py> IntoPyObject<'py> for Capability {
    type Target = PyBytes;
    type Output = Bound<'py, PyBytes>;
    type Error = std::convert::Infallible;

    fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
        Ok(PyBytes::new(py, &self.0))
    }
}

impl<'py> IntoPyObject<'py> for &Capability {
    type Target = PyBytes;
    type Output = Bound<'py, PyBytes>;
    type Error = std::convert::Infallible;

    fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
        Ok(PyBytes::new(py, &self.0))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Capability {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let bytes: PyBackedBytes = obj.extract()?;
        let array = <[u8; Capability::LEN]>::try_from(&*bytes).map_err(|_| {
            PyValueError::new_err(format!(
                "a session capability is {} bytes, got {}",
                Capability::LEN,
                bytes.len()
            ))
        })?;
        Ok(Capability(array))
    }
}

impl<'py> IntoPyObject<'py> for KeyShare {
    type Target = PyBytes;
    type Output = Bound<'py, PyBytes>;
    type Error = std::convert::Infallible;

    fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
        Ok(PyBytes::new(py, &self.0))
    }
}

impl<'py> IntoPyObject<'py> for &KeyShare {
    type Target = PyBytes;
    type Output = Bound<'py, PyBytes>;
    type Error = std::convert::Infallible;

    fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
        Ok(PyBytes::new(py, &self.0))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for KeyShare {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let bytes: PyBackedBytes = obj.extract()?;
        let array = <[u8; KeyShare::LEN]>::try_from(&*bytes).map_err(|_| {
            PyValueError::new_err(format!("a key share is {} bytes, got {}", KeyShare::LEN, bytes.len()))
        })?;
        Ok(KeyShare(array))
    }
}

/// `DecodeError` as the `lookout.wire.errors` exception named after its variant.
pub(crate) fn decode_error(py: Python<'_>, err: DecodeError) -> PyErr {
    let text = err.to_string();
    let raised = (|| -> PyResult<PyErr> {
        let errors = py.import("lookout.wire.errors")?;
        let exception = match err {
            DecodeError::VersionMismatch { ours, theirs } => {
                errors.getattr("ProtocolVersionMismatch")?.call1((ours, theirs))?
            }
            // Python's Malformed adds the "malformed message body: " of the Rust text itself.
            DecodeError::Malformed(what) => errors.getattr("Malformed")?.call1((what,))?,
            DecodeError::Truncated => errors.getattr("Truncated")?.call1((text,))?,
            DecodeError::BadMagic => errors.getattr("BadMagic")?.call1((text,))?,
            DecodeError::UnknownKind(_) => errors.getattr("UnknownKind")?.call1((text,))?,
            DecodeError::WrongKind { .. } => errors.getattr("WrongKind")?.call1((text,))?,
            DecodeError::TooLarge => errors.getattr("TooLarge")?.call1((text,))?,
            DecodeError::TrailingBytes { .. } => errors.getattr("TrailingBytes")?.call1((text,))?,
            DecodeError::Unauthenticated => errors.getattr("Unauthenticated")?.call1((text,))?,
        };
        Ok(PyErr::from_value(exception))
    })();
    raised.unwrap_or_else(|import_failed| import_failed)
}

/// The `lookout.wire.errors.UnknownKind` of a deployment node's message (kinds 8 and 9): its type
/// is another crate's (`lookout-deploy`'s), so this module does not decode it.
fn node_message(py: Python<'_>, kind: MessageKind) -> PyErr {
    let text =
        format!("{kind} is a deployment node's message (lookout-deploy's), which this codec does not decode");
    let raised = (|| -> PyResult<PyErr> {
        let exception = py
            .import("lookout.wire.errors")?
            .getattr("UnknownKind")?
            .call1((text,))?;
        Ok(PyErr::from_value(exception))
    })();
    raised.unwrap_or_else(|import_failed| import_failed)
}

/// Encodes `message`, any lookout message (a request or reply struct stands for its
/// `ControlRequest` / `ControlReply` variant), header included.
#[pyfunction]
pub fn encode<'py>(message: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyBytes>> {
    let py = message.py();
    let bytes = encoded(message)?.ok_or_else(|| {
        let type_name = message
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        PyTypeError::new_err(format!("not a lookout message: {type_name}"))
    })?;
    Ok(PyBytes::new(py, &bytes))
}

fn encoded(message: &Bound<'_, PyAny>) -> PyResult<Option<Vec<u8>>> {
    macro_rules! first_of {
        ($($ty:ty => $wrap:expr),* $(,)?) => {$(
            if let Ok(inner) = message.cast::<$ty>() {
                let inner: $ty = inner.get().clone();
                return Ok(Some(crate::encode(&$wrap(inner))));
            }
        )*};
    }
    first_of!(
        OpenRequest => ControlRequest::Open,
        ResetRequest => ControlRequest::Reset,
        CloseRequest => ControlRequest::Close,
        GetAttrRequest => ControlRequest::GetAttr,
        SetAttrRequest => ControlRequest::SetAttr,
        RenderRequest => ControlRequest::Render,
        EvaluateRequest => ControlRequest::Evaluate,
        OpenReply => ControlReply::Opened,
        ObservationBatch => ControlReply::Reset,
        AttrReply => ControlReply::Attr,
        RenderReply => ControlReply::Rendered,
        ErrorReply => ControlReply::Error,
        EvaluateReply => ControlReply::Evaluated,
        StepRequest => std::convert::identity,
        StepReply => std::convert::identity,
        StepError => std::convert::identity,
        WorkerInfo => std::convert::identity,
        LearnerInfo => std::convert::identity,
        Goodbye => std::convert::identity,
    );
    if message.is_instance_of::<Closed>() {
        return Ok(Some(crate::encode(&ControlReply::Closed)));
    }
    if message.is_instance_of::<AttrSet>() {
        return Ok(Some(crate::encode(&ControlReply::AttrSet)));
    }
    Ok(None)
}

/// The kind of the message in `payload`, its header checked (size, magic, version, kind).
#[pyfunction]
pub fn peek_kind(py: Python<'_>, payload: PyBackedBytes) -> PyResult<MessageKind> {
    crate::peek_header(&payload)
        .map(|header| header.kind)
        .map_err(|err| decode_error(py, err))
}

/// Decodes `payload` into its message; with `kind`, a message of another kind is a `WrongKind`
/// error. A `ControlRequest` or `ControlReply` comes back as its variant's struct (`Closed`
/// and `AttrSet` for the unit replies); an `OpenReply`'s spec is checked by
/// [`EnvSpec::check_bounds`], an `EvaluateReply` by [`EvaluateReply::check_metrics`].
#[pyfunction]
#[pyo3(signature = (payload, kind = None))]
pub fn decode(py: Python<'_>, payload: PyBackedBytes, kind: Option<MessageKind>) -> PyResult<Py<PyAny>> {
    let found = crate::peek_header(&payload)
        .map_err(|err| decode_error(py, err))?
        .kind;
    if let Some(expected) = kind.filter(|&expected| expected != found) {
        return Err(decode_error(py, DecodeError::WrongKind { expected, found }));
    }
    decoded(py, &payload, found)
}

fn body<M: Message>(py: Python<'_>, payload: &[u8]) -> PyResult<M> {
    crate::decode::<M>(payload).map_err(|err| decode_error(py, err))
}

fn decoded(py: Python<'_>, payload: &[u8], kind: MessageKind) -> PyResult<Py<PyAny>> {
    fn object<'py, T: IntoPyObject<'py>>(py: Python<'py>, value: T) -> PyResult<Py<PyAny>> {
        value.into_py_any(py)
    }
    match kind {
        MessageKind::WorkerInfo => object(py, body::<WorkerInfo>(py, payload)?),
        MessageKind::LearnerInfo => object(py, body::<LearnerInfo>(py, payload)?),
        MessageKind::Goodbye => object(py, body::<Goodbye>(py, payload)?),
        MessageKind::StepRequest => object(py, body::<StepRequest>(py, payload)?),
        MessageKind::StepReply => object(py, body::<StepReply>(py, payload)?),
        MessageKind::StepError => object(py, body::<StepError>(py, payload)?),
        MessageKind::NodeInput | MessageKind::NodeOutput => Err(node_message(py, kind)),
        MessageKind::ControlRequest => match body::<ControlRequest>(py, payload)? {
            ControlRequest::Open(r) => object(py, r),
            ControlRequest::Reset(r) => object(py, r),
            ControlRequest::Close(r) => object(py, r),
            ControlRequest::GetAttr(r) => object(py, r),
            ControlRequest::SetAttr(r) => object(py, r),
            ControlRequest::Render(r) => object(py, r),
            ControlRequest::Evaluate(r) => object(py, r),
        },
        MessageKind::ControlReply => match body::<ControlReply>(py, payload)? {
            ControlReply::Opened(r) => {
                r.spec.check_bounds().map_err(|err| decode_error(py, err))?;
                object(py, r)
            }
            ControlReply::Reset(r) => object(py, r),
            ControlReply::Closed => object(py, Closed),
            ControlReply::Attr(r) => object(py, r),
            ControlReply::AttrSet => object(py, AttrSet),
            ControlReply::Rendered(r) => object(py, r),
            ControlReply::Error(r) => object(py, r),
            ControlReply::Evaluated(r) => {
                r.check_metrics().map_err(|err| decode_error(py, err))?;
                object(py, r)
            }
        },
    }
}

/// A [`StepReply`] whose arrays are numpy views of the received payload (read-only, flat, in
/// the wire's row-major order; `episodes` a structured array of `EPISODE_FIELDS`).
#[pyclass(module = "lookout._wire", frozen, get_all)]
pub struct StepReplyView {
    session_id: u64,
    seq: u64,
    num_envs: u32,
    step_time_us: u32,
    rewards: Py<PyAny>,
    terminated: Py<PyAny>,
    truncated: Py<PyAny>,
    episodes: Py<PyAny>,
    episode_metrics: Py<PyAny>,
    terminal_obs: Py<PyAny>,
    terminal_maps: Py<PyAny>,
    obs: Py<PyAny>,
    maps: Py<PyAny>,
}

#[pymethods]
impl StepReplyView {
    fn __repr__(&self) -> String {
        format!(
            "StepReplyView(session_id={}, seq={}, num_envs={})",
            self.session_id, self.seq, self.num_envs
        )
    }
}

/// numpy's `frombuffer`, the dtype of each `StepReply` array and an empty array of each.
struct ArrayMaker {
    frombuffer: Py<PyAny>,
    dtypes: [Py<PyAny>; 9],
    empty: [Py<PyAny>; 9],
}

static ARRAY_MAKER: PyOnceLock<ArrayMaker> = PyOnceLock::new();

fn array_maker(py: Python<'_>) -> PyResult<&ArrayMaker> {
    ARRAY_MAKER.get_or_try_init(py, || {
        let numpy = py.import("numpy")?;
        let dtype = numpy.getattr("dtype")?;
        let (f32_, f64_, u8_) = (
            dtype.call1(("<f4",))?,
            dtype.call1(("<f8",))?,
            dtype.call1(("u1",))?,
        );
        let episode = dtype.call1((PyList::new(py, EpisodeEnd::WIRE_FIELDS)?,))?;
        let dtypes =
            [&f32_, &u8_, &u8_, &episode, &f64_, &f32_, &u8_, &f32_, &u8_].map(|d| d.clone().unbind());
        let frombuffer = numpy.getattr("frombuffer")?;
        let empty_bytes = PyBytes::new(py, b"");
        let mut empty = Vec::with_capacity(dtypes.len());
        for dtype in &dtypes {
            empty.push(frombuffer.call1((&empty_bytes, dtype))?.unbind());
        }
        Ok(ArrayMaker {
            frombuffer: frombuffer.unbind(),
            dtypes,
            empty: empty.try_into().expect("one per dtype"),
        })
    })
}

/// Decodes a `StepReply` (kind 5) with its arrays viewing `payload` in place: the layout is
/// checked as [`decode`] checks it ([`StepReplyLayout::read`]), then each array is one
/// `numpy.frombuffer` over the payload (an empty array, shared, when it has no elements).
#[pyfunction]
pub fn decode_step_reply(payload: &Bound<'_, PyBytes>) -> PyResult<StepReplyView> {
    step_reply_view(payload, payload.as_bytes().len())
}

/// The [`StepReplyView`] of the first `len` bytes of `payload` (a sealed reply's message).
pub(crate) fn step_reply_view(payload: &Bound<'_, PyBytes>, len: usize) -> PyResult<StepReplyView> {
    let py = payload.py();
    let layout = StepReplyLayout::read(&payload.as_bytes()[..len]).map_err(|err| decode_error(py, err))?;
    let maker = array_maker(py)?;
    let mut arrays = Vec::with_capacity(layout.arrays.len());
    for (k, &(offset, count)) in layout.arrays.iter().enumerate() {
        arrays.push(if count == 0 {
            maker.empty[k].clone_ref(py)
        } else {
            maker
                .frombuffer
                .call1(py, (payload, &maker.dtypes[k], count, offset))?
        });
    }
    let [rewards, terminated, truncated, episodes, episode_metrics, terminal_obs, terminal_maps, obs, maps] =
        <[Py<PyAny>; 9]>::try_from(arrays).expect("one per array of the layout");
    Ok(StepReplyView {
        session_id: layout.session_id,
        seq: layout.seq,
        num_envs: layout.num_envs,
        step_time_us: layout.step_time_us,
        rewards,
        terminated,
        truncated,
        episodes,
        episode_metrics,
        terminal_obs,
        terminal_maps,
        obs,
        maps,
    })
}

/// One session's step requests: the session id, capability and key are kept, each
/// [`encode`](StepRequestEncoder::encode) writes the sequence number and the actions and
/// returns the message, sealed with `seq`.
#[pyclass(module = "lookout._wire")]
pub struct StepRequestEncoder {
    request: StepRequest,
    key: SessionKey,
    buf: Vec<u8>,
}

#[pymethods]
impl StepRequestEncoder {
    #[new]
    fn new(session_id: u64, capability: Capability, num_actions: usize, key: &PySessionKey) -> Self {
        let request = StepRequest {
            session_id,
            seq: 0,
            capability,
            actions: vec![0.0; num_actions],
        };
        StepRequestEncoder {
            buf: crate::encode(&request),
            key: key.key.clone(),
            request,
        }
    }

    /// The `StepRequest` of `seq` with `actions` (a C-contiguous float32 buffer of
    /// `num_actions` values, any shape).
    fn encode<'py>(
        &mut self,
        py: Python<'py>,
        seq: u64,
        actions: PyBuffer<f32>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        if actions.item_count() != self.request.actions.len() {
            return Err(PyValueError::new_err(format!(
                "this session steps {} action values, got {}",
                self.request.actions.len(),
                actions.item_count()
            )));
        }
        actions.copy_to_slice(py, &mut self.request.actions)?;
        self.request.seq = seq;
        crate::encode_into(&self.request, &mut self.buf);
        self.key.seal(&mut self.buf, seq);
        Ok(PyBytes::new(py, &self.buf))
    }
}

/// One side of a session's key exchange (`Handshake` in Python): `share` goes to the peer,
/// then `learner_key` (the learner, with the worker's share) or `worker_key` (the worker, with
/// the learner's) makes the session's key.
#[pyclass(module = "lookout._wire", name = "Handshake", frozen)]
pub struct PyHandshake {
    handshake: Handshake,
}

#[pymethods]
impl PyHandshake {
    #[new]
    fn new() -> PyResult<Self> {
        let handshake = Handshake::new().map_err(|err| PyValueError::new_err(err.to_string()))?;
        Ok(PyHandshake { handshake })
    }

    /// The handshake of a given 32-byte secret: for golden files and tests, never a session.
    #[staticmethod]
    fn from_secret(secret: [u8; 32]) -> Self {
        PyHandshake {
            handshake: Handshake::from_secret(secret),
        }
    }

    /// This side's share (32 bytes), for the peer.
    #[getter]
    fn share(&self) -> KeyShare {
        self.handshake.share()
    }

    /// The learner's session key, from the worker's share (an `OpenReply`'s `worker_share`).
    fn learner_key(&self, worker_share: KeyShare) -> PyResult<PySessionKey> {
        let key = self.handshake.learner_key(&worker_share);
        key.map(|key| PySessionKey { key }).map_err(|err| PyValueError::new_err(err.to_string()))
    }

    /// The worker's session key, from the learner's share (an `OpenRequest`'s `learner_share`).
    fn worker_key(&self, learner_share: KeyShare) -> PyResult<PySessionKey> {
        let key = self.handshake.worker_key(&learner_share);
        key.map(|key| PySessionKey { key }).map_err(|err| PyValueError::new_err(err.to_string()))
    }

    /// (the `OpenReply`, the learner's session key) of a sealed `Opened` reply to the `Open`
    /// that carried this handshake's share: sealed with the key its `worker_share` makes and
    /// control seq 0, else `Unauthenticated` (its spec is checked as `decode` checks it).
    fn opened(&self, py: Python<'_>, payload: PyBackedBytes) -> PyResult<(OpenReply, PySessionKey)> {
        let (reply, used) = crate::decode_prefix::<ControlReply>(&payload).map_err(|err| decode_error(py, err))?;
        let ControlReply::Opened(opened) = reply else {
            return Err(decode_error(py, DecodeError::Unauthenticated));
        };
        let key = self
            .handshake
            .learner_key(&opened.worker_share)
            .map_err(|_| decode_error(py, DecodeError::Unauthenticated))?;
        match key.open(&payload) {
            Ok((message, 0)) if message.len() == used => {
                opened.spec.check_bounds().map_err(|err| decode_error(py, err))?;
                Ok((opened, PySessionKey { key }))
            }
            _ => Err(decode_error(py, DecodeError::Unauthenticated)),
        }
    }
}

/// A session's key on one side (`SessionKey` in Python): seals what this side sends, opens
/// what the other side sealed; a payload that does not open raises
/// `lookout.wire.errors.Unauthenticated`.
#[pyclass(module = "lookout._wire", name = "SessionKey", frozen)]
pub struct PySessionKey {
    pub(crate) key: SessionKey,
}

#[pymethods]
impl PySessionKey {
    /// `payload` (an encoded message) sealed with `seq`.
    fn seal<'py>(&self, py: Python<'py>, payload: PyBackedBytes, seq: u64) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.key.sealed(&payload, seq))
    }

    /// (the message, its sequence number) of a sealed `payload`, decoded as `decode` does
    /// (with `kind`, another kind is a `WrongKind` error).
    #[pyo3(signature = (payload, kind = None))]
    fn open(&self, py: Python<'_>, payload: PyBackedBytes, kind: Option<MessageKind>) -> PyResult<(Py<PyAny>, u64)> {
        let (message, seq) = self.key.open(&payload).map_err(|err| decode_error(py, err))?;
        let found = crate::peek_header(message).map_err(|err| decode_error(py, err))?.kind;
        if let Some(expected) = kind.filter(|&expected| expected != found) {
            return Err(decode_error(py, DecodeError::WrongKind { expected, found }));
        }
        Ok((decoded(py, message, found)?, seq))
    }

    fn __repr__(&self) -> &'static str {
        "SessionKey(..)"
    }
}

/// Registers the classes, functions and constants of the wire on `module`.
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    macro_rules! classes {
        ($($ty:ty),* $(,)?) => {$( module.add_class::<$ty>()?; )*};
    }
    classes!(
        WorkerInfo,
        LearnerInfo,
        LearnerSession,
        Goodbye,
        EnvSpec,
        Spaces,
        ObsPart,
        ObservationBatch,
        OpenRequest,
        ResetRequest,
        CloseRequest,
        GetAttrRequest,
        SetAttrRequest,
        RenderRequest,
        EvaluateRequest,
        OpenReply,
        Closed,
        AttrReply,
        AttrSet,
        RenderReply,
        ErrorReply,
        ErrorCode,
        EvaluateReply,
        GameResult,
        StepRequest,
        StepReply,
        EpisodeEnd,
        MetricSpec,
        Better,
        StepError,
        MessageKind,
        StepReplyView,
        StepRequestEncoder,
        PyHandshake,
        PySessionKey,
    );
    module.add_function(wrap_pyfunction!(encode, module)?)?;
    module.add_function(wrap_pyfunction!(decode, module)?)?;
    module.add_function(wrap_pyfunction!(peek_kind, module)?)?;
    module.add_function(wrap_pyfunction!(decode_step_reply, module)?)?;
    let py = module.py();
    module.add("PROTOCOL_VERSION", PROTOCOL_VERSION)?;
    module.add("MAGIC", PyBytes::new(py, &MAGIC))?;
    module.add("HEADER_LEN", HEADER_LEN)?;
    module.add("MAX_MESSAGE_BYTES", MAX_MESSAGE_BYTES)?;
    module.add("MAX_EVALUATE_GAMES", MAX_EVALUATE_GAMES)?;
    module.add("CAPABILITY_LEN", Capability::LEN)?;
    module.add("KEY_SHARE_LEN", KeyShare::LEN)?;
    module.add("SEAL_LEN", crate::SEAL_LEN)?;
    module.add("STEP_SEQ_OFFSET", STEP_SEQ_OFFSET)?;
    module.add("EPISODE_FIELDS", PyList::new(py, EpisodeEnd::WIRE_FIELDS)?)?;
    Ok(())
}
