//! Tests of scenario loading: the exact message of every check, in the order
//! the checks run, and the graph forms a file may use.

use super::*;

/// Pieces the files of [`MESSAGES`] are written with.
const PIECES: [(&str, &str); 6] = [
    ("$SIM", "[sim]\ndt = 0.001\nt_final = 1.0\n"),
    (
        "$TEAM",
        "[[agents]]\nid = \"L\"\ncontroller = { kind = \"leader\" }\n\
         [[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\" }\n\
         [[agents]]\nid = \"G\"\ncontroller = { kind = \"follower\" }\n\
         [graph]\nedges = [{ from = \"L\", to = \"F\" }, { from = \"F\", to = \"G\" }]\n",
    ),
    (
        "$GRAPH",
        "[graph]\nedges = [{ from = \"L\", to = \"F\" }, { from = \"F\", to = \"G\" }]\n",
    ),
    (
        "$L",
        "[[agents]]\nid = \"L\"\ncontroller = { kind = \"leader\" }\n",
    ),
    (
        "$F",
        "[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\" }\n",
    ),
    (
        "$G",
        "[[agents]]\nid = \"G\"\ncontroller = { kind = \"follower\" }\n",
    ),
];

/// A file of [`MESSAGES`] with its pieces written out.
fn expand(src: &str) -> String {
    let mut s = src.to_string();
    for (name, text) in PIECES {
        s = s.replace(name, text);
    }
    s
}

/// What loading says about a file: `OK` or the error as `check` prints it
/// after `FILE: `.
fn message(src: &str) -> String {
    match Scenario::from_toml_str(&expand(src), "s") {
        Ok(_) => "OK".to_string(),
        Err(e) => e.to_string(),
    }
}

