//! The network between agents (`[network]`): broadcasts, latency, loss,
//! range limits, link failures, and what each receiver holds of each
//! in-neighbour, which is what its controller sees through
//! [`TeamView::with_received`](crate::control::TeamView::with_received).
//!
//! Without `[network]` nothing here runs and every controller reads the
//! exact snapshot, as in the paper.
//!
//! ## One control instant
//!
//! [`Network::exchange`] runs at every control instant t = n·dt, after the
//! team snapshot (each agent's sample: what it measures of itself) and
//! before the controllers:
//!
//! 1. **Broadcasts.** Agent j broadcasts at the control instants k (counted
//!    from 0) with k ≡ phase (mod period), its `broadcast_period` in control
//!    periods; with a `trigger`, such an instant sends only when some
//!    channel c moved more than its threshold from what j last sent,
//!    |q_c − q_c,sent| > θ_c (the ∞-norm of the deviation scaled per
//!    channel), at least `min_interval` after the last broadcast, or when
//!    `max_interval` has passed. A message carries the sample of the
//!    instant it is sent at (its time stamp). The broadcast leaves after a
//!    jitter, uniform in [0, `jitter`], the same for all its receivers.
//! 2. **Links.** The message is offered to every link j → i of any graph of
//!    the schedule (a receiver keeps listening to the agents of the other
//!    graphs too, so a switch finds its holds filled). On each link, in this
//!    order: a link failure of `[[network.failures]]` covering the send time
//!    drops it; a 3-D distance between the two agents' true positions above
//!    `range` at the send time drops it; the loss model drops it
//!    (Bernoulli, or Gilbert–Elliott, whose state moves once per offered
//!    message); otherwise it is due at send time + jitter + a latency drawn
//!    for it.
//! 3. **Delivery.** Every message due at or before t is delivered (a
//!    message is usable at the first control instant at or after its
//!    arrival). The receiver keeps, per in-edge, the latest message **by
//!    time stamp**: a message older than the one it holds (overtaken on the
//!    way) is counted as delivered and stale, and dropped — a zero-order
//!    hold of the newest information, never of the latest arrival.
//! 4. **Views.** The held samples of the graph in force are laid out by the
//!    graph's CSR edge position for the controllers, each optionally
//!    extrapolated with its own velocity, q + q̇·age (`extrapolate`), age =
//!    t − time stamp; the ages of the information the followers use are
//!    accumulated for the metrics.
//!
//! Before the first message arrives on an edge the receiver holds the
//! sender's exact sample at t = 0 (the initial state is known to all, as
//! agreed before take-off); its age grows from 0.
//!
//! ## Delay models
//!
//! - `neighbours` (default): the own state in the consensus differences is
//!   the agent's current sample, its in-neighbours' are as held:
//!   Σⱼ aᵢⱼ[(qⱼ(t − τᵢⱼ) − ρⱼ) − (qᵢ(t) − ρᵢ)].
//! - `uniform`: the whole consensus term is delayed. Each agent also
//!   receives its own broadcasts over a loopback link with the file-level
//!   `latency` (no loss, range or failure; its jitter applies), held and
//!   extrapolated like the rest, and that is the own sample of its
//!   consensus differences: Σⱼ aᵢⱼ[(qⱼ(t − τᵢⱼ) − ρⱼ) − (qᵢ(t − τᵢᵢ) − ρᵢ)].
//!   With a constant latency τ that is a whole multiple of the control
//!   period, broadcasts every control period and no loss, every consensus
//!   term uses states exactly τ old (before t = τ, the exact states at 0:
//!   the constant initial history), the model x_i(t − τ) − x_j(t − τ) of the
//!   classical analysis (Olfati-Saber & Murray 2004). The local damping
//!   −k·q̇ᵢ of Eq. (25) is the agent's own feedback and stays current in
//!   both models.
//!
//! The formation heading of a leader frame and the leader's sample the
//! followers' trace targets use stay exact: offsets are the formation's
//! definition, evaluated centrally; each message carries its sender's
//! offsets ρⱼ as they were at its time stamp.
//!
//! ## Bounded memory
//!
//! Messages in flight sit on their link in a buffer of
//! ⌈(L_max + J)/P⌉ + 1 slots (L_max the link's largest latency, J its
//! sender's jitter, P the sender's broadcast period): a message is in flight
//! at most L_max + J, broadcasts are at least P apart, so no more can be in
//! flight at once; the payload (the sample) is stored once per broadcast in
//! the sender's ring of ⌈(L_max + J)/P⌉ + 2 entries, the links hold
//! (sequence number, due time). Every unbounded latency distribution needs
//! its `max`. The memory is O(N + E·window), fixed at construction, never
//! growing with the run.
//!
//! ## Randomness
//!
//! Every draw comes from a stream of [`Stream::keyed`] on `[sim] seed`:
//! `network.latency` and `network.loss` per link (`"from->to"`; the
//! loopback `"id->id"`), `network.jitter` and `network.phase` per agent.
//! A link's draws depend on nothing but its own messages, so they are the
//! same on any number of threads and do not shift when an unrelated agent
//! or link is added. A constant latency and no loss draw nothing.
//!
//! ## Cost
//!
//! Per control instant O(N + E): each broadcast visits its sender's links,
//! each link with something due scans its (bounded) buffer, and the held
//! samples of the graph in force are copied into the view. Nothing is
//! allocated.

