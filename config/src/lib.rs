//! Configuration of every SABiR process, loaded from TOML in two stages: [`raw`] parses the file
//! (unknown keys and wrong types are refused by the parser, which names the key, line and column),
//! then [`typed`] validates it into the typed [`SabirConfig`] (every out-of-range or inconsistent
//! value is reported with its dotted key, all at once).
//!
//! `config/sabir.toml` is the documented default; it is compiled in as [`DEFAULT_TOML`] and a test
//! keeps it equal to the built-in defaults.

mod error;
pub mod raw;
pub mod typed;

use std::path::{Path, PathBuf};

pub use error::{ConfigError, Problem};
pub use raw::RawConfig;
pub use typed::{
    BridgeConfig, ClockConfig, ClockMode, ControllerConfig, DriveParams, EstimationConfig,
    Geometry, JOINT_KEYS, JointParams, MonitorConfig, MotionConfig, PlantConfig, PoleConfig,
    SabirConfig, SafeAction, SafetyConfig, SecurityConfig, SensorParams, TissueBlock, TissueParams,
    TlsFiles, ZenohAccess, ZenohConfig, ZenohMode, check_endpoint,
};

/// The documented default configuration file, `config/sabir.toml`.
pub const DEFAULT_TOML: &str = include_str!("../sabir.toml");

/// A configuration as loaded: where it came from, the effective file, and the validated result.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The file it was read from (`<built-in defaults>` when none was given).
    pub origin: PathBuf,
    /// Every setting, defaults filled in: what `print-config` shows.
    pub raw: RawConfig,
    /// The validated configuration.
    pub config: SabirConfig,
}

impl LoadedConfig {
    /// The effective configuration as TOML, every default filled in.
    pub fn effective_toml(&self) -> String {
        toml::to_string_pretty(&self.raw).expect("the raw configuration always serializes")
    }
}

/// Reads and validates a configuration file.
pub fn load_file(path: &Path) -> Result<LoadedConfig, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: path.to_owned(),
        source,
    })?;
    load_str(&text, path)
}

/// Reads `path` if given, else the built-in defaults.
pub fn load_or_default(path: Option<&Path>) -> Result<LoadedConfig, ConfigError> {
    match path {
        Some(path) => load_file(path),
        None => load_str(DEFAULT_TOML, Path::new("<built-in defaults>")),
    }
}

/// Reads `path` (or the built-in defaults) and, if given, overrides `ipc.prefix` before
/// validation, so a bad prefix is reported like a bad file value. What every binary's
/// `--config FILE --prefix P` does.
pub fn load_with_prefix(
    path: Option<&Path>,
    prefix: Option<&str>,
) -> Result<LoadedConfig, ConfigError> {
    load_with_overrides(path, |raw| {
        if let Some(prefix) = prefix {
            raw.ipc.prefix = prefix.to_owned();
        }
    })
}

/// Reads `path` (or the built-in defaults), applies a binary's command-line overrides to the
/// raw settings, and only then validates: an override goes through exactly the checks a value in
/// the file does (a `--threshold NaN` is refused like `threshold = nan`), and `print-config`,
/// incident files and logs show the effective value.
pub fn load_with_overrides(
    path: Option<&Path>,
    overrides: impl FnOnce(&mut RawConfig),
) -> Result<LoadedConfig, ConfigError> {
    let loaded = load_or_default(path)?;
    let mut raw = loaded.raw;
    overrides(&mut raw);
    validate_raw(raw, &loaded.origin)
}

/// Parses and validates configuration text; `origin` names it in error messages.
pub fn load_str(text: &str, origin: &Path) -> Result<LoadedConfig, ConfigError> {
    let raw: RawConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
        file: origin.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    validate_raw(raw, origin)
}

