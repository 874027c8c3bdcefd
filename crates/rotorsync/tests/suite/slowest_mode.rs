//! The sparse slowest mode (`graph::slowest`) against the dense spectrum
//! (`graph::spectrum`) on generated 50-agent graphs, the Gershgorin bound on
//! the fastest mode, and the errors.

use rotorsync::graph::generate::{Generator, NearBy};
use rotorsync::graph::{Digraph, GraphError, SlowestModeError, SlowestOptions};
use rotorsync::rng::Stream;

const N: usize = 50;

/// Least real part of the dense followers' spectrum.
fn dense_slowest(g: &Digraph, leader: usize) -> f64 {
    let ev = g.reduced_laplacian_eigenvalues(leader).unwrap();
    ev.iter().map(|z| z.re).fold(f64::INFINITY, f64::min)
}

/// Asserts the sparse λ_min equals the dense one to 1e-8 relative, lies in
/// its own enclosure, and that the Gershgorin bounds hold; returns λ_min.
fn agrees(g: &Digraph, leader: usize, what: &str) -> f64 {
    let sparse = g
        .reduced_laplacian_slowest_mode(leader, &SlowestOptions::default())
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let dense = dense_slowest(g, leader);
    assert!(dense > 0.0, "{what}: {dense}");
    let rel = (sparse.lambda - dense).abs() / dense;
    assert!(
        rel < 1e-8,
        "{what}: sparse {sparse:?}, dense {dense}, rel {rel:e}"
    );
    let (lo, hi) = sparse.enclosure;
    let slack = 1e-12 * dense;
    assert!(
        lo - slack <= dense && dense <= hi + slack,
        "{what}: dense {dense} outside the enclosure {:?}",
        sparse.enclosure
    );
    // Gershgorin: every eigenvalue of L and of the followers' block.
    let full = g.laplacian_eigenvalues().unwrap();
    let reduced = g.reduced_laplacian_eigenvalues(leader).unwrap();
    for (ev, bound) in [
        (&full, g.gershgorin_bound(None).unwrap()),
        (&reduced, g.gershgorin_bound(Some(leader)).unwrap()),
    ] {
        let max = ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!(
            max <= bound * (1.0 + 1e-12),
            "{what}: |λ| = {max} > {bound}"
        );
        assert!(ev.iter().all(|z| z.re >= -1e-12), "{what}");
    }
    let max_d = (0..g.len()).map(|i| g.in_degree_of(i)).fold(0.0, f64::max);
    assert_eq!(g.gershgorin_bound(None).unwrap(), 2.0 * max_d, "{what}");
    sparse.lambda
}

/// Edges from the leader to whoever it does not reach yet (nearest-k
/// graphs guarantee no spanning tree).
fn spanning(n: usize, leader: usize, mut edges: Vec<(usize, usize, f64)>) -> Digraph {
    let g = Digraph::from_edges(n, &edges).unwrap();
    edges.extend(
        g.unreachable_from(leader)
            .into_iter()
            .map(|i| (leader, i, 1.0)),
    );
    Digraph::from_edges(n, &edges).unwrap()
}

fn positions(seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Stream::new(seed, 0);
    (0..N)
        .map(|_| [rng.uniform() * 10.0, rng.uniform() * 10.0, 0.0])
        .collect()
}

#[test]
fn random_in_graphs_agree_with_the_dense_spectrum() {
    for (seed, k, leader) in [(1, 3, 0), (2, 2, 7), (3, 5, 49), (4, 1, 0)] {
        let e = Generator::RandomIn { k, seed }
            .edges(N, Some(leader), None)
            .unwrap();
        let g = Digraph::from_edges(N, &e).unwrap();
        agrees(&g, leader, &format!("random_in k={k} seed={seed}"));
        // Unequal weights: in-degrees spread over [0.2, 3.2] per edge.
        let mut rng = Stream::new(seed, 9);
        let weighted: Vec<_> = e
            .iter()
            .map(|&(f, t, _)| (f, t, 0.2 + 3.0 * rng.uniform()))
            .collect();
        let g = Digraph::from_edges(N, &weighted).unwrap();
        agrees(&g, leader, &format!("weighted random_in k={k} seed={seed}"));
    }
}

#[test]
fn a_chain_is_defective_and_exact() {
    // One Jordan block of size 49: λ_min = 1 exactly, no iteration needed.
    let e = Generator::Chain.edges(N, Some(3), None).unwrap();
    let g = Digraph::from_edges(N, &e).unwrap();
    assert_eq!(agrees(&g, 3, "chain"), 1.0);
    let m = g
        .reduced_laplacian_slowest_mode(3, &SlowestOptions::default())
        .unwrap();
    assert_eq!(
        (m.enclosure, m.iterations, m.component_size),
        ((1.0, 1.0), 0, 1)
    );
    // A chain whose last link is weaker: λ_min is that weight.
    let mut e = e;
    e.last_mut().unwrap().2 = 0.25;
    let g = Digraph::from_edges(N, &e).unwrap();
    assert_eq!(agrees(&g, 3, "weak chain"), 0.25);
}

#[test]
fn nearest_neighbour_graphs_agree_with_the_dense_spectrum() {
    for (seed, k) in [(1, 3), (2, 4), (3, 6)] {
        let pos = positions(seed);
        let e = Generator::Nearest {
            k,
            by: NearBy::Initial,
        }
        .edges(N, Some(0), Some(&pos))
        .unwrap();
        let g = spanning(N, 0, e);
        agrees(&g, 0, &format!("nearest k={k} seed={seed}"));
    }
    // A lattice: many ties broken by index, so information drifts one way.
    let lat: Vec<[f64; 3]> = (0..N)
        .map(|i| [(i % 7) as f64, (i / 7) as f64, 0.0])
        .collect();
    let e = Generator::Nearest {
        k: 6,
        by: NearBy::Initial,
    }
    .edges(N, Some(0), Some(&lat))
    .unwrap();
    agrees(&spanning(N, 0, e), 0, "nearest on a lattice");
    let e = Generator::Grid { columns: 7 }
        .edges(N, Some(24), None)
        .unwrap();
    agrees(&Digraph::from_edges(N, &e).unwrap(), 24, "grid");
}

