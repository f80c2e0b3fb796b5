//! `silo-dem` as one process or as the ranks of `mpirun`, for the tests over MPI ranks.

use std::process::Command;

/// `mpirun -np ranks` as root and with more ranks than cores, as CI runs it.
pub fn mpirun(ranks: usize) -> Command {
    let mut command = Command::new("mpirun");
    command.args([
        "--allow-run-as-root",
        "--oversubscribe",
        "-np",
        &ranks.to_string(),
    ]);
    command
}

/// The built `silo-dem`, as one process (`ranks` None) or under `mpirun -np ranks`.
pub fn silo_dem_command(ranks: Option<usize>) -> Command {
    let binary = env!("CARGO_BIN_EXE_silo-dem");
    match ranks {
        None => Command::new(binary),
        Some(np) => {
            let mut command = mpirun(np);
            command.arg(binary);
            command
        }
    }
}