/// Validates an already parsed configuration (for programs that adjust settings in code).
pub fn validate_raw(raw: RawConfig, origin: &Path) -> Result<LoadedConfig, ConfigError> {
    let mut problems = error::Problems::default();
    let config = typed::validate(&raw, &mut problems);
    match config {
        Some(config) if problems.0.is_empty() => Ok(LoadedConfig {
            origin: origin.to_owned(),
            raw,
            config,
        }),
        _ => Err(ConfigError::Invalid {
            file: origin.to_owned(),
            problems: problems.0,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<LoadedConfig, ConfigError> {
        load_str(text, Path::new("test.toml"))
    }

    #[test]
    fn the_documented_default_file_equals_the_built_in_defaults() {
        let parsed: RawConfig = toml::from_str(DEFAULT_TOML).unwrap();
        assert_eq!(parsed, RawConfig::default());
        load(DEFAULT_TOML).unwrap();
    }

    #[test]
    fn an_empty_file_means_every_default() {
        let loaded = load("").unwrap();
        assert_eq!(loaded.raw, RawConfig::default());
        assert_eq!(loaded.config.prefix.as_str(), "sabir");
        assert_eq!(loaded.config.clock.period_ns, 500_000);
    }

    #[test]
    fn unknown_keys_are_refused_naming_the_key_and_the_file() {
        let err = load("[plant.drive]\nresistance = 2.0\n").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, ConfigError::Parse { .. }), "{msg}");
        assert!(msg.contains("test.toml"), "{msg}");
        assert!(msg.contains("resistance"), "{msg}");
        let err = load("[plant]\nsubstep = 3\n").unwrap_err().to_string();
        assert!(err.contains("substep"), "{err}");
    }

    #[test]
    fn wrong_types_are_refused() {
        let err = load("[ipc]\nsubscriber-buffer = \"many\"\n").unwrap_err();
        assert!(matches!(err, ConfigError::Parse { .. }));
        assert!(err.to_string().contains("subscriber-buffer"), "{err}");
    }

    #[test]
    fn out_of_range_values_are_all_reported_with_their_keys() {
        let err = load(
            "[clock]\nmode = \"fast\"\n[plant.drive]\nresistance-ohm = -1.0\n[plant]\nsubsteps = 0\n\
             [monitor]\ncontact-check-mm = nan\n",
        )
        .unwrap_err();
        let ConfigError::Invalid { problems, .. } = &err else {
            panic!("expected Invalid, got {err}");
        };
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert!(keys.contains(&"clock.mode"), "{keys:?}");
        assert!(keys.contains(&"plant.drive.resistance-ohm"), "{keys:?}");
        assert!(keys.contains(&"plant.substeps"), "{keys:?}");
        assert!(keys.contains(&"monitor.contact-check-mm"), "{keys:?}");
        assert!(err.to_string().contains("-1"), "{err}");
    }

    #[test]
    fn the_bridge_section_names_the_rig_and_a_listen_address_or_is_refused() {
        let c = load("[ipc]\nprefix = \"rig-a\"\n").unwrap().config.bridge;
        assert_eq!(c.rig, "rig-a", "the prefix when no rig is named");
        assert_eq!(c.metrics_listen, Some("127.0.0.1:9464".parse().unwrap()));
        let c = load("[bridge]\nrig = \"bench_2\"\nmetrics-listen = \"\"\n")
            .unwrap()
            .config
            .bridge;
        assert_eq!((c.rig.as_str(), c.metrics_listen), ("bench_2", None));
        let err = load("[bridge]\nrig = \"a/b\"\nmetrics-listen = \"localhost\"\n").unwrap_err();
        let ConfigError::Invalid { problems, .. } = &err else {
            panic!("expected Invalid, got {err}");
        };
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(keys, ["bridge.rig", "bridge.metrics-listen"], "{err}");
        assert!(err.to_string().contains("\"localhost\""), "{err}");
        // Zenoh: off by default; a peer with its endpoints; bad modes, endpoints, rates named.
        assert_eq!(load("").unwrap().config.bridge.zenoh, None);
        let z = load("[bridge]\nzenoh-mode = \"peer\"\nzenoh-listen = [\"tcp/127.0.0.1:7447\"]\n")
            .unwrap()
            .config
            .bridge
            .zenoh
            .expect("zenoh on");
        assert_eq!((z.mode, z.listen.len()), (ZenohMode::Peer, 1));
        let err = load(
            "[bridge]\nzenoh-mode = \"client\"\nzenoh-listen = [\"udp/1.2.3.4:7\", \"tcp/x\", \"tls/1.2.3.4:7447\"]\nstate-hz = 0\n",
        )
        .unwrap_err();
        let ConfigError::Invalid { problems, .. } = &err else {
            panic!("expected Invalid, got {err}");
        };
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "bridge.zenoh-listen",
                "bridge.zenoh-listen",
                "bridge.zenoh-connect",
                "bridge.state-hz",
                "bridge.zenoh-tls-ca"
            ],
            "{err}"
        );
        let err = load("[bridge]\nzenoh-mode = \"router\"\n").unwrap_err();
        assert!(err.to_string().contains("bridge.zenoh-mode"), "{err}");
        // TLS: the three files together, or the missing one named.
        let tls = "[bridge]\nzenoh-mode = \"peer\"\nzenoh-listen = [\"tls/127.0.0.1:7447\"]\nzenoh-tls-ca = \"ca.pem\"\nzenoh-tls-cert = \"rig.pem\"\n";
        let err = load(tls).unwrap_err();
        let ConfigError::Invalid { problems, .. } = &err else {
            panic!("expected Invalid, got {err}");
        };
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(keys, ["bridge.zenoh-tls-key"], "{err}");
        let z = load(&format!("{tls}zenoh-tls-key = \"rig.key\"\n"))
            .unwrap()
            .config
            .bridge
            .zenoh
            .expect("zenoh on");
        let files = z.tls.expect("tls files");
        assert_eq!(
            (files.ca.to_str(), files.key.to_str()),
            (Some("ca.pem"), Some("rig.key"))
        );
        assert_eq!((z.access, z.commands), (None, false));
    }

    #[test]
    fn the_foxglove_server_listens_on_loopback_unless_remote_readers_are_allowed() {
        let c = load("[bridge]\nfoxglove-listen = \"127.0.0.1:8765\"\n").unwrap();
        assert_eq!(
            c.config.bridge.foxglove_listen,
            Some("127.0.0.1:8765".parse().unwrap())
        );
        let c = load("[bridge]\nfoxglove-listen = \"[::1]:0\"\n").unwrap();
        assert!(c.config.bridge.foxglove_listen.is_some());
        // Every interface, or one other hosts reach: refused, the key and the way out named.
        for remote in ["0.0.0.0:8765", "10.0.0.7:8765", "[::]:8765"] {
            let err = load(&format!("[bridge]\nfoxglove-listen = \"{remote}\"\n")).unwrap_err();
            let ConfigError::Invalid { problems, .. } = &err else {
                panic!("expected Invalid, got {err}");
            };
            let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
            assert_eq!(keys, ["bridge.foxglove-listen"], "{err}");
            let msg = err.to_string();
            assert!(msg.contains("no authentication"), "{msg}");
            assert!(msg.contains("bridge.foxglove-allow-remote"), "{msg}");
            let allowed = load(&format!(
                "[bridge]\nfoxglove-listen = \"{remote}\"\nfoxglove-allow-remote = true\n"
            ))
            .unwrap();
            assert_eq!(
                allowed.config.bridge.foxglove_listen,
                Some(remote.parse().unwrap())
            );
        }
    }

    #[test]
    fn network_commands_need_tls_and_names_that_may_send_them() {
        let keys = |toml: &str| -> Vec<String> {
            match load(toml).unwrap_err() {
                ConfigError::Invalid { problems, .. } => {
                    problems.iter().map(|p| p.key.clone()).collect()
                }
                other => panic!("expected Invalid, got {other}"),
            }
        };
        let tcp = "[bridge]\nzenoh-mode = \"peer\"\nzenoh-listen = [\"tcp/127.0.0.1:7447\"]\n";
        let tls = "[bridge]\nzenoh-mode = \"peer\"\nzenoh-listen = [\"tls/127.0.0.1:7447\"]\nzenoh-tls-ca = \"ca.pem\"\nzenoh-tls-cert = \"rig.pem\"\nzenoh-tls-key = \"rig.key\"\n";
        // Over plain TCP there are no certificates to name, and no commands.
        assert_eq!(
            keys(&format!("{tcp}zenoh-commands = true\n")),
            ["bridge.zenoh-commands"]
        );
        assert_eq!(
            keys(&format!("{tcp}zenoh-allow-read = [\"ops\"]\n")),
            ["bridge.zenoh-allow-read"]
        );
        // Commands with TLS but nobody named; names for commands while they are off; an
        // empty name; commands with Zenoh off.
        assert_eq!(
            keys(&format!("{tls}zenoh-commands = true\n")),
            ["bridge.zenoh-commands"]
        );
        assert_eq!(
            keys(&format!("{tls}zenoh-allow-command = [\"alice\"]\n")),
            ["bridge.zenoh-allow-command"]
        );
        assert_eq!(
            keys(&format!("{tls}zenoh-allow-read = [\"\"]\n")),
            ["bridge.zenoh-allow-read"]
        );
        assert_eq!(
            keys("[bridge]\nzenoh-commands = true\n"),
            ["bridge.zenoh-commands"]
        );
        let z = load(&format!(
            "{tls}zenoh-commands = true\nzenoh-allow-command = [\"alice\"]\nzenoh-allow-read = [\"watcher\"]\n"
        ))
        .unwrap()
        .config
        .bridge
        .zenoh
        .expect("zenoh on");
        assert!(z.commands);
        // Whose signature a command needs: the commanders' names unless others are given
        // (behind a router, the people; the router is the one peer that may command).
        assert_eq!(z.command_signers, ["alice"]);
        let behind_router = load(&format!(
            "{tls}zenoh-commands = true\nzenoh-allow-command = [\"router\"]\nzenoh-command-signers = [\"alice\", \"bob\"]\n"
        ))
        .unwrap()
        .config
        .bridge
        .zenoh
        .expect("zenoh on");
        assert_eq!(behind_router.command_signers, ["alice", "bob"]);
        assert_eq!(
            keys(&format!("{tls}zenoh-command-signers = [\"alice\"]\n")),
            ["bridge.zenoh-command-signers"]
        );
        let access = z.access.expect("names given");
        assert_eq!(
            (access.read, access.command),
            (vec!["watcher".to_owned()], vec!["alice".to_owned()])
        );
    }

    #[test]
    fn inconsistent_settings_are_refused() {
        let err =
            load("[plant.tissue.inner]\nmin-mm = [90.0, -6.0, -6.0]\nmax-mm = [100.0, 6.0, 6.0]\n")
                .unwrap_err()
                .to_string();
        assert!(err.contains("plant.tissue.inner"), "{err}");
        assert!(err.contains("inside the outer block"), "{err}");
        let err = load("[plant.geometry]\nhome-deg = [250.0, 45.0, 135.0, 45.0, 0.0]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("plant.geometry.home-deg"), "{err}");
        let err = load("[ipc]\nprefix = \"a b\"\n").unwrap_err().to_string();
        assert!(err.contains("ipc.prefix"), "{err}");
    }

    #[test]
    fn the_effective_config_round_trips() {
        let loaded = load("[ipc]\nprefix = \"rig7\"\n").unwrap();
        let again = load(&loaded.effective_toml()).unwrap();
        assert_eq!(again.raw, loaded.raw);
        assert_eq!(again.config.prefix.as_str(), "rig7");
    }

    #[test]
    fn a_missing_file_names_the_file() {
        let err = load_file(Path::new("/nonexistent/sabir.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/sabir.toml"));
    }
}
