//! The `ColliderHandle -> granule index` table.

use crate::rapier::geometry::ColliderHandle;

/// A dense `ColliderHandle -> granule index` table, indexed by the handle's arena slot and
/// checked against its generation (no hashing in per-step loops).
#[derive(Debug, Clone, Default)]
pub(crate) struct HandleIndex {
    slots: Vec<(u32, u32)>,
}

/// The empty slot (and the gather's "not a granule").
pub(crate) const NONE: u32 = u32::MAX;

impl HandleIndex {
    pub(crate) fn get(&self, handle: ColliderHandle) -> Option<usize> {
        let (slot, generation) = handle.into_raw_parts();
        match self.slots.get(slot as usize) {
            Some(&(g, i)) if i != NONE && g == generation => Some(i as usize),
            _ => None,
        }
    }

    pub(crate) fn insert(&mut self, handle: ColliderHandle, index: usize) {
        let (slot, generation) = handle.into_raw_parts();
        let slot = slot as usize;
        if self.slots.len() <= slot {
            self.slots.resize(slot + 1, (0, NONE));
        }
        self.slots[slot] = (generation, index as u32);
    }

    pub(crate) fn rebuild(&mut self, handles: &[ColliderHandle]) {
        self.slots.iter_mut().for_each(|s| *s = (0, NONE));
        for (i, &h) in handles.iter().enumerate() {
            self.insert(h, i);
        }
    }
}