/// Bad (and two good) files with the exact message of the first problem,
/// recorded before loading was split into one function per section. Several
/// files have more than one problem: the one reported must stay the same.
const MESSAGES: &[(&str, &str)] = &[
    (
        "[sim]\ndt = -1.0\nt_final = 1.0\n$L",
        "field `sim.dt`: must be a positive number, got -1",
    ),
    (
        "[sim]\ndt = 0.01\nt_final = 0.001\n$L",
        "field `sim.t_final`: must be at least dt = 0.01, got 0.001",
    ),
    (
        "$SIMcontrol_period = 0.0015\n$L",
        "field `sim.control_period`: must be a whole multiple of dt = 0.001, got 0.0015",
    ),
    (
        "$SIMcontrol_period = -1.0\n$L",
        "field `sim.control_period`: must be a positive number, got -1",
    ),
    (
        "$SIMrecord_every = 0.0\n$L",
        "field `sim.record_every`: must be a positive number, got 0",
    ),
    (
        "$SIMrtol = 0.0\n$L",
        "field `sim.rtol`: must be a positive number, got 0",
    ),
    (
        "$SIMatol = -1.0\n$L",
        "field `sim.atol`: must be a positive number, got -1",
    ),
    (
        "$SIM[sim.bounds]\nmax_tilt_deg = 95.0\n$L",
        "field `sim.bounds.max_tilt_deg`: must be in (0, 90), got 95",
    ),
    (
        "$SIM[sim.bounds]\nmax_position = 0.0\n$L",
        "field `sim.bounds.max_position`: must be a positive number, got 0",
    ),
    (
        "$SIM[sim.bounds]\nmax_speed = -1.0\n$L",
        "field `sim.bounds.max_speed`: must be a positive number, got -1",
    ),
    (
        "$SIM[sim.bounds]\nmax_rate = nan\n$L",
        "field `sim.bounds.max_rate`: must be a positive number, got NaN",
    ),
    (
        "$SIM",
        "field `agents`: no agents: add at least one [[agents]] table",
    ),
    (
        "$SIM[vehicle]\nm = -1.0\n",
        "field `agents`: no agents: add at least one [[agents]] table",
    ),
    (
        "$SIM[vehicle]\nm = -1.0\n$L",
        "field `vehicle.m`: must be a positive finite number, got -1",
    ),
    (
        "$SIM[vehicle]\nomega_min = 300.0\nomega_max = 100.0\n$L",
        "field `vehicle.omega_max`: must exceed omega_min (300), got 100",
    ),
    (
        "$SIM[vehicle]\nJp = -1.0\n$L",
        "field `vehicle.Jp`: must be >= 0, got -1",
    ),
    (
        "$SIM[vehicle]\nmotor_tau = 0.0\n$L",
        "field `vehicle.motor_tau`: must be > 0, got 0",
    ),
    (
        "$SIM[vehicle]\nomega_min = -1.0\n$L",
        "field `vehicle.omega_min`: must be >= 0, got -1",
    ),
    (
        "$SIM[vehicle]\nomega_max = 0.0\n$L",
        "field `vehicle.omega_max`: must be > 0, got 0",
    ),
    (
        "$SIM[vehicle]\nIzz = inf\n$L",
        "field `vehicle.Izz`: must be a positive finite number, got inf",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\nvehicle = { Ixx = 0.0 }\n",
        "field `agents[1].vehicle.Ixx`: must be a positive finite number, got 0",
    ),
    (
        "$SIM[consensus]\nK_x = inf\n$TEAM",
        "field `consensus.K_x`: must be finite, got inf",
    ),
    (
        "$SIM[consensus]\nK_q = 1.0\n$TEAM",
        "field `consensus.K_q`: unknown field `K_q`, expected one of `k_x`, `K_x`, `k_y`, `K_y`, `K_z1`, `K_z2`, `K_psi1`, `K_psi2`, `gravity_feedforward`",
    ),
    (
        "$SIM[[agents]]\nid = \"a.b\"\n",
        "field `agents[0].id`: `a.b` is not a usable id (non-empty, no '.', ',', spaces or quotes)",
    ),
    (
        "$SIM[[agents]]\nid = \"\"\n",
        "field `agents[0].id`: `` is not a usable id (non-empty, no '.', ',', spaces or quotes)",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\n[[agents]]\nid = \"b\"\n[[agents]]\nid = \"a\"\n",
        "field `agents[2].id`: agent id `a` is used twice",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\nvehicle = { m = -1.0 }\n[[agents]]\nid = \"a\"\n",
        "field `agents[0].vehicle.m`: must be a positive finite number, got -1",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\n[[agents]]\nid = \"a\"\nvehicle = { m = -1.0 }\n",
        "field `agents[1].id`: agent id `a` is used twice",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ninitial = { height = 1.0 }\n",
        "field `agents[0].initial.height`: unknown state `height`, expected one of altitude, x, y, z, phi, theta, psi, u, v, w, p, q, r",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ninitial = { altitude = 1.0, z = 1.0 }\n",
        "field `agents[0].initial.altitude`: give either `z` or `altitude`, not both",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ninitial = { theta = 1.56 }\n",
        "field `agents[0].initial.theta`: pitch at or beyond the gimbal-lock bound",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ninitial = { x = nan }\n",
        "field `agents[0].initial.x`: must be finite",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { gains = 1 }\n",
        "field `agents[0].controller.kind`: missing: one of open_loop, leader, follower",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = 1 }\n",
        "field `agents[0].controller.kind`: must be a string",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"pid\" }\n",
        "field `agents[0].controller.kind`: unknown kind `pid`, expected open_loop, leader or follower",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\" }\n",
        "field `agents[0].controller`: open_loop needs `schedule` or `rotor_schedule`",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\", schedule = [[0,1,0,0,0]], rotor_schedule = [[0,1,1,1,1]] }\n",
        "field `agents[0].controller`: give either `schedule` or `rotor_schedule`, not both",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\", schedule = [[0,1,0,0,0]], rows = 1 }\n",
        "field `agents[0].controller.rows`: unknown key for kind = \"open_loop\" (expected schedule or rotor_schedule)",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\", schedule = [[0,1,0]] }\n",
        "field `agents[0].controller.schedule[0]`: a row has 5 numbers [t, a, b, c, d], got 3",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\", schedule = [[1,1,0,0,0],[0.5,1,0,0,0]] }\n",
        "field `agents[0].controller.schedule[1]`: schedule is not sorted in time: t = 0.5 follows t = 1",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\", schedule = [] }\n",
        "field `agents[0].controller.schedule`: needs at least one row",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"open_loop\", rotor_schedule = [[0,1,0,0,inf]] }\n",
        "field `agents[0].controller.rotor_schedule[0]`: values must be finite",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", gain = 1 }\n",
        "field `agents[0].controller.gain`: unknown field `gain`, expected one of `references`, `x`, `y`, `altitude`, `roll`, `pitch`, `yaw`, `limits`",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", references = { z = 1.0, altitude = 1.0 } }\n",
        "field `agents[0].controller.references`: give either `z` or `altitude`, not both",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", references = { x = \"2t\" } }\n",
        "field `agents[0].controller.references.x`: in formula \"2t\" at column 2: expected an operator or end of input, found \"t\" (implicit multiplication is not supported: write \"*\")",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", references = { z = \"u(t-1)\" } }\n",
        "OK",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", limits = { thrust = [5.0, 1.0] } }\n",
        "field `agents[0].controller.limits.thrust`: needs min < max, got [5, 1]",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", limits = { max_tilt_deg = 95.0 } }\n",
        "field `agents[0].controller.limits.max_tilt_deg`: must be in (0, 90), got 95",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", limits = { torque = [1.0, 0.0, 1.0] } }\n",
        "field `agents[0].controller.limits.torque`: limits must be positive, got [1.0, 0.0, 1.0]",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", roll = { b0_meaning = \"gain\" } }\n",
        "field `agents[0].controller.roll.b0_meaning`: unknown variant `gain`, expected `inertia` or `input_gain`",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", altitude = { omega0 = -1.0 } }\n",
        "field `agents[0].controller.altitude.omega0`: is -1, must be positive and finite",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", altitude = { nlpd = { e1 = { alpha = -1.0 } } } }\n",
        "field `agents[0].controller.altitude.nlpd.e1.alpha`: is -1, must be positive and finite",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", x = { p = { alpha = -1.0 } } }\n",
        "field `agents[0].controller.x.p.alpha`: is -1, must be positive and finite",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\ncontroller = { kind = \"leader\", y = { i = { k1 = -1.0 } } }\n",
        "field `agents[0].controller.y.i.k1`: is -1, must be non-negative and finite",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", gains = { K_x = inf } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.gains.K_x`: must be finite, got inf",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", limits = { thrust = [1.0, 1.0] } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.limits.thrust`: needs min < max, got [1, 1]",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", saturation = { max_accel = 0.0 } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.saturation.max_accel`: must be positive and finite, got 0",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", saturation = { max_speed = inf } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.saturation.max_speed`: must be positive and finite, got inf",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", saturation = { max_climb_rate = -1.0 } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.saturation.max_climb_rate`: must be positive and finite, got -1",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", gains = { k_x = 0.0 }, saturation = { max_speed = 2.0 } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.saturation.max_speed`: needs a positive gain k_x, got k_x = 0",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", gains = { K_z2 = 0.0 }, saturation = { max_climb_rate = 1.0 } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.saturation.max_climb_rate`: needs a positive gain K_z2, got K_z2 = 0",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", saturation = { max_tilt_deg = 20.0 } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.saturation.max_tilt_deg`: unknown field `max_tilt_deg`, expected one of `max_accel`, `max_speed`, `max_climb_rate`",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", saturation = { max_accel = 3.0, max_speed = 2.0, max_climb_rate = 1.0 } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "OK",
    ),
    (
        "$SIM$L[[agents]]\nid = \"F\"\ncontroller = { kind = \"follower\", pitch = { itd = { r = 0.0 } } }\n[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `agents[1].controller.pitch.itd.r`: is 0, must be positive and finite",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\nrole = \"follower\"\ncontroller = { kind = \"leader\" }\n",
        "field `agents[0].role`: a follower needs controller kind = \"follower\"",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\nrole = \"leader\"\ncontroller = { kind = \"follower\" }\n",
        "field `agents[0].role`: controller kind = \"follower\" needs role = \"follower\"",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\nrole = \"solo\"\ncontroller = { kind = \"follower\" }\n",
        "field `agents[0].role`: controller kind = \"follower\" needs role = \"follower\"",
    ),
    (
        "$SIM$L[[agents]]\nid = \"M\"\nrole = \"leader\"\n",
        "field `agents[1].role`: a second leader: `L` is already the leader",
    ),
    (
        "$SIM$L$F",
        "field `graph`: followers need a communication graph: add [graph] with edges",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = []\nadjacency = []\n",
        "field `graph`: give either `edges` or `adjacency`, not both",
    ),
    (
        "$SIM$L$F$G[graph]\n",
        "field `graph`: needs `edges` or `adjacency`",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"X\", to = \"F\" }]\n",
        "field `graph.edges[0].from`: unknown agent `X`",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"L\", to = \"Y\" }]\n",
        "field `graph.edges[0].to`: unknown agent `Y`",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"F\", to = \"F\" }]\n",
        "field `graph.edges`: edge (1 -> 1) is a self loop; agents do not receive from themselves",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"L\", to = \"F\" }, { from = \"L\", to = \"G\" }, { from = \"L\", to = \"F\", weight = 2.0 }]\n",
        "field `graph.edges`: edge (0 -> 1) is given more than once",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"L\", to = \"F\", weight = -1.0 }]\n",
        "field `graph.edges`: edge (0 -> 1) has weight -1; weights must be finite and non-negative",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"L\", to = \"F\", w = 1.0 }]\n",
        "field `graph.edges[0].w`: unknown field `w`, expected one of `from`, `to`, `weight`",
    ),
    (
        "$SIM$L$F$G[graph]\nadjacency = [[0, 0], [1, 0]]\n",
        "field `graph.adjacency`: must be 3×3 for 3 agents, got 2 rows",
    ),
    (
        "$SIM$L$F$G[graph]\nadjacency = [[0, 0, 0], [1, 1, 0], [0, 1, 0]]\n",
        "field `graph.adjacency`: adjacency row 1 has 1 on the diagonal; it must be 0 (no self loops)",
    ),
    (
        "$SIM$L$F$G[graph]\nadjacency = [[0, 0, 0], [1, 0], [0, 1, 0]]\n",
        "field `graph.adjacency`: matrix row 1 has 2 entries; a square matrix of 3 rows needs 3",
    ),
    (
        "$SIM$L$F$G[graph]\nadjacency = [[0, 0, 0], [1, 0, 0], [0, -1, 0]]\n",
        "field `graph.adjacency`: matrix entry (2, 1) = -1 gives edge (1 -> 2) a weight that is negative or not finite",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `graph`: no directed spanning tree from the leader `L` at t = 0: follower(s) G receive nothing from it",
    ),
    (
        "$SIM$F$G[graph]\nedges = [{ from = \"F\", to = \"G\" }]\n[[agents]]\nid = \"H\"\ncontroller = { kind = \"follower\" }\n",
        "field `graph`: leaderless graph at t = 0 has no directed spanning tree: consensus is impossible",
    ),
    (
        "$SIM$F$G[graph]\nedges = [{ from = \"F\", to = \"G\" }, { from = \"G\", to = \"F\" }]\n",
        "OK",
    ),
    (
        "$SIM[[agents]]\nid = \"H\"\n$F$G[graph]\nedges = [{ from = \"F\", to = \"G\" }]\n",
        "field `graph`: leaderless graph at t = 0 has no directed spanning tree: consensus is impossible",
    ),
    (
        "$SIM$TEAM[[graph.schedule]]\nt = 0.0\nedges = []\n",
        "field `graph.schedule[0].t`: switch times must increase from 0, got 0 after 0",
    ),
    (
        "$SIM$TEAM[[graph.schedule]]\nt = 0.5\nedges = [{ from = \"L\", to = \"F\" }, { from = \"L\", to = \"G\" }]\n[[graph.schedule]]\nt = 0.4\nedges = []\n",
        "field `graph.schedule[1].t`: switch times must increase from 0, got 0.4 after 0.5",
    ),
    (
        "$SIM$TEAM[[graph.schedule]]\nt = 0.5\nedges = [{ from = \"L\", to = \"F\" }]\n",
        "field `graph.schedule[0]`: no directed spanning tree from the leader `L` at t = 0.5: follower(s) G receive nothing from it",
    ),
    (
        "$SIM$TEAM[[graph.schedule]]\nt = 0.5\nedges = [{ from = \"Q\", to = \"F\" }]\n",
        "field `graph.schedule[0].edges[0].from`: unknown agent `Q`",
    ),
    (
        "$SIM$TEAM[[graph.schedule]]\nt = 0.5\nadjacency = [[0]]\n",
        "field `graph.schedule[0].adjacency`: must be 3×3 for 3 agents, got 1 rows",
    ),
    (
        "$SIM$TEAM[[graph.schedule]]\nt = 0.5\n",
        "field `graph.schedule[0]`: needs `edges` or `adjacency`",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"Q\"\nquantity = \"f_wx\"\nshape = \"step\"\nstart = 0.0\namplitude = 1.0\n",
        "field `disturbances[0].agent`: no agent with id `Q`",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"L\"\nquantity = \"f_wx\"\nshape = \"step\"\nstart = nan\namplitude = 1.0\n",
        "field `disturbances[0].start`: must be finite",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"L\"\nquantity = \"f_wx\"\nshape = \"step\"\nstart = 0.0\namplitude = inf\n",
        "field `disturbances[0].amplitude`: must be finite",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"L\"\nquantity = \"f_wx\"\nshape = \"pulse\"\nstart = 0.0\namplitude = 1.0\n",
        "field `disturbances[0].width`: a pulse needs a width",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"L\"\nquantity = \"f_wx\"\nshape = \"step\"\nstart = 0.0\nwidth = 1.0\namplitude = 1.0\n",
        "field `disturbances[0].width`: a step has no width",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"L\"\nquantity = \"f_wx\"\nshape = \"pulse\"\nstart = 0.0\nwidth = 0.0\namplitude = 1.0\n",
        "field `disturbances[0].width`: must be a positive number, got 0",
    ),
    (
        "$SIM$TEAM[[disturbances]]\nagent = \"L\"\nquantity = \"force_x\"\nshape = \"pulse\"\nstart = 0.0\nwidth = 0.0\namplitude = 1.0\n",
        "field `disturbances[0].quantity`: unknown variant `force_x`, expected one of `f_wx`, `f_wy`, `f_wz`, `tau_wx`, `tau_wy`, `tau_wz`",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = []\n[[disturbances]]\nagent = \"Q\"\nquantity = \"f_wx\"\nshape = \"step\"\nstart = 0.0\namplitude = 1.0\n",
        "field `disturbances[0].agent`: no agent with id `Q`",
    ),
    (
        "$SIM$TEAM[metrics]\nconsensus_fraction = 0.0\n",
        "field `metrics.consensus_fraction`: must be a positive number, got 0",
    ),
    (
        "$SIM$TEAM[metrics]\nconsensus_floor = -1.0\n",
        "field `metrics.consensus_floor`: must be a positive number, got -1",
    ),
    (
        "$SIM$TEAM[metrics]\nsettle_time = -1.0\n",
        "field `metrics.settle_time`: must be >= 0, got -1",
    ),
    (
        "$SIM$TEAM[metrics]\nopi = { pair = [1.0] }\n",
        "field `metrics.opi`: 1 pair weights given for 3 agent pairs",
    ),
    (
        "$SIM$TEAM[metrics]\nopi = { channel = [1.0, -1.0, 0.0, 0.0] }\n",
        "field `metrics.opi`: OPI weight for channel y is -1; it must be finite and non-negative",
    ),
    (
        "$SIM$TEAM[metrics]\nconsensus_fraction = 0.0\nconsensus_floor = 0.0\nsettle_time = -1.0\nopi = { pair = [1.0] }\n",
        "field `metrics.opi`: 1 pair weights given for 3 agent pairs",
    ),
    (
        "[sim]\nrtol = 0.0\ndt = 0.001\nt_final = 1.0\n[vehicle]\nm = -1.0\n$TEAM[metrics]\nconsensus_fraction = 0.0\n",
        "field `sim.rtol`: must be a positive number, got 0",
    ),
    (
        "$SIM$L$F$G[graph]\nedges = []\n[metrics]\nconsensus_fraction = 0.0\n",
        "field `graph`: no directed spanning tree from the leader `L` at t = 0: follower(s) F, G receive nothing from it",
    ),
    (
        "$SIM$TEAM[formation]\nframe = \"body\"\n",
        "field `formation.frame`: unknown variant `body`, expected one of `inertial`, `leader_yaw`, `leader_velocity`, `leader_polar`, `leader_polar_printed`",
    ),
    (
        "$SIM[[agents]]\nid = \"a\"\n[[agents]]\nid = \"b\"\n[metrics]\nopi = { pair = [1.0, 1.0] }\n",
        "field `metrics.opi`: 2 pair weights given for 1 agent pairs",
    ),
];

