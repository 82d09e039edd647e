//! Which ranks this process runs with: under an MPI launcher (mpirun, srun) in the
//! `mpi` build, its rank of the launched group; otherwise it is alone, or splits
//! its run over threads (`run --split N`).

use std::sync::Arc;

use mpscast_pipeline::comm::Comm;

use super::run::Spread;

/// The MPI world of this process, kept alive (finalised when dropped) while the
/// command runs.
pub struct World {
    #[cfg(feature = "mpi")]
    _mpi: super::mpi::Mpi,
    comm: Arc<dyn Comm>,
}

/// Whether a launcher started this process as one of a group: the variables that
/// OpenMPI, MPICH (Hydra), PMIx and Slurm set.
fn launched() -> bool {
    [
        "OMPI_COMM_WORLD_SIZE",
        "PMI_SIZE",
        "PMIX_RANK",
        "MPI_LOCALNRANKS",
    ]
    .iter()
    .any(|v| std::env::var_os(v).is_some())
}

/// The launched group, when there is one and this build speaks MPI.
pub fn world() -> Option<World> {
    if !launched() {
        return None;
    }
    #[cfg(feature = "mpi")]
    {
        let mpi = super::mpi::Mpi::init()?;
        let comm: Arc<dyn Comm> = Arc::new(mpi.comm());
        Some(World { _mpi: mpi, comm })
    }
    #[cfg(not(feature = "mpi"))]
    {
        tracing::warn!(
            "started by an MPI launcher, but this build has no MPI (build with --features mpi): each process runs the whole case alone"
        );
        None
    }
}

/// How a command spreads its run: over the launched group, else over `split`
/// threads.
pub fn spread(split: usize, world: &Option<World>) -> Spread {
    match world {
        Some(w) if w.comm.size() > 1 => {
            if split > 1 {
                tracing::warn!("--split {split} is ignored: the run goes over the MPI ranks it was launched with");
            }
            Spread::Comm(w.comm.clone())
        }
        _ if split == 1 => Spread::One,
        _ => Spread::Threads(split),
    }
}
