//! The overall performance index (OPI) of Eq. (33):
//!
//! ```text
//! opi_κ = Σ_j ω_κj · IAE_κj        (per channel κ ∈ {x, y, h, ψ})
//! OPI   = Σ_κ ω̂_κ · opi_κ
//! ```
//!
//! where `IAE_κj = ∫|e_κj| dt` (the paper calls it "ITAE") for the consensus
//! error of channel κ between the two agents of pair j. Pairs are ordered as
//! [`agent_pairs`] lists them: `(0,1), (0,2), …, (1,2), …`, the error being
//! `κ_a − κ_b` for pair `(a, b)`; with the leader as agent 0 the first `n − 1`
//! pairs are leader–follower. The paper's weights (the [`Default`]) are
//! `ω̂_κ = 0.25` and `ω_κj = 1/3` for its three pairs; in general
//! `1/number_of_pairs`. The pair weights are shared by all channels.

use serde::{Deserialize, Serialize};

/// The weights of Eq. (33).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OpiWeights {
    /// Channel weights ω̂_κ for x, y, altitude, ψ (default 0.25 each).
    pub channel: [f64; 4],
    /// Pair weights ω_j, one per agent pair in [`agent_pairs`] order, shared
    /// by all channels. `None` (default): `1/number_of_pairs` each.
    pub pair: Option<Vec<f64>>,
}

impl Default for OpiWeights {
    fn default() -> Self {
        OpiWeights {
            channel: [0.25; 4],
            pair: None,
        }
    }
}

/// Why the OPI could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OpiError {
    /// No agent pairs (fewer than two agents).
    #[error("the OPI needs at least one agent pair (two agents)")]
    NoPairs,
    /// Pair weights given, but not one per pair.
    #[error("{given} pair weights given for {pairs} agent pairs")]
    PairWeightCount {
        /// Number of pair weights given.
        given: usize,
        /// Number of pairs (IAE rows).
        pairs: usize,
    },
    /// A channel weight that is negative or not finite.
    #[error("OPI weight for channel {channel} is {value}; it must be finite and non-negative")]
    ChannelWeight {
        /// Channel name.
        channel: &'static str,
        /// The weight.
        value: f64,
    },
    /// A pair weight that is negative or not finite.
    #[error("OPI weight for pair {pair} is {value}; it must be finite and non-negative")]
    PairWeight {
        /// Pair index.
        pair: usize,
        /// The weight.
        value: f64,
    },
    /// An IAE that is negative or NaN.
    #[error("IAE of channel {channel} for pair {pair} is {value}; it must be non-negative")]
    Iae {
        /// Pair index.
        pair: usize,
        /// Channel name.
        channel: &'static str,
        /// The value.
        value: f64,
    },
}

/// The agent pairs `(a, b)`, `a < b`, of `n` agents in the order the OPI
/// uses: `(0,1), (0,2), …, (0,n−1), (1,2), …` — `n(n−1)/2` pairs.
pub fn agent_pairs(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .collect()
}

impl OpiWeights {
    /// The paper's weights (Eq. 33): ω̂ = 0.25, ω = 1/number_of_pairs.
    pub fn paper() -> Self {
        Self::default()
    }

    /// The pair weights for `pairs` pairs, validated (the default when
    /// [`OpiWeights::pair`] is `None`).
    pub fn pair_weights(&self, pairs: usize) -> Result<Vec<f64>, OpiError> {
        let w = match &self.pair {
            Some(w) if w.len() != pairs => {
                return Err(OpiError::PairWeightCount {
                    given: w.len(),
                    pairs,
                });
            }
            Some(w) => w.clone(),
            None => vec![1.0 / pairs as f64; pairs],
        };
        if let Some((pair, &value)) = w
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || **v < 0.0)
        {
            return Err(OpiError::PairWeight { pair, value });
        }
        Ok(w)
    }

    /// Checks the channel weights and, for `pairs` pairs, the pair weights.
    pub fn validate(&self, pairs: usize) -> Result<(), OpiError> {
        for (k, &value) in self.channel.iter().enumerate() {
            if !value.is_finite() || value < 0.0 {
                return Err(OpiError::ChannelWeight {
                    channel: crate::channel::Channel::from_index(k).symbol(),
                    value,
                });
            }
        }
        self.pair_weights(pairs).map(|_| ())
    }
}

/// The per-channel indices `opi_κ = Σ_j ω_j · IAE_κj` of Eq. (33), in
/// [`Channel::ALL`](crate::channel::Channel::ALL) order. `iae` has one row per agent pair
/// ([`agent_pairs`] order) holding the IAE of x, y, h, ψ.
///
/// IAE values must be non-negative; `+∞` is accepted (a diverged run) and
/// gives an infinite index. Terms with zero weight are skipped, so a zero
/// weight never turns `∞` into NaN.
pub fn channel_indices(iae: &[[f64; 4]], w: &OpiWeights) -> Result<[f64; 4], OpiError> {
    if iae.is_empty() {
        return Err(OpiError::NoPairs);
    }
    w.validate(iae.len())?;
    let pair_w = w.pair_weights(iae.len())?;
    let mut out = [0.0; 4];
    for (pair, (row, &wp)) in iae.iter().zip(&pair_w).enumerate() {
        for (k, &value) in row.iter().enumerate() {
            if value.is_nan() || value < 0.0 {
                return Err(OpiError::Iae {
                    pair,
                    channel: crate::channel::Channel::from_index(k).symbol(),
                    value,
                });
            }
            if wp != 0.0 {
                out[k] += wp * value;
            }
        }
    }
    Ok(out)
}