#[test]
fn every_check_gives_its_exact_message_in_order() {
    for (src, want) in MESSAGES {
        assert_eq!(message(src), *want, "file:\n{}", expand(src));
    }
}

/// The two forms of a graph in a file (an edge list over agent ids, an
/// adjacency matrix in file order) give the same graph, in `[graph]` and in
/// the schedule; zero weights mean no edge. (Moved here from the removed
/// second graph schema, `graph/spec.rs`.)
#[test]
fn edges_and_adjacency_give_the_same_graph() {
    let figure7 = crate::graph::Digraph::paper_figure7();
    let src = expand(
        "$SIM$L$F$G[graph]\nedges = [{ from = \"L\", to = \"F\" }, { from = \"L\", to = \"G\" }, \
         { from = \"F\", to = \"G\", weight = 1.0 }, { from = \"G\", to = \"F\" }, \
         { from = \"F\", to = \"L\", weight = 0.0 }]\n\
         [[graph.schedule]]\nt = 0.5\nadjacency = [[0, 0, 0], [1, 0, 1], [1, 1, 0]]\n",
    );
    let s = Scenario::from_toml_str(&src, "s").unwrap();
    assert_eq!(s.graphs, vec![(0.0, figure7.clone()), (0.5, figure7)]);
}

/// `docs/scenario.md`, whose tables document every default.
const DOC: &str = include_str!("../../../../docs/scenario.md");

