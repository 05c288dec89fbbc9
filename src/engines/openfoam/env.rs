//! The environment every OpenFOAM utility needs, and the checks that it is
//! installed.
//!
//! Debian's `openfoam` package (ESI v1912) puts the binaries in /usr/bin
//! and its `etc/` tree under /usr/share/openfoam. The utilities find that
//! tree through `WM_PROJECT_DIR`; without it they stop with "Could not find
//! mandatory etc entry (mode=ugo) 'controlDict'". They also compare `$PWD`
//! with the real working directory and warn "PWD is not the cwd()" when
//! they differ, so `PWD` is set to the case directory.

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

use crate::engines::runner::{find_program, EngineCommand, EngineError};

/// Installation root of the Debian `openfoam` package.
pub const DEFAULT_WM_PROJECT_DIR: &str = "/usr/share/openfoam";

/// How to install OpenFOAM here.
pub const INSTALL_HINT: &str = "apt-get install openfoam";

/// `WM_PROJECT_DIR` for the utilities: the caller's own setting when it has
/// one (another OpenFOAM installation, a sourced `etc/bashrc`), else the
/// Debian package's root.
pub fn wm_project_dir() -> OsString {
    match std::env::var_os("WM_PROJECT_DIR") {
        Some(dir) if !dir.is_empty() => dir,
        _ => OsString::from(DEFAULT_WM_PROJECT_DIR),
    }
}

/// The variables an OpenFOAM program run in `case_dir` needs:
/// `WM_PROJECT_DIR` and `PWD` (= `case_dir`).
pub fn foam_env(case_dir: &Path) -> Vec<(OsString, OsString)> {
    vec![(OsString::from("WM_PROJECT_DIR"), wm_project_dir()), (OsString::from("PWD"), case_dir.as_os_str().to_owned())]
}

/// True when OpenFOAM can run here: `blockMesh` is on `PATH` and the
/// `etc/controlDict` the utilities read exists under [`wm_project_dir`].
pub fn openfoam_installed() -> bool {
    find_program(OsStr::new("blockMesh"), None).is_some()
        && Path::new(&wm_project_dir()).join("etc").join("controlDict").is_file()
}

/// The path of OpenFOAM program `program` (a utility or solver), or
/// [`EngineError::NotInstalled`] naming it with the fix
/// `apt-get install openfoam`.
pub fn require(program: &str) -> Result<PathBuf, EngineError> {
    require_with_hint(program, INSTALL_HINT)
}

/// The path of `program`, or [`EngineError::NotInstalled`] with `hint`.
pub(crate) fn require_with_hint(program: &str, hint: &str) -> Result<PathBuf, EngineError> {
    find_program(OsStr::new(program), None).ok_or_else(|| EngineError::NotInstalled {
        stage: None,
        program: program.to_owned(),
        hint: Some(hint.to_owned()),
    })
}

/// `utility -case <case_dir>` with the OpenFOAM environment, logging to
/// `log.<utility>` in the case directory, stage label `utility`. Add
/// arguments, a timeout or a longer stage label with the
/// [`EngineCommand`] builder methods.
///
/// A relative `case_dir` is made absolute first, so that `-case` and `PWD`
/// agree with the working directory.
pub fn foam_command(utility: &str, case_dir: &Path) -> EngineCommand {
    let absolute = std::path::absolute(case_dir).unwrap_or_else(|_| case_dir.to_path_buf());
    let case_dir = absolute.as_path();
    let mut cmd = EngineCommand::new(utility, case_dir).arg("-case").arg(case_dir).install_hint(INSTALL_HINT);
    for (key, value) in foam_env(case_dir) {
        cmd = cmd.env(key, value);
    }
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_carries_the_environment() {
        let cmd = foam_command("decomposePar", Path::new("/cases/a"));
        assert_eq!(cmd.command_line(), "decomposePar -case /cases/a");
        assert_eq!(cmd.log_path(), PathBuf::from("/cases/a/log.decomposePar"));
        let get = |k: &str| cmd.env.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
        assert_eq!(get("PWD"), Some(OsString::from("/cases/a")));
        assert!(get("WM_PROJECT_DIR").is_some_and(|d| !d.is_empty()));
        assert_eq!(cmd.install_hint.as_deref(), Some(INSTALL_HINT));
    }

    #[test]
    fn missing_utility_names_the_fix() {
        let err = require("noSuchUtilityFoam").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("`noSuchUtilityFoam`") && msg.contains("apt-get install openfoam"), "{msg}");
    }
}
