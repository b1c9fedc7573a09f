//! Set-up fields that take one of a few names (`mode = "mpc"`): [`string_choice!`].
//!
//! serde's derived `Deserialize` of a unit enum also accepts a table with one key
//! (`mode = {mpc = {}}`) and names a wrong type as "unit variant"; a choice here accepts a
//! string only, and its errors say which names it takes and what came instead.

/// `"a", "b" or "c"`: a choice's names for its error messages.
pub fn listed(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    match quoted.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// An enum of unit variants, each with its name in set-up files: `name()`, `NAMES`, and
/// serde that writes the name and reads only a string that is one of them.
#[macro_export]
macro_rules! string_choice {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $name {
            /// Every name, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($text),+];

            /// The name in set-up and result files.
            pub fn name(self) -> &'static str {
                match self {
                    $( Self::$variant => $text ),+
                }
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error> {
                struct Names;
                impl serde::de::Visitor<'_> for Names {
                    type Value = $name;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        write!(f, "{}", $crate::choice::listed($name::NAMES))
                    }
                    fn visit_str<E: serde::de::Error>(self, v: &str) -> ::core::result::Result<$name, E> {
                        match v {
                            $( $text => Ok($name::$variant), )+
                            _ => Err(E::custom(format_args!(
                                "must be {} (got {v:?})",
                                $crate::choice::listed($name::NAMES)
                            ))),
                        }
                    }
                }
                d.deserialize_str(Names)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::listed;

    string_choice! {
        /// A test choice.
        enum Pick {
            One = "one",
            Two = "two",
        }
    }

    #[derive(Debug, serde::Deserialize)]
    struct Holder {
        #[allow(dead_code)]
        pick: Pick,
    }

    fn read(text: &str) -> Result<Pick, String> {
        toml::from_str::<Holder>(text)
            .map(|h| h.pick)
            .map_err(|e| e.message().to_string())
    }

    #[test]
    fn a_choice_reads_its_names_and_nothing_else() {
        assert_eq!(read(r#"pick = "two""#), Ok(Pick::Two));
        assert_eq!(Pick::NAMES, ["one", "two"]);
        assert_eq!((Pick::One.name(), Pick::Two.name()), ("one", "two"));
        assert_eq!(serde_json::to_string(&Pick::Two).unwrap(), r#""two""#);
        let e = read(r#"pick = "One""#).unwrap_err();
        assert_eq!(e, r#"must be "one" or "two" (got "One")"#);
        // A line break in the value stays escaped: the message is one line.
        let e = read(r#"pick = "a\nb""#).unwrap_err();
        assert_eq!(e, r#"must be "one" or "two" (got "a\nb")"#);
        // Not a string: the derive would take `{one = {}}`, and name a number a "unit variant".
        for (text, found) in [
            ("pick = {one = {}}", "map"),
            ("pick = 1", "integer `1`"),
            ("pick = true", "boolean `true`"),
            (r#"pick = ["one"]"#, "sequence"),
        ] {
            let e = read(text).unwrap_err();
            assert_eq!(
                e,
                format!(r#"invalid type: {found}, expected "one" or "two""#),
                "{text}"
            );
        }
    }

    #[test]
    fn names_are_listed_with_or() {
        assert_eq!(listed(&[]), "");
        assert_eq!(listed(&["a"]), r#""a""#);
        assert_eq!(listed(&["a", "b", "c"]), r#""a", "b" or "c""#);
    }
}
