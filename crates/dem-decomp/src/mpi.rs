//! The MPI transport (feature `mpi`): rsmpi over the system's MPI.

use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, request::WaitGuard};

use crate::{Transport, TransportError};

/// This process's rank of `MPI_COMM_WORLD`. Holds the MPI environment: MPI is
/// finalised when it is dropped, and initialised once per process.
pub struct Mpi {
    world: SimpleCommunicator,
    // Dropped last: MPI_Finalize after every use of the communicator.
    _universe: Universe,
}

impl Mpi {
    /// Initialises MPI; `None` when it already was in this process. Asks for
    /// `MPI_THREAD_FUNNELED`: the thread that initialised MPI makes every MPI
    /// call, and the other threads (rayon's) compute only.
    pub fn init() -> Option<Mpi> {
        let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Funneled)?;
        Some(Mpi {
            world: universe.world(),
            _universe: universe,
        })
    }

    /// Whether this process was started by an MPI launcher (`mpirun`, `mpiexec`,
    /// `srun`): OpenMPI, MPICH and PMIx set these variables. A program then
    /// initialises MPI; without them it runs as one process and never touches it.
    pub fn launched() -> bool {
        ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
            .iter()
            .any(|v| std::env::var_os(v).is_some())
    }

    /// Ends every rank of the world with `code`: what a rank that failed does,
    /// so that the others do not wait for it forever.
    pub fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    fn peer(&self, peer: usize) -> Result<i32, TransportError> {
        match i32::try_from(peer) {
            Ok(p) if (p as usize) < self.size() => Ok(p),
            _ => Err(TransportError::NoSuchRank {
                rank: self.rank(),
                peer,
                size: self.size(),
            }),
        }
    }
}

impl Transport for Mpi {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    /// Non-blocking sends, then blocking receives from each listed peer: no
    /// ordering between peers can deadlock.
    fn exchange(
        &mut self,
        sends: &[(usize, &[f64])],
        recvs: &mut [(usize, &mut [f64])],
    ) -> Result<(), TransportError> {
        let to: Vec<i32> = sends
            .iter()
            .map(|s| self.peer(s.0))
            .collect::<Result<_, _>>()?;
        let from: Vec<i32> = recvs
            .iter()
            .map(|r| self.peer(r.0))
            .collect::<Result<_, _>>()?;
        let world = &self.world;
        let rank = self.rank();
        mpi::request::scope(|scope| {
            let _sent: Vec<WaitGuard<'_, [f64], _>> = sends
                .iter()
                .zip(&to)
                .map(|((_, values), &p)| {
                    WaitGuard::from(world.process_at_rank(p).immediate_send(scope, *values))
                })
                .collect();
            for ((_, buf), &p) in recvs.iter_mut().zip(&from) {
                let (msg, status) = world.process_at_rank(p).matched_probe();
                let got = status.count(f64::equivalent_datatype()) as usize;
                if got != buf.len() {
                    return Err(TransportError::Length {
                        rank,
                        peer: p as usize,
                        expected: buf.len(),
                        got,
                    });
                }
                msg.matched_receive_into(&mut buf[..]);
            }
            Ok(())
        })
    }

    fn all_gather(&mut self, local: &[f64]) -> Result<Vec<Vec<f64>>, TransportError> {
        let n = self.size();
        let mine = local.len() as Count;
        let mut counts = vec![0 as Count; n];
        self.world.all_gather_into(&mine, &mut counts[..]);
        let displs: Vec<Count> = counts
            .iter()
            .scan(0, |at, &c| {
                let d = *at;
                *at += c;
                Some(d)
            })
            .collect();
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut all = vec![0.0; total];
        {
            let mut part = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
            self.world.all_gather_varcount_into(local, &mut part);
        }
        Ok(counts
            .iter()
            .zip(&displs)
            .map(|(&c, &d)| all[d as usize..(d + c) as usize].to_vec())
            .collect())
    }
}
