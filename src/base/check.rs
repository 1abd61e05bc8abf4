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

/// Whether a value read from an input is finite and at most `limit` in magnitude: the bound of
/// what its physical quantity can take, so that one absurd cell (`1e308`) is refused with its
/// row instead of overflowing what is computed from it.
pub fn within(v: f64, limit: f64) -> bool {
    v.is_finite() && v.abs() <= limit
}

/// Largest time an input table may give, s (about 30 years).
pub const MAX_TIME_S: f64 = 1e9;
/// Largest length an input table may give, mm (10 km).
pub const MAX_LENGTH_MM: f64 = 1e7;
/// Largest speed an input table may give, mm/s (100 m/s).
pub const MAX_SPEED_MM_S: f64 = 1e5;
/// Largest angle an input table may give, degrees (a hundred turns).
pub const MAX_ANGLE_DEG: f64 = 36_000.0;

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
        assert!(within(1e3, MAX_TIME_S) && within(-1e3, MAX_TIME_S));
        assert!(!within(1e308, MAX_SPEED_MM_S) && !within(f64::NAN, 1.0) && !within(f64::INFINITY, 1.0));
    }
}