/// `(key, default)` of the table that follows the first line of [`DOC`]
/// starting with `marker`: the first column and the column headed
/// `Default…`, each without the backticks of a cell that is one code span.
fn documented(marker: &str) -> Vec<(String, String)> {
    let cells = |line: &str| -> Vec<String> {
        line.trim()
            .trim_matches('|')
            .replace("\\|", "¦")
            .split('|')
            .map(|c| {
                let c = c.trim();
                // A cell that is one code span loses its backticks.
                match c.strip_prefix('`').and_then(|c| c.strip_suffix('`')) {
                    Some(inner) if !inner.contains('`') => inner.to_string(),
                    _ => c.to_string(),
                }
            })
            .collect()
    };
    let start = DOC
        .lines()
        .position(|l| l.starts_with(marker))
        .unwrap_or_else(|| panic!("docs/scenario.md has no line starting with {marker:?}"));
    let mut rows = DOC
        .lines()
        .skip(start + 1)
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'));
    let header = cells(rows.next().expect("a table"));
    let col = header
        .iter()
        .position(|h| h.starts_with("Default"))
        .unwrap_or_else(|| panic!("{marker}: no Default column in {header:?}"));
    rows.skip(1)
        .map(|l| {
            let c = cells(l);
            (c[0].clone(), c[col].clone())
        })
        .collect()
}

