//! Communication graphs for swarms, generated deterministically from a few
//! parameters: chain, ring, star, complete, k nearest neighbours, random k
//! in-neighbours with a guaranteed spanning tree from a root, and a 2-D grid
//! lattice. Each generator returns `(from j, to i, a_ij = 1)` edges — agent i
//! receives from agent j (Eq. 5) — ready for [`super::Digraph::from_edges`],
//! to be combined with edges written by hand.
//!
//! Cost: O(N + E) for all but the nearest-neighbour graph, O(N log N + N·k)
//! with a k-d tree ([`kiddo`]); no generator is sized N × N except
//! [`Generator::Complete`], which is refused beyond [`COMPLETE_MAX`] agents.

use crate::rng::Stream;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};

/// Largest team for which [`Generator::Complete`] is generated: N(N − 1)
/// edges, 10⁶ at this size.
pub const COMPLETE_MAX: usize = 1000;

/// Which positions the nearest-neighbour graph measures distances between.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NearBy {
    /// The agents' initial positions.
    #[default]
    Initial,
    /// Their formation offsets ρ (at t = 0): neighbours in the shape to form.
    Formation,
}

/// A graph generator. Agents are indexed `0..n`; the root (the leader, or
/// agent 0 in a leaderless team) is where information starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Generator {
    /// The root first, then the others in index order, each receiving from
    /// the one before.
    Chain,
    /// [`Generator::Chain`] closed: the first receives from the last too
    /// (the root as well, unless it is a leader).
    Ring,
    /// Every other agent receives from the root.
    Star,
    /// Every agent receives from every other (not the leader, which receives
    /// nothing).
    Complete,
    /// Each agent (not the leader) receives from its `k` nearest agents by
    /// the given positions (ties broken by the lower index).
    Nearest {
        /// In-neighbours per agent.
        k: usize,
        /// Distances between initial positions or formation offsets.
        #[serde(default)]
        by: NearBy,
    },
    /// Each agent (not the leader) receives from `k` distinct random
    /// agents, one of which comes before it in a random order starting at
    /// the root: every agent is reachable from the root.
    RandomIn {
        /// In-neighbours per agent.
        k: usize,
        /// Seed of the draw.
        seed: u64,
    },
    /// A 2-D lattice, agents in row-major order `columns` wide: each
    /// receives from its left, right, upper and lower neighbours (not the
    /// leader, which receives nothing).
    Grid {
        /// Agents per row.
        columns: usize,
    },
}

/// `generate`: one generator table or an array of them, whose edge sets
/// are combined (an edge two generators make is kept once).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Generators(pub Vec<Generator>);

