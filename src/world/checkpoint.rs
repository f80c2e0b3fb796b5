//! Checkpoints: the full state of a world in one file, and the state of a run stopped as
//! unstable kept for inspection.

use crate::error::{CheckpointError, StepError};

use super::{Pipeline, World};

/// Format 5: wall candidates listed compactly, by offsets per particle (format 4 kept four
/// slots per particle; format 3 kept a planar pair's spring as a vector; format 2 listed pairs
/// by second particle; format 1 had six wall-contact slots per particle).
const CHECKPOINT_FORMAT: u8 = 5;
const CHECKPOINT_MAGIC: &[u8; 8] = b"SILODEM5";

impl World {
    /// Writes the state of a run stopped as unstable to the failure directory, and names the
    /// file in the error.
    pub(super) fn keep_failed_state(&self, mut error: StepError) -> StepError {
        let Some(dir) = &self.settings.failure_checkpoint_dir else {
            return error;
        };
        let path = dir.join(format!("unstable-step-{}.ckpt", self.step_count));
        let saved = std::fs::create_dir_all(dir)
            .map_err(|e| e.to_string())
            .and_then(|()| self.save_checkpoint(&path).map_err(|e| e.to_string()));
        let note = match saved {
            Ok(()) => format!("; its state is saved in {}", path.display()),
            Err(e) => format!("; saving its state failed: {e}"),
        };
        if let StepError::NonFinite { checkpoint, .. }
        | StepError::ExcessiveOverlap { checkpoint, .. } = &mut error
        {
            *checkpoint = note;
        }
        error
    }

    /// Writes the full state (particles, walls, contact history, time) to `path`.
    pub fn save_checkpoint(&self, path: &std::path::Path) -> Result<(), CheckpointError> {
        let io = |source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let mut bytes = CHECKPOINT_MAGIC.to_vec();
        bincode::serialize_into(&mut bytes, self).map_err(|e| CheckpointError::Format {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        // Write then rename, so that a crash never leaves half a checkpoint under the name.
        let partial = path.with_extension("partial");
        std::fs::write(&partial, &bytes).map_err(io)?;
        std::fs::rename(&partial, path).map_err(io)
    }

    /// Restores a world saved by [`World::save_checkpoint`].
    pub fn load_checkpoint(
        path: &std::path::Path,
        threads: usize,
    ) -> Result<World, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let format = |message: String| CheckpointError::Format {
            path: path.display().to_string(),
            message,
        };
        if !bytes.starts_with(CHECKPOINT_MAGIC) {
            let version = bytes
                .strip_prefix(b"SILODEM")
                .and_then(|rest| rest.first())
                .filter(|digit| digit.is_ascii_digit());
            return Err(format(match version {
                Some(digit) => format!(
                    "written by another silo-dem (checkpoint format {}); this version reads format {CHECKPOINT_FORMAT}: rerun from the configuration",
                    *digit as char
                ),
                None => format!("missing {} header", String::from_utf8_lossy(CHECKPOINT_MAGIC)),
            }));
        }
        let mut world: World = bincode::deserialize(&bytes[CHECKPOINT_MAGIC.len()..])
            .map_err(|e| format(e.to_string()))?;
        world.pipeline = Pipeline::new(threads);
        Ok(world)
    }
}
