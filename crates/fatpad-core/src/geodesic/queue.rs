//! The front of the window propagation: [`BucketQueue`], a monotone priority queue of
//! events by distance (the module documentation of `geodesic.rs` says why buckets).

use super::*;

/// Number of buckets of the [`BucketQueue`] ring.
const RING: usize = 1024;

/// A monotone priority queue for the front of the propagation: a ring of
/// [`RING`] buckets of fixed width (a fraction of the mean edge length) over the
/// keys ahead of the last popped one, unordered until the queue reaches them;
/// the current bucket is then sorted and drained in key order, and keys pushed
/// into it are inserted in place, so events leave in exact key order. Keys below
/// the current bucket (round-off: a child window a few ulps nearer than its
/// parent) are raised into it, which changes nothing but the order of near-ties;
/// keys beyond the ring wait in an overflow list.
///
/// Each entry is moved about twice (into its bucket, then sorted), where a radix
/// heap on the key bits moved it ~7 times. Entries are 16-byte `(key bits,
/// slot)` pairs; the events stay in `slots`, written once at push and read once
/// at pop, and freed slots are reused last-in first-out so that the slots in use
/// stay few (about the queue size) and warm in cache.
#[derive(Debug)]
pub(super) struct BucketQueue {
    /// 1 / bucket width.
    scale: f64,
    /// Absolute index of the current bucket.
    cur: u64,
    /// The current bucket, sorted by decreasing key: pop from the end.
    front: Vec<(u64, u32)>,
    ring: Vec<Vec<(u64, u32)>>,
    /// Entries in `ring`.
    in_ring: usize,
    overflow: Vec<(u64, u64, u32)>,
    /// Smallest absolute bucket index in `overflow`.
    overflow_min: u64,
    slots: Vec<Event>,
    free: Vec<u32>,
}

impl BucketQueue {
    pub(super) fn new(width: f64) -> Self {
        let width = if width > 0.0 && width.is_finite() { width } else { 1.0 };
        Self {
            scale: 1.0 / width,
            cur: 0,
            front: Vec::with_capacity(64),
            ring: (0..RING).map(|_| Vec::new()).collect(),
            in_ring: 0,
            overflow: Vec::new(),
            overflow_min: u64::MAX,
            slots: Vec::with_capacity(1024),
            free: Vec::with_capacity(1024),
        }
    }

    /// Absolute bucket index of a key (bits of a non-negative `f64`).
    #[inline]
    pub(super) fn index(&self, key: f64) -> u64 {
        // Saturating float-to-int conversion; NaN gives 0.
        (key * self.scale) as u64
    }

    #[inline]
    pub(super) fn push(&mut self, ev: Event) -> u32 {
        let key = if ev.key >= 0.0 { ev.key } else { 0.0 };
        let slot = match self.free.pop() {
            Some(slot) => {
                self.slots[slot as usize] = ev;
                slot
            }
            None => {
                self.slots.push(ev);
                (self.slots.len() - 1) as u32
            }
        };
        let bits = key.to_bits();
        let idx = self.index(key);
        if idx <= self.cur {
            // Into the sorted current bucket (a raised key goes last: popped next).
            let at = self.front.partition_point(|e| e.0 > bits);
            self.front.insert(at, (bits, slot));
        } else if idx < self.cur + RING as u64 {
            self.ring[(idx % RING as u64) as usize].push((bits, slot));
            self.in_ring += 1;
        } else {
            self.overflow.push((idx, bits, slot));
            self.overflow_min = self.overflow_min.min(idx);
        }
        slot
    }

    /// The event in `slot`, which must not have been popped.
    #[inline]
    pub(super) fn event_mut(&mut self, slot: u32) -> &mut Event {
        &mut self.slots[slot as usize]
    }

    #[inline]
    pub(super) fn pop(&mut self) -> Option<Event> {
        if self.front.is_empty() && !self.advance() {
            return None;
        }
        let (_, slot) = self.front.pop()?;
        self.free.push(slot);
        Some(self.slots[slot as usize])
    }

    /// Moves to the next non-empty bucket and sorts it into `front`; false when
    /// the queue is empty.
    pub(super) fn advance(&mut self) -> bool {
        loop {
            if self.in_ring == 0 {
                if self.overflow.is_empty() {
                    return false;
                }
                // Jump to the overflow's first bucket.
                self.cur = self.overflow_min - 1;
            }
            self.cur += 1;
            if self.overflow_min < self.cur + RING as u64 {
                self.pull_overflow();
            }
            let b = (self.cur % RING as u64) as usize;
            if !self.ring[b].is_empty() {
                std::mem::swap(&mut self.front, &mut self.ring[b]);
                self.in_ring -= self.front.len();
                self.front.sort_unstable_by_key(|e| std::cmp::Reverse(e.0));
                return true;
            }
        }
    }

    /// Moves the overflow entries that now fall within the ring into it.
    #[cold]
    pub(super) fn pull_overflow(&mut self) {
        let end = self.cur + RING as u64;
        let mut min = u64::MAX;
        let mut i = 0;
        while i < self.overflow.len() {
            let (idx, bits, slot) = self.overflow[i];
            if idx < end {
                let idx = idx.max(self.cur);
                self.ring[(idx % RING as u64) as usize].push((bits, slot));
                self.in_ring += 1;
                self.overflow.swap_remove(i);
            } else {
                min = min.min(idx);
                i += 1;
            }
        }
        self.overflow_min = min;
    }
}