pub mod config;
pub mod dist;
mod metrics;

#[cfg(test)]
mod tests;

pub use config::{
    AgentNet, DelayModel, LinkSpec, NetworkSection, NetworkSpec, Phase, Trigger, validate,
};
pub use dist::{Latency, LatencySampler, Loss};
pub use metrics::{AgeMetric, AgentNetMetrics, EdgeNetMetrics, NetworkMetrics};

use crate::control::{ChannelSample, TeamView};
use crate::rng::Stream;
use crate::scenario::{Role, Scenario};
use dist::LossProcess;

/// Tolerance of a due time [steps]: a message due at n + 10⁻⁶ steps (a
/// latency that is a multiple of dt, up to rounding) is usable at step n.
const DUE_EPS: f64 = 1e-6;

/// Above this many agents `metrics.network.edges` is left out.
pub const EDGE_METRICS_MAX_AGENTS: usize = 60;

/// A sample and the step of its time stamp.
#[derive(Clone, Copy, Debug, Default)]
struct Held {
    sample: ChannelSample,
    step: u64,
}

/// A broadcast kept in its sender's ring.
#[derive(Clone, Copy, Debug, Default)]
struct Payload {
    held: Held,
    seq: u64,
}

/// A message on its way: which broadcast, and when it is due [steps].
#[derive(Clone, Copy, Debug, Default)]
struct InFlight {
    seq: u64,
    due: f64,
}

/// Ages of the information used [steps].
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct AgeSum {
    pub(crate) sum: u64,
    pub(crate) max: u64,
    pub(crate) n: u64,
}

impl AgeSum {
    #[inline]
    fn add(&mut self, age: u64) {
        self.sum += age;
        self.max = self.max.max(age);
        self.n += 1;
    }

    pub(crate) fn merge(&mut self, o: &AgeSum) {
        self.sum += o.sum;
        self.max = self.max.max(o.max);
        self.n += o.n;
    }
}

/// Message counts of one link.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counts {
    pub(crate) sent: u64,
    pub(crate) delivered: u64,
    pub(crate) lost_channel: u64,
    pub(crate) lost_range: u64,
    pub(crate) lost_link_down: u64,
    pub(crate) stale: u64,
    /// Control instants at which the hold was too old to use.
    pub(crate) expired: u64,
    pub(crate) age: AgeSum,
}

/// One directed link at run time.
struct Link {
    from: usize,
    to: usize,
    latency: LatencySampler,
    lat_rng: Option<Box<Stream>>,
    loss: LossProcess,
    loss_rng: Option<Box<Stream>>,
    /// range² [m²] (∞: unlimited).
    range_sq: f64,
    /// Its failure windows in `Network::failures`.
    failures: std::ops::Range<usize>,
    /// Its buffer in `Network::bag`: offset, capacity, length.
    bag_off: usize,
    bag_cap: usize,
    bag_len: usize,
    /// Earliest due time in the buffer [steps] (∞: empty).
    next_due: f64,
    counts: Counts,
}