/// What the code says a documented default is.
enum Want {
    /// A value, written in the docs as it is written in a file.
    Value(toml::Value),
    /// Words (the docs' text exactly), for defaults that are not a value.
    Text(String),
}

/// Words of the docs.
fn text(s: &str) -> Want {
    Want::Text(s.to_string())
}

/// A number as a TOML value.
fn num(x: f64) -> Want {
    Want::Value(toml::Value::Float(x))
}

/// Anything serialisable (an enum's default, a parameter struct) as a TOML value.
fn ser<T: serde::Serialize>(x: T) -> toml::Value {
    toml::Value::try_from(x).unwrap()
}

/// Numbers compare as numbers, exactly (`89` = `89.0`, `1e-3` = `0.001`), the rest as values.
fn same_value(doc: &toml::Value, code: &toml::Value) -> bool {
    let as_f64 = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
    match (doc, code) {
        (toml::Value::Array(a), toml::Value::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same_value(x, y))
        }
        _ => match (as_f64(doc), as_f64(code)) {
            (Some(x), Some(y)) => x == y,
            _ => doc == code,
        },
    }
}

/// Every row of the table after `marker` documents exactly the code's
/// default, and every default the code has is documented.
fn check_table(marker: &str, want: &[(&str, Want)]) {
    let doc = documented(marker);
    let doc_keys: Vec<&str> = doc.iter().map(|(k, _)| k.as_str()).collect();
    let want_keys: Vec<&str> = want.iter().map(|(k, _)| *k).collect();
    assert_eq!(doc_keys, want_keys, "{marker}: keys");
    for ((key, text), (_, w)) in doc.iter().zip(want) {
        match w {
            Want::Text(t) => assert_eq!(text, t, "{marker}: `{key}`"),
            Want::Value(v) => {
                let parsed = format!("v = {text}")
                    .parse::<toml::Table>()
                    .unwrap_or_else(|e| panic!("{marker}: `{key}` default {text:?}: {e}"));
                assert!(
                    same_value(&parsed["v"], v),
                    "{marker}: `{key}` documented as {text}, the code's default is {v}"
                );
            }
        }
    }
}

