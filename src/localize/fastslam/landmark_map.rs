//! A persistent (copy-on-write) map from landmark id to its 2x2 EKF, shared between particles.
//!
//! A 16-way trie of reference-counted nodes: cloning a map is one pointer copy, so resampling
//! copies no landmarks; changing one landmark copies only the shared nodes on its path (one per
//! 4 bits of the largest id, 4 for ids below 65,536) and changes in place those the map holds
//! alone, so an update costs the same with 10 or 10,000 landmarks. Particles that descend from one parent share every landmark neither has changed
//! since (Montemerlo et al.'s log(N) tree, with ids as keys).

use nalgebra::{Matrix2, Vector2};
use std::sync::Arc;

/// One landmark's estimate in one particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkEstimate {
    pub mean: Vector2<f64>,
    pub covariance: Matrix2<f64>,
    /// How many observations have updated it (the first one included).
    pub observations: u32,
}

const BITS: u32 = 4;
const FAN: usize = 1 << BITS;

#[derive(Debug, Clone)]
enum Node {
    Branch([Option<Arc<Node>>; FAN]),
    Leaf(LandmarkEstimate),
}

/// The landmarks of one particle. `Clone` is O(1).
#[derive(Debug, Clone, Default)]
pub struct LandmarkMap {
    root: Option<Arc<Node>>,
    /// Trie levels below the root: ids up to `16^levels - 1` fit.
    levels: u32,
    len: usize,
}

impl LandmarkMap {
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn capacity(levels: u32) -> u64 {
        1u64 << (BITS * levels)
    }

    fn digit(id: u32, level: u32) -> usize {
        ((id as u64 >> (BITS * level)) as usize) & (FAN - 1)
    }

    pub fn get(&self, id: u32) -> Option<&LandmarkEstimate> {
        if id as u64 >= Self::capacity(self.levels) {
            return None;
        }
        let mut node = self.root.as_deref()?;
        for level in (0..self.levels).rev() {
            match node {
                Node::Branch(children) => node = children[Self::digit(id, level)].as_deref()?,
                Node::Leaf(_) => return None,
            }
        }
        match node {
            Node::Leaf(l) => Some(l),
            Node::Branch(_) => None,
        }
    }

    /// Sets landmark `id`, copying only the nodes on its path.
    pub fn insert(&mut self, id: u32, landmark: LandmarkEstimate) {
        while id as u64 >= Self::capacity(self.levels) {
            // Grow at the top: the old root becomes child 0 of a new root.
            if let Some(old) = self.root.take() {
                let mut children: [Option<Arc<Node>>; FAN] = Default::default();
                children[0] = Some(old);
                self.root = Some(Arc::new(Node::Branch(children)));
            }
            self.levels += 1;
        }
        let mut added = false;
        Self::insert_at(&mut self.root, self.levels, id, landmark, &mut added);
        if added {
            self.len += 1;
        }
    }

    /// Sets `id` below `slot`: a node this map alone holds is changed in place, a shared one is
    /// copied first (`Arc::make_mut`), so a particle updating its own landmarks allocates
    /// nothing.
    fn insert_at(
        slot: &mut Option<Arc<Node>>,
        level: u32,
        id: u32,
        landmark: LandmarkEstimate,
        added: &mut bool,
    ) {
        if level == 0 {
            match slot {
                Some(node) => {
                    *added = !matches!(**node, Node::Leaf(_));
                    *Arc::make_mut(node) = Node::Leaf(landmark);
                }
                None => {
                    *added = true;
                    *slot = Some(Arc::new(Node::Leaf(landmark)));
                }
            }
            return;
        }
        let node = slot.get_or_insert_with(|| Arc::new(Node::Branch(Default::default())));
        let node = Arc::make_mut(node);
        if let Node::Leaf(_) = node {
            *node = Node::Branch(Default::default());
        }
        if let Node::Branch(children) = node {
            let d = Self::digit(id, level - 1);
            Self::insert_at(&mut children[d], level - 1, id, landmark, added);
        }
    }

