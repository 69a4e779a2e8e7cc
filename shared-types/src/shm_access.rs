//! Who may touch a cell's shared memory: only the user that runs it
//! (README "Threat model: who may touch the shared memory").
//!
//! Left to itself iceoryx2 reads its config from the first of
//! `config/iceoryx2.toml` under the current directory,
//! `~/.config/iceoryx2/iceoryx2.toml` and `/etc/iceoryx2/iceoryx2.toml`, and
//! keeps its files under `/tmp/iceoryx2/`, which belongs to whichever user
//! got there first. Here every node gets a config built in code: files
//! under `/tmp/pour-<uid>/` (mode 0700, checked on every node creation),
//! shared memory names `/dev/shm/pour_<uid>_*`. [`crate::Instance::node`]
//! is the one caller, so all four processes get it.

use std::fs;
use std::io::{ErrorKind, Write};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock, PoisonError};

use iceoryx2::config::{Config, ConfigCreationError};
use iceoryx2::prelude::{FileName, FilePath, SemanticString};

/// Where Linux keeps POSIX shared memory (`shm_open` names): one directory
/// for all users, not configurable in iceoryx2, so names are what separates
/// users there.
pub const SHM_DIR: &str = "/dev/shm";

/// Permission bits of group and others.
const GROUP_OTHER_BITS: u32 = 0o077;

/// Why this user's shared memory cannot be set up safely.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AccessError {
    /// The private root could not be created.
    #[error("cannot create {path}: {kind}")]
    CreateRoot { path: PathBuf, kind: ErrorKind },
    /// Something other than a directory (a symlink, a file) sits where the
    /// root belongs: possibly planted by another user.
    #[error("{path} is not a directory (a symlink or file planted there?); remove it")]
    RootNotADirectory { path: PathBuf },
    /// The root belongs to another user, who could plant files in it.
    #[error("{path} belongs to uid {owner_uid}, not to this user (uid {euid}); remove it")]
    RootForeign {
        path: PathBuf,
        owner_uid: u32,
        euid: u32,
    },
    /// Group or others have access to the root.
    #[error("{path} has mode {mode:o}: group and others must have no access (chmod 700)")]
    RootOpen { path: PathBuf, mode: u32 },
    /// The root's name is not a path iceoryx2 accepts.
    #[error("{path} is not a path iceoryx2 accepts")]
    InvalidPath { path: PathBuf },
    /// A shared memory object with this user's prefix belongs to another
    /// user: planted, since iceoryx2 opens shared memory by name without
    /// looking at its owner.
    #[error("{path} belongs to uid {owner_uid}, not to this user: planted? remove it")]
    ForeignShm { path: PathBuf, owner_uid: u32 },
    /// A name with this user's prefix in `/dev/shm` is not a regular file.
    #[error("{path} is not a regular file (planted?); remove it")]
    ShmNotAFile { path: PathBuf },
    /// A file could not be read, written, listed or changed.
    #[error("cannot {action} {path}: {kind}")]
    Io {
        action: &'static str,
        path: PathBuf,
        kind: ErrorKind,
    },
    /// iceoryx2 refused the config this module wrote.
    #[error("iceoryx2 cannot load {path}: {error}")]
    LoadConfig {
        path: PathBuf,
        error: ConfigCreationError,
    },
    /// iceoryx2's process-wide config was set up before this module's
    /// (something in this process asked for it first, and it may have come
    /// from a file).
    #[error("iceoryx2's process-wide config was set up elsewhere before pour's")]
    GlobalConfigTaken,
}

fn io_error(action: &'static str, path: &Path, e: &std::io::Error) -> AccessError {
    AccessError::Io {
        action,
        path: path.to_path_buf(),
        kind: e.kind(),
    }
}

/// The effective user id: the owner of everything this process creates.
pub fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The directory under which iceoryx2 keeps this user's node and service
/// files and event sockets: one per user, so that users never share one.
pub fn root_dir() -> PathBuf {
    PathBuf::from(format!("/tmp/pour-{}", euid()))
}

/// The prefix of every name iceoryx2 creates for this user, in the root and
/// in `/dev/shm`.
pub fn shm_prefix() -> String {
    format!("pour_{}_", euid())
}

/// Creates `path` as a directory only this user may enter (0700), or checks
/// that the existing one is such a directory: not a symlink, owned by this
/// user, no access for group or others. `lstat`, not `stat`: a planted
/// symlink is refused, never followed.
pub fn prepare_private_dir(path: &Path) -> Result<(), AccessError> {
    match fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
        Err(e) => {
            return Err(AccessError::CreateRoot {
                path: path.to_path_buf(),
                kind: e.kind(),
            })
        }
    }
    let meta = fs::symlink_metadata(path).map_err(|e| io_error("inspect", path, &e))?;
    if !meta.file_type().is_dir() {
        return Err(AccessError::RootNotADirectory {
            path: path.to_path_buf(),
        });
    }
    let me = euid();
    if meta.uid() != me {
        return Err(AccessError::RootForeign {
            path: path.to_path_buf(),
            owner_uid: meta.uid(),
            euid: me,
        });
    }
    let mode = meta.mode() & 0o7777;
    if mode & GROUP_OTHER_BITS != 0 {
        return Err(AccessError::RootOpen {
            path: path.to_path_buf(),
            mode,
        });
    }
    Ok(())
}

