//! Enums named by strings: one definition of every choice's name, from which `as_str`,
//! `Display`, `FromStr` (with an error that lists the choices), `ALL` and serde follow. The
//! CLI, the Python binding and the JSON files all parse and print through these.

/// The error of a named enum's `FromStr`: the unknown text and the choices.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{got}': expected one of {}", .choices.join(", "))]
pub struct UnknownChoice {
    /// What was being parsed (`"controller"`, `"classification"`, …).
    pub what: &'static str,
    /// The text given.
    pub got: String,
    /// Every accepted name.
    pub choices: Vec<&'static str>,
}

impl From<UnknownChoice> for crate::Error {
    fn from(e: UnknownChoice) -> Self {
        crate::Error::UnknownName {
            what: e.what,
            name: e.got,
            known: e.choices.join(", "),
        }
    }
}

/// Implements names for a field-less enum: `named_enum!(Type, "what", { Variant => "name", … })`.
macro_rules! named_enum {
    ($ty:ident, $what:literal, { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The variant's name (as in the CLI, the JSON files and Python).
            #[must_use]
            pub fn as_str(&self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl std::str::FromStr for $ty {
            type Err = $crate::names::UnknownChoice;

            fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
                match s {
                    $($name => Ok($ty::$variant),)+
                    _ => Err($crate::names::UnknownChoice {
                        what: $what,
                        got: s.to_string(),
                        choices: vec![$($name),+],
                    }),
                }
            }
        }

        impl serde::Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> serde::Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
                let s = <std::borrow::Cow<'de, str> as serde::Deserialize>::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}

pub(crate) use named_enum;