impl<'de> Deserialize<'de> for Generators {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Generators;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a generator table `{ kind = ... }` or an array of them")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, m: A) -> Result<Generators, A::Error> {
                Generator::deserialize(serde::de::value::MapAccessDeserializer::new(m))
                    .map(|g| Generators(vec![g]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut s: A,
            ) -> Result<Generators, A::Error> {
                let mut v = Vec::new();
                while let Some(g) = s.next_element::<Generator>()? {
                    v.push(g);
                }
                if v.is_empty() {
                    return Err(serde::de::Error::custom(
                        "an empty array: give at least one generator",
                    ));
                }
                Ok(Generators(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// Why a generator cannot produce a graph.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GenerateError {
    /// No agents, or one.
    #[error("a generated graph needs at least 2 agents, got {0}")]
    TooFew(usize),
    /// `k` must be in `1..n`.
    #[error("k = {k} must be at least 1 and less than the number of agents ({n})")]
    BadK {
        /// Requested in-degree.
        k: usize,
        /// Number of agents.
        n: usize,
    },
    /// A grid needs at least one column.
    #[error("a grid needs at least 1 column")]
    NoColumns,
    /// The complete graph is O(N²).
    #[error(
        "a complete graph of {n} agents has {edges} edges; generate it for at most {COMPLETE_MAX} agents (use nearest or random_in for larger teams)",
        edges = n * (n - 1)
    )]
    TooLarge {
        /// Number of agents.
        n: usize,
    },
    /// Positions were needed and not given, or not one per agent.
    #[error("the nearest-neighbour graph needs one position per agent ({n}), got {got}")]
    Positions {
        /// Number of agents.
        n: usize,
        /// Positions given.
        got: usize,
    },
    /// A position that is not finite.
    #[error("position of agent {0} is not finite")]
    NonFinite(usize),
}

impl Generator {
    /// An upper bound on the number of edges [`Generator::edges`] makes for
    /// `n` agents, known before any is made (checked against the scenario's
    /// edge budget).
    pub fn max_edges(&self, n: usize) -> f64 {
        let n = n as f64;
        match *self {
            Generator::Chain | Generator::Ring | Generator::Star => n,
            Generator::Complete => n * (n - 1.0).max(0.0),
            Generator::Nearest { k, .. } | Generator::RandomIn { k, .. } => n * k as f64,
            Generator::Grid { .. } => 4.0 * n,
        }
    }

    /// The edges of the graph of `n` agents rooted at `root` (`Some(leader)`:
    /// the leader receives nothing; `None`: a leaderless team rooted at agent
    /// 0). `positions` (one `[x, y, h]` per agent) is needed by
    /// [`Generator::Nearest`] only.
    pub fn edges(
        &self,
        n: usize,
        leader: Option<usize>,
        positions: Option<&[[f64; 3]]>,
    ) -> Result<Vec<(usize, usize, f64)>, GenerateError> {
        if n < 2 {
            return Err(GenerateError::TooFew(n));
        }
        let root = leader.unwrap_or(0);
        // The leader receives nothing; in a leaderless team everyone may.
        let receives = |i: usize| leader != Some(i);
        let mut out = Vec::new();
        let mut edge = |from: usize, to: usize| {
            if receives(to) {
                out.push((from, to, 1.0));
            }
        };
        // The root first, then the others in index order.
        let order = || std::iter::once(root).chain((0..n).filter(move |&i| i != root));
        match *self {
            Generator::Chain | Generator::Ring => {
                let ord: Vec<usize> = order().collect();
                for w in ord.windows(2) {
                    edge(w[0], w[1]);
                }
                if *self == Generator::Ring && n > 2 {
                    edge(ord[n - 1], ord[0]);
                }
            }
            Generator::Star => order().skip(1).for_each(|i| edge(root, i)),
            Generator::Complete => {
                if n > COMPLETE_MAX {
                    return Err(GenerateError::TooLarge { n });
                }
                for to in 0..n {
                    for from in (0..n).filter(|&j| j != to) {
                        edge(from, to);
                    }
                }
            }
            Generator::Grid { columns } => {
                if columns == 0 {
                    return Err(GenerateError::NoColumns);
                }
                for i in 0..n {
                    let (r, c) = (i / columns, i % columns);
                    if c > 0 {
                        edge(i - 1, i);
                    }
                    if c + 1 < columns && i + 1 < n {
                        edge(i + 1, i);
                    }
                    if r > 0 {
                        edge(i - columns, i);
                    }
                    if i + columns < n {
                        edge(i + columns, i);
                    }
                }
            }
            Generator::RandomIn { k, seed } => {
                check_k(k, n)?;
                let mut rng = Stream::new(seed, 0);
                let mut ord: Vec<usize> = order().collect();
                rng.shuffle(&mut ord[1..]);
                // Marks of the in-neighbours chosen for the current agent.
                let mut mark = vec![usize::MAX; n];
                for (p, &i) in ord.iter().enumerate() {
                    if !receives(i) {
                        continue;
                    }
                    mark[i] = i;
                    let mut chosen = 0;
                    if p > 0 {
                        // The spanning tree: a parent earlier in the order.
                        let parent = ord[rng.index(p)];
                        mark[parent] = i;
                        edge(parent, i);
                        chosen = 1;
                    }
                    while chosen < k {
                        let j = rng.index(n);
                        if mark[j] != i {
                            mark[j] = i;
                            edge(j, i);
                            chosen += 1;
                        }
                    }
                }
            }
            Generator::Nearest { k, .. } => {
                check_k(k, n)?;
                let pos = match positions {
                    Some(p) if p.len() == n => p,
                    p => {
                        return Err(GenerateError::Positions {
                            n,
                            got: p.map_or(0, <[_]>::len),
                        });
                    }
                };
                if let Some(i) = pos.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
                    return Err(GenerateError::NonFinite(i));
                }
                // The immutable tree is balanced and takes any number of
                // coincident points; items are indices into `pos`.
                let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(pos);
                let mut near: Vec<(f64, usize)> = Vec::new();
                for (i, p) in pos.iter().enumerate() {
                    if !receives(i) {
                        continue;
                    }
                    // The k-th smallest distance to the others bounds the
                    // search; everything within it (ties included) is then
                    // sorted by (distance, index).
                    let nn = tree.nearest_n::<SquaredEuclidean>(
                        p,
                        std::num::NonZero::new(k + 1).expect("k + 1 > 0"),
                    );
                    let bound = nn
                        .iter()
                        .filter(|m| m.item as usize != i)
                        .map(|m| m.distance)
                        .nth(k - 1)
                        .unwrap_or(f64::INFINITY);
                    near.clear();
                    near.extend(
                        tree.within_unsorted::<SquaredEuclidean>(p, bound)
                            .iter()
                            .map(|m| (m.distance, m.item as usize))
                            .filter(|&(_, j)| j != i),
                    );
                    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    for &(_, j) in near.iter().take(k) {
                        edge(j, i);
                    }
                }
            }
        }
        Ok(out)
    }
}

fn check_k(k: usize, n: usize) -> Result<(), GenerateError> {
    if k == 0 || k >= n {
        Err(GenerateError::BadK { k, n })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Digraph;

    fn sorted(mut e: Vec<(usize, usize, f64)>) -> Vec<(usize, usize)> {
        let mut v: Vec<(usize, usize)> = e.drain(..).map(|(a, b, _)| (a, b)).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn small_graphs_equal_the_same_graphs_written_by_hand() {
        let g = |generator: Generator, leader| sorted(generator.edges(4, leader, None).unwrap());
        assert_eq!(g(Generator::Chain, Some(0)), [(0, 1), (1, 2), (2, 3)]);
        // Root 2 first, then 0, 1, 3.
        assert_eq!(g(Generator::Chain, Some(2)), [(0, 1), (1, 3), (2, 0)]);
        assert_eq!(g(Generator::Ring, Some(0)), [(0, 1), (1, 2), (2, 3)]);
        assert_eq!(g(Generator::Ring, None), [(0, 1), (1, 2), (2, 3), (3, 0)]);
        assert_eq!(g(Generator::Star, Some(1)), [(1, 0), (1, 2), (1, 3)]);
        assert_eq!(g(Generator::Complete, Some(0)).len(), 9);
        assert_eq!(g(Generator::Complete, None).len(), 12);
        // 2 × 2 grid: 0 1 / 2 3.
        assert_eq!(
            g(Generator::Grid { columns: 2 }, None),
            [
                (0, 1),
                (0, 2),
                (1, 0),
                (1, 3),
                (2, 0),
                (2, 3),
                (3, 1),
                (3, 2)
            ]
        );
        // A ragged last row: 0 1 2 / 3 4, leader 0 receives nothing.
        let e = sorted(
            Generator::Grid { columns: 3 }
                .edges(5, Some(0), None)
                .unwrap(),
        );
        assert_eq!(
            e,
            [
                (0, 1),
                (0, 3),
                (1, 2),
                (1, 4),
                (2, 1),
                (3, 4),
                (4, 1),
                (4, 3)
            ]
        );
    }

    #[test]
    fn random_in_neighbours_span_from_the_root_and_depend_only_on_the_seed() {
        let n = 300;
        let generator = Generator::RandomIn { k: 3, seed: 7 };
        let e = generator.edges(n, Some(5), None).unwrap();
        assert_eq!(e, generator.edges(n, Some(5), None).unwrap());
        assert_ne!(
            e,
            Generator::RandomIn { k: 3, seed: 8 }
                .edges(n, Some(5), None)
                .unwrap()
        );
        let g = Digraph::from_edges(n, &e).expect("no duplicates, no self loops");
        assert!(g.unreachable_from(5).is_empty());
        for i in 0..n {
            let d = g.neighbors_in(i).count();
            assert_eq!(d, if i == 5 { 0 } else { 3 }, "agent {i}");
        }
        // Leaderless: everyone receives k, root 0 reaches everyone.
        let e = generator.edges(n, None, None).unwrap();
        let g = Digraph::from_edges(n, &e).unwrap();
        assert!(g.unreachable_from(0).is_empty());
        assert!((0..n).all(|i| g.neighbors_in(i).count() == 3));
        // k = n − 1 is the complete graph.
        let e = Generator::RandomIn { k: 4, seed: 1 }
            .edges(5, None, None)
            .unwrap();
        assert_eq!(e.len(), 20);
    }

    #[test]
    fn nearest_neighbours_equal_the_brute_force_answer_ties_included() {
        let mut rng = Stream::new(3, 1);
        let mut pos: Vec<[f64; 3]> = (0..150)
            .map(|_| [rng.uniform() * 10.0, rng.uniform() * 10.0, 0.0])
            .collect();
        // A lattice part: many exact ties.
        pos.extend((0..50).map(|i| [20.0 + (i % 7) as f64, (i / 7) as f64, 1.0]));
        let n = pos.len();
        for k in [1, 4, 9] {
            let e = Generator::Nearest {
                k,
                by: NearBy::Initial,
            }
            .edges(n, Some(0), Some(&pos))
            .unwrap();
            let mut want = Vec::new();
            for i in 1..n {
                let mut d: Vec<(f64, usize)> = (0..n)
                    .filter(|&j| j != i)
                    .map(|j| {
                        let s: f64 = (0..3).map(|c| (pos[i][c] - pos[j][c]).powi(2)).sum();
                        (s, j)
                    })
                    .collect();
                d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                want.extend(d.iter().take(k).map(|&(_, j)| (j, i)));
            }
            want.sort_unstable();
            assert_eq!(sorted(e), want, "k = {k}");
        }
    }

    #[test]
    fn nearest_neighbours_on_a_large_flat_lattice() {
        // Many agents share each coordinate value (a k-d tree's worst case).
        let pos: Vec<[f64; 3]> = (0..1600)
            .map(|i| [(i % 40) as f64 * 2.0, (i / 40) as f64 * 2.0, 0.0])
            .collect();
        let e = Generator::Nearest {
            k: 4,
            by: NearBy::Initial,
        }
        .edges(pos.len(), None, Some(&pos))
        .unwrap();
        assert_eq!(e.len(), 4 * 1600);
        let g = Digraph::from_edges(pos.len(), &e).unwrap();
        // An interior agent receives from its four lattice neighbours.
        let i = 20 * 40 + 20;
        let mut got: Vec<usize> = g.neighbors_in(i).map(|(j, _)| j).collect();
        got.sort_unstable();
        assert_eq!(got, [i - 40, i - 1, i + 1, i + 40]);
    }

    #[test]
    fn nearest_neighbours_of_coincident_agents() {
        let pos = vec![[1.0, 2.0, 3.0]; 200];
        let e = Generator::Nearest {
            k: 3,
            by: NearBy::Initial,
        }
        .edges(pos.len(), Some(0), Some(&pos))
        .unwrap();
        // All at distance 0: the three lowest other indices.
        assert!(e.contains(&(0, 1, 1.0)) && e.contains(&(2, 1, 1.0)) && e.contains(&(3, 1, 1.0)));
        assert!(e.contains(&(0, 199, 1.0)) && e.contains(&(2, 199, 1.0)));
    }

    #[test]
    fn bad_parameters_are_refused_with_the_reason() {
        let p = [[0.0; 3]; 4];
        for (generator, n, pos, msg) in [
            (Generator::Chain, 1, None, "at least 2 agents, got 1"),
            (
                Generator::Nearest {
                    k: 4,
                    by: NearBy::Initial,
                },
                4,
                Some(&p[..]),
                "k = 4 must be",
            ),
            (Generator::RandomIn { k: 0, seed: 1 }, 4, None, "k = 0"),
            (
                Generator::Nearest {
                    k: 1,
                    by: NearBy::Initial,
                },
                4,
                None,
                "one position per agent (4), got 0",
            ),
            (
                Generator::Nearest {
                    k: 1,
                    by: NearBy::Initial,
                },
                4,
                Some(&p[..3]),
                "got 3",
            ),
            (Generator::Grid { columns: 0 }, 4, None, "at least 1 column"),
            (
                Generator::Complete,
                COMPLETE_MAX + 1,
                None,
                "for at most 1000 agents",
            ),
        ] {
            let e = generator.edges(n, Some(0), pos).unwrap_err().to_string();
            assert!(e.contains(msg), "{generator:?}: {e}");
        }
        let bad = [[0.0, f64::NAN, 0.0], [0.0; 3], [1.0; 3]];
        assert_eq!(
            Generator::Nearest {
                k: 1,
                by: NearBy::Initial
            }
            .edges(3, None, Some(&bad)),
            Err(GenerateError::NonFinite(0))
        );
    }
}