/// One agent's broadcasting at run time.
struct Sender {
    period: u64,
    phase: u64,
    jitter: f64,
    jitter_rng: Option<Box<Stream>>,
    trigger: Option<Trigger>,
    /// What it last sent, and at which control instant.
    last_q: [f64; 4],
    last_k: u64,
    /// Number of its last broadcast (0: none yet).
    seq: u64,
    /// Its ring in `Network::ring`.
    ring_off: usize,
    ring_cap: usize,
    broadcasts: u64,
    /// Its links in `Network::out_links`.
    out: std::ops::Range<usize>,
}

/// The network of a run: senders, links, messages in flight, holds and the
/// views laid out for the controllers.
pub struct Network {
    dt: f64,
    control_every: u64,
    model: DelayModel,
    extrapolate: bool,
    max_age: Option<u64>,
    senders: Vec<Sender>,
    ring: Vec<Payload>,
    out_links: Vec<u32>,
    links: Vec<Link>,
    holds: Vec<Held>,
    /// Loopback links and holds (the `uniform` model; empty otherwise).
    loops: Vec<Link>,
    own_holds: Vec<Held>,
    bag: Vec<InFlight>,
    failures: Vec<(u64, u64)>,
    /// Per graph of the schedule: CSR edge position → link.
    maps: Vec<Vec<u32>>,
    /// The held samples of the graph in force, by CSR edge position.
    received: Vec<ChannelSample>,
    /// Whether each is young enough to use (with `max_age`; else empty).
    live: Vec<bool>,
    /// The own samples of the consensus terms (`uniform`).
    own: Vec<ChannelSample>,
    follower: Vec<bool>,
    own_age: Vec<AgeSum>,
    started: bool,
    overflow: u64,
}

/// The buffer slots for a largest delay `delay` and a broadcast period
/// `period` of `period_steps` steps: ⌈delay/period⌉ + `extra`, where a
/// delay within the due tolerance of a whole number of periods counts as
/// that number (as deliveries do).
fn slots(delay: f64, period: f64, period_steps: f64, extra: usize) -> usize {
    let tol = 1e-9_f64.min(0.5 * DUE_EPS / period_steps);
    (delay / period - tol).ceil().max(0.0) as usize + extra
}

impl Link {
    /// The run-time link of `spec` (`key` names its streams).
    fn new(
        spec: &LinkSpec,
        seed: u64,
        key: &str,
        failures: std::ops::Range<usize>,
        bag: (usize, usize),
    ) -> Self {
        let stream = |purpose: &str| Some(Box::new(Stream::keyed(seed, purpose, key)));
        Link {
            from: spec.from,
            to: spec.to,
            latency: LatencySampler::new(spec.latency),
            lat_rng: if spec.latency.is_random() {
                stream("network.latency")
            } else {
                None
            },
            loss: LossProcess::new(spec.loss),
            loss_rng: if spec.loss.is_random() {
                stream("network.loss")
            } else {
                None
            },
            range_sq: spec.range.map_or(f64::INFINITY, |r| r * r),
            failures,
            bag_off: bag.0,
            bag_cap: bag.1,
            bag_len: 0,
            next_due: f64::INFINITY,
            counts: Counts::default(),
        }
    }
}

