//! SROS2: which enclave the node's DDS participant is secured with, resolved as rcl does.
//!
//! * `ROS_SECURITY_ENABLE` must be exactly `true` to turn security on (rcl compares the
//!   string); anything else leaves the node unsecured and the other variables unread.
//! * `ROS_SECURITY_STRATEGY=Enforce` (exactly) refuses to start without a usable enclave;
//!   anything else is Permissive: warn and run unsecured.
//! * The enclave directory is `ROS_SECURITY_ENCLAVE_OVERRIDE` if set, else
//!   `$ROS_SECURITY_KEYSTORE/enclaves/<enclave>`, the enclave from `--ros-args --enclave`
//!   (default `/`).
//! * It must hold the six files rmw_dds_common asks for ([`ENCLAVE_FILES`]); the first missing
//!   one is named. Their contents (signatures, validity, subject) are checked by RustDDS when
//!   the participant is created: a tampered `permissions.p7s` fails there, in both strategies,
//!   as an rmw that cannot create its participant does.
//!
//! The DDS Security plugins come with the `security` cargo feature; without it a request for
//! security is an error under Enforce and a warning under Permissive.

use std::path::{Path, PathBuf};

use log::warn;
use thiserror::Error;

/// The files an enclave directory must hold (rmw_dds_common's `get_security_files`).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// The enclave rcl uses when `--enclave` is not given.
pub const DEFAULT_ENCLAVE: &str = "/";

#[derive(Debug, Error, Clone, PartialEq)]
pub enum SecurityError {
    #[error(
        "ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce, but {what} \
         (set ROS_SECURITY_KEYSTORE to a keystore made by `ros2 security create_keystore` or \
         launch_config/security/create_keystore.sh, or ROS_SECURITY_STRATEGY=Permissive to \
         run unsecured)"
    )]
    Enforced { what: String },
    #[error("--enclave '{name}': {reason}")]
    BadEnclave { name: String, reason: &'static str },
    #[error(
        "ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce, but this silo-dem was \
         built without the `security` feature (cargo build --release --features security)"
    )]
    NotBuiltIn,
}

/// The security variables, read once (a function of the environment, so tests pass their own).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SecurityEnv {
    pub enable: Option<String>,
    pub strategy: Option<String>,
    pub keystore: Option<String>,
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    pub fn from_process() -> SecurityEnv {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> SecurityEnv {
        SecurityEnv {
            enable: get("ROS_SECURITY_ENABLE"),
            strategy: get("ROS_SECURITY_STRATEGY"),
            keystore: get("ROS_SECURITY_KEYSTORE").filter(|s| !s.is_empty()),
            enclave_override: get("ROS_SECURITY_ENCLAVE_OVERRIDE").filter(|s| !s.is_empty()),
        }
    }

    pub fn enabled(&self) -> bool {
        self.enable.as_deref() == Some("true")
    }

    pub fn enforce(&self) -> bool {
        self.strategy.as_deref() == Some("Enforce")
    }
}

/// What the participant is created with.
#[derive(Clone, Debug, PartialEq)]
pub enum Security {
    Off,
    /// An enclave directory holding every file of [`ENCLAVE_FILES`].
    Enclave(PathBuf),
}

/// Checks an enclave name as rcl does: absolute, ROS name characters, no empty or trailing
/// segment (except `/` itself).
pub fn check_enclave_name(name: &str) -> Result<(), SecurityError> {
    let bad = |reason| {
        Err(SecurityError::BadEnclave {
            name: name.to_string(),
            reason,
        })
    };
    if !name.starts_with('/') {
        return bad("must be absolute, e.g. /silo_dem");
    }
    if name == "/" {
        return Ok(());
    }
    if name.ends_with('/') || name.contains("//") {
        return bad("has an empty or trailing '/'");
    }
    for seg in name[1..].split('/') {
        if seg.starts_with(|c: char| c.is_ascii_digit()) {
            return bad("a segment starts with a digit");
        }
        if !seg.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return bad("only letters, digits, '_' and '/' are allowed");
        }
    }
    Ok(())
}

/// Resolves what the participant is secured with, or why the node must not start.
/// Permissive fallbacks are logged as warnings.
pub fn resolve(env: &SecurityEnv, enclave: Option<&str>) -> Result<Security, SecurityError> {
    let enclave = enclave.unwrap_or(DEFAULT_ENCLAVE);
    check_enclave_name(enclave)?;
    if !env.enabled() {
        return Ok(Security::Off);
    }
    let fallback = |what: String| {
        if env.enforce() {
            Err(SecurityError::Enforced { what })
        } else {
            warn!("SROS2 (Permissive): {what}; running UNSECURED");
            Ok(Security::Off)
        }
    };
    let dir = match (&env.enclave_override, &env.keystore) {
        (Some(dir), _) => PathBuf::from(dir),
        (None, Some(keystore)) => enclave_dir(Path::new(keystore), enclave),
        (None, None) => return fallback("ROS_SECURITY_KEYSTORE is not set".into()),
    };
    if !dir.is_dir() {
        return fallback(format!(
            "the enclave directory {} for enclave '{enclave}' does not exist",
            dir.display()
        ));
    }
    if let Some(missing) = ENCLAVE_FILES.iter().find(|f| !dir.join(f).is_file()) {
        return fallback(format!(
            "{} is missing (enclave '{enclave}')",
            dir.join(missing).display()
        ));
    }
    if !cfg!(feature = "security") {
        return if env.enforce() {
            Err(SecurityError::NotBuiltIn)
        } else {
            warn!(
                "SROS2 (Permissive): this silo-dem was built without the `security` feature; \
                 running UNSECURED"
            );
            Ok(Security::Off)
        };
    }
    Ok(Security::Enclave(dir))
}

