//! `rotorsync check`: validate, describe, analyse the graph and predict the
//! consensus modes from the linearised laws.

use super::load_scenario;
use crate::error::CliResult;
use rotorsync::Channel;
use rotorsync::control::ConsensusGains;
use rotorsync::graph::{Complex64, ModeModel};
use rotorsync::scenario::{ControllerSpec, Role, Scenario};
use std::fmt::Write;
use std::path::Path;

/// Prints what would run.
pub fn check(path: &Path) -> CliResult {
    let sc = load_scenario(path)?;
    print!("{}", describe(&sc));
    Ok(())
}

fn fmt_complex(z: &Complex64) -> String {
    if z.im.abs() < 1e-12 {
        format!("{:.4}", z.re)
    } else {
        format!("{:.4}{:+.4}i", z.re, z.im)
    }
}

/// A human-readable description of a validated scenario.
pub fn describe(sc: &Scenario) -> String {
    let mut s = String::new();
    let s_ = &mut s;
    let _ = writeln!(s_, "scenario `{}` is valid", sc.name);
    if !sc.description.is_empty() {
        let _ = writeln!(s_, "  {}", sc.description);
    }
    let _ = writeln!(
        s_,
        "time: dt = {} s, t_final = {} s, {} steps, control every {} step(s), trace every {} step(s), integrator {:?}",
        sc.sim.dt,
        sc.sim.t_final,
        sc.sim.steps,
        sc.sim.control_every,
        sc.sim.record_every,
        sc.sim.integrator
    );
    let _ = writeln!(s_, "agents:");
    for a in &sc.agents {
        let nonzero: Vec<String> = rotorsync::model::STATE_NAMES
            .iter()
            .zip(a.initial)
            .filter(|(_, v)| *v != 0.0)
            .map(|(n, v)| format!("{n}={v}"))
            .collect();
        let _ = writeln!(
            s_,
            "  {:<8} {:<9} {:<32} m={} initial [{}]{}",
            a.id,
            format!("{:?}", a.role).to_lowercase(),
            a.controller.kind(),
            a.vehicle.m,
            nonzero.join(", "),
            if a.disturbances.is_empty() {
                String::new()
            } else {
                format!(", {} disturbance(s)", a.disturbances.len())
            }
        );
    }
    for (t, g) in &sc.graphs {
        let _ = writeln!(s_, "graph from t = {t} s: {} edge(s)", g.edge_count());
        for (from, to, w) in g.edges() {
            let _ = writeln!(
                s_,
                "  {} -> {} (weight {w})",
                sc.agents[from].id, sc.agents[to].id
            );
        }
        let l = g.laplacian();
        let _ = writeln!(
            s_,
            "  Laplacian L = Δ − A (Eq. 8), rows = what each agent receives:"
        );
        for i in 0..l.nrows() {
            let row: Vec<String> = (0..l.ncols())
                .map(|j| format!("{:6.2}", l[(i, j)]))
                .collect();
            let _ = writeln!(s_, "    {:<8} [{}]", sc.agents[i].id, row.join(" "));
        }
        match g.laplacian_eigenvalues() {
            Ok(ev) => {
                let _ = writeln!(
                    s_,
                    "  eig(L) = {{{}}}",
                    ev.iter().map(fmt_complex).collect::<Vec<_>>().join(", ")
                );
            }
            Err(e) => {
                let _ = writeln!(s_, "  eig(L): {e}");
            }
        }
        let lambdas = match sc.leader {
            Some(l) => {
                let _ = writeln!(
                    s_,
                    "  every follower is reachable from the leader `{}` (directed spanning tree)",
                    sc.agents[l].id
                );
                g.reduced_laplacian_eigenvalues(l)
            }
            None => {
                let roots: Vec<&str> = g
                    .spanning_tree_roots()
                    .iter()
                    .map(|&i| sc.agents[i].id.as_str())
                    .collect();
                let _ = writeln!(
                    s_,
                    "  leaderless; spanning-tree roots: {}",
                    roots.join(", ")
                );
                g.laplacian_eigenvalues()
                    .map(|v| v.into_iter().filter(|z| z.norm() > 1e-9).collect())
            }
        };
        let Ok(lambdas) = lambdas else { continue };
        let _ = writeln!(
            s_,
            "  followers' eigenvalues λ = {{{}}}",
            lambdas
                .iter()
                .map(fmt_complex)
                .collect::<Vec<_>>()
                .join(", ")
        );
        // Linear prediction for the first follower's gains and vehicle.
        if let Some(f) = sc.agents.iter().find(|a| a.role == Role::Follower)
            && let ControllerSpec::Follower(cfg) = &f.controller
        {
            let k: &ConsensusGains = &cfg.gains;
            let models = [
                (
                    Channel::X.name(),
                    ModeModel::translational(k.k_x, k.K_x),
                    "s² + k_x s + K_x λ",
                ),
                (
                    Channel::Y.name(),
                    ModeModel::translational(k.k_y, k.K_y),
                    "s² + k_y s + K_y λ",
                ),
                (
                    Channel::Altitude.name(),
                    ModeModel::altitude(k.K_z1, k.K_z2, f.vehicle.m),
                    "s² + (K_z2 λ/m) s + K_z1 λ/m",
                ),
                (
                    Channel::Psi.name(),
                    ModeModel::yaw(k.K_psi1, k.K_psi2, f.vehicle.izz),
                    "s² + (K_ψ2 λ/I_zz) s + K_ψ1 λ/I_zz",
                ),
            ];
            let _ = writeln!(
                s_,
                "  linear prediction of the consensus modes (gains of `{}`):",
                f.id
            );
            for (name, m, poly) in models {
                let _ = writeln!(s_, "    {name:<8} roots of {poly}:");
                for p in m.predict(&lambdas) {
                    let _ = writeln!(
                        s_,
                        "      λ = {:<10} roots {:<22} {:<22} decay {:.3}/s, 2% settling ≈ {:.2} s{}",
                        fmt_complex(&p.lambda),
                        fmt_complex(&p.roots[0]),
                        fmt_complex(&p.roots[1]),
                        p.decay_rate,
                        p.settling_time_2pct,
                        if p.is_stable() { "" } else { "  UNSTABLE" }
                    );
                }
            }
            let _ = writeln!(
                s_,
                "    ramp lag for slope v (x): k_x·v/K_x = {:.4}·v",
                rotorsync::graph::ramp_lag(k.k_x, k.K_x, 1.0)
            );
        }
    }
    s
}
