//! A small map for collecting like terms: most sums have a handful of terms, where scanning a
//! list costs less than hashing, and a few have hundreds, where it does not.

use std::hash::Hash;

use rustc_hash::FxHashMap;

/// Distinct keys with a value each, in insertion order, searched linearly up to `linear` entries
/// and through a hash index beyond.
pub struct LinearMap<K, V> {
    entries: Vec<(K, V)>,
    index: Option<FxHashMap<K, usize>>,
    linear: usize,
}

impl<K: Copy + Eq + Hash, V> LinearMap<K, V> {
    /// An empty map with room for `capacity` entries that starts hashing past `linear` of them.
    pub fn with_capacity(linear: usize, capacity: usize) -> LinearMap<K, V> {
        LinearMap {
            entries: Vec::with_capacity(capacity),
            index: None,
            linear,
        }
    }

    /// The value of `key`, if it is in the map.
    pub fn get_mut(&mut self, key: K) -> Option<&mut V> {
        let i = match &self.index {
            Some(m) => m.get(&key).copied(),
            None => self.entries.iter().position(|e| e.0 == key),
        }?;
        Some(&mut self.entries[i].1)
    }

    /// Adds `key`, which must not be in the map yet, with `value`.
    pub fn insert_new(&mut self, key: K, value: V) {
        self.entries.push((key, value));
        match &mut self.index {
            Some(m) => {
                m.insert(key, self.entries.len() - 1);
            }
            None if self.entries.len() > self.linear => self.reindex(),
            None => {}
        }
    }

    /// Merges `value` into the value of `key` with `merge`, or inserts it for a new key; `None`
    /// if `merge` fails (an overflow, say), the map then holding whatever `merge` left.
    pub fn add(
        &mut self,
        key: K,
        value: V,
        merge: impl FnOnce(&mut V, V) -> Option<()>,
    ) -> Option<()> {
        match self.get_mut(key) {
            Some(old) => merge(old, value),
            None => {
                self.insert_new(key, value);
                Some(())
            }
        }
    }

    /// Changes every entry with `f`, keys included (they must stay distinct); `None` as soon as
    /// `f` fails.
    pub fn update_all(&mut self, mut f: impl FnMut(&mut (K, V)) -> Option<()>) -> Option<()> {
        let result = self.entries.iter_mut().try_for_each(&mut f);
        if self.index.is_some() {
            self.reindex();
        }
        result
    }

    /// The entries, in the order their keys were first added.
    pub fn entries(&self) -> &[(K, V)] {
        &self.entries
    }

    /// The entries, in the order their keys were first added.
    pub fn into_entries(self) -> Vec<(K, V)> {
        self.entries
    }

    /// Removes every entry, keeping the room.
    pub fn clear(&mut self) {
        self.entries.clear();
        self.index = None;
    }

    fn reindex(&mut self) {
        // Room for every entry the map was made for, so that it is not rehashed on the way.
        let room = self.entries.capacity();
        let index = self
            .index
            .get_or_insert_with(|| FxHashMap::with_capacity_and_hasher(room, Default::default()));
        index.clear();
        index.extend(self.entries.iter().enumerate().map(|(i, e)| (e.0, i)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_collects_as_a_hash_map_does_on_both_sides_of_the_switch() {
        for linear in [0, 3, 1000] {
            let mut map = LinearMap::with_capacity(linear, 0);
            let mut reference: FxHashMap<u32, i64> = FxHashMap::default();
            for i in 0..500u32 {
                let key = (i * 7919) % 61;
                map.add(key, i64::from(i), |acc, v| {
                    *acc += v;
                    Some(())
                });
                *reference.entry(key).or_default() += i64::from(i);
            }
            assert_eq!(map.entries().len(), reference.len());
            for &(k, v) in map.entries() {
                assert_eq!(reference[&k], v, "linear {linear}");
            }
            map.update_all(|e| {
                e.0 += 1000;
                Some(())
            });
            map.add(1000, 1, |acc, v| {
                *acc += v;
                Some(())
            });
            assert_eq!(map.entries().len(), reference.len(), "linear {linear}");
            assert_eq!(
                map.entries()[0],
                (1000, reference[&0] + 1),
                "linear {linear}"
            );
        }
    }
}