/// The iceoryx2 config of every node of this user's cells: root
/// [`root_dir`], prefix [`shm_prefix`], iceoryx2's defaults otherwise.
/// Checks the root on every call (it is the only barrier to other users).
/// Also installs it as iceoryx2's process-wide config, which iceoryx2 falls
/// back to (and would otherwise load from the files above) when it cleans up
/// a dead node whose details it cannot read.
pub fn config() -> Result<&'static Config, AccessError> {
    static CONFIG: OnceLock<&'static Config> = OnceLock::new();
    // One writer of the config file at a time: threads of one process
    // share its name.
    static INSTALL: Mutex<()> = Mutex::new(());
    let root = root_dir();
    prepare_private_dir(&root)?;
    if let Some(config) = CONFIG.get() {
        return Ok(config);
    }
    let _turn = INSTALL.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(config) = CONFIG.get() {
        return Ok(config);
    }
    let root_text = format!("{}/", root.display());
    let prefix = shm_prefix();
    let mut wanted = Config::default();
    let root_path = iceoryx2::prelude::Path::new(root_text.as_bytes())
        .map_err(|_| AccessError::InvalidPath { path: root.clone() })?;
    wanted.global.set_root_path(&root_path);
    wanted.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|_| AccessError::InvalidPath { path: root.clone() })?;
    let global = install_global(&root, &root_text, &prefix)?;
    if *global != wanted {
        return Err(AccessError::GlobalConfigTaken);
    }
    Ok(CONFIG.get_or_init(|| global))
}

/// iceoryx2 takes a process-wide config only from a file: written here into
/// the private root (nobody else can swap it), loaded, removed at once.
fn install_global(
    root: &Path,
    root_text: &str,
    prefix: &str,
) -> Result<&'static Config, AccessError> {
    let path = root.join(format!("iceoryx2-{}.toml", std::process::id()));
    // Both strings are ours (digits, '/', a-z, '-', '_'): nothing to escape.
    let text = format!("[global]\nroot-path = \"{root_text}\"\nprefix = \"{prefix}\"\n");
    match fs::remove_file(&path) {
        // Left by a process of the same pid that died right here.
        Ok(()) => {}
        Err(e) if e.kind() == ErrorKind::NotFound => {}
        Err(e) => return Err(io_error("remove", &path, &e)),
    }
    let mut file = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .map_err(|e| io_error("create", &path, &e))?;
    file.write_all(text.as_bytes())
        .map_err(|e| io_error("write", &path, &e))?;
    drop(file);
    let file_path = FilePath::new(path.as_os_str().as_bytes())
        .map_err(|_| AccessError::InvalidPath { path: path.clone() })?;
    let loaded = Config::setup_global_config_from_file(&file_path);
    let removed = fs::remove_file(&path);
    let global = loaded.map_err(|error| AccessError::LoadConfig {
        path: path.clone(),
        error,
    })?;
    removed.map_err(|e| io_error("remove", &path, &e))?;
    Ok(global)
}

/// Checks this user's names in `/dev/shm` after iceoryx2 has created a node:
/// one that belongs to another user was planted there (iceoryx2 would open
/// it and trust its contents), so the cell must not start; one of ours that
/// group or others may use is closed to the owner. iceoryx2 makes its node
/// counter (`*.global_mgmt`) 0666 on purpose, to share it between users of
/// one prefix: with a per-user prefix there is nobody to share it with.
pub fn secure_shm() -> Result<(), AccessError> {
    let prefix = shm_prefix();
    let me = euid();
    let dir = Path::new(SHM_DIR);
    let entries = fs::read_dir(dir).map_err(|e| io_error("list", dir, &e))?;
    for entry in entries {
        let entry = entry.map_err(|e| io_error("list", dir, &e))?;
        if !entry.file_name().as_bytes().starts_with(prefix.as_bytes()) {
            continue;
        }
        let path = entry.path();
        // Not followed: a symlink is judged as itself.
        let meta = match entry.metadata() {
            Ok(meta) => meta,
            // Removed meanwhile by the process that owned it.
            Err(e) if e.kind() == ErrorKind::NotFound => continue,
            Err(e) => return Err(io_error("inspect", &path, &e)),
        };
        if meta.uid() != me {
            return Err(AccessError::ForeignShm {
                path,
                owner_uid: meta.uid(),
            });
        }
        if !meta.file_type().is_file() {
            return Err(AccessError::ShmNotAFile { path });
        }
        if meta.mode() & GROUP_OTHER_BITS != 0 {
            // Ours and a regular file, in a sticky directory: nobody else
            // can swap it before the chmod.
            let owner_only = fs::Permissions::from_mode(meta.mode() & 0o700);
            match fs::set_permissions(&path, owner_only) {
                Ok(()) => {}
                Err(e) if e.kind() == ErrorKind::NotFound => {}
                Err(e) => return Err(io_error("chmod", &path, &e)),
            }
        }
    }
    Ok(())
}