/// The overall performance index of Eq. (33):
/// `OPI = Σ_κ ω̂_κ · Σ_j ω_j · IAE_κj`. `iae` has one row per agent pair
/// ([`agent_pairs`] order) holding the IAE of x, y, h, ψ; see
/// [`channel_indices`] for the accepted values.
pub fn opi(iae: &[[f64; 4]], w: &OpiWeights) -> Result<f64, OpiError> {
    let per = channel_indices(iae, w)?;
    Ok(per
        .iter()
        .zip(&w.channel)
        .filter(|&(_, &wc)| wc != 0.0)
        .map(|(v, wc)| wc * v)
        .sum())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Channel;
    use crate::paper;
    use approx::assert_relative_eq;

    /// Table 8, one row per pair (L−F1, L−F2, F1−F2), columns x, y, z(h), ψ.
    const TABLE8: [[f64; 4]; 3] = paper::tuning_case_iae_by_pair();

    #[test]
    fn table8_gives_the_printed_opi() {
        let total: f64 = TABLE8.iter().flatten().sum();
        assert_relative_eq!(total, 10.143896, epsilon = 1e-9);
        let v = opi(&TABLE8, &OpiWeights::default()).unwrap();
        assert!((v - paper::TUNING_CASE_OPI).abs() < 1e-6, "{v}");
        assert_relative_eq!(v, total / 12.0, epsilon = 1e-12);
        let per = channel_indices(&TABLE8, &OpiWeights::paper()).unwrap();
        assert_relative_eq!(
            per[0],
            paper::TUNING_CASE_IAE[Channel::X].iter().sum::<f64>() / 3.0,
            epsilon = 1e-12
        );
        // Explicit pair weights equal to the default give the same value.
        let explicit = OpiWeights {
            pair: Some(vec![1.0 / 3.0; 3]),
            ..OpiWeights::default()
        };
        assert_relative_eq!(opi(&TABLE8, &explicit).unwrap(), v, epsilon = 1e-15);
    }

    #[test]
    fn weights_select_terms() {
        let only_x_leader = OpiWeights {
            channel: [1.0, 0.0, 0.0, 0.0],
            pair: Some(vec![1.0, 0.0, 0.0]),
        };
        assert_eq!(opi(&TABLE8, &only_x_leader).unwrap(), TABLE8[0][0]);
        // A zero weight on an infinite IAE does not give NaN.
        let mut rows = TABLE8;
        rows[2][3] = f64::INFINITY;
        let w = OpiWeights {
            channel: [0.25, 0.25, 0.25, 0.0],
            pair: None,
        };
        assert!(opi(&rows, &w).unwrap().is_finite());
        assert_eq!(opi(&rows, &OpiWeights::default()).unwrap(), f64::INFINITY);
    }

    #[test]
    fn errors() {
        let d = OpiWeights::default();
        assert_eq!(opi(&[], &d).unwrap_err(), OpiError::NoPairs);
        let w = OpiWeights {
            pair: Some(vec![0.5, 0.5]),
            ..d.clone()
        };
        assert_eq!(
            opi(&TABLE8, &w).unwrap_err(),
            OpiError::PairWeightCount { given: 2, pairs: 3 }
        );
        let w = OpiWeights {
            channel: [0.25, -1.0, 0.25, 0.25],
            pair: None,
        };
        assert!(matches!(
            opi(&TABLE8, &w).unwrap_err(),
            OpiError::ChannelWeight { channel: "y", .. }
        ));
        let w = OpiWeights {
            pair: Some(vec![0.5, f64::NAN, 0.5]),
            ..d.clone()
        };
        assert!(matches!(
            opi(&TABLE8, &w).unwrap_err(),
            OpiError::PairWeight { pair: 1, .. }
        ));
        let mut rows = TABLE8;
        rows[1][2] = f64::NAN;
        let e = opi(&rows, &d).unwrap_err();
        assert!(matches!(
            e,
            OpiError::Iae {
                pair: 1,
                channel: "h",
                ..
            }
        ));
        assert_eq!(
            e.to_string(),
            "IAE of channel h for pair 1 is NaN; it must be non-negative"
        );
    }

    #[test]
    fn pairs_order() {
        assert_eq!(agent_pairs(3), vec![(0, 1), (0, 2), (1, 2)]);
        assert_eq!(
            agent_pairs(4),
            vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
        );
        assert!(agent_pairs(1).is_empty());
        assert!(agent_pairs(0).is_empty());
        assert_eq!(agent_pairs(7).len(), 21);
    }

    #[test]
    fn weights_deserialize_with_defaults() {
        let w: OpiWeights = serde_json::from_str("{}").unwrap();
        assert_eq!(w, OpiWeights::default());
        let w: OpiWeights = serde_json::from_str(r#"{"pair": [1, 0, 0]}"#).unwrap();
        assert_eq!(w.pair, Some(vec![1.0, 0.0, 0.0]));
        assert_eq!(w.channel, [0.25; 4]);
        let w: OpiWeights = toml::from_str("channel = [1.0, 1.0, 0.0, 0.0]").unwrap();
        assert_eq!(w.channel, [1.0, 1.0, 0.0, 0.0]);
        assert!(serde_json::from_str::<OpiWeights>(r#"{"pairs": [1]}"#).is_err());
    }
}
