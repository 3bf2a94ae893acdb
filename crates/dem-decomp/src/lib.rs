//! Static domain decomposition of a bonded sample, for runs spread over ranks
//! (processes under MPI, or threads standing in for them).
//!
//! Bonds are permanent, so the cut is made once: the elements, already in Morton
//! order (`dem-geometry` packs them so), are split into contiguous ranges, one per
//! rank ([`Partition`]). A rank integrates the elements it owns and evaluates every
//! bond that touches one of them; a bond cut by the partition is evaluated on both
//! sides, so that only positions and orientations travel, forward, once per step
//! ([`Halo`]), and no force travels back.
//!
//! **Bitwise the serial run.** Each element's loads are a sum whose order the
//! serial load pass fixes (`dem_bonds::BeamBonds::element_loads`: bonds in
//! segments that start at elements a multiple of 128 apart; in a segment, the end-2 and end-1 loads in
//! bond order; then the deferred far ends in bond order). The partition cuts only
//! where a serial segment starts, and [`Subdomain::segment_plan`] gives the rank's
//! load pass the serial segments of its own bonds plus one segment per side for the
//! bonds it evaluates for a neighbour. Every owned element then receives the same
//! terms in the same order as in the serial pass, whatever the rank count. Sums
//! over elements or bonds (energies, the virial) become ordered folds of per-rank
//! partials ([`Transport::all_gather`]), never a floating-point reduction whose
//! order the transport picks.
//!
//! **Transports.** [`Transport`] is the little a step needs: a neighbour exchange
//! and a gather. [`Serial`] is one rank; [`Emulated`] runs `P` ranks as threads of
//! one process over channels, so that `cargo test` covers the distributed path on
//! any machine; `Mpi` (cargo feature `mpi`, off by default) is a process of an
//! `mpirun`.
//!
//! Written by hand: the decomposition is a few hundred lines over the bond list,
//! and what it must preserve (the serial summation order of `dem-bonds`) is ours;
//! the general partitioners (METIS, Zoltan) optimise a cut this one does not need
//! (Morton ranges cut 2.8 % of the main job's 125 799 bonds at two ranks, 9.3 % at
//! eight: `dem check --ranks`).

#![warn(missing_docs)]

#[cfg(feature = "mpi")]
mod mpi;
mod partition;
mod subdomain;
mod transport;

#[cfg(feature = "mpi")]
pub use crate::mpi::Mpi;
pub use partition::Partition;
pub use subdomain::{Halo, Subdomain};
pub use transport::{Emulated, Serial, Transport};

/// The number of ranks an MPI launcher (`mpirun`, `mpiexec`, `srun --mpi`) started
/// this process as one of, read from the variables OpenMPI (`OMPI_COMM_WORLD_SIZE`)
/// and the PMI of MPICH and Slurm (`PMI_SIZE`) set; `None` without a launcher.
/// It needs no MPI library: a program built without MPI asks it so as to refuse
/// to run as that many copies that know nothing of each other.
pub fn launcher_size() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.trim().parse().ok())
}

/// What building a decomposition can refuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecompError {
    /// More ranks than places to cut.
    #[error(
        "{ranks} ranks asked for, but the sample's load pass has {segments} segments (about 8192 bonds each) and a rank owns whole segments: at most {segments} ranks"
    )]
    TooManyRanks {
        /// Ranks asked for.
        ranks: usize,
        /// Segments of the serial load pass.
        segments: usize,
    },
    /// No ranks.
    #[error("a partition needs at least one rank")]
    NoRanks,
    /// The range starts are not ascending from 0 to the element count.
    #[error(
        "range starts must rise strictly from 0 and stay below the element count {elements}: {detail}"
    )]
    BadStarts {
        /// Element count.
        elements: usize,
        /// What is wrong.
        detail: String,
    },
    /// A rank's range does not start where a serial segment does.
    #[error(
        "rank {rank}'s range starts at element {element}, where no segment of the serial load pass starts: its loads could not be summed in the serial order"
    )]
    NotOnSegment {
        /// The rank.
        rank: usize,
        /// Its first element.
        element: u32,
    },
    /// A bond names an element the partition does not have.
    #[error("bond {bond} names element {element}, beyond the partition's {elements} elements")]
    BondOutOfRange {
        /// Which bond.
        bond: usize,
        /// The element it names.
        element: u32,
        /// Elements in the partition.
        elements: usize,
    },
    /// The bonds are not sorted by end 1 (as `dem-geometry` makes them), so the
    /// serial load pass runs them as one segment and cannot be cut.
    #[error("bond {bond} has end 1 before bond {previous}'s: the bonds must be sorted by end 1")]
    Unsorted {
        /// The bond out of order.
        bond: usize,
        /// The bond before it.
        previous: usize,
    },
    /// A rank index beyond the partition.
    #[error("rank {rank} asked for, of {ranks}")]
    NoSuchRank {
        /// Rank asked for.
        rank: usize,
        /// Ranks in the partition.
        ranks: usize,
    },
}

/// What a transport can report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransportError {
    /// A rank left (its end of the channel closed) while this one waited for it.
    #[error("rank {peer} is gone (rank {rank} was waiting for it)")]
    PeerGone {
        /// This rank.
        rank: usize,
        /// The rank that left.
        peer: usize,
    },
    /// A message of the wrong length: the ranks disagree about the halo.
    #[error("rank {rank} expected {expected} values from rank {peer}, got {got}")]
    Length {
        /// This rank.
        rank: usize,
        /// The sender.
        peer: usize,
        /// Values expected.
        expected: usize,
        /// Values received.
        got: usize,
    },
    /// A rank index beyond the world.
    #[error("rank {rank} addressed rank {peer}, of {size}")]
    NoSuchRank {
        /// This rank.
        rank: usize,
        /// The rank addressed.
        peer: usize,
        /// Ranks in the world.
        size: usize,
    },
}
