//! Range checks shared by the configuration structs. Each failure is `(key, problem)`: the
//! key relative to the struct checked, and what is allowed; `config` prefixes the key path.

/// A failed check: the key and what is wrong with its value.
pub(crate) type Invalid = (String, String);

/// `Ok` when `ok`, else the key and the problem.
pub(crate) fn require(ok: bool, key: &str, problem: &str) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err((key.to_owned(), problem.to_owned()))
    }
}

/// A probability in [0, 1].
pub(crate) fn probability(key: &str, p: f64) -> Result<(), Invalid> {
    require((0.0..=1.0).contains(&p), key, "must be a probability in [0, 1]")
}

/// A finite number >= 0.
pub(crate) fn non_negative(key: &str, v: f64) -> Result<(), Invalid> {
    require(v.is_finite() && v >= 0.0, key, "must be a finite number >= 0")
}

/// A finite number > 0.
pub(crate) fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    require(v.is_finite() && v > 0.0, key, "must be a finite number > 0")
}

/// A finite number.
pub(crate) fn finite(key: &str, v: f64) -> Result<(), Invalid> {
    require(v.is_finite(), key, "must be a finite number")
}