impl Network {
    /// The network of scenario `sc` as `spec` describes it (`None` without
    /// `[network]`).
    pub fn new(sc: &Scenario) -> Option<Self> {
        let spec = sc.network.as_ref()?;
        let n = sc.agents.len();
        let seed = sc.sim.seed;
        let dt = sc.sim.dt;
        let dtc = dt * sc.sim.control_every as f64;
        let uniform = spec.delay_model == DelayModel::Uniform;
        let ids: Vec<&str> = sc.agents.iter().map(|a| a.id.as_str()).collect();

        // Out-links of each sender (links are sorted by receiver).
        let mut out_off = vec![0usize; n + 1];
        for l in &spec.links {
            out_off[l.from + 1] += 1;
        }
        for j in 0..n {
            out_off[j + 1] += out_off[j];
        }
        let mut fill = out_off.clone();
        let mut out_links = vec![0u32; spec.links.len()];
        for (e, l) in spec.links.iter().enumerate() {
            out_links[fill[l.from]] = e as u32;
            fill[l.from] += 1;
        }

        // Senders and their rings.
        let mut ring_len = 0;
        let mut senders = Vec::with_capacity(n);
        for (j, a) in spec.agents.iter().enumerate() {
            let period_s = a.period as f64 * dtc;
            let mut delay: f64 = 0.0;
            for &e in &out_links[out_off[j]..out_off[j + 1]] {
                delay = delay.max(spec.links[e as usize].latency.max());
            }
            if uniform {
                delay = delay.max(spec.self_latency.max());
            }
            let ring_cap = slots(delay + a.jitter, period_s, period_s / dt, 2);
            let phase = match a.phase {
                Phase::Fixed(k) => k,
                Phase::Random => {
                    Stream::keyed(seed, "network.phase", ids[j]).index(a.period as usize) as u64
                }
            };
            senders.push(Sender {
                period: a.period,
                phase,
                jitter: a.jitter,
                jitter_rng: (a.jitter > 0.0)
                    .then(|| Box::new(Stream::keyed(seed, "network.jitter", ids[j]))),
                trigger: a.trigger,
                last_q: [0.0; 4],
                last_k: 0,
                seq: 0,
                ring_off: ring_len,
                ring_cap,
                broadcasts: 0,
                out: out_off[j]..out_off[j + 1],
            });
            ring_len += ring_cap;
        }

        // Links, their buffers and failure windows.
        let mut bag_len = 0;
        let mut failures = Vec::new();
        let mut links = Vec::with_capacity(spec.links.len());
        for l in &spec.links {
            let s = &senders[l.from];
            let period_s = s.period as f64 * dtc;
            let cap = slots(l.latency.max() + s.jitter, period_s, period_s / dt, 1);
            let f0 = failures.len();
            failures.extend_from_slice(&l.failures);
            let key = format!("{}->{}", ids[l.from], ids[l.to]);
            links.push(Link::new(l, seed, &key, f0..failures.len(), (bag_len, cap)));
            bag_len += cap;
        }
        let mut loops = Vec::new();
        if uniform {
            for (i, id) in ids.iter().enumerate() {
                let s = &senders[i];
                let period_s = s.period as f64 * dtc;
                let cap = slots(
                    spec.self_latency.max() + s.jitter,
                    period_s,
                    period_s / dt,
                    1,
                );
                let own = LinkSpec {
                    from: i,
                    to: i,
                    latency: spec.self_latency,
                    loss: Loss::None,
                    range: None,
                    failures: Vec::new(),
                };
                let key = format!("{id}->{id}");
                let f = failures.len();
                loops.push(Link::new(&own, seed, &key, f..f, (bag_len, cap)));
                bag_len += cap;
            }
        }

        // CSR position → link, per graph.
        let maps: Vec<Vec<u32>> = sc
            .graphs
            .iter()
            .map(|(_, g)| {
                g.edges()
                    .map(|(j, i, _)| spec.link(j, i).expect("every graph edge is a link") as u32)
                    .collect()
            })
            .collect();
        let widest = maps.iter().map(Vec::len).max().unwrap_or(0);
        Some(Network {
            dt,
            control_every: sc.sim.control_every as u64,
            model: spec.delay_model,
            extrapolate: spec.extrapolate,
            max_age: spec.max_age,
            senders,
            ring: vec![Payload::default(); ring_len],
            out_links,
            holds: vec![Held::default(); links.len()],
            links,
            own_holds: vec![Held::default(); loops.len()],
            own: vec![ChannelSample::default(); loops.len()],
            own_age: vec![AgeSum::default(); loops.len()],
            loops,
            bag: vec![InFlight::default(); bag_len],
            failures,
            maps,
            received: vec![ChannelSample::default(); widest],
            live: vec![true; if spec.max_age.is_some() { widest } else { 0 }],
            follower: sc.agents.iter().map(|a| a.role == Role::Follower).collect(),
            started: false,
            overflow: 0,
        })
    }

    /// The delay model.
    pub fn delay_model(&self) -> DelayModel {
        self.model
    }

    /// Agent `me`'s view `view` (of the graph in force at the last
    /// [`Network::exchange`]) through the network: what it holds.
    #[inline]
    pub fn view<'a>(&'a self, view: TeamView<'a>) -> TeamView<'a> {
        let own = (self.model == DelayModel::Uniform).then_some(&self.own[..]);
        let live = self.max_age.map(|_| &self.live[..]);
        view.with_received(&self.received, live, own)
    }

