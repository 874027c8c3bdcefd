//! `metrics.network` of `summary.json`: messages sent, delivered and lost
//! (totals, per agent, per edge for small teams), the achieved loss rate,
//! and the age of the information the followers used.

use super::{AgeSum, Counts, DelayModel, EDGE_METRICS_MAX_AGENTS, Network};
use serde::Serialize;
use std::collections::BTreeMap;

/// Age of the information used at the control instants: the time since the
/// time stamp of each held sample a follower's controller read (one per
/// in-edge of the graph in force per control instant).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AgeMetric {
    /// Mean age [s] (null without samples).
    pub mean: Option<f64>,
    /// Largest age [s] (null without samples).
    pub max: Option<f64>,
    /// Number of (control instant, edge) samples.
    pub samples: u64,
}

impl AgeMetric {
    fn of(a: &AgeSum, dt: f64) -> Self {
        let some = a.n > 0;
        AgeMetric {
            mean: some.then(|| a.sum as f64 * dt / a.n as f64),
            max: some.then_some(a.max as f64 * dt),
            samples: a.n,
        }
    }
}

/// One agent's messages.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AgentNetMetrics {
    /// Its broadcasts.
    pub broadcasts: u64,
    /// Messages it offered to its links (broadcasts × out-links).
    pub sent: u64,
    /// Of those, delivered.
    pub delivered: u64,
    /// Of those, lost (channel, range, link failures).
    pub lost: u64,
    /// Messages delivered to it over its in-links.
    pub received: u64,
    /// Age of what it used (as a follower).
    pub age: AgeMetric,
}

/// One link's messages.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EdgeNetMetrics {
    /// Offered.
    pub sent: u64,
    /// Delivered (stale ones included).
    pub delivered: u64,
    /// Lost: `lost_channel + lost_range + lost_link_down`.
    pub lost: u64,
    /// Lost by the loss model.
    pub lost_channel: u64,
    /// Dropped by the range limit.
    pub lost_range: u64,
    /// Dropped by a link failure.
    pub lost_link_down: u64,
    /// Delivered after a newer message (not used).
    pub stale: u64,
    /// Control instants at which its receiver (a follower) could not use
    /// it: the held message older than `max_age`.
    pub expired: u64,
    /// In flight at the end.
    pub in_flight: u64,
    /// lost / (sent − in_flight) (null when nothing was settled).
    pub loss_rate: Option<f64>,
    /// Age of what its receiver used from it.
    pub age: AgeMetric,
}

/// `metrics.network`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NetworkMetrics {
    /// `neighbours` or `uniform`.
    pub delay_model: DelayModel,
    /// Broadcasts of all agents.
    pub broadcasts: u64,
    /// Messages offered to links (a broadcast to k receivers is k).
    pub sent: u64,
    /// Delivered (stale ones included).
    pub delivered: u64,
    /// Lost: `lost_channel + lost_range + lost_link_down`.
    pub lost: u64,
    /// Lost by the loss models.
    pub lost_channel: u64,
    /// Dropped by range limits.
    pub lost_range: u64,
    /// Dropped by link failures.
    pub lost_link_down: u64,
    /// Delivered after a newer message from the same sender (not used).
    pub stale: u64,
    /// (Control instant, in-edge of a follower) pairs left out because the
    /// held message was older than `max_age` (not in `age`).
    pub expired: u64,
    /// In flight at the end (`sent = delivered + lost + in_flight`).
    pub in_flight: u64,
    /// The achieved loss rate lost / (sent − in_flight) (null when nothing
    /// was settled).
    pub loss_rate: Option<f64>,
    /// Age of the information the followers used, over their in-edges.
    pub age: AgeMetric,
    /// Under `uniform`: age of the own samples in the followers' consensus
    /// terms (null under `neighbours`).
    pub own_age: Option<AgeMetric>,
    /// Per agent, by id.
    pub agents: BTreeMap<String, AgentNetMetrics>,
    /// Per link `"from->to"`, up to [`EDGE_METRICS_MAX_AGENTS`] agents
    /// (null beyond).
    pub edges: Option<BTreeMap<String, EdgeNetMetrics>>,
}

/// One agent's sums over its links.
#[derive(Clone, Copy, Default)]
struct PerAgent {
    /// Over its out-links.
    sent: u64,
    delivered: u64,
    lost: u64,
    /// Over its in-links.
    received: u64,
    age: AgeSum,
}

fn lost(c: &Counts) -> u64 {
    c.lost_channel + c.lost_range + c.lost_link_down
}

fn rate(lost: u64, settled: u64) -> Option<f64> {
    (settled > 0).then(|| lost as f64 / settled as f64)
}

/// The metrics of `net` so far.
pub(super) fn collect(net: &Network, ids: &[String]) -> NetworkMetrics {
    let dt = net.dt;
    let n = ids.len();
    let mut total = Counts::default();
    let mut in_flight = 0;
    let mut per_agent = vec![PerAgent::default(); n];
    let mut edges = (n <= EDGE_METRICS_MAX_AGENTS).then(BTreeMap::new);
    for l in &net.links {
        let c = &l.counts;
        total.sent += c.sent;
        total.delivered += c.delivered;
        total.lost_channel += c.lost_channel;
        total.lost_range += c.lost_range;
        total.lost_link_down += c.lost_link_down;
        total.stale += c.stale;
        total.expired += c.expired;
        total.age.merge(&c.age);
        in_flight += l.bag_len as u64;
        let a = &mut per_agent[l.from];
        a.sent += c.sent;
        a.delivered += c.delivered;
        a.lost += lost(c);
        per_agent[l.to].received += c.delivered;
        per_agent[l.to].age.merge(&c.age);
        if let Some(e) = &mut edges {
            let lost = lost(c);
            let flying = l.bag_len as u64;
            e.insert(
                format!("{}->{}", ids[l.from], ids[l.to]),
                EdgeNetMetrics {
                    sent: c.sent,
                    delivered: c.delivered,
                    lost,
                    lost_channel: c.lost_channel,
                    lost_range: c.lost_range,
                    lost_link_down: c.lost_link_down,
                    stale: c.stale,
                    expired: c.expired,
                    in_flight: flying,
                    loss_rate: rate(lost, c.sent - flying),
                    age: AgeMetric::of(&c.age, dt),
                },
            );
        }
    }
    let lost_total = lost(&total);
    let agents = ids
        .iter()
        .zip(&net.senders)
        .zip(per_agent)
        .map(|((id, s), a)| {
            (
                id.clone(),
                AgentNetMetrics {
                    broadcasts: s.broadcasts,
                    sent: a.sent,
                    delivered: a.delivered,
                    lost: a.lost,
                    received: a.received,
                    age: AgeMetric::of(&a.age, dt),
                },
            )
        })
        .collect();
    let own_age = (net.model == DelayModel::Uniform).then(|| {
        let mut a = AgeSum::default();
        for o in &net.own_age {
            a.merge(o);
        }
        AgeMetric::of(&a, dt)
    });
    NetworkMetrics {
        delay_model: net.model,
        broadcasts: net.senders.iter().map(|s| s.broadcasts).sum(),
        sent: total.sent,
        delivered: total.delivered,
        lost: lost_total,
        lost_channel: total.lost_channel,
        lost_range: total.lost_range,
        lost_link_down: total.lost_link_down,
        stale: total.stale,
        expired: total.expired,
        in_flight,
        loss_rate: rate(lost_total, total.sent - in_flight),
        age: AgeMetric::of(&total.age, dt),
        own_age,
        agents,
        edges,
    }
}
