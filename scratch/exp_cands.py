"""Candidate sets under look-ahead, VALIDATION episodes 1_000_000..1_000_029: optimum over each set / exact optimum."""
import sys, numpy as np
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.baselines import Episode, optimal_association, sequence_value, make_env
import reqiba_sb3.envs.lookahead as la

def values(rates, tau):
    """Q_stay, Q_switch (T, N): K-step plan value of serving j now (staying / switching to it)."""
    T, K, N = rates.shape
    V = np.zeros((T, N))
    for k in range(K - 1, 0, -1):
        r = rates[:, k]
        W = tau * r + V
        order = np.argsort(-W, axis=1)
        best = np.take_along_axis(W, order[:, :1], 1); second = np.take_along_axis(W, order[:, 1:2], 1)
        other = np.where(np.arange(N)[None] == order[:, :1], second, best)
        V = np.maximum(r + V, other)
    return rates[:, 0] + V, tau * rates[:, 0] + V

def top(score, z):
    return np.argsort(-score, axis=1, kind="stable")[:, :z]

heights = [float(x) for x in sys.argv[1].split(",")]
q = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0
K = int(sys.argv[3]) if len(sys.argv) > 3 else 8
for h in heights:
    cfg = ReqibaConfig(uav_height_m=h, candidate_rule="predicted_sinr", turn_probability=q)
    env = make_env(cfg)
    res = {}
    for seed in range(1_000_000, 1_000_030):
        ep = Episode.from_seed(cfg, seed, env)
        sc = ep.scenario; tau = cfg.handover_penalty; R = ep.rates; z = cfg.n_candidates
        opt = sequence_value(R, optimal_association(R, tau, ep.initial_bs), tau, ep.initial_bs)
        rates = la.predicted_rates(sc, K)
        qst, qsw = values(rates, tau)
        sets = {
            "pred": sc.candidate_ids,
            "stay": top(qst, z), "switch": top(qsw, z), "mean": top(rates.mean(1), z),
            "half": None,
        }
        a, b = top(sc.predicted_sinr, z), np.argsort(-qsw, axis=1, kind="stable")
        mixed = []
        for t in range(sc.n_steps):
            ids = list(a[t, : z // 2])
            for j in b[t]:
                if len(ids) == z: break
                if j not in ids: ids.append(j)
            mixed.append(ids)
        sets["half"] = np.array(mixed)
        for name, ids in sets.items():
            allowed = np.zeros_like(R, dtype=bool); allowed[np.arange(sc.n_steps)[:, None], ids] = True
            v = sequence_value(R, optimal_association(R, tau, ep.initial_bs, allowed), tau, ep.initial_bs)
            res.setdefault(name, []).append(v / opt)
    print(f"h={h} q={q} K={K} " + " ".join(f"{k}={100*np.mean(v):.2f}(min {100*np.min(v):.1f})" for k, v in res.items()), flush=True)
