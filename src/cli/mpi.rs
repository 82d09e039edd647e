//! The MPI transport of a run over ranks (the `mpi` build): [`Comm`] over rsmpi's
//! world communicator, with variable-size messages as an exchange of counts
//! followed by the bytes.

use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Count;
use mpscast_pipeline::comm::Comm;

pub struct MpiComm {
    world: SimpleCommunicator,
}

// SAFETY: MPI is initialised with MPI_THREAD_SERIALIZED, and every call comes from
// the thread that runs the step (stages reduce and refresh outside their parallel
// loops), one at a time.
unsafe impl Send for MpiComm {}
unsafe impl Sync for MpiComm {}

/// MPI's universe, alive while the process uses MPI (dropping it finalises).
pub struct Mpi {
    pub universe: mpi::environment::Universe,
}

impl Mpi {
    /// Initialises MPI; None when the library refuses (already initialised).
    pub fn init() -> Option<Mpi> {
        let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Serialized)?;
        Some(Mpi { universe })
    }

    pub fn comm(&self) -> MpiComm {
        MpiComm {
            world: self.universe.world(),
        }
    }
}

fn count(n: usize) -> Count {
    Count::try_from(n).expect("a message under 2 GiB")
}

fn offsets(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let at = *acc;
            *acc += c;
            Some(at)
        })
        .collect()
}

fn split(buf: &[u8], counts: &[Count]) -> Vec<Vec<u8>> {
    let mut at = 0usize;
    counts
        .iter()
        .map(|&c| {
            let part = buf[at..at + c as usize].to_vec();
            at += c as usize;
            part
        })
        .collect()
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }
    fn size(&self) -> usize {
        self.world.size() as usize
    }
    fn all_gather(&self, mine: Vec<u8>) -> Vec<Vec<u8>> {
        let n = self.size();
        let mut counts = vec![0 as Count; n];
        self.world
            .all_gather_into(&count(mine.len()), &mut counts[..]);
        let displs = offsets(&counts);
        let total = counts.iter().map(|&c| c as usize).sum();
        // a byte more than is sent: two empty Vecs share one dangling address, and
        // MPI refuses a send buffer that is the receive buffer
        let (mut buf, mut mine) = (vec![0u8; total + 1], mine);
        let len = mine.len();
        mine.push(0);
        {
            let mut part = PartitionMut::new(&mut buf[..total], &counts[..], &displs[..]);
            self.world.all_gather_varcount_into(&mine[..len], &mut part);
        }
        split(&buf, &counts)
    }
    fn exchange(&self, to: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let n = self.size();
        assert_eq!(to.len(), n);
        let send_counts: Vec<Count> = to.iter().map(|m| count(m.len())).collect();
        let mut recv_counts = vec![0 as Count; n];
        self.world
            .all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let mut send: Vec<u8> = to.concat();
        let len = send.len();
        send.push(0);
        let (sd, rd) = (offsets(&send_counts), offsets(&recv_counts));
        let total = recv_counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![0u8; total + 1];
        {
            let sp = Partition::new(&send[..len], &send_counts[..], &sd[..]);
            let mut rp = PartitionMut::new(&mut buf[..total], &recv_counts[..], &rd[..]);
            self.world.all_to_all_varcount_into(&sp, &mut rp);
        }
        split(&buf, &recv_counts)
    }
}
