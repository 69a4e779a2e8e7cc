//! The sim's data files (drinks, containers, cameras) by name: an embedded
//! preset, or `DIR/name.toml` on disk. Each kind parses and validates the
//! text itself and words its own errors; this finds the text, and the names
//! that do exist when a name is unknown.

use std::path::{Path, PathBuf};

/// Why a data file's text could not be had.
#[derive(Debug)]
pub(crate) enum Missing {
    /// No file of that name; these exist.
    Unknown { known: Vec<String> },
    /// The file is there but could not be read.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The text of preset `name` among `presets` (name, text).
pub(crate) fn embedded(
    presets: &[(&str, &'static str)],
    name: &str,
) -> Result<&'static str, Missing> {
    presets
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| Missing::Unknown {
            known: presets.iter().map(|(n, _)| (*n).to_owned()).collect(),
        })
}

/// The text of `DIR/name.toml`; an unknown name lists the files there.
pub(crate) fn from_dir(dir: &Path, name: &str) -> Result<String, Missing> {
    let path = dir.join(format!("{name}.toml"));
    if !is_plain_name(name) || !path.is_file() {
        return Err(Missing::Unknown {
            known: names_in_dir(dir),
        });
    }
    std::fs::read_to_string(&path).map_err(|source| Missing::Io { path, source })
}

/// A name that stays inside its directory.
fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// Stems of the `.toml` files in `dir`, sorted (empty if unreadable).
fn names_in_dir(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "toml") {
                p.file_stem().and_then(|s| s.to_str()).map(str::to_owned)
            } else {
                None
            }
        })
        .collect();
    names.sort();
    names
}