/// The defaults documented in docs/scenario.md are the code's: the
/// `DEFAULT_*` constants of the schema and the structs' `Default`s.
#[test]
fn documented_defaults_are_the_codes() {
    use super::schema::{BoundsSection as B, MetricsSection as M, SimSection as S};
    use crate::control::ConsensusGains;
    use crate::control::itd::ItdParams;
    use crate::integrate::{Dopri5Settings, IntegratorKind};
    let dopri = Dopri5Settings::default();
    check_table(
        "## `[sim]`",
        &[
            ("dt", text("**required**")),
            ("t_final", text("**required**")),
            ("integrator", Want::Value(ser(IntegratorKind::default()))),
            ("record_every", num(S::DEFAULT_RECORD_EVERY)),
            ("control_period", text("dt")),
            ("rtol", num(dopri.rtol)),
            ("atol", num(dopri.atol)),
            ("bounds", text("see below")),
            ("seed", num(0.0)),
        ],
    );
    check_table(
        "## `[sim.bounds]`",
        &[
            ("max_position", num(B::DEFAULT_MAX_POSITION)),
            ("max_speed", num(B::DEFAULT_MAX_SPEED)),
            ("max_rate", num(B::DEFAULT_MAX_RATE)),
            ("max_tilt_deg", num(B::DEFAULT_MAX_TILT_DEG)),
        ],
    );
    // Vehicle: the documented keys are the file's (`[vehicle]` accepts each)
    // and include every key of Vehicle's serde form; unset options are "none".
    let v = ser(crate::model::Vehicle::default());
    let rows = documented("## `[vehicle]`");
    for k in v.as_table().unwrap().keys() {
        assert!(
            rows.iter().any(|(d, _)| d == k),
            "[vehicle] `{k}` undocumented"
        );
    }
    let want: Vec<_> = rows
        .iter()
        .map(|(k, _)| {
            let one: toml::Table = format!("{k} = 1.0").parse().unwrap();
            let accepted: Result<super::schema::VehicleOverrides, _> =
                toml::Value::Table(one).try_into();
            assert!(accepted.is_ok(), "[vehicle] refuses the documented `{k}`");
            (
                k.as_str(),
                v.get(k).map_or(text("none"), |x| Want::Value(x.clone())),
            )
        })
        .collect();
    check_table("## `[vehicle]`", &want);
    let c = ser(ConsensusGains::paper());
    let keys = ConsensusGains::NAMES
        .iter()
        .copied()
        .chain(["gravity_feedforward"]);
    let want: Vec<_> = keys.map(|k| (k, Want::Value(c[k].clone()))).collect();
    check_table("## `[consensus]`", &want);
    check_table(
        "## `[formation]`",
        &[
            (
                "frame",
                Want::Value(ser(crate::formation::FormationFrame::default())),
            ),
            (
                "law",
                Want::Value(ser(crate::formation::FormationLaw::default())),
            ),
        ],
    );
    let settle = format!("{}·t_final", M::DEFAULT_SETTLE_FRACTION);
    check_table(
        "## `[metrics]`",
        &[
            ("consensus_fraction", num(M::DEFAULT_CONSENSUS_FRACTION)),
            ("consensus_floor", num(M::DEFAULT_CONSENSUS_FLOOR)),
            ("settle_time", Want::Text(settle)),
            ("opi", text("paper")),
            (
                "pairs",
                Want::Text(format!(
                    "`\"all\"` up to {} team agents, `\"leader\"` beyond",
                    crate::metrics::PairMode::DEFAULT_ALL_MAX
                )),
            ),
            (
                "separation_radius",
                Want::Text(format!(
                    "`2·l` ({} m for Table 2's vehicle; the largest `l` of the agents' vehicles)",
                    2.0 * crate::model::Vehicle::paper().l
                )),
            ),
        ],
    );
    let opi = ser(crate::metrics::opi::OpiWeights::default());
    check_table(
        "`opi` (Eq. 33",
        &[
            ("channel", Want::Value(opi["channel"].clone())),
            ("pair", text("`1/pairs` each")),
        ],
    );
    let itd = ser(ItdParams::default());
    let want: Vec<_> = ["alpha", "beta", "gamma", "r", "form"]
        .map(|k| (k, Want::Value(itd[k].clone())))
        .into_iter()
        .collect();
    check_table("##### ITD", &want);
    let a = ser(crate::control::IadrcParams::paper_altitude());
    check_table(
        "##### IADRC",
        &[
            ("omega0", text("Table 3")),
            ("b0", text("Table 3")),
            ("b0_meaning", Want::Value(a["b0_meaning"].clone())),
            ("leso_gains", Want::Value(a["leso_gains"].clone())),
            ("itd", text("Table 4")),
            ("nlpd", text("Table 5")),
        ],
    );
    let weight = format!(
        "(`weight` default {})",
        super::schema::EdgeSection::DEFAULT_WEIGHT
    );
    assert!(DOC.contains(&weight), "docs/scenario.md: {weight}");
}

