//! Reachability along the information flow: which agents hear, directly or
//! through others, from a root; whether the digraph has a directed spanning
//! tree (the condition for leader-follower and leaderless consensus); and the
//! strongly connected components, which also block-triangularise the
//! Laplacian for [`super::spectrum`].

use super::Digraph;

impl Digraph {
    /// Agents, sorted, that have no directed path `root → … → i` along the
    /// information flow (edges `j → i`, "i receives from j"). The root itself
    /// always reaches itself. A `root` outside `0..len()` reaches nobody, so
    /// every agent is returned.
    pub fn unreachable_from(&self, root: usize) -> Vec<usize> {
        let reached = self.reached_from(root);
        (0..self.len()).filter(|&i| !reached[i]).collect()
    }

    /// True when every agent hears, directly or indirectly, from `root`: the
    /// digraph has a directed spanning tree rooted at `root`. False for a
    /// `root` outside `0..len()`.
    pub fn has_spanning_tree_from(&self, root: usize) -> bool {
        root < self.len() && self.reached_from(root).iter().all(|&r| r)
    }

    /// All agents, sorted, from which every agent is reachable (the possible
    /// roots of a directed spanning tree; leaderless consensus needs this to
    /// be non-empty). They form the unique source strongly connected
    /// component of the condensation, when there is exactly one; otherwise
    /// the list is empty.
    pub fn spanning_tree_roots(&self) -> Vec<usize> {
        let (comp, count) = self.strongly_connected_components();
        // A component is a source when no edge enters it from another one.
        let mut has_input = vec![false; count];
        for (j, i, _) in self.edges() {
            if comp[i] != comp[j] {
                has_input[comp[i]] = true;
            }
        }
        let mut sources = (0..count).filter(|&c| !has_input[c]);
        match (sources.next(), sources.next()) {
            (Some(c), None) => (0..self.len()).filter(|&i| comp[i] == c).collect(),
            _ => Vec::new(),
        }
    }

    /// Strongly connected components (Tarjan, iterative). Returns each
    /// agent's component index and the number of components. Components are
    /// numbered in topological order of the information flow: every edge
    /// `j → i` between different components has `comp[j] < comp[i]`.
    pub fn strongly_connected_components(&self) -> (Vec<usize>, usize) {
        self.components_within(&vec![true; self.len()])
    }

    /// Strongly connected components of the subgraph induced by the agents
    /// with `keep[i]` (others get `usize::MAX`), numbered topologically as in
    /// [`Digraph::strongly_connected_components`].
    pub(super) fn components_within(&self, keep: &[bool]) -> (Vec<usize>, usize) {
        const UNSEEN: usize = usize::MAX;
        let n = self.len();
        let mut index = vec![UNSEEN; n];
        let mut low = vec![0; n];
        let mut on_stack = vec![false; n];
        let mut stack = Vec::new();
        let mut comp = vec![UNSEEN; n];
        let mut found = 0;
        let mut next_index = 0;
        // Call stack of (agent, position in its receiver list).
        let mut calls: Vec<(usize, usize)> = Vec::new();
        for start in 0..n {
            if !keep[start] || index[start] != UNSEEN {
                continue;
            }
            calls.push((start, 0));
            index[start] = next_index;
            low[start] = next_index;
            next_index += 1;
            stack.push(start);
            on_stack[start] = true;
            while let Some(&mut (v, ref mut pos)) = calls.last_mut() {
                let succ = self.receivers(v);
                if *pos < succ.len() {
                    let w = succ[*pos];
                    *pos += 1;
                    if !keep[w] {
                        continue;
                    }
                    if index[w] == UNSEEN {
                        index[w] = next_index;
                        low[w] = next_index;
                        next_index += 1;
                        stack.push(w);
                        on_stack[w] = true;
                        calls.push((w, 0));
                    } else if on_stack[w] {
                        low[v] = low[v].min(index[w]);
                    }
                } else {
                    calls.pop();
                    if let Some(&(parent, _)) = calls.last() {
                        low[parent] = low[parent].min(low[v]);
                    }
                    if low[v] == index[v] {
                        while let Some(w) = stack.pop() {
                            on_stack[w] = false;
                            comp[w] = found;
                            if w == v {
                                break;
                            }
                        }
                        found += 1;
                    }
                }
            }
        }
        // Tarjan (following out-edges) completes sinks first: reverse so
        // that senders come before receivers.
        for c in comp.iter_mut().filter(|c| **c != UNSEEN) {
            *c = found - 1 - *c;
        }
        (comp, found)
    }