/// `KEYSTORE/enclaves/<enclave>` (the `/` enclave is `KEYSTORE/enclaves` itself).
pub fn enclave_dir(keystore: &Path, enclave: &str) -> PathBuf {
    let mut dir = keystore.join("enclaves");
    for seg in enclave.split('/').filter(|s| !s.is_empty()) {
        dir.push(seg);
    }
    dir
}

/// The context options of a participant on `domain` secured as `security` says.
pub fn context_options(domain: u16, security: &Security) -> ros2_client::ContextOptions {
    let options = ros2_client::ContextOptions::new().domain_id(domain);
    match security {
        Security::Off => options,
        #[cfg(feature = "security")]
        // sros2 writes unencrypted keys, so no password.
        Security::Enclave(dir) => options.enable_security(dir, String::new()),
        #[cfg(not(feature = "security"))]
        Security::Enclave(_) => unreachable!("resolve() returns no enclave without the feature"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(enable: &str, strategy: &str, keystore: Option<&Path>) -> SecurityEnv {
        SecurityEnv {
            enable: Some(enable.into()),
            strategy: Some(strategy.into()),
            keystore: keystore.map(|p| p.display().to_string()),
            enclave_override: None,
        }
    }

    fn keystore(name: &str, files: &[&str]) -> PathBuf {
        let root = std::env::temp_dir().join(format!("silo-dem-sec-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = root.join("enclaves/silo_dem");
        std::fs::create_dir_all(&dir).unwrap();
        for f in files {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        root
    }

    #[test]
    fn off_unless_enable_is_exactly_true() {
        for value in ["", "True", "1", "yes", "false"] {
            let e = env(value, "Enforce", None);
            assert_eq!(resolve(&e, Some("/silo_dem")), Ok(Security::Off), "{value}");
        }
        assert_eq!(
            resolve(&SecurityEnv::default(), Some("/silo_dem")),
            Ok(Security::Off)
        );
    }

    #[test]
    fn enforce_without_keystore_refuses() {
        let err = resolve(&env("true", "Enforce", None), Some("/silo_dem")).unwrap_err();
        assert!(err.to_string().contains("ROS_SECURITY_KEYSTORE"), "{err}");
    }

    #[test]
    fn enforce_names_the_missing_file_and_permissive_runs_unsecured() {
        let root = keystore("missing", &ENCLAVE_FILES[..4]);
        let err = resolve(&env("true", "Enforce", Some(&root)), Some("/silo_dem")).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("enclaves/silo_dem/governance.p7s"), "{text}");
        assert!(text.contains("is missing"), "{text}");
        for strategy in ["Permissive", "enforce", ""] {
            assert_eq!(
                resolve(&env("true", strategy, Some(&root)), Some("/silo_dem")),
                Ok(Security::Off),
                "{strategy}"
            );
        }
        let _ = std::fs::remove_dir_all(root);
    }

    #[test]
    fn enforce_names_a_missing_enclave_directory() {
        let root = keystore("nodir", &ENCLAVE_FILES);
        let err = resolve(&env("true", "Enforce", Some(&root)), Some("/other")).unwrap_err();
        assert!(err.to_string().contains("enclaves/other"), "{err}");
        let _ = std::fs::remove_dir_all(root);
    }

    #[test]
    fn a_complete_enclave_is_used() {
        let root = keystore("full", &ENCLAVE_FILES);
        let got = resolve(&env("true", "Enforce", Some(&root)), Some("/silo_dem"));
        if cfg!(feature = "security") {
            assert_eq!(got, Ok(Security::Enclave(root.join("enclaves/silo_dem"))));
        } else {
            assert_eq!(got, Err(SecurityError::NotBuiltIn));
            assert_eq!(
                resolve(&env("true", "Permissive", Some(&root)), Some("/silo_dem")),
                Ok(Security::Off)
            );
        }
        let _ = std::fs::remove_dir_all(root);
    }

    #[test]
    fn the_override_wins_over_the_keystore() {
        let root = keystore("override", &ENCLAVE_FILES);
        let mut e = env("true", "Enforce", Some(Path::new("/nonexistent")));
        e.enclave_override = Some(root.join("enclaves/silo_dem").display().to_string());
        let got = resolve(&e, Some("/silo_dem"));
        if cfg!(feature = "security") {
            assert_eq!(got, Ok(Security::Enclave(root.join("enclaves/silo_dem"))));
        } else {
            assert_eq!(got, Err(SecurityError::NotBuiltIn));
        }
        let _ = std::fs::remove_dir_all(root);
    }

    #[test]
    fn enclave_names_are_checked() {
        for bad in ["silo_dem", "/silo_dem/", "//x", "/a-b", "/1a"] {
            let err = resolve(&SecurityEnv::default(), Some(bad)).unwrap_err();
            assert!(err.to_string().contains(&format!("'{bad}'")), "{err}");
        }
        for good in ["/", "/silo_dem", "/plant/silo_dem_2"] {
            check_enclave_name(good).unwrap();
        }
        assert_eq!(
            enclave_dir(Path::new("/k"), "/plant/a"),
            PathBuf::from("/k/enclaves/plant/a")
        );
        assert_eq!(
            enclave_dir(Path::new("/k"), "/"),
            PathBuf::from("/k/enclaves")
        );
    }
}
