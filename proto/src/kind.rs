//! [`MessageKind`]: byte 6 of the header, which message follows.

use std::fmt;

/// Which message a payload carries: byte 6 of the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(module = "lookout._wire", frozen, eq, eq_int, hash, from_py_object)
)]
#[repr(u8)]
pub enum MessageKind {
    /// [`WorkerInfo`](crate::WorkerInfo), the reply of the info queryable.
    WorkerInfo = 1,
    /// [`ControlRequest`](crate::ControlRequest), a query to a worker's control queryable.
    ControlRequest = 2,
    /// [`ControlReply`](crate::ControlReply), the reply to a control request.
    ControlReply = 3,
    /// [`StepRequest`](crate::StepRequest), the actions of one vector step.
    StepRequest = 4,
    /// [`StepReply`](crate::StepReply), the outcome of one vector step.
    StepReply = 5,
    /// [`StepError`](crate::StepError), a refused step request.
    StepError = 6,
    /// [`Goodbye`](crate::Goodbye), a worker shutting down.
    Goodbye = 7,
    /// The input of a deployment node, a message of the crate that runs the node
    /// (`lookout-deploy`).
    NodeInput = 8,
    /// The output of a deployment node, a message of the crate that runs the node
    /// (`lookout-deploy`).
    NodeOutput = 9,
    /// [`LearnerInfo`](crate::LearnerInfo), the reply of a learner's info queryable.
    LearnerInfo = 10,
}

impl MessageKind {
    /// Every kind, in byte order.
    pub const ALL: [MessageKind; 10] = [
        MessageKind::WorkerInfo,
        MessageKind::ControlRequest,
        MessageKind::ControlReply,
        MessageKind::StepRequest,
        MessageKind::StepReply,
        MessageKind::StepError,
        MessageKind::Goodbye,
        MessageKind::NodeInput,
        MessageKind::NodeOutput,
        MessageKind::LearnerInfo,
    ];

    /// The kind with wire byte `byte`, or `None` for a byte no message uses.
    pub fn from_u8(byte: u8) -> Option<MessageKind> {
        MessageKind::ALL.into_iter().find(|kind| kind.as_u8() == byte)
    }

    /// The wire byte of this kind.
    pub fn as_u8(self) -> u8 {
        self as u8
    }

    /// The Rust type name of the message, e.g. `"StepReply"`; the kind's own name for the two
    /// deployment-node kinds, whose messages another crate defines.
    pub fn name(self) -> &'static str {
        match self {
            MessageKind::WorkerInfo => "WorkerInfo",
            MessageKind::ControlRequest => "ControlRequest",
            MessageKind::ControlReply => "ControlReply",
            MessageKind::StepRequest => "StepRequest",
            MessageKind::StepReply => "StepReply",
            MessageKind::StepError => "StepError",
            MessageKind::Goodbye => "Goodbye",
            MessageKind::NodeInput => "NodeInput",
            MessageKind::NodeOutput => "NodeOutput",
            MessageKind::LearnerInfo => "LearnerInfo",
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (kind {})", self.name(), self.as_u8())
    }
}
