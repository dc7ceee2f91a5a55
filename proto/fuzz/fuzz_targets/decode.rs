//! Decodes arbitrary bytes as every lookout message. Must never panic, and a successful
//! decode must re-encode to exactly the input (the encoding is canonical).
#![no_main]

use libfuzzer_sys::fuzz_target;
use lookout_proto::{
    decode, encode, peek_header, ControlReply, ControlRequest, Goodbye, LearnerInfo, Message,
    StepError, StepReply, StepRequest, WorkerInfo,
};

fn check<M: Message>(data: &[u8]) {
    if let Ok(message) = decode::<M>(data) {
        assert_eq!(encode(&message), data, "decoded bytes must re-encode identically");
    }
}

fuzz_target!(|data: &[u8]| {
    let _ = peek_header(data);
    check::<WorkerInfo>(data);
    check::<ControlRequest>(data);
    check::<ControlReply>(data);
    check::<StepRequest>(data);
    check::<StepReply>(data);
    check::<StepError>(data);
    check::<Goodbye>(data);
    check::<LearnerInfo>(data);
});
