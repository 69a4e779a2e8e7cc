//! The sim's data files (drinks, containers, cameras) by name: an embedded
//! preset, or `DIR/name.toml` on disk, and the one error type their loaders
//! share. This finds the text (and the names that do exist when a name is
//! unknown) and parses the TOML; each kind validates its own values and
//! says which key is out of which range.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use thiserror::Error;

/// Which kind of data file, for the messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataKind {
    /// `sim/data/drinks/*.toml`.
    Drink,
    /// `sim/data/containers/*.toml`.
    Container,
    /// `sim/data/cameras/*.toml`.
    Camera,
}

impl fmt::Display for DataKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DataKind::Drink => "drink",
            DataKind::Container => "container",
            DataKind::Camera => "camera",
        })
    }
}

/// Why a drink, container or camera could not be loaded.
#[derive(Debug, Error)]
pub enum DataFileError {
    /// No file of that name.
    #[error("unknown {kind} `{name}`; known {kind}s: {}", .known.join(", "))]
    Unknown {
        /// What was asked for.
        kind: DataKind,
        /// The name asked for.
        name: String,
        /// The names that exist.
        known: Vec<String>,
    },
    /// The file is there but could not be read.
    #[error("cannot read {kind} file {path}: {source}")]
    Io {
        /// What was asked for.
        kind: DataKind,
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file is not valid TOML for its kind.
    #[error("{kind} `{name}`: {source}")]
    Parse {
        /// What was read.
        kind: DataKind,
        /// The file name without `.toml`, or `<text>`.
        name: String,
        /// What the parser said (names the key).
        source: toml::de::Error,
    },
    /// A value is out of its allowed range.
    #[error("{kind} `{name}`: `{key}` {reason}")]
    Invalid {
        /// What was read.
        kind: DataKind,
        /// The drink, container or camera, by its `name`.
        name: String,
        /// The key at fault.
        key: &'static str,
        /// What is allowed.
        reason: &'static str,
    },
}

impl DataFileError {
    /// `key` of the `kind` file `name` is out of range: `reason` says what
    /// is allowed.
    pub(crate) fn invalid(
        kind: DataKind,
        name: &str,
        key: &'static str,
        reason: &'static str,
    ) -> DataFileError {
        DataFileError::Invalid {
            kind,
            name: name.to_owned(),
            key,
            reason,
        }
    }
}

/// The text of preset `name` among `presets` (name, text).
pub(crate) fn embedded(
    kind: DataKind,
    presets: &[(&str, &'static str)],
    name: &str,
) -> Result<&'static str, DataFileError> {
    presets
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| DataFileError::Unknown {
            kind,
            name: name.to_owned(),
            known: presets.iter().map(|(n, _)| (*n).to_owned()).collect(),
        })
}

/// The text of `DIR/name.toml`; an unknown name lists the files there.
pub(crate) fn from_dir(kind: DataKind, dir: &Path, name: &str) -> Result<String, DataFileError> {
    let path = dir.join(format!("{name}.toml"));
    if !is_plain_name(name) || !path.is_file() {
        return Err(DataFileError::Unknown {
            kind,
            name: name.to_owned(),
            known: names_in_dir(dir),
        });
    }
    std::fs::read_to_string(&path).map_err(|source| DataFileError::Io { kind, path, source })
}

/// The `kind` file `name`'s text as `T`; unknown keys and wrong types are
/// refused by the parser, which names them.
pub(crate) fn parse<T: DeserializeOwned>(
    kind: DataKind,
    name: &str,
    text: &str,
) -> Result<T, DataFileError> {
    toml::from_str(text).map_err(|source| DataFileError::Parse {
        kind,
        name: name.to_owned(),
        source,
    })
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

#[cfg(test)]
mod tests {
    use crate::camera::CameraConfig;
    use crate::container::Container;
    use crate::drink::Drink;

    #[test]
    fn data_file_unknown_name_lists_known_fails() {
        let messages = [
            Drink::load("lemonade").map(|_| ()),
            Container::load("vase").map(|_| ()),
            CameraConfig::load("4").map(|_| ()),
        ]
        .map(|r| r.map_or_else(|e| e.to_string(), |()| String::new()));
        assert_eq!(
            messages,
            [
                "unknown drink `lemonade`; known drinks: coke, mtn-dew, sprite, water, beer",
                "unknown container `vase`; known containers: cup, measuring-cup, bowl, mug, none",
                "unknown camera `4`; known cameras: 1, 2, 3",
            ]
        );
    }

    #[test]
    fn data_file_bad_value_names_key_and_range_fails() {
        let drink = include_str!("../data/drinks/coke.toml")
            .replace("translucency = 0.05", "translucency = 1.5");
        let camera =
            include_str!("../data/cameras/1.toml").replace("focal_px = 615.0", "focal_px = -3.0");
        let container = include_str!("../data/containers/cup.toml")
            .replace("wall_thickness_mm = 1.5", "wall_thickness_mm = 60.0");
        let messages = [
            Drink::from_toml_str(&drink).map(|_| ()),
            CameraConfig::from_toml_str(&camera).map(|_| ()),
            Container::from_toml_str(&container).map(|_| ()),
        ]
        .map(|r| r.map_or_else(|e| e.to_string(), |()| String::new()));
        assert_eq!(
            messages,
            [
                "drink `coke`: `translucency` must lie in [0, 1]",
                "camera `1`: `image.focal_px` must lie in (10, 10000) px",
                "container `cup`: `wall_thickness_mm` must lie in [0, 50] mm",
            ]
        );
    }
}
