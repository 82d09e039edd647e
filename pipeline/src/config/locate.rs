//! Maps key paths of a YAML document (`time.end`, `regions[2].shape`) to the line and
//! column where they stand, so that every configuration error can name its place even
//! when it is found after deserialisation (validation, stage parameters).

use std::collections::HashMap;

use granit_parser::{Event, Parser};

/// Line (1-based) and column (1-based) of a key in the source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Position {
    pub line: usize,
    pub column: usize,
}

/// Key path → position of the key (for mapping entries) or of the item (for sequence
/// entries).
#[derive(Clone, Debug, Default)]
pub struct LocationIndex {
    map: HashMap<String, Position>,
}

enum Frame {
    Map {
        path: String,
        pending_key: Option<String>,
    },
    Seq {
        path: String,
        next: usize,
    },
}

impl LocationIndex {
    /// Indexes `text`. A document that does not parse gives an empty index (the
    /// deserialiser reports the syntax error with its own position).
    pub fn build(text: &str) -> Self {
        let mut map = HashMap::new();
        let mut stack: Vec<Frame> = Vec::new();
        for item in Parser::new_from_str(text) {
            let Ok((event, span)) = item else { break };
            let here = Position {
                line: span.start.line(),
                column: span.start.col() + 1,
            };
            // The path of a node standing in value position, consuming the key or index.
            let value_path = |stack: &mut Vec<Frame>, map: &mut HashMap<String, Position>| {
                match stack.last_mut() {
                    Some(Frame::Map { path, pending_key }) => pending_key.take().map(|k| {
                        if path.is_empty() {
                            k
                        } else {
                            format!("{path}.{k}")
                        }
                    }),
                    Some(Frame::Seq { path, next }) => {
                        let p = format!("{path}[{next}]");
                        *next += 1;
                        map.entry(p.clone()).or_insert(here);
                        Some(p)
                    }
                    None => Some(String::new()),
                }
            };
            match event {
                Event::Scalar { value, .. } => {
                    if let Some(Frame::Map { path, pending_key }) = stack.last_mut() {
                        if pending_key.is_none() {
                            let full = if path.is_empty() {
                                value.to_string()
                            } else {
                                format!("{path}.{value}")
                            };
                            map.entry(full).or_insert(here);
                            *pending_key = Some(value.to_string());
                            continue;
                        }
                    }
                    value_path(&mut stack, &mut map);
                }
                Event::Alias { .. } => {
                    value_path(&mut stack, &mut map);
                }
                Event::MappingStart { .. } => {
                    let path = value_path(&mut stack, &mut map).unwrap_or_default();
                    stack.push(Frame::Map {
                        path,
                        pending_key: None,
                    });
                }
                Event::SequenceStart { .. } => {
                    let path = value_path(&mut stack, &mut map).unwrap_or_default();
                    stack.push(Frame::Seq { path, next: 0 });
                }
                Event::MappingEnd { .. } | Event::SequenceEnd { .. } => {
                    stack.pop();
                }
                _ => {}
            }
        }
        LocationIndex { map }
    }

    /// The position of `path`, or of its nearest indexed ancestor (a key that is
    /// missing from the file is reported where its parent stands).
    /// Whether the file holds `path` itself (not only a key above it).
    pub fn holds(&self, path: &str) -> bool {
        self.map.contains_key(path)
    }

    pub fn locate(&self, path: &str) -> Option<Position> {
        let mut p = path;
        loop {
            if let Some(pos) = self.map.get(p) {
                return Some(*pos);
            }
            let cut = p.rfind(['.', '['])?;
            p = &p[..cut];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_keys_and_sequence_items() {
        let text = "a: 1\nb:\n  c: 2\n  d:\n    - x: 3\n    - {y: 4}\n";
        let idx = LocationIndex::build(text);
        assert_eq!(idx.locate("a"), Some(Position { line: 1, column: 1 }));
        assert_eq!(idx.locate("b.c"), Some(Position { line: 3, column: 3 }));
        assert_eq!(
            idx.locate("b.d[0].x"),
            Some(Position { line: 5, column: 7 })
        );
        assert_eq!(idx.locate("b.d[1].y").map(|p| p.line), Some(6));
        // missing key: nearest ancestor
        assert_eq!(idx.locate("b.c.zz"), Some(Position { line: 3, column: 3 }));
    }
}
