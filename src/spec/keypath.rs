//! Key paths (`env."Humanoid-v2".hyperparameters.gamma`) and the errors that carry them: every
//! spec error names the key the user typed and, where the file writes it, its line and column.

use std::ops::Range;
use std::path::Path;

use serde::Deserialize;

use super::error::{Location, SpecError};

#[derive(Clone, Debug, PartialEq, Eq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// A dotted key path like `env.Humanoid-v2.hyperparameters.gamma` or `envs[2]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(super) struct KeyPath(Vec<Seg>);

impl KeyPath {
    pub(super) fn root() -> KeyPath {
        KeyPath(Vec::new())
    }
    pub(super) fn key(&self, k: &str) -> KeyPath {
        let mut p = self.clone();
        p.0.push(Seg::Key(k.to_string()));
        p
    }
    pub(super) fn index(&self, i: usize) -> KeyPath {
        let mut p = self.clone();
        p.0.push(Seg::Index(i));
        p
    }
    pub(super) fn keys(&self, dotted: &str) -> KeyPath {
        dotted.split('.').fold(self.clone(), |p, k| p.key(k))
    }
    pub(super) fn render(&self) -> String {
        let mut s = String::new();
        for seg in &self.0 {
            match seg {
                Seg::Key(k) => {
                    if !s.is_empty() {
                        s.push('.');
                    }
                    let bare = !k.is_empty()
                        && k.chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
                    if bare {
                        s.push_str(k);
                    } else {
                        s.push_str(&serde_json::to_string(k).unwrap_or_default());
                    }
                }
                Seg::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        s
    }
}

/// A spec file being resolved: its path and text, and its parsed document for locating
/// key paths, so every error names the file, the key and the line.
pub(super) struct Ctx<'a> {
    file: &'a Path,
    text: &'a str,
    doc: Option<toml::Spanned<toml::de::DeTable<'a>>>,
}

impl<'a> Ctx<'a> {
    pub(super) fn new(file: &'a Path, text: &'a str) -> Ctx<'a> {
        Ctx {
            file,
            text,
            doc: toml::de::DeTable::parse(text).ok(),
        }
    }

    /// The span of the value at `path`, if it is written in the file.
    fn span(&self, path: &KeyPath) -> Option<Range<usize>> {
        let doc = self.doc.as_ref()?;
        let mut span = doc.span();
        let mut cur: Option<&toml::de::DeValue<'_>> = None;
        let mut table: Option<&toml::de::DeTable<'_>> = Some(doc.get_ref());
        for seg in &path.0 {
            let next = match (seg, table, cur) {
                (Seg::Key(k), Some(t), _) => t
                    .iter()
                    .find(|(key, _)| key.get_ref().as_ref() == k.as_str())
                    .map(|(_, v)| v),
                (Seg::Index(i), _, Some(toml::de::DeValue::Array(a))) => a.get(*i),
                _ => None,
            }?;
            span = next.span();
            cur = Some(next.get_ref());
            table = match next.get_ref() {
                toml::de::DeValue::Table(t) => Some(t),
                _ => None,
            };
        }
        Some(span)
    }

    pub(super) fn invalid(&self, path: &KeyPath, problem: impl Into<String>) -> SpecError {
        let location = self
            .span(path)
            .and_then(|s| Location::of_span(self.text, s));
        SpecError::Invalid {
            file: self.file.to_path_buf(),
            path: path.render(),
            problem: problem.into(),
            location,
        }
    }

    pub(super) fn toml_error(&self, path: &KeyPath, e: &toml::de::Error) -> SpecError {
        // toml gives a missing top-level key the document's span (or an empty one at 0):
        // that locates nothing.
        let whole =
            |s: &Range<usize>| s.start == 0 && (s.end == 0 || s.end >= self.text.trim_end().len());
        let location = e
            .span()
            .filter(|s| !whole(s))
            .and_then(|s| Location::of_span(self.text, s));
        SpecError::Syntax {
            file: self.file.to_path_buf(),
            path: path.render(),
            problem: e.message().to_string(),
            location,
        }
    }
}

fn from_path(p: &serde_path_to_error::Path) -> KeyPath {
    use serde_path_to_error::Segment;
    let mut out = KeyPath::root();
    for seg in p.iter() {
        out = match seg {
            Segment::Seq { index } => out.index(*index),
            Segment::Map { key } | Segment::Enum { variant: key } => out.key(key),
            Segment::Unknown => out,
        };
    }
    out
}

/// Deserialises the whole file as `T`, with the key path of the first failure.
pub(super) fn parse_as<'de, T: Deserialize<'de>>(
    ctx: &Ctx<'_>,
    text: &'de str,
) -> Result<T, SpecError> {
    let de =
        toml::de::Deserializer::parse(text).map_err(|e| ctx.toml_error(&KeyPath::root(), &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = from_path(e.path());
        ctx.toml_error(&path, e.inner())
    })
}
