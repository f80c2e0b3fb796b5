//! The process logger: env_logger (`RUST_LOG`), minus one known, harmless line of a dependency.
//!
//! ros2-client 0.12 warns `RequestWrapper::unwrap: related_sample_identity missing` on every
//! request from a client that sends no related sample identity in the inline QoS (Eclipse
//! Cyclone DDS does not), then answers under the request's own sample identity, which is what
//! such a client matches replies against. Logged once per request, it read as a fault. That
//! exact message from that exact module is moved to debug; every other record passes as is.

use log::{Level, Log, Metadata, Record};

const NOISY_TARGET: &str = "ros2_client::service::wrappers";
const NOISY_PREFIX: &str = "RequestWrapper::unwrap: related_sample_identity missing";

/// Wraps a logger; see the module docs.
pub struct QuietKnownNoise<L>(pub L);

impl<L: Log> QuietKnownNoise<L> {
    fn is_noise(record: &Record) -> bool {
        record.level() == Level::Warn
            && record.target() == NOISY_TARGET
            && record.args().to_string().starts_with(NOISY_PREFIX)
    }
}

impl<L: Log> Log for QuietKnownNoise<L> {
    fn enabled(&self, metadata: &Metadata) -> bool {
        self.0.enabled(metadata)
    }

    fn log(&self, record: &Record) {
        if !Self::is_noise(record) {
            self.0.log(record);
            return;
        }
        let demoted = Record::builder()
            .args(*record.args())
            .level(Level::Debug)
            .target(record.target())
            .module_path(record.module_path())
            .file(record.file())
            .line(record.line())
            .build();
        if self.0.enabled(demoted.metadata()) {
            self.0.log(&demoted);
        }
    }

    fn flush(&self) {
        self.0.flush()
    }
}

/// Installs env_logger (`RUST_LOG`, else `default_filter`) behind [`QuietKnownNoise`].
pub fn init(default_filter: &str) {
    let logger =
        env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(default_filter))
            .build();
    let max = logger.filter();
    if log::set_boxed_logger(Box::new(QuietKnownNoise(logger))).is_ok() {
        log::set_max_level(max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[derive(Default)]
    struct Capture(Mutex<Vec<(Level, String)>>);

    impl Log for Capture {
        fn enabled(&self, m: &Metadata) -> bool {
            m.level() <= Level::Info
        }
        fn log(&self, r: &Record) {
            if self.enabled(r.metadata()) {
                self.0
                    .lock()
                    .unwrap()
                    .push((r.level(), r.args().to_string()));
            }
        }
        fn flush(&self) {}
    }

    fn send(l: &impl Log, level: Level, target: &str, text: &str) {
        l.log(
            &Record::builder()
                .args(format_args!("{text}"))
                .level(level)
                .target(target)
                .build(),
        );
    }

    #[test]
    fn only_the_known_warning_is_demoted() {
        let l = QuietKnownNoise(Capture::default());
        let noise =
            "RequestWrapper::unwrap: related_sample_identity missing. Using sample_identity = X";
        send(&l, Level::Warn, NOISY_TARGET, noise);
        // The same text elsewhere, another warning of the module, and errors all pass.
        send(&l, Level::Warn, "rustdds::dds", noise);
        send(
            &l,
            Level::Warn,
            NOISY_TARGET,
            "RequestWrapper::unwrap: bad payload",
        );
        send(&l, Level::Error, NOISY_TARGET, noise);
        let got = l.0 .0.lock().unwrap().clone();
        assert_eq!(got.len(), 3, "{got:?}");
        assert_eq!(got[0], (Level::Warn, noise.to_string()));
        assert_eq!(got[1].1, "RequestWrapper::unwrap: bad payload");
        assert_eq!(got[2].0, Level::Error);
    }
}
