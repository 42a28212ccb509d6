"""Design measurements on VALIDATION episodes 1_000_000..1_000_029 (prototype planner)."""
import sys, time, numpy as np
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.baselines import Episode, optimal_association, sequence_value, make_env
from reqiba_sb3.envs import lookahead, channel, Scenario
import reqiba_sb3.envs.lookahead as la

def plan(rates_tkn, tau, initial, allowed=None):
    T, K, N = rates_tkn.shape
    s = initial; out = []
    for t in range(T):
        r = rates_tkn[t]
        al = None if allowed is None else np.broadcast_to(allowed[t], (K, N)).copy()
        seq = optimal_association(r, tau, s, al)
        s = int(seq[0]); out.append(s)
    return np.array(out)

signal = sys.argv[1] if len(sys.argv) > 1 else "ipnn"
if signal == "formula":
    def point_rates(scenario, points):
        pts = np.asarray(points).reshape(-1, 2)
        world = Scenario(scenario.config, scenario.bs_xy, scenario.grid, pts)
        est = channel.directional_sinr(world.omni_power_w, world.predicted_interference_w, scenario.config)
        return channel.rate(est)
    la.point_rates = point_rates
heights = [float(x) for x in sys.argv[2].split(",")] if len(sys.argv) > 2 else [20, 100, 200]
q = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
Ks = [5, 8, 10]
for h in heights:
    cfg = ReqibaConfig(uav_height_m=h, candidate_rule="predicted_sinr", turn_probability=q)
    env = make_env(cfg)
    res = {k: [] for k in ["cand", "greedy"] + [f"K{K}" for K in Ks] + [f"K{K}c" for K in Ks]}
    tt = 0
    for seed in range(1_000_000, 1_000_030):
        ep = Episode.from_seed(cfg, seed, env)
        sc = ep.scenario; tau = cfg.handover_penalty
        R = ep.rates
        opt = sequence_value(R, optimal_association(R, tau, ep.initial_bs), tau, ep.initial_bs)
        # candidate optimum
        allowed = np.zeros_like(R, dtype=bool); allowed[np.arange(sc.n_steps)[:, None], sc.candidate_ids] = True
        res["cand"].append(sequence_value(R, optimal_association(R, tau, ep.initial_bs, allowed), tau, ep.initial_bs) / opt)
        res["greedy"].append(sequence_value(R, np.argmax(sc.predicted_sinr, 1), tau, ep.initial_bs) / opt)
        t0 = time.perf_counter()
        rates = la.predicted_rates(sc, max(Ks))
        tt += time.perf_counter() - t0
        for K in Ks:
            res[f"K{K}"].append(sequence_value(R, plan(rates[:, :K], tau, ep.initial_bs), tau, ep.initial_bs) / opt)
            res[f"K{K}c"].append(sequence_value(R, plan(rates[:, :K], tau, ep.initial_bs, allowed), tau, ep.initial_bs) / opt)
    print(f"h={h} q={q} signal={signal} " + " ".join(f"{k}={100*np.mean(v):.2f}" for k, v in res.items()) + f" rates_ms={1e3*tt/30:.0f}", flush=True)