/// One file or directory iceoryx2 made for this user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Created {
    pub path: PathBuf,
    /// Permission bits (`st_mode & 0o7777`).
    pub mode: u32,
    pub owner_uid: u32,
}

/// Everything under [`root_dir`] (the root included) and every
/// `/dev/shm/<prefix>*`, as they are now: what a check of who may touch the
/// shared memory looks at. Entries that vanish while listed are skipped.
pub fn created_files() -> Vec<Created> {
    let mut found = Vec::new();
    let mut dirs = vec![root_dir()];
    let mut note = |path: PathBuf, meta: &fs::Metadata| {
        found.push(Created {
            path,
            mode: meta.mode() & 0o7777,
            owner_uid: meta.uid(),
        });
    };
    if let Ok(meta) = fs::symlink_metadata(root_dir()) {
        note(root_dir(), &meta);
    }
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let Ok(meta) = entry.metadata() else { continue };
            if meta.file_type().is_dir() {
                dirs.push(entry.path());
            }
            note(entry.path(), &meta);
        }
    }
    let prefix = shm_prefix();
    if let Ok(entries) = fs::read_dir(SHM_DIR) {
        for entry in entries.flatten() {
            if entry.file_name().as_bytes().starts_with(prefix.as_bytes()) {
                if let Ok(meta) = entry.metadata() {
                    note(entry.path(), &meta);
                }
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh path under the system's temp directory for one test.
    fn scratch(test: &str) -> PathBuf {
        let path = std::env::temp_dir().join(format!("pour-access-{}-{test}", std::process::id()));
        let _ = fs::remove_dir_all(&path);
        let _ = fs::remove_file(&path);
        path
    }

    #[test]
    fn private_dir_created_owner_only_works() {
        let path = scratch("fresh");
        prepare_private_dir(&path).unwrap();
        let meta = fs::symlink_metadata(&path).unwrap();
        assert_eq!(meta.mode() & 0o777, 0o700);
        // The existing one passes too.
        prepare_private_dir(&path).unwrap();
        fs::remove_dir(&path).unwrap();
    }

    #[test]
    fn private_dir_open_to_others_fails() {
        let path = scratch("open");
        fs::create_dir(&path).unwrap();
        fs::set_permissions(&path, fs::Permissions::from_mode(0o733)).unwrap();
        let e = prepare_private_dir(&path).unwrap_err();
        assert!(
            matches!(e, AccessError::RootOpen { mode: 0o733, .. }),
            "{e}"
        );
        fs::remove_dir(&path).unwrap();
    }

    #[test]
    fn private_dir_symlink_fails() {
        let target = scratch("target");
        fs::create_dir(&target).unwrap();
        fs::set_permissions(&target, fs::Permissions::from_mode(0o700)).unwrap();
        let link = scratch("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = prepare_private_dir(&link).unwrap_err();
        assert!(matches!(e, AccessError::RootNotADirectory { .. }), "{e}");
        fs::remove_file(&link).unwrap();
        fs::remove_dir(&target).unwrap();
    }

    /// Only root can give a directory to another user.
    #[test]
    fn private_dir_of_another_user_fails() {
        if euid() != 0 {
            eprintln!("skipped: needs root to chown");
            return;
        }
        let path = scratch("foreign");
        fs::create_dir(&path).unwrap();
        fs::set_permissions(&path, fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::chown(&path, Some(65534), Some(65534)).unwrap();
        let e = prepare_private_dir(&path).unwrap_err();
        assert!(
            matches!(
                e,
                AccessError::RootForeign {
                    owner_uid: 65534,
                    ..
                }
            ),
            "{e}"
        );
        fs::remove_dir(&path).unwrap();
    }

    #[test]
    fn config_is_private_and_process_wide_works() {
        let config = config().unwrap();
        let root = format!("{}/", root_dir().display());
        assert_eq!(config.global.root_path().as_bytes(), root.as_bytes());
        assert_eq!(config.global.prefix.as_bytes(), shm_prefix().as_bytes());
        // What iceoryx2 falls back to is the same config, not a file's.
        assert_eq!(Config::global_config(), config);
    }
}