/// Loading applies those defaults: a file that gives only `dt` and
/// `t_final` gets the constants (and the structs' `Default`s) everywhere.
#[test]
fn absent_keys_take_the_defaults() {
    use super::schema::{BoundsSection as B, MetricsSection as M, SimSection as S};
    let s = Scenario::from_toml_str(&expand("$SIM$L"), "s").unwrap();
    assert_eq!(
        s.sim.record_every,
        (S::DEFAULT_RECORD_EVERY / s.sim.dt).round() as usize
    );
    assert_eq!(s.sim.control_every, 1);
    assert_eq!(s.sim.integrator, Default::default());
    assert_eq!(s.sim.dopri, Default::default());
    assert_eq!(
        s.sim.bounds,
        Bounds {
            max_position: B::DEFAULT_MAX_POSITION,
            max_speed: B::DEFAULT_MAX_SPEED,
            max_rate: B::DEFAULT_MAX_RATE,
            max_tilt: B::DEFAULT_MAX_TILT_DEG.to_radians(),
        }
    );
    assert_eq!(s.agents[0].vehicle, crate::model::Vehicle::default());
    assert_eq!(
        s.agents[0].controller,
        ControllerSpec::Leader(Box::default())
    );
    assert_eq!(s.formation_frame, Default::default());
    assert_eq!(s.formation_law, Default::default());
    assert_eq!(s.metrics.consensus_fraction, M::DEFAULT_CONSENSUS_FRACTION);
    assert_eq!(s.metrics.consensus_floor, M::DEFAULT_CONSENSUS_FLOOR);
    assert_eq!(
        s.metrics.settle_time,
        M::DEFAULT_SETTLE_FRACTION * s.sim.t_final
    );
    assert_eq!(s.metrics.opi, Default::default());
}

