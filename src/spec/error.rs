//! The one error type of the spec layer: every variant names the file, the key path and the
//! problem, so a user can go straight to the line they wrote.

use std::fmt;
use std::path::PathBuf;

/// Where in the spec file a problem is, when it can be located.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
    /// The offending source line, for the caret display.
    pub source_line: String,
    /// How many characters the caret covers (at least 1).
    pub width: usize,
}

impl Location {
    /// Locates a byte span of `text`; `None` if the span is outside it.
    pub(crate) fn of_span(text: &str, span: std::ops::Range<usize>) -> Option<Location> {
        if span.start > text.len() || !text.is_char_boundary(span.start) {
            return None;
        }
        let before = &text[..span.start];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let line_end = text[span.start..]
            .find('\n')
            .map_or(text.len(), |i| span.start + i);
        let column = text[line_start..span.start].chars().count() + 1;
        let source_line = text[line_start..line_end]
            .trim_end_matches('\r')
            .to_string();
        let end = span.end.clamp(span.start, line_end);
        let width = text
            .get(span.start..end)
            .map_or(1, |s| s.chars().count())
            .max(1);
        Some(Location {
            line,
            column,
            source_line,
            width,
        })
    }
}

/// Why a spec file could not be turned into cells.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", file.display())]
    Read {
        /// The spec file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML, or a value has the wrong type, or a key is unknown
    /// (toml's and serde's message, with toml's line and column).
    #[error("{}", Rendered { file, location: location.as_ref(), path, problem })]
    Syntax {
        /// The spec file.
        file: PathBuf,
        /// Dotted key path (`hyperparameters.gamma`); empty for pure syntax errors.
        path: String,
        /// The problem, as toml or serde states it.
        problem: String,
        /// Line and column, when toml reports a span.
        location: Option<Location>,
    },
    /// The file is well-formed but a value makes no sense (gamma 1.5, an unknown env, a
    /// mirrored architecture on a robot without mirrored halves, ...).
    #[error("{}", Rendered { file, location: location.as_ref(), path, problem })]
    Invalid {
        /// The spec file.
        file: PathBuf,
        /// Dotted key path of the offending value (`env.Ant-v2.epochs`, `--profile`).
        path: String,
        /// What is wrong, with the value found.
        problem: String,
        /// Line and column of the value, when it is written in the file.
        location: Option<Location>,
    },
}

impl SpecError {
    /// The spec file the error is about.
    pub fn file(&self) -> &std::path::Path {
        match self {
            SpecError::Read { file, .. }
            | SpecError::Syntax { file, .. }
            | SpecError::Invalid { file, .. } => file,
        }
    }

    /// The dotted key path (empty for read and pure syntax errors).
    pub fn key_path(&self) -> &str {
        match self {
            SpecError::Read { .. } => "",
            SpecError::Syntax { path, .. } | SpecError::Invalid { path, .. } => path,
        }
    }

    /// The problem without file, path or location.
    pub fn problem(&self) -> String {
        match self {
            SpecError::Read { source, .. } => format!("cannot read: {source}"),
            SpecError::Syntax { problem, .. } | SpecError::Invalid { problem, .. } => {
                problem.clone()
            }
        }
    }
}

/// `file:line:col: path: problem`, then the source line with a caret under the value.
struct Rendered<'a> {
    file: &'a PathBuf,
    location: Option<&'a Location>,
    path: &'a str,
    problem: &'a str,
}

impl fmt::Display for Rendered<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.location {
            write!(f, ":{}:{}", l.line, l.column)?;
        }
        f.write_str(": ")?;
        if !self.path.is_empty() {
            write!(f, "{}: ", self.path)?;
        }
        f.write_str(self.problem.trim_end())?;
        if let Some(l) = self.location {
            let num = l.line.to_string();
            let pad = " ".repeat(num.len());
            write!(
                f,
                "\n{pad} |\n{num} | {}\n{pad} | {}{}",
                l.source_line,
                " ".repeat(l.column - 1),
                "^".repeat(l.width)
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn location_counts_lines_and_characters() {
        let text = "a = 1\n[hyperparameters]\ngamma = 1.5\n";
        let start = text.find("1.5").unwrap();
        let l = Location::of_span(text, start..start + 3).unwrap();
        assert_eq!((l.line, l.column, l.width), (3, 9, 3));
        assert_eq!(l.source_line, "gamma = 1.5");
    }

    #[test]
    fn rendering_names_file_line_path_and_problem() {
        let text = "[hyperparameters]\ngamma = 1.5\n";
        let start = text.find("1.5").unwrap();
        let e = SpecError::Invalid {
            file: "experiments/x.toml".into(),
            path: "hyperparameters.gamma".into(),
            problem: "must be in (0, 1], got 1.5".into(),
            location: Location::of_span(text, start..start + 3),
        };
        let s = e.to_string();
        assert!(
            s.starts_with(
                "experiments/x.toml:2:9: hyperparameters.gamma: must be in (0, 1], got 1.5\n"
            ),
            "{s}"
        );
        assert!(s.ends_with("2 | gamma = 1.5\n  |         ^^^"), "{s}");
    }
}
