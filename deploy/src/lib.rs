//! lookout deployment runtime.
