"""Whether two source trees train the same model from the same seed (prints JSON lines).

Each tree (its own ``reqiba_sb3``, in a subprocess: ``tree_runs.py``) runs ``reqiba_sb3.training.train`` for a preset,
candidate rule, episode count and seed, and prints the SHA-256 of the policy's state dict and the
target-Q cache's counts. A tree that has ``frozen_stage_per_episode`` runs with it set to False: the
per-episode frozen stage is equal to the per-step one only to float32 rounding, every other
speed-up is exact, so with it off the two trees must give identical models. ``--defaults`` trains
with the defaults instead (the frozen stage once per episode), for two trees that both have it.

    python bench/train_identity.py --trees /path/base /path/new [--preset fast] [--episodes 40]
        [--rules paper predicted_sinr] [--seed 3] [--defaults]
"""

from __future__ import annotations

import argparse
import json

from tree_runs import run_in_tree

TRAIN = r"""
import hashlib, json, sys, warnings
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.training import train
try:
    from reqiba_sb3.algorithms.hyperparams import allowed_hyperparams
except ImportError:  # a tree from before the layout (hyperparams at the package root)
    from reqiba_sb3.hyperparams import allowed_hyperparams
preset, rule, episodes, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
defaults = sys.argv[5] == "1"
per_step = not defaults and "frozen_stage_per_episode" in allowed_hyperparams()
overrides = {"frozen_stage_per_episode": False} if per_step else {}
warnings.simplefilter("ignore")
config = ReqibaConfig(candidate_rule=rule)
model = train(config, episodes=episodes, preset_name=preset, seed=seed, overrides=overrides).model
digest = hashlib.sha256()
for key, value in sorted(model.policy.state_dict().items()):
    digest.update(key.encode())
    digest.update(value.numpy().tobytes())
cache = getattr(model, "_target_cache", None)
print(json.dumps({"sha256": digest.hexdigest()[:16], "gradient_steps": model._n_updates,
                  "target_rows_computed_served": None if cache is None else [cache.computed_rows, cache.served_rows]}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, required=True)
    parser.add_argument("--preset", default="fast")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--rules", nargs="+", default=["paper", "predicted_sinr"])
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument(
        "--defaults",
        action="store_true",
        help="train with the defaults (the frozen stage once per episode): for trees that both have it",
    )
    args = parser.parse_args()
    for rule in args.rules:
        runs = {}
        for tree in args.trees:
            argv = [args.preset, rule, str(args.episodes), str(args.seed), str(int(args.defaults))]
            done = run_in_tree(tree, TRAIN, argv)
            runs[tree] = json.loads(done.stdout.strip().splitlines()[-1])
        same = len({run["sha256"] for run in runs.values()}) == 1
        line = {"preset": args.preset, "rule": rule, "episodes": args.episodes, "seed": args.seed}
        print(json.dumps({**line, "identical": same, "runs": runs}), flush=True)


if __name__ == "__main__":
    main()
