//! Integer voxel keys for the point clouds the server and the simulator accumulate (the terrain
//! analysis' down-sampled cloud, the server's scan map, the local planner's obstacle voxels): a
//! floor that needs no libm call, a packed 64-bit key, and a fixed hasher for it.
//!
//! Why not `f64::floor` and SipHash: on the baseline x86-64 target `floor` is a library call, and a
//! registered scan is ~28,000 points folded in at 5 Hz; the default hasher is built to resist keys
//! an adversary chooses, and voxel indices are not chosen by anyone. Both were a fifth of an
//! evaluation episode's time.
//!
//! ```
//! use embodied_nav_mcp::geometry::voxel::{VoxelMap, floor_i64, pack_voxel_key};
//! assert_eq!(floor_i64(-0.5), -1);
//! assert_eq!(floor_i64(2.0), 2);
//! let mut map: VoxelMap<u32> = VoxelMap::default();
//! map.insert(pack_voxel_key(-3, 4, 0).unwrap(), 7);
//! assert_eq!(map.get(&pack_voxel_key(-3, 4, 0).unwrap()), Some(&7));
//! assert!(pack_voxel_key(1 << 21, 0, 0).is_none());
//! ```

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

/// `x.floor() as i64`, exactly (NaN gives 0, out-of-range values saturate), without the libm call
/// `f64::floor` compiles to where SSE4.1 is not assumed.
#[inline]
pub fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Bits per axis of a packed key: +-2^20 voxels per axis (+-52 km at 0.05 m).
pub const KEY_BITS: u32 = 21;
const KEY_OFFSET: i64 = 1 << (KEY_BITS - 1);

/// Pack three voxel indices into one key, or `None` when an index is out of the packed range.
#[inline]
pub fn pack_voxel_key(i: i64, j: i64, k: i64) -> Option<u64> {
    let range = 0..(1i64 << KEY_BITS);
    let (a, b, c) = (i + KEY_OFFSET, j + KEY_OFFSET, k + KEY_OFFSET);
    (range.contains(&a) && range.contains(&b) && range.contains(&c))
        .then_some(((a as u64) << (2 * KEY_BITS)) | ((b as u64) << KEY_BITS) | c as u64)
}

/// Pack two column indices into one key (`i32` each, so every pair is representable).
#[inline]
pub fn pack_cell_key(i: i32, j: i32) -> u64 {
    (u64::from(i as u32) << 32) | u64::from(j as u32)
}

/// A fast, fixed hash of a packed key (the splitmix64 finaliser): deterministic, so iteration order
/// does not change from run to run, and far cheaper than SipHash.
#[derive(Default, Clone, Copy)]
pub struct VoxelKeyHasher(u64);

impl Hasher for VoxelKeyHasher {
    fn finish(&self) -> u64 {
        let mut z = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn write(&mut self, bytes: &[u8]) {
        // Only `u64` keys are hashed here; other writes still mix every byte in.
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(b);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = v;
    }
}

/// A small direct-mapped cache in front of a [`VoxelMap`]: the slot of each recently looked-up key,
/// one entry per hashed index (a newer key evicts an older one). A robot's consecutive sweeps hit
/// mostly the same voxels, and this table fits in cache where the map does not, so most lookups
/// never touch the map. It holds only what the owner put there: the owner must [`RecentSlots::clear`]
/// it whenever a key's value in the map changes.
#[derive(Debug, Clone)]
pub struct RecentSlots {
    /// (key, slot) side by side: a hit reads one cache line.
    entries: Vec<(u64, u32)>,
    mask: usize,
}

/// No packed key is `u64::MAX` (a packed voxel key has 63 bits), so it marks an empty entry.
const EMPTY: u64 = u64::MAX;

impl RecentSlots {
    /// A cache of `2^bits` entries.
    pub fn new(bits: u32) -> Self {
        let n = 1usize << bits;
        RecentSlots {
            entries: vec![(EMPTY, 0); n],
            mask: n - 1,
        }
    }

    #[inline]
    fn index(&self, key: u64) -> usize {
        let mut h = VoxelKeyHasher::default();
        h.write_u64(key);
        h.finish() as usize & self.mask
    }

    /// The slot last put for `key`, if it is still held.
    #[inline]
    pub fn get(&self, key: u64) -> Option<u32> {
        let (k, slot) = self.entries[self.index(key)];
        (key != EMPTY && k == key).then_some(slot)
    }

    #[inline]
    pub fn put(&mut self, key: u64, slot: u32) {
        let i = self.index(key);
        self.entries[i] = (key, slot);
    }

    pub fn clear(&mut self) {
        self.entries.iter_mut().for_each(|e| e.0 = EMPTY);
    }
}

/// A hash map keyed by a packed voxel or cell key.
pub type VoxelMap<V> = HashMap<u64, V, BuildHasherDefault<VoxelKeyHasher>>;
/// A hash set of packed voxel or cell keys.
pub type VoxelSet = HashSet<u64, BuildHasherDefault<VoxelKeyHasher>>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_matches_the_library_floor() {
        let xs = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1.0 - 1e-12,
            123.999_999,
            -123.000_001,
            4.5e15,
            -4.5e15,
            1e30,
            -1e30,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        for x in xs {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
        for k in -20_000..20_000 {
            let x = k as f64 * 0.013_7 / 0.05;
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn packed_keys_are_distinct_and_bounded() {
        let mut seen = VoxelSet::default();
        for i in -3..=3 {
            for j in -3..=3 {
                for k in -3..=3 {
                    assert!(seen.insert(pack_voxel_key(i, j, k).unwrap()));
                }
            }
        }
        let lim = 1i64 << (KEY_BITS - 1);
        assert!(pack_voxel_key(lim - 1, -lim, 0).is_some());
        assert!(pack_voxel_key(lim, 0, 0).is_none());
        assert!(pack_voxel_key(0, -lim - 1, 0).is_none());
        assert_ne!(pack_cell_key(-1, 0), pack_cell_key(0, -1));
        assert_ne!(pack_cell_key(i32::MIN, 1), pack_cell_key(1, i32::MIN));
    }

    #[test]
    fn recent_slots_hold_the_newest_key_per_entry() {
        let mut recent = RecentSlots::new(4);
        let keys: Vec<u64> = (0..64)
            .map(|i| pack_voxel_key(i, -i, 2 * i).unwrap())
            .collect();
        for (slot, &k) in keys.iter().enumerate() {
            recent.put(k, slot as u32);
            assert_eq!(recent.get(k), Some(slot as u32));
        }
        // Whatever is still held maps to its own slot; 64 keys in 16 entries evict most.
        let held: Vec<usize> = (0..64).filter(|&s| recent.get(keys[s]).is_some()).collect();
        assert!(!held.is_empty() && held.len() <= 16);
        assert!(held.iter().all(|&s| recent.get(keys[s]) == Some(s as u32)));
        recent.clear();
        assert!(keys.iter().all(|&k| recent.get(k).is_none()));
        assert_eq!(recent.get(u64::MAX), None);
    }
}
