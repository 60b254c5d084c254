//! Which particles a packing holds rigidly, so that voids leave no mechanism: a particle has
//! three motions (two translations and a rotation) and a bond fixes two of them.

use fracfit_dem::Particles;

use crate::model::CrackLine;
use crate::packing::{CONTACT_TOLERANCE, touching_pairs};

/// The particles of the largest part of the packing that is held rigidly. A particle has
/// three motions and a bond fixes two, so the floppy parts go first: a particle with one bond,
/// or with two whose far ends are not bonded to each other (a chain of such particles is a
/// rope: n particles, 3n motions, 2n + 2 constraints; with 10 % voids one made the stiffness
/// singular); then bridges (bonds whose loss would split the packing: a part hanging on one
/// keeps a rigid-body mode).
pub(crate) fn largest_rigid_component(particles: &Particles, crack: &CrackLine) -> Vec<usize> {
    let n = particles.len();
    // The bonds: pairs touching across the notch are not bonded (as in `bond_packing`).
    let pairs: Vec<(usize, usize)> = touching_pairs(particles, CONTACT_TOLERANCE)
        .into_iter()
        .filter(|&(i, j)| !crack.cuts(particles, i, j))
        .collect();
    let alive = prune_floppy(n, &pairs);
    let pairs: Vec<(usize, usize)> = pairs
        .into_iter()
        .filter(|&(i, j)| alive[i] && alive[j])
        .collect();
    let bridge = bridges(n, &pairs);
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    for (&(i, j), _) in pairs.iter().zip(&bridge).filter(|(_, b)| !**b) {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let roots: Vec<usize> = (0..n).map(|k| root(&mut parent, k)).collect();
    let mut size = vec![0usize; n];
    for (k, &r) in roots.iter().enumerate() {
        size[r] += usize::from(alive[k]);
    }
    let Some(best) = (0..n).max_by_key(|&r| (size[r], std::cmp::Reverse(r))) else {
        return Vec::new();
    };
    (0..n).filter(|&k| alive[k] && roots[k] == best).collect()
}

/// Which of `n` particles bonded by `pairs` survive removing, until none is left, those with
/// fewer than two bonds or with two whose other ends are not bonded to each other.
fn prune_floppy(n: usize, pairs: &[(usize, usize)]) -> Vec<bool> {
    let mut adjacent: Vec<std::collections::BTreeSet<usize>> = vec![Default::default(); n];
    for &(i, j) in pairs {
        adjacent[i].insert(j);
        adjacent[j].insert(i);
    }
    let floppy = |adjacent: &[std::collections::BTreeSet<usize>], k: usize| {
        let mut far = adjacent[k].iter();
        match (far.next(), far.next(), far.next()) {
            (None, _, _) | (Some(_), None, _) => true,
            (Some(&a), Some(&b), None) => !adjacent[a].contains(&b),
            _ => false,
        }
    };
    let mut alive = vec![true; n];
    let mut queue: Vec<usize> = (0..n).filter(|&k| floppy(&adjacent, k)).collect();
    while let Some(k) = queue.pop() {
        if !alive[k] || !floppy(&adjacent, k) {
            continue;
        }
        alive[k] = false;
        let far: Vec<usize> = std::mem::take(&mut adjacent[k]).into_iter().collect();
        for j in far {
            adjacent[j].remove(&k);
            queue.push(j);
        }
    }
    alive
}

/// Which of `pairs` (bonds among `n` particles) are bridges.
fn bridges(n: usize, pairs: &[(usize, usize)]) -> Vec<bool> {
    use petgraph::graph::{NodeIndex, UnGraph};
    use petgraph::visit::EdgeRef;
    let mut graph = UnGraph::<(), ()>::with_capacity(n, pairs.len());
    for _ in 0..n {
        graph.add_node(());
    }
    for &(i, j) in pairs {
        graph.add_edge(NodeIndex::new(i), NodeIndex::new(j), ());
    }
    let mut bridge = vec![false; pairs.len()];
    for e in petgraph::algo::bridges::bridges(&graph) {
        bridge[e.id().index()] = true;
    }
    bridge
}

#[cfg(test)]
mod tests {
    use super::prune_floppy;

    #[test]
    fn a_rope_of_two_bond_particles_is_pruned_and_a_triangle_is_kept() {
        // A triangle 0-1-2 with a rope 2-3-4-5 hanging from it.
        let pairs = [(0, 1), (1, 2), (0, 2), (2, 3), (3, 4), (4, 5)];
        assert_eq!(
            prune_floppy(6, &pairs),
            vec![true, true, true, false, false, false]
        );
        // A two-bond particle whose neighbours are bonded to each other is held.
        let pairs = [(0, 1), (1, 2), (0, 2), (1, 3), (2, 3)];
        assert_eq!(prune_floppy(4, &pairs), vec![true; 4]);
    }
}
