//! How ranks talk: the halo exchange and the gathers of ordered reductions.

use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, Sender, channel};

use crate::TransportError;

/// The communication a distributed step needs. Every rank calls each method in
/// the same order (as MPI collectives are called), with matching lists.
pub trait Transport {
    /// This rank, `0..size()`.
    fn rank(&self) -> usize;

    /// How many ranks.
    fn size(&self) -> usize;

    /// Sends each `(rank, values)` of `sends` and fills each `(rank, buffer)` of
    /// `recvs` with what that rank sent here (of the buffer's length exactly).
    fn exchange(
        &mut self,
        sends: &[(usize, &[f64])],
        recvs: &mut [(usize, &mut [f64])],
    ) -> Result<(), TransportError>;

    /// Every rank's `local`, in rank order, on every rank: a sum over ranks is then
    /// an ordered fold, the same bits on every rank and for every rank count that
    /// keeps the partials.
    fn all_gather(&mut self, local: &[f64]) -> Result<Vec<Vec<f64>>, TransportError>;
}

/// Copies the message `v` from `peer` into `buf`, which must be of its length.
fn receive_into(
    rank: usize,
    peer: usize,
    buf: &mut [f64],
    v: &[f64],
) -> Result<(), TransportError> {
    if v.len() != buf.len() {
        return Err(TransportError::Length {
            rank,
            peer,
            expected: buf.len(),
            got: v.len(),
        });
    }
    buf.copy_from_slice(v);
    Ok(())
}

/// One rank: the serial run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Serial;

impl Transport for Serial {
    fn rank(&self) -> usize {
        0
    }

    fn size(&self) -> usize {
        1
    }

    fn exchange(
        &mut self,
        sends: &[(usize, &[f64])],
        recvs: &mut [(usize, &mut [f64])],
    ) -> Result<(), TransportError> {
        let no_such = |peer| TransportError::NoSuchRank {
            rank: 0,
            peer,
            size: 1,
        };
        if let Some(&(peer, _)) = sends.iter().find(|s| s.0 != 0) {
            return Err(no_such(peer));
        }
        let mut sent = sends.iter().map(|s| s.1);
        for (peer, buf) in recvs.iter_mut() {
            if *peer != 0 {
                return Err(no_such(*peer));
            }
            let v = sent
                .next()
                .ok_or(TransportError::PeerGone { rank: 0, peer: 0 })?;
            receive_into(0, 0, buf, v)?;
        }
        Ok(())
    }

    fn all_gather(&mut self, local: &[f64]) -> Result<Vec<Vec<f64>>, TransportError> {
        Ok(vec![local.to_vec()])
    }
}

/// A message between emulated ranks: its sender and its values.
type Message = (usize, Vec<f64>);

/// One of `P` ranks in one process, talking over channels: what the tests and a
/// machine without MPI run the distributed path on. Messages from one rank to
/// another arrive in the order sent, and each rank takes them by sender.
#[derive(Debug)]
pub struct Emulated {
    rank: usize,
    /// A sender to every other rank's inbox (none to its own, so that a rank
    /// whose peers have all left sees its inbox close instead of waiting).
    peers: Vec<Option<Sender<Message>>>,
    inbox: Receiver<Message>,
    /// Arrived but not yet taken, by sender.
    pending: Vec<VecDeque<Vec<f64>>>,
}

impl Emulated {
    /// The ranks of a world of `size`, to be moved one to each thread.
    pub fn world(size: usize) -> Vec<Emulated> {
        let (senders, inboxes): (Vec<_>, Vec<_>) = (0..size).map(|_| channel()).unzip();
        inboxes
            .into_iter()
            .enumerate()
            .map(|(rank, inbox)| Emulated {
                rank,
                peers: (0..size)
                    .map(|r| (r != rank).then(|| senders[r].clone()))
                    .collect(),
                inbox,
                pending: vec![VecDeque::new(); size],
            })
            .collect()
    }

    fn check(&self, peer: usize) -> Result<(), TransportError> {
        if peer < self.peers.len() {
            Ok(())
        } else {
            Err(TransportError::NoSuchRank {
                rank: self.rank,
                peer,
                size: self.peers.len(),
            })
        }
    }

    fn send(&mut self, peer: usize, values: Vec<f64>) -> Result<(), TransportError> {
        self.check(peer)?;
        if peer == self.rank {
            self.pending[peer].push_back(values);
            return Ok(());
        }
        self.peers[peer]
            .as_ref()
            .expect("a sender to every other rank")
            .send((self.rank, values))
            .map_err(|_| TransportError::PeerGone {
                rank: self.rank,
                peer,
            })
    }

    fn take(&mut self, peer: usize) -> Result<Vec<f64>, TransportError> {
        self.check(peer)?;
        loop {
            if let Some(v) = self.pending[peer].pop_front() {
                return Ok(v);
            }
            let (from, v) = self.inbox.recv().map_err(|_| TransportError::PeerGone {
                rank: self.rank,
                peer,
            })?;
            self.pending[from].push_back(v);
        }
    }
}

impl Transport for Emulated {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.peers.len()
    }

    fn exchange(
        &mut self,
        sends: &[(usize, &[f64])],
        recvs: &mut [(usize, &mut [f64])],
    ) -> Result<(), TransportError> {
        for &(peer, values) in sends {
            self.send(peer, values.to_vec())?;
        }
        for (peer, buf) in recvs.iter_mut() {
            let v = self.take(*peer)?;
            receive_into(self.rank, *peer, buf, &v)?;
        }
        Ok(())
    }

    fn all_gather(&mut self, local: &[f64]) -> Result<Vec<Vec<f64>>, TransportError> {
        for peer in 0..self.size() {
            self.send(peer, local.to_vec())?;
        }
        (0..self.size()).map(|peer| self.take(peer)).collect()
    }
}

/// A borrowed transport is one: a field or stage can hold `&mut` the world's.
impl<T: Transport + ?Sized> Transport for &mut T {
    fn rank(&self) -> usize {
        (**self).rank()
    }

    fn size(&self) -> usize {
        (**self).size()
    }

    fn exchange(
        &mut self,
        sends: &[(usize, &[f64])],
        recvs: &mut [(usize, &mut [f64])],
    ) -> Result<(), TransportError> {
        (**self).exchange(sends, recvs)
    }

    fn all_gather(&mut self, local: &[f64]) -> Result<Vec<Vec<f64>>, TransportError> {
        (**self).all_gather(local)
    }
}
