//! The serde form of a [`Digraph`]: exactly one of an edge list, an adjacency
//! matrix (Eq. 5) or a Laplacian (Eq. 8, as the paper prints it), with the
//! same validation as the constructors. In TOML:
//!
//! ```toml
//! [graph]
//! laplacian = [[0, 0, 0], [-1, 2, -1], [-1, -1, 2]]
//! # or: agents = 3
//! #     edges = [{ from = 0, to = 1 }, { from = 0, to = 2 }, { from = 1, to = 2 }, { from = 2, to = 1 }]
//! ```

use super::{Digraph, GraphError};
use serde::{Deserialize, Serialize};

/// One edge in serialized form: agent `to` receives from agent `from` with
/// `weight` (default 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeSpec {
    /// Sending agent j.
    pub from: usize,
    /// Receiving agent i.
    pub to: usize,
    /// Weight a_ij (default 1).
    #[serde(default = "one")]
    pub weight: f64,
}

/// Default edge weight.
fn one() -> f64 {
    1.0
}

/// A graph as written in a scenario file: `agents` plus exactly one of
/// `edges`, `adjacency` (row i = what agent i receives) or `laplacian`.
/// `agents` is required with `edges` and optional (but checked) with a matrix.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    /// Number of agents.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agents: Option<usize>,
    /// Edge list.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edges: Option<Vec<EdgeSpec>>,
    /// Adjacency matrix A, Eq. (5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adjacency: Option<Vec<Vec<f64>>>,
    /// Laplacian L = Δ − A, Eq. (8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laplacian: Option<Vec<Vec<f64>>>,
}

impl TryFrom<GraphSpec> for Digraph {
    type Error = GraphError;

    fn try_from(spec: GraphSpec) -> Result<Self, GraphError> {
        let given = [
            spec.edges.is_some(),
            spec.adjacency.is_some(),
            spec.laplacian.is_some(),
        ]
        .iter()
        .filter(|&&g| g)
        .count();
        if given != 1 {
            return Err(GraphError::SpecForm { given });
        }
        let check_rows = |rows: usize| match spec.agents {
            Some(agents) if agents != rows => Err(GraphError::AgentsMismatch { agents, rows }),
            _ => Ok(()),
        };
        if let Some(edges) = &spec.edges {
            let n = spec.agents.ok_or(GraphError::MissingAgents)?;
            let triples: Vec<_> = edges.iter().map(|e| (e.from, e.to, e.weight)).collect();
            Digraph::from_edges(n, &triples)
        } else if let Some(rows) = &spec.adjacency {
            check_rows(rows.len())?;
            Digraph::from_adjacency(rows)
        } else {
            let rows = spec.laplacian.as_deref().unwrap_or_default();
            check_rows(rows.len())?;
            Digraph::from_laplacian(rows)
        }
    }
}

impl From<Digraph> for GraphSpec {
    fn from(g: Digraph) -> Self {
        GraphSpec {
            agents: Some(g.len()),
            edges: Some(
                g.edges()
                    .map(|(from, to, weight)| EdgeSpec { from, to, weight })
                    .collect(),
            ),
            adjacency: None,
            laplacian: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Digraph, GraphError};

    #[test]
    fn three_forms_parse_to_figure7() {
        let fig7 = Digraph::paper_figure7();
        let forms = [
            r#"{"laplacian": [[0,0,0],[-1,2,-1],[-1,-1,2]]}"#,
            r#"{"agents": 3, "adjacency": [[0,0,0],[1,0,1],[1,1,0]]}"#,
            r#"{"agents": 3, "edges": [{"from":0,"to":1},{"from":0,"to":2},
                {"from":1,"to":2,"weight":1.0},{"from":2,"to":1}]}"#,
        ];
        for f in forms {
            let g: Digraph = serde_json::from_str(f).unwrap();
            assert_eq!(g, fig7, "{f}");
        }
        let toml_form = "laplacian = [[0.0, 0.0, 0.0], [-1.0, 2.0, -1.0], [-1.0, -1.0, 2.0]]";
        assert_eq!(toml::from_str::<Digraph>(toml_form).unwrap(), fig7);
    }

    #[test]
    fn serialize_round_trips() {
        let g = Digraph::from_edges(4, &[(0, 1, 0.5), (2, 1, 2.0), (1, 3, 1.5)]).unwrap();
        let json = serde_json::to_string(&g).unwrap();
        assert!(json.contains("\"agents\":4"), "{json}");
        let back: Digraph = serde_json::from_str(&json).unwrap();
        assert_eq!(back, g);
    }

    #[test]
    fn bad_specs_are_rejected_with_one_line_messages() {
        let cases = [
            (
                r#"{"agents": 3}"#,
                GraphError::SpecForm { given: 0 }.to_string(),
            ),
            (
                r#"{"edges": [], "laplacian": [[0]]}"#,
                GraphError::SpecForm { given: 2 }.to_string(),
            ),
            (r#"{"edges": []}"#, GraphError::MissingAgents.to_string()),
            (
                r#"{"agents": 2, "laplacian": [[0]]}"#,
                GraphError::AgentsMismatch { agents: 2, rows: 1 }.to_string(),
            ),
            (
                r#"{"agents": 2, "edges": [{"from": 0, "to": 0}]}"#,
                GraphError::SelfLoop { agent: 0 }.to_string(),
            ),
        ];
        for (text, want) in cases {
            let err = serde_json::from_str::<Digraph>(text)
                .unwrap_err()
                .to_string();
            assert!(err.starts_with(&want), "{text}: {err}");
        }
        assert!(serde_json::from_str::<Digraph>(r#"{"agent": 3, "edges": []}"#).is_err());
        assert!(
            serde_json::from_str::<Digraph>(r#"{"agents": 2, "edges": [{"from":0,"to":1,"w":1}]}"#)
                .is_err()
        );
    }
}
