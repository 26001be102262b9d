//! The MPI communicator (feature `mpi`) through real `mpirun` jobs of 1, 2 and 3 ranks
//! (oversubscribed on a 2-core machine): `fluid-mpi-check` compares the split spectral solves
//! with the serial ones bit for bit on every rank, and the other operations with what they
//! must deliver. Needs Open MPI's `mpirun` (Debian: openmpi-bin, which `.ci/run` installs).
#![cfg(feature = "mpi")]

use std::process::Command;

#[test]
fn the_split_solves_over_mpi_give_the_serial_bits_on_one_two_and_three_ranks() {
    for ranks in 1..=3 {
        // Bounded: a broken collective would otherwise hang the test.
        let o = Command::new("timeout")
            .args(["120", "mpirun", "-np", &ranks.to_string()])
            .arg(env!("CARGO_BIN_EXE_fluid-mpi-check"))
            // Open MPI refuses root unless told, and more ranks than cores unless told.
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
            .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
            .output()
            .expect("mpirun: install Open MPI as .ci/run does (apt-get install libopenmpi-dev openmpi-bin)");
        let said = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(o.status.success(), "{ranks} ranks: {said}");
        assert!(
            said.contains(&format!(
                "{ranks} ranks: the split spectral solves equal the serial ones bit for bit"
            )),
            "{ranks} ranks: {said}"
        );
    }
}
