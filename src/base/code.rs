//! Values written to a CSV column as a short code and read back from it (reasons): the type
//! has `fn code(&self) -> String` and `fn from_code(&str) -> Option<Self>`, and
//! `serde_via_code!` makes its serde impls from them, so
//! the text exists only where a row is written or read.

/// `impl Serialize` and `impl Deserialize` for a type through its `code` and `from_code`;
/// text that is no code is a deserialisation error naming it.
macro_rules! serde_via_code {
    ($t:ty) => {
        impl serde::Serialize for $t {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(&self.code())
            }
        }

        impl<'de> serde::Deserialize<'de> for $t {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<$t, D::Error> {
                let text = <String as serde::Deserialize>::deserialize(deserializer)?;
                <$t>::from_code(&text).ok_or_else(|| serde::de::Error::custom(format!("unknown reason `{text}`")))
            }
        }
    };
}

pub(crate) use serde_via_code;
