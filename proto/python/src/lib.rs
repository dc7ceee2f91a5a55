//! `lookout._wire`: the wire contract of `lookout-proto` as a Python extension module, the
//! learner's one codec (the messages as classes, `encode`, `decode`, the step hot path). What
//! it registers is `lookout_proto::python` and `lookout_proto::python_reader`; this crate
//! only makes it a module.

use pyo3::prelude::*;

#[pymodule]
fn _wire(module: &Bound<'_, PyModule>) -> PyResult<()> {
    lookout_proto::python::register(module)?;
    lookout_proto::python_reader::register(module)
}
