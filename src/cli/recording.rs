//! The recorders of `simulate` and the `report`/`recover` subcommands, or, in a build without
//! the `record` feature, their stand-ins that refuse recording flags with a clear error.

#[cfg(feature = "record")]
mod enabled {
    pub use silo_dem::record::RunTap as Tap;
    use silo_dem::record::{report, stop_on_signals, RunRecordOptions, RunRecorder, DEFAULT_NODE};
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    pub type Recorder = RunRecorder;

    /// The recorders (if asked for) and the stop flag that SIGINT/SIGTERM set.
    pub fn start(
        args: &crate::cli::RecordArgs,
    ) -> anyhow::Result<(Option<Recorder>, Option<Tap>, Arc<AtomicBool>)> {
        let recorder = RunRecorder::start(&RunRecordOptions {
            file: args.record.clone(),
            bag_dir: args.record_bag.clone(),
            node: DEFAULT_NODE.to_string(),
            particles_every_s: args.record_particles_every,
        })?;
        let tap = recorder.as_ref().map(RunRecorder::tap);
        Ok((recorder, tap, stop_on_signals()?))
    }

    /// Finishes the files and prints what they hold and what recording cost the solver thread.
    pub fn finish(
        recorder: Option<Recorder>,
        tap: Option<&Tap>,
        summary: &silo_dem::simulate::Summary,
    ) -> anyhow::Result<()> {
        if let Some(tap) = tap {
            let busy = tap.busy().as_secs_f64();
            println!(
                "recording: {:.3} ms on the solver thread, {:.5} % of its {:.1} s of steps",
                1e3 * busy,
                100.0 * busy / summary.wall_seconds.max(1e-9),
                summary.wall_seconds
            );
        }
        for (path, s) in recorder
            .map(Recorder::finish)
            .transpose()?
            .unwrap_or_default()
        {
            let messages: u64 = s.messages.iter().map(|m| m.1).sum();
            println!(
                "recorded {messages} messages in {} chunks, {} bytes ({}), into {} ({} dropped)",
                s.chunks,
                s.bytes,
                super::bytes_rate(s.bytes, summary.simulated_discharge_s),
                path.display(),
                s.dropped
            );
        }
        Ok(())
    }

    pub fn recover(input: &std::path::Path, out: Option<&std::path::Path>) -> anyhow::Result<()> {
        print!("{}", silo_dem::record::recover::recover(input, out)?);
        Ok(())
    }

    pub fn report(file: &std::path::Path, out: &std::path::Path) -> anyhow::Result<()> {
        let rec = report::read_recording(file)?;
        let files = report::write_report(&rec, out)?;
        print!("{}", report::describe(&rec));
        println!(
            "{} figures and {} ({} rows) in {}",
            files.figures.len(),
            files.csv.display(),
            files.rows,
            out.display()
        );
        Ok(())
    }
}

#[cfg(not(feature = "record"))]
mod disabled {
    use silo_dem::config::ParameterValue;
    use silo_dem::simulate::Run;
    use silo_dem::snapshot::Telemetry;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    #[derive(Clone)]
    pub struct Tap;
    pub struct Recorder;

    impl Tap {
        pub fn parameters(&self, _: f64, _: &silo_dem::config::Config) {}
        pub fn parameter_change(&self, _: f64, _: &[(String, ParameterValue)]) {}
        pub fn telemetry(&mut self, _: &Telemetry, _: &Run) {}
    }

    pub fn start(
        args: &crate::cli::RecordArgs,
    ) -> anyhow::Result<(Option<Recorder>, Option<Tap>, Arc<AtomicBool>)> {
        anyhow::ensure!(
            args.record.is_none() && args.record_bag.is_none(),
            "this silo-dem was built without the `record` feature"
        );
        Ok((None, None, silo_dem::interrupt::flag()))
    }

    pub fn finish(
        _: Option<Recorder>,
        _: Option<&Tap>,
        _: &silo_dem::simulate::Summary,
    ) -> anyhow::Result<()> {
        Ok(())
    }

    pub fn report(_: &std::path::Path, _: &std::path::Path) -> anyhow::Result<()> {
        anyhow::bail!("this silo-dem was built without the `record` feature")
    }

    pub fn recover(_: &std::path::Path, _: Option<&std::path::Path>) -> anyhow::Result<()> {
        anyhow::bail!("this silo-dem was built without the `record` feature")
    }
}

#[cfg(not(feature = "record"))]
pub use disabled::*;
#[cfg(feature = "record")]
pub use enabled::*;

/// The recording's size per simulated second of discharge; none after a discharge of 0 s
/// (a run stopped during the fill), where a rate would be a division by ~0.
#[cfg_attr(not(feature = "record"), allow(dead_code))]
fn bytes_rate(bytes: u64, discharge_s: f64) -> String {
    if discharge_s > 0.0 {
        format!(
            "{:.0} bytes per simulated second",
            bytes as f64 / discharge_s
        )
    } else {
        "no discharge simulated".to_string()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn no_rate_after_a_discharge_of_zero_seconds() {
        assert_eq!(super::bytes_rate(12958, 0.0), "no discharge simulated");
        assert_eq!(
            super::bytes_rate(1000, 0.5),
            "2000 bytes per simulated second"
        );
    }
}