    /// Every landmark, in increasing id order.
    pub fn iter(&self) -> Vec<(u32, LandmarkEstimate)> {
        let mut out = Vec::with_capacity(self.len);
        if let Some(root) = &self.root {
            Self::collect(root, self.levels, 0, &mut out);
        }
        out
    }

    fn collect(node: &Node, level: u32, prefix: u64, out: &mut Vec<(u32, LandmarkEstimate)>) {
        match node {
            Node::Leaf(l) => out.push((prefix as u32, *l)),
            Node::Branch(children) => {
                for (d, c) in children.iter().enumerate() {
                    if let Some(c) = c {
                        let p = prefix | ((d as u64) << (BITS * (level - 1)));
                        Self::collect(c, level - 1, p, out);
                    }
                }
            }
        }
    }

    /// Whether two maps share the node holding `id` (the same allocation): for tests of the
    /// copy-on-write sharing.
    pub fn shares_landmark_with(&self, other: &LandmarkMap, id: u32) -> bool {
        match (self.get(id), other.get(id)) {
            (Some(a), Some(b)) => std::ptr::eq(a, b),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lm(x: f64) -> LandmarkEstimate {
        LandmarkEstimate {
            mean: Vector2::new(x, -x),
            covariance: Matrix2::identity() * x.abs().max(0.1),
            observations: 1,
        }
    }

    #[test]
    fn insert_get_and_iterate_in_id_order() {
        let mut m = LandmarkMap::default();
        let ids = [7u32, 0, 586, 15, 16, 65_535, 65_536, 3, u32::MAX];
        for &id in &ids {
            m.insert(id, lm(id as f64));
        }
        assert_eq!(m.len(), ids.len());
        for &id in &ids {
            assert_eq!(m.get(id).unwrap().mean.x, id as f64);
        }
        assert!(m.get(1).is_none() && m.get(17).is_none() && m.get(65_537).is_none());
        let mut sorted = ids.to_vec();
        sorted.sort();
        let got: Vec<u32> = m.iter().iter().map(|(id, _)| *id).collect();
        assert_eq!(got, sorted);
        // Replacing does not grow it.
        m.insert(586, lm(1.0));
        assert_eq!(m.len(), ids.len());
        assert_eq!(m.get(586).unwrap().mean.x, 1.0);
    }

    #[test]
    fn a_clone_is_independent_and_shares_what_neither_changed() {
        let mut a = LandmarkMap::default();
        for id in 0..100 {
            a.insert(id, lm(id as f64));
        }
        let mut b = a.clone();
        b.insert(42, lm(-1.0));
        b.insert(1000, lm(5.0));
        assert_eq!(a.get(42).unwrap().mean.x, 42.0);
        assert!(a.get(1000).is_none());
        assert_eq!(b.get(42).unwrap().mean.x, -1.0);
        assert!(a.shares_landmark_with(&b, 7));
        assert!(!a.shares_landmark_with(&b, 42));
        assert_eq!((a.len(), b.len()), (100, 101));
    }

    #[test]
    fn a_map_held_alone_is_updated_in_place_and_a_shared_one_copied() {
        let mut a = LandmarkMap::default();
        for id in 0..100 {
            a.insert(id, lm(id as f64));
        }
        let before: *const LandmarkEstimate = a.get(42).unwrap();
        a.insert(42, lm(-2.0));
        assert!(std::ptr::eq(before, a.get(42).unwrap()), "reallocated");
        assert_eq!(a.get(42).unwrap().mean.x, -2.0);
        let b = a.clone();
        a.insert(42, lm(-3.0));
        assert!(!a.shares_landmark_with(&b, 42));
        assert_eq!(b.get(42).unwrap().mean.x, -2.0);
        assert!(a.shares_landmark_with(&b, 41));
    }
}