#[test]
fn several_strongly_connected_blocks() {
    // Two random strongly connected groups of 25, the second fed by one
    // link from the first, the leader feeding the first: the least of the
    // two blocks' values is found, whichever it is.
    for w in [0.01, 1.0, 30.0] {
        let mut e = Vec::new();
        for (base, seed) in [(1, 5), (26, 6)] {
            // A directed ring (strongly connected) plus random links.
            let mut part = Generator::Ring.edges(25, None, None).unwrap();
            for x in (Generator::RandomIn { k: 2, seed })
                .edges(25, None, None)
                .unwrap()
            {
                if !part.iter().any(|y| (y.0, y.1) == (x.0, x.1)) {
                    part.push(x);
                }
            }
            e.extend(part.into_iter().map(|(f, t, a)| (f + base, t + base, a)));
        }
        e.push((0, 1, 1.0));
        e.push((10, 30, w));
        let g = Digraph::from_edges(51, &e).unwrap();
        assert_eq!(g.strongly_connected_components().1, 3);
        agrees(&g, 0, &format!("two blocks, link {w}"));
    }
}

#[test]
fn leaderless_symmetric_graphs_give_the_algebraic_connectivity() {
    let e = Generator::Grid { columns: 5 }.edges(N, None, None).unwrap();
    let g = Digraph::from_edges(N, &e).unwrap();
    let dense = g
        .laplacian_eigenvalues()
        .unwrap()
        .iter()
        .map(|z| z.re)
        .filter(|&re| re > 1e-9)
        .fold(f64::INFINITY, f64::min);
    let m = g
        .laplacian_slowest_nonzero_mode(&SlowestOptions::default())
        .unwrap();
    assert!((m.lambda - dense).abs() < 1e-8 * dense, "{m:?} vs {dense}");
    let slack = 1e-12 * dense;
    assert!(
        m.enclosure.0 - slack <= dense && dense <= m.enclosure.1 + slack,
        "{m:?}"
    );
    assert_eq!(m.component_size, N);
    // Leaderless random graphs are directed: refused, not guessed.
    let e = Generator::RandomIn { k: 3, seed: 1 }
        .edges(N, None, None)
        .unwrap();
    let g = Digraph::from_edges(N, &e).unwrap();
    let err = g
        .laplacian_slowest_nonzero_mode(&SlowestOptions::default())
        .unwrap_err();
    assert!(
        matches!(err, SlowestModeError::DirectedRoot { size } if size > 1),
        "{err}"
    );
}

#[test]
fn unreachable_followers_and_limits_give_clear_errors() {
    let g = Digraph::from_edges(4, &[(0, 1, 1.0), (2, 3, 1.0), (3, 2, 1.0)]).unwrap();
    let err = g
        .reduced_laplacian_slowest_mode(0, &SlowestOptions::default())
        .unwrap_err();
    assert_eq!(
        err,
        SlowestModeError::Graph(GraphError::NotSpanning {
            root: 0,
            unreachable: vec![2, 3]
        })
    );
    let msg = err.to_string();
    assert_eq!(
        msg,
        "agents [2, 3] receive no information, even indirectly, from agent 0"
    );
    assert!(matches!(
        g.reduced_laplacian_slowest_mode(9, &SlowestOptions::default()),
        Err(SlowestModeError::Graph(GraphError::AgentOutOfRange {
            agent: 9,
            agents: 4
        }))
    ));
    assert_eq!(
        Digraph::new(1).reduced_laplacian_slowest_mode(0, &SlowestOptions::default()),
        Err(SlowestModeError::NoModes)
    );
    // An iteration budget too small for a 50-agent lattice: a bounded
    // failure naming the component, the count and the residual.
    let e = Generator::Grid { columns: 7 }
        .edges(N, Some(0), None)
        .unwrap();
    let g = Digraph::from_edges(N, &e).unwrap();
    let opts = SlowestOptions {
        max_iterations: 5,
        ..SlowestOptions::default()
    };
    let err = g.reduced_laplacian_slowest_mode(0, &opts).unwrap_err();
    assert!(
        matches!(
            err,
            SlowestModeError::NoConvergence {
                size: 49,
                iterations: 5,
                ..
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.starts_with("the slowest-mode iteration did not converge on a component of 49 agents in 5 iterations"),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
}

#[test]
fn a_large_random_graph_converges_in_few_iterations() {
    // 3 000 agents: no dense matrix; the certified enclosure is tight.
    let n = 3000;
    let e = Generator::RandomIn { k: 3, seed: 11 }
        .edges(n, Some(0), None)
        .unwrap();
    let g = Digraph::from_edges(n, &e).unwrap();
    let m = g
        .reduced_laplacian_slowest_mode(0, &SlowestOptions::default())
        .unwrap();
    let (lo, hi) = m.enclosure;
    assert!(lo <= m.lambda && m.lambda <= hi, "{m:?}");
    assert!((hi - lo) < 1e-6 * m.lambda, "{m:?}");
    assert!(m.iterations < 500, "{m:?}");
    // The tolerance, or the rounding floor 10³·ε·max d_in / λ.
    assert!(m.relative_residual <= 1e-9, "{m:?}");
}
