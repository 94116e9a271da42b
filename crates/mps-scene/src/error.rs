//! Scene errors: what is wrong, under which key, and where in the file.

/// Why a scene cannot be used.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    /// Dotted key path of the offending value, e.g. `wall[0].points[2]` (empty when the
    /// error concerns the whole scene).
    pub key: String,
    /// What is wrong, naming the value.
    pub message: String,
    /// Line and column (1-based) of the key in the scene file, where known.
    pub location: Option<(usize, usize)>,
}

impl SceneError {
    /// An error at `key`.
    pub fn at(key: impl Into<String>, message: impl Into<String>) -> SceneError {
        SceneError {
            key: key.into(),
            message: message.into(),
            location: None,
        }
    }

    /// Fills in the location from the scene text, if the key can be found in it.
    pub fn locate_in(mut self, text: &str) -> SceneError {
        if self.location.is_none() && !self.key.is_empty() {
            self.location = locate(text, &self.key);
        }
        self
    }
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some((line, column)) = self.location {
            write!(f, "line {line}, column {column}: ")?;
        }
        if self.key.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "`{}`: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

/// One step of a key path: a table key or an array index.
#[derive(Debug, PartialEq)]
pub(crate) enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

pub(crate) fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(k) => (&part[..k], &part[k..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            out.push(Step::Key(name));
        }
        while let Some(end) = rest.find(']') {
            if let Ok(i) = rest[1..end].parse() {
                out.push(Step::Index(i));
            }
            rest = &rest[end + 1..];
        }
    }
    out
}

/// Line and column (1-based) of the value at `path` in a TOML document, following the
/// path as deep as it exists (an index past the end of an array locates the array).
pub fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    use toml::de::{DeTable, DeValue};
    let root = DeTable::parse(text).ok()?;
    let mut span = root.span();
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut array: Option<&toml::de::DeArray<'_>> = None;
    for step in steps(path) {
        let value = match step {
            Step::Key(k) => {
                let Some(t) = table else { break };
                let Some((key, value)) = t.get_key_value(k) else {
                    break;
                };
                span = key.span();
                value
            }
            Step::Index(i) => {
                let Some(a) = array else { break };
                let Some(value) = a.get(i) else { break };
                span = value.span();
                value
            }
        };
        table = None;
        array = None;
        match value.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(a),
            _ => {}
        }
    }
    let before = &text[..span.start.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |k| k + 1) + 1;
    Some((line, column))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"x\"\n[particles]\nsize = -1.0\n\n[[wall]]\npoints = [[0, 1], [0, 0]]\n\n[[wall]]\npoints = [\n  [0, 0],\n  [1, 0],\n]\n";

    #[test]
    fn keys_are_found_by_path() {
        assert_eq!(locate(TEXT, "particles.size"), Some((3, 1)));
        assert_eq!(locate(TEXT, "wall[1].points"), Some((9, 1)));
        assert_eq!(locate(TEXT, "wall[1].points[1]"), Some((11, 3)));
        // Deepest part that exists: the array itself.
        assert_eq!(locate(TEXT, "wall[1].points[7]"), Some((9, 1)));
    }

    #[test]
    fn paths_split_into_keys_and_indices() {
        assert_eq!(
            steps("wall[0].points[2]"),
            vec![
                Step::Key("wall"),
                Step::Index(0),
                Step::Key("points"),
                Step::Index(2)
            ]
        );
    }
}
