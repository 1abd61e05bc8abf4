//! Range checks of parameter values that types cannot express. Each params struct checks
//! itself (`validate`) and names the bad key within its own table; the config adds the table
//! and the file.

/// A value outside its range: the key within its table, the value as written, and what it
/// must be.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Invalid {
    /// Key within its table, e.g. `kernel_size` or `dh[2]`.
    pub key: String,
    /// The value, as written.
    pub value: String,
    /// What it must be.
    pub reason: String,
}

impl Invalid {
    /// `key` = `value` is wrong: it `reason` (e.g. "must be a positive number").
    pub fn new(key: &str, value: impl std::fmt::Display, reason: &str) -> Invalid {
        Invalid { key: key.to_string(), value: value.to_string(), reason: reason.to_string() }
    }
}

/// `Ok` when `v` is finite and above 0.
///
/// # Errors
/// [`Invalid`] naming `key` otherwise.
pub fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(key, v, "must be a positive number"))
    }
}

/// `Ok` when every value is finite; the error shows them as `shown`.
///
/// # Errors
/// [`Invalid`] naming `key` otherwise.
pub fn finite(key: &str, values: &[f64], shown: impl std::fmt::Display) -> Result<(), Invalid> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Invalid::new(key, shown, "must be finite"))
    }
}

/// `Ok` when `ok` holds, else `key` = `value` with `reason`.
///
/// # Errors
/// [`Invalid`] naming `key` when `ok` is false.
pub fn require(ok: bool, key: &str, value: impl std::fmt::Display, reason: &str) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err(Invalid::new(key, value, reason))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_key_and_the_value() {
        assert_eq!(positive("a", 1.0), Ok(()));
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = positive("a", v).unwrap_err();
            assert_eq!((e.key.as_str(), e.reason.as_str()), ("a", "must be a positive number"));
            assert_eq!(e.value, v.to_string());
        }
        assert_eq!(finite("p", &[1.0, 2.0], "[1, 2]"), Ok(()));
        assert_eq!(finite("p", &[1.0, f64::NAN], "[1, NaN]").unwrap_err().value, "[1, NaN]");
        assert!(require(false, "k", 3, "must be even").is_err());
    }
}
