//! Value parsers of the flags several lookout binaries share: [`seconds`], a duration in
//! seconds (`loadgen --seconds`, `bench --seconds`).

/// A duration flag in seconds: finite, above 0, at most a day.
pub fn seconds(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .parse()
        .map_err(|err| format!("{text:?} is not a number: {err}"))?;
    if value.is_finite() && value > 0.0 && value <= 86_400.0 {
        Ok(value)
    } else {
        Err(format!(
            "{text} seconds is out of range: give more than 0 and at most 86400"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_are_finite_positive_and_at_most_a_day() {
        assert!(seconds("0").is_err() && seconds("inf").is_err() && seconds("1e10").is_err());
        assert!(seconds("ten").unwrap_err().contains("\"ten\""));
        assert_eq!(seconds("2.5"), Ok(2.5));
    }
}