/// The annotated example of docs/scenario.md loads, and what it writes out
/// "as the defaults" (bounds, Table 2, Table 7, metric tolerances) is the
/// code's defaults.
#[test]
fn annotated_example_loads_with_the_defaults_written_out() {
    let from = DOC
        .find("## A complete annotated example")
        .expect("annotated example");
    let block = &DOC[from..];
    let start = block.find("```toml\n").expect("toml block") + "```toml\n".len();
    let src = &block[start..start + block[start..].find("```").expect("end of block")];
    let s = Scenario::from_toml_str(src, "annotated").unwrap();
    let d = Scenario::from_toml_str(&expand("$SIM$L"), "s").unwrap();
    assert_eq!(s.sim.bounds, d.sim.bounds);
    assert_eq!(s.sim.record_every, d.sim.record_every);
    assert_eq!(s.sim.integrator, d.sim.integrator);
    for a in &s.agents {
        assert_eq!(a.vehicle, d.agents[0].vehicle, "{}", a.id);
    }
    match &s.agents[1].controller {
        ControllerSpec::Follower(f) => {
            assert_eq!(f.gains, crate::control::ConsensusGains::paper())
        }
        other => panic!("F1 is {}", other.kind()),
    }
    assert_eq!(s.formation_frame, d.formation_frame);
    assert_eq!(s.formation_law, d.formation_law);
    assert_eq!(s.metrics.consensus_fraction, d.metrics.consensus_fraction);
    assert_eq!(s.metrics.consensus_floor, d.metrics.consensus_floor);
}
