//! Ranks as threads of one process: the transport of the tests, which check that a
//! run split over ranks gives one rank's results without an MPI installation.

use std::sync::{Arc, Barrier, Mutex};

use super::Comm;

struct Mailbox {
    barrier: Barrier,
    /// `slots[from][to]`: the message on its way.
    slots: Mutex<Vec<Vec<Option<Vec<u8>>>>>,
}

/// One rank of a group made by [`ThreadComm::group`]; each rank is driven by its own
/// thread.
pub struct ThreadComm {
    rank: usize,
    size: usize,
    mail: Arc<Mailbox>,
}

impl ThreadComm {
    /// The `n` ranks of one group.
    pub fn group(n: usize) -> Vec<ThreadComm> {
        let mail = Arc::new(Mailbox {
            barrier: Barrier::new(n),
            slots: Mutex::new(vec![vec![None; n]; n]),
        });
        (0..n)
            .map(|rank| ThreadComm {
                rank,
                size: n,
                mail: mail.clone(),
            })
            .collect()
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn all_gather(&self, mine: Vec<u8>) -> Vec<Vec<u8>> {
        self.exchange(vec![mine; self.size])
    }
    fn exchange(&self, to: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        assert_eq!(to.len(), self.size);
        {
            let mut s = self.mail.slots.lock().expect("mailbox");
            for (b, m) in to.into_iter().enumerate() {
                s[self.rank][b] = Some(m);
            }
        }
        self.mail.barrier.wait();
        let got = {
            let mut s = self.mail.slots.lock().expect("mailbox");
            (0..self.size)
                .map(|a| s[a][self.rank].take().expect("sent"))
                .collect()
        };
        // nobody writes the next round's messages before all have read this one's
        self.mail.barrier.wait();
        got
    }
}