    /// The held samples of the graph in force by CSR edge position (as the
    /// last [`Network::exchange`] laid them out).
    pub fn received(&self) -> &[ChannelSample] {
        &self.received
    }

    /// Slots of the senders' rings and of the links' buffers (fixed at
    /// construction).
    pub fn capacity(&self) -> (usize, usize) {
        (self.ring.len(), self.bag.len())
    }

    /// Messages dropped because a buffer was full (0 by construction; a
    /// test checks it).
    pub fn overflow(&self) -> u64 {
        self.overflow
    }

    /// Messages in flight now, over all links (loopbacks not counted).
    pub fn in_flight(&self) -> u64 {
        self.links.iter().map(|l| l.bag_len as u64).sum()
    }

    /// The exchange at the control instant of step `step` (t = step·dt):
    /// broadcasts of the snapshot `team`, losses, deliveries, and the view
    /// of graph `graph` (its index in the schedule) laid out for the
    /// controllers. `position(i)` is agent i's true position (x, y, h) [m]
    /// for the range limits.
    pub fn exchange(
        &mut self,
        step: usize,
        team: &[ChannelSample],
        graph: usize,
        position: impl Fn(usize) -> [f64; 3],
    ) {
        let n = step as u64;
        let k = n / self.control_every;
        if !self.started {
            self.start(team, n, k);
        }
        self.broadcast(team, n, k, &position);
        let Network {
            links,
            holds,
            loops,
            own_holds,
            bag,
            ring,
            senders,
            overflow,
            ..
        } = self;
        let now = n as f64 + DUE_EPS;
        for (l, h) in links.iter_mut().zip(holds.iter_mut()) {
            if l.next_due <= now {
                deliver(l, h, bag, ring, &senders[l.from], now, overflow);
            }
        }
        for (l, h) in loops.iter_mut().zip(own_holds.iter_mut()) {
            if l.next_due <= now {
                deliver(l, h, bag, ring, &senders[l.from], now, overflow);
            }
        }
        self.lay_out(n, graph);
    }

    /// Before the first exchange: every hold is its sender's exact sample at
    /// the first instant, what each agent sent so far too.
    fn start(&mut self, team: &[ChannelSample], n: u64, k: u64) {
        for (l, h) in self.links.iter().zip(&mut self.holds) {
            *h = Held {
                sample: team[l.from],
                step: n,
            };
        }
        for (i, h) in self.own_holds.iter_mut().enumerate() {
            *h = Held {
                sample: team[i],
                step: n,
            };
        }
        for (s, t) in self.senders.iter_mut().zip(team) {
            s.last_q = t.q;
            s.last_k = k;
        }
        self.started = true;
    }

