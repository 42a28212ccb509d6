"""FlatAdam: torch's Adam bit for bit (parameters, moments, steps), through its flat buffers or torch's own step."""

from __future__ import annotations

import copy
import io
import subprocess
import sys
from collections.abc import Callable

import pytest
import torch as th
from torch import nn

from reqiba_sb3.policies.optimizers import ALIGNMENT, FlatAdam

# the shapes of the REQIBA dueling head (aligned and odd sizes), plus a tensor with a tail and one of 1 element
SHAPES = [(128, 32), (128,), (64, 128), (64,), (1, 64), (1,), (64, 128), (64,), (10, 64), (10,), (3, 33), ()]


def make_params(seed: int = 0) -> list[nn.Parameter]:
    gen = th.Generator().manual_seed(seed)
    return [nn.Parameter(th.randn(shape, generator=gen)) for shape in SHAPES]


def set_grads(params: list[nn.Parameter], k: int) -> None:
    gen = th.Generator().manual_seed(1000 + k)
    for p in params:  # gradients over many magnitudes, zeros included
        scale = 10.0 ** th.randint(-8, 3, (1,), generator=gen).item()
        grad = th.randn(p.shape, generator=gen) * scale
        p.grad = grad * (th.rand(p.shape, generator=gen) > 0.1)


def state_bytes(optimizer: th.optim.Optimizer, params: list[nn.Parameter]) -> list[bytes]:
    out = [p.detach().numpy().tobytes() for p in params]
    for p in params:
        out += [optimizer.state[p][key].numpy().tobytes() for key in ("step", "exp_avg", "exp_avg_sq")]
    return out


def run(make: Callable[[list[nn.Parameter]], th.optim.Optimizer], steps: int) -> tuple[th.optim.Optimizer, list]:
    params = make_params()
    optimizer = make(params)
    for k in range(steps):
        set_grads(params, k)
        optimizer.step()
    return optimizer, params


@pytest.mark.parametrize("kwargs", [{}, {"lr": 3e-2, "betas": (0.5, 0.9), "eps": 1e-4}])
def test_flat_steps_are_torchs_adam_bit_for_bit(kwargs: dict) -> None:
    reference, ref_params = run(lambda p: th.optim.Adam(p, foreach=True, **kwargs), 60)
    single, single_params = run(lambda p: th.optim.Adam(p, foreach=False, **kwargs), 60)
    flat, flat_params = run(lambda p: FlatAdam(p, **kwargs), 60)
    assert flat._layout is not None  # the flat path ran (after the first step, which builds the state)
    assert [p.numel() % ALIGNMENT for p in flat._layout.flat] == [0] * len(flat._layout.flat)
    assert len(flat._layout.flat) == 8 and len(flat._layout.other) == 4
    assert state_bytes(flat, flat_params) == state_bytes(reference, ref_params) == state_bytes(single, single_params)


def test_a_loaded_state_continues_as_torchs_adam() -> None:
    reference, ref_params = run(lambda p: th.optim.Adam(p, foreach=True), 30)
    flat, flat_params = run(FlatAdam, 30)
    buffer = io.BytesIO()  # saved and loaded as SB3 saves an optimizer (our own bytes, in a test)
    th.save(flat.state_dict(), buffer)
    buffer.seek(0)
    resumed_params = [nn.Parameter(p.detach().clone()) for p in flat_params]
    resumed = FlatAdam(resumed_params)
    resumed.load_state_dict(th.load(buffer, weights_only=True))
    for k in range(30, 50):
        for params, optimizer in ((ref_params, reference), (flat_params, flat), (resumed_params, resumed)):
            set_grads(params, k)
            optimizer.step()
    expected = state_bytes(reference, ref_params)
    assert state_bytes(flat, flat_params) == expected and state_bytes(resumed, resumed_params) == expected
    assert resumed._layout is not None
    flat.load_state_dict(copy.deepcopy(reference.state_dict()))  # a loaded state replaces the flat buffers' values
    assert th.equal(flat.state[flat_params[0]]["exp_avg"], reference.state[ref_params[0]]["exp_avg"])
    set_grads(flat_params, 99), set_grads(ref_params, 99)
    flat.step(), reference.step()
    assert state_bytes(flat, flat_params) == state_bytes(reference, ref_params)


@pytest.mark.parametrize("kwargs", [{"weight_decay": 0.01}, {"amsgrad": True}, {"maximize": True}])
def test_other_settings_take_torchs_step(kwargs: dict) -> None:
    reference, ref_params = run(lambda p: th.optim.Adam(p, foreach=True, **kwargs), 20)
    flat, flat_params = run(lambda p: FlatAdam(p, **kwargs), 20)
    assert flat._layout is None
    assert state_bytes(flat, flat_params) == state_bytes(reference, ref_params)


def test_step_hooks_run_once_per_step_and_a_parameter_without_gradient_is_left_alone() -> None:
    params = make_params()
    flat = FlatAdam(params)
    calls = []
    flat.register_step_pre_hook(lambda *_: calls.append("pre"))
    flat.register_step_post_hook(lambda *_: calls.append("post"))
    for k in range(3):
        set_grads(params, k)
        flat.step()
    assert calls == ["pre", "post"] * 3
    params[0].grad = None  # torch's step skips it: so must this one
    before = params[0].detach().clone()
    set_grads(params[1:], 7)
    flat.step()
    assert th.equal(params[0].detach(), before) and flat.state[params[0]]["step"].item() == 3.0


def test_zero_grad_and_profiling_are_torchs() -> None:
    params = make_params()
    flat = FlatAdam(params)
    set_grads(params, 0)
    flat.zero_grad()
    assert all(p.grad is None for p in params)
    set_grads(params, 1)
    flat.zero_grad(set_to_none=False)
    assert all(p.grad is not None and not p.grad.any() for p in params)
    with th.profiler.profile() as prof:  # a profiler sees the step and zero_grad as torch's records
        for k in range(2, 4):
            set_grads(params, k)
            flat.step()
            flat.zero_grad()
    names = {event.name for event in prof.events()}
    assert "Optimizer.step#FlatAdam.step" in names and "Optimizer.zero_grad#FlatAdam.zero_grad" in names


# Trains (gradient steps on both FlatAdam paths), saves, loads and steps again in a fresh interpreter, then
# reports which of the modules torch imports only for torch.compile (and torch.broadcast_shapes) got imported.
COMPILE_ONLY_IMPORTS = """
import sys, tempfile
from pathlib import Path
from reqiba_sb3 import DoubleDQN
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.training.train import make_model, save_model
model = make_model(ReqibaConfig(), preset_name="fast", seed=0, overrides={"learning_starts": 150, "batch_size": 32})
model.learn(250)
with tempfile.TemporaryDirectory() as tmp:
    path = save_model(model, Path(tmp) / "m.zip")
    loaded = DoubleDQN.load(path)
loaded.set_env(model.get_env())
loaded.learn(20, reset_num_timesteps=False)
assert model.policy.optimizer.__class__.__name__ == loaded.policy.optimizer.__class__.__name__ == "FlatAdam"
print(sorted(m for m in ("torch._dynamo", "sympy") if m in sys.modules))
"""


def test_a_reqiba_run_imports_nothing_torch_compile_needs() -> None:
    done = subprocess.run([sys.executable, "-c", COMPILE_ONLY_IMPORTS], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip().splitlines()[-1] == "[]"  # ~1.5-3.5 s of imports per process otherwise