    /// Breadth-first search along out-edges from `root`.
    fn reached_from(&self, root: usize) -> Vec<bool> {
        let n = self.len();
        let mut reached = vec![false; n];
        if root >= n {
            return reached;
        }
        reached[root] = true;
        let mut queue = std::collections::VecDeque::from([root]);
        while let Some(j) = queue.pop_front() {
            for &i in self.receivers(j) {
                if !reached[i] {
                    reached[i] = true;
                    queue.push_back(i);
                }
            }
        }
        reached
    }
}

#[cfg(test)]
mod tests {
    use super::super::Digraph;

    /// Roots by definition: every agent reachable by BFS.
    fn roots_by_bfs(g: &Digraph) -> Vec<usize> {
        (0..g.len())
            .filter(|&r| g.has_spanning_tree_from(r))
            .collect()
    }

    #[test]
    fn figure7_reachability() {
        let g = Digraph::paper_figure7();
        assert!(g.has_spanning_tree_from(0));
        assert!(!g.has_spanning_tree_from(1));
        assert_eq!(g.unreachable_from(0), Vec::<usize>::new());
        assert_eq!(g.unreachable_from(1), vec![0]);
        assert_eq!(g.unreachable_from(7), vec![0, 1, 2]);
        assert!(!g.has_spanning_tree_from(7));
        assert_eq!(g.spanning_tree_roots(), vec![0]);
    }

    #[test]
    fn disconnected_and_cyclic_graphs() {
        // Two leaders, no spanning tree.
        let g = Digraph::from_edges(4, &[(0, 2, 1.0), (1, 3, 1.0)]).unwrap();
        assert_eq!(g.spanning_tree_roots(), Vec::<usize>::new());
        assert_eq!(g.unreachable_from(0), vec![1, 3]);
        // Directed cycle 0 → 1 → 2 → 0 feeding 3: every cycle member is a root.
        let g =
            Digraph::from_edges(4, &[(0, 1, 1.0), (1, 2, 1.0), (2, 0, 1.0), (2, 3, 1.0)]).unwrap();
        assert_eq!(g.spanning_tree_roots(), vec![0, 1, 2]);
        assert_eq!(g.unreachable_from(3), vec![0, 1, 2]);
        // Graph without edges: a single agent is its own root, two are not.
        assert_eq!(Digraph::new(1).spanning_tree_roots(), vec![0]);
        assert_eq!(Digraph::new(2).spanning_tree_roots(), Vec::<usize>::new());
        assert_eq!(Digraph::new(0).spanning_tree_roots(), Vec::<usize>::new());
    }

    #[test]
    fn scc_roots_agree_with_bfs_on_many_graphs() {
        // Deterministic pseudo-random graphs (LCG), 1..=7 agents.
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as usize
        };
        for _ in 0..400 {
            let n = 1 + next() % 7;
            let mut edges = Vec::new();
            for j in 0..n {
                for i in 0..n {
                    if i != j && next() % 4 == 0 {
                        edges.push((j, i, 1.0));
                    }
                }
            }
            let g = Digraph::from_edges(n, &edges).unwrap();
            assert_eq!(g.spanning_tree_roots(), roots_by_bfs(&g), "edges {edges:?}");
            let (comp, count) = g.strongly_connected_components();
            assert!(comp.iter().all(|&c| c < count));
            for (j, i, _) in g.edges() {
                assert!(
                    comp[j] <= comp[i],
                    "edge {j}->{i} against topological order"
                );
                // Same component iff mutually reachable.
                let mutual =
                    !g.unreachable_from(j).contains(&i) && !g.unreachable_from(i).contains(&j);
                assert_eq!(comp[i] == comp[j], mutual);
            }
        }
    }
}