    /// Every agent whose broadcast instant this is sends its sample.
    fn broadcast(
        &mut self,
        team: &[ChannelSample],
        n: u64,
        k: u64,
        position: &impl Fn(usize) -> [f64; 3],
    ) {
        let dt = self.dt;
        for (j, me) in team.iter().enumerate() {
            let s = &mut self.senders[j];
            if k < s.phase || !(k - s.phase).is_multiple_of(s.period) {
                continue;
            }
            let q = me.q;
            if let Some(tr) = &s.trigger {
                let since = k - s.last_k;
                let heartbeat = tr.max_interval.is_some_and(|m| since >= m);
                let moved = (0..4).any(|c| (q[c] - s.last_q[c]).abs() > tr.threshold[c]);
                if !heartbeat && (since < tr.min_interval || !moved) {
                    continue;
                }
            }
            s.seq += 1;
            s.broadcasts += 1;
            s.last_q = q;
            s.last_k = k;
            let seq = s.seq;
            self.ring[s.ring_off + (seq % s.ring_cap as u64) as usize] = Payload {
                held: Held {
                    sample: *me,
                    step: n,
                },
                seq,
            };
            let jitter = match &mut s.jitter_rng {
                Some(r) => s.jitter * r.uniform(),
                None => 0.0,
            };
            for e in s.out.clone() {
                let l = &mut self.links[self.out_links[e] as usize];
                l.counts.sent += 1;
                if l.failures.clone().any(|f| {
                    let (a, b) = self.failures[f];
                    a <= n && n < b
                }) {
                    l.counts.lost_link_down += 1;
                    continue;
                }
                if l.range_sq.is_finite() {
                    let (a, b) = (position(l.from), position(l.to));
                    let d2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2);
                    if d2.is_nan() || d2 > l.range_sq {
                        l.counts.lost_range += 1;
                        continue;
                    }
                }
                if l.loss.lost(l.loss_rng.as_deref_mut()) {
                    l.counts.lost_channel += 1;
                    continue;
                }
                let latency = l.latency.sample(l.lat_rng.as_deref_mut());
                post(
                    l,
                    &mut self.bag,
                    seq,
                    n as f64 + (jitter + latency) / dt,
                    &mut self.overflow,
                );
            }
            if let Some(l) = self.loops.get_mut(j) {
                l.counts.sent += 1;
                let latency = l.latency.sample(l.lat_rng.as_deref_mut());
                post(
                    l,
                    &mut self.bag,
                    seq,
                    n as f64 + (jitter + latency) / dt,
                    &mut self.overflow,
                );
            }
        }
    }

    /// The held samples of graph `graph` into the view, extrapolated if
    /// asked; the ages of what the followers use.
    fn lay_out(&mut self, n: u64, graph: usize) {
        let (dt, extrapolate) = (self.dt, self.extrapolate);
        let sample = |h: &Held| -> ChannelSample {
            if !extrapolate {
                return h.sample;
            }
            let age = (n - h.step) as f64 * dt;
            let mut s = h.sample;
            for c in 0..4 {
                s.q[c] += s.qd[c] * age;
            }
            s
        };
        let max_age = self.max_age.unwrap_or(u64::MAX);
        if let Some(map) = self.maps.get(graph) {
            for (k, (slot, &e)) in self.received.iter_mut().zip(map).enumerate() {
                let e = e as usize;
                let h = &self.holds[e];
                *slot = sample(h);
                let l = &mut self.links[e];
                let age = n - h.step;
                let live = age <= max_age;
                if let Some(m) = self.live.get_mut(k) {
                    *m = live;
                }
                if self.follower[l.to] {
                    if live {
                        l.counts.age.add(age);
                    } else {
                        l.counts.expired += 1;
                    }
                }
            }
        }
        for (i, h) in self.own_holds.iter().enumerate() {
            self.own[i] = sample(h);
            if self.follower[i] {
                self.own_age[i].add(n - h.step);
            }
        }
    }

    /// The metrics so far (`ids`: agent ids in scenario order).
    pub fn metrics(&self, ids: &[String]) -> NetworkMetrics {
        metrics::collect(self, ids)
    }
}

/// Puts message `seq`, due at `due` [steps], on link `l`.
#[inline]
fn post(l: &mut Link, bag: &mut [InFlight], seq: u64, due: f64, overflow: &mut u64) {
    if l.bag_len == l.bag_cap {
        // Cannot happen (see the module documentation); counted, not kept.
        *overflow += 1;
        return;
    }
    bag[l.bag_off + l.bag_len] = InFlight { seq, due };
    l.bag_len += 1;
    l.next_due = l.next_due.min(due);
}

/// Delivers every message of link `l` due by `now` [steps] into its hold
/// `h` (the newest by time stamp wins).
fn deliver(
    l: &mut Link,
    h: &mut Held,
    bag: &mut [InFlight],
    ring: &[Payload],
    sender: &Sender,
    now: f64,
    overflow: &mut u64,
) {
    let slots = &mut bag[l.bag_off..l.bag_off + l.bag_cap];
    let mut next = f64::INFINITY;
    // Whether `h` came from this delivery (then a newer one supersedes it
    // unused: stale, whatever the order the buffer is scanned in).
    let mut fresh = false;
    let mut i = 0;
    while i < l.bag_len {
        let m = slots[i];
        if m.due > now {
            next = next.min(m.due);
            i += 1;
            continue;
        }
        let p = &ring[sender.ring_off + (m.seq % sender.ring_cap as u64) as usize];
        if p.seq != m.seq {
            // Overwritten in the ring: cannot happen (module documentation).
            *overflow += 1;
        } else {
            l.counts.delivered += 1;
            if p.held.step >= h.step {
                l.counts.stale += u64::from(fresh);
                *h = p.held;
                fresh = true;
            } else {
                l.counts.stale += 1;
            }
        }
        l.bag_len -= 1;
        slots[i] = slots[l.bag_len];
    }
    l.next_due = next;
}
