"""Crafted files, tried as an attacker would, against the readers of reqiba-sb3: outcome and peak memory.

Crafts each file of :data:`CASES` (the attacks of docs/model_files.md) in a temporary folder, then reads it in a
fresh Python process (``load_model``, ``read_mapping_file``, ``read_weights``, ``PriorClassifier.load``) and
prints one JSON line per file: the outcome (the first 160 characters of the error, or "loaded"), the peak resident
memory of that process before and after the read (``resource.getrusage``, MB; "before" is the
interpreter with the package imported), the seconds of the read, and whether the read wrote any file.
The first line is a valid model of the default scenario (``ReqibaConfig()``, the "paper" preset's
networks), loaded ``--repeats`` times (median seconds).

    python bench/model_file_attacks.py [--repeats 5] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import struct
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

CHILD = r"""
import json, os, sys, time
from pathlib import Path

def peak_mb():
    # VmHWM: the peak resident set of this process image (ru_maxrss would carry the parent's across exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024

what, path, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
from reqiba_sb3.model_files import load_model
from reqiba_sb3.common.yaml_loader import read_mapping_file
from reqiba_sb3.ipnn.weights import read_weights
from reqiba_sb3.baselines.prior.model import PriorClassifier
read = {"model": load_model, "settings": lambda p: read_mapping_file(p, "settings file"),
        "weights": read_weights, "prior": PriorClassifier.load}[what]
folder = Path(path).parent
files = sorted(str(p) for p in folder.rglob("*"))
before = peak_mb()
times, outcome = [], "loaded"
for _ in range(repeats):
    start = time.perf_counter()
    try:
        read(path)
    except Exception as err:
        outcome = f"{type(err).__name__}: {str(err)[:160]}"
    times.append(time.perf_counter() - start)
after = peak_mb()
wrote = sorted(str(p) for p in folder.rglob("*")) != files
print(json.dumps({"outcome": outcome, "peak_mb_before": round(before), "peak_mb_after": round(after),
                  "seconds": round(sorted(times)[len(times) // 2], 3), "wrote_files": wrote}))
"""


def valid_model(folder: Path) -> Path:
    from reqiba_sb3 import ReqibaConfig
    from reqiba_sb3.model_files import save_model
    from reqiba_sb3.training import make_model

    return save_model(make_model(ReqibaConfig(), preset_name="paper"), folder / "valid.zip")


def rewrite(src: Path, out: Path, info: Callable[[dict], None] | None = None, **entries: Any) -> Path:
    """Copy a model zip, editing reqiba.json and writing ``entries`` (name -> bytes, or a callable
    writing into an open member, with its compression)."""
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as b:
        for name in a.namelist():
            blob = a.read(name)
            if name == "reqiba.json" and info is not None:
                data = json.loads(blob)
                info(data)
                blob = json.dumps(data).encode()
            key = name.replace("/", "__").replace(".", "_")
            if key in entries:
                continue
            b.writestr(name, blob)
        for name, method, write in entries.values():
            member = zipfile.ZipInfo(name)
            member.compress_type = method
            with b.open(member, "w") as fh:
                write(fh)
    return out


def stream(total: int, chunk: bytes = b" " * 2**20) -> Callable[[Any], None]:
    def write(fh: Any) -> None:
        for _ in range(total // len(chunk)):
            fh.write(chunk)

    return write


def declare(path: Path, name: str, size: int) -> Path:
    """Patch the declared (uncompressed) size of ``name`` in its local header and directory entry."""
    blob = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        local = archive.getinfo(name).header_offset
    central = blob.index(b"PK\x01\x02")
    while blob[central + 46 : central + 46 + struct.unpack_from("<H", blob, central + 28)[0]] != name.encode():
        central = blob.index(b"PK\x01\x02", central + 4)
    struct.pack_into("<I", blob, local + 22, size)
    struct.pack_into("<I", blob, central + 24, size)
    path.write_bytes(bytes(blob))
    return path


def bzip2_member(valid: Path, out: Path) -> Path:
    """reqiba.json as a bzip2 stream of 600 MB of spaces (declaring 1 KB)."""
    entries = {"reqiba_json": ("reqiba.json", zipfile.ZIP_BZIP2, stream(600 * 2**20))}
    return declare(rewrite(valid, out, **entries), "reqiba.json", 1024)


def deflate_tensors(valid: Path, out: Path) -> Path:
    """The policy tensors as a deflate stream of 1 GB of spaces declaring 1 KB."""
    entries = {"reqiba__policy_safetensors": ("reqiba/policy.safetensors", zipfile.ZIP_DEFLATED, stream(2**30))}
    return declare(rewrite(valid, out, **entries), "reqiba/policy.safetensors", 1024)


def many_embedded(valid: Path, out: Path) -> Path:
    records = [
        {"field": "config.ipnn_weights", "source": "x", "sha256": hashlib.sha256(str(i).encode()).hexdigest()}
        for i in range(5000)
    ]
    return rewrite(valid, out, info=lambda i: i.update(embedded_files=records))


def edit(change: Callable[[dict], None]) -> Callable[[Path, Path], Path]:
    return lambda valid, out: rewrite(valid, out, info=change)


def deep_json(valid: Path, out: Path) -> Path:
    with zipfile.ZipFile(out, "w") as b, zipfile.ZipFile(valid) as a:
        for name in a.namelist():
            b.writestr(name, b"[" * 200_000 if name == "reqiba.json" else a.read(name))
    return out


def tensors(fill: float) -> Callable[[Path, Path], Path]:
    def craft(valid: Path, out: Path) -> Path:
        from safetensors.torch import load, save

        with zipfile.ZipFile(valid) as a:
            state = dict(load(a.read("reqiba/policy.safetensors")))
        state["q_net.shared.0.weight"].fill_(fill)
        with zipfile.ZipFile(out, "w") as b, zipfile.ZipFile(valid) as a:
            for name in a.namelist():
                b.writestr(name, save(state) if name == "reqiba/policy.safetensors" else a.read(name))
        return out

    return craft


def laughs(levels: int) -> Callable[[Path, Path], Path]:
    def craft(_: Path, out: Path) -> Path:
        lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
        lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
        out.with_suffix(".yml").write_text("\n".join(lines) + "\n")
        return out.with_suffix(".yml")

    return craft


def wide_ipnn_weights(_: Path, out: Path) -> Path:
    from safetensors import safe_open
    from safetensors.numpy import save_file

    from reqiba_sb3.policies import default_weights_path

    with safe_open(str(default_weights_path()), framework="np") as fh:
        meta, arrays = dict(fh.metadata()), {k: fh.get_tensor(k) for k in fh.keys()}
    arch = json.loads(meta["architecture"])
    meta["architecture"] = json.dumps({**arch, "hidden_sizes": [12000, 12000]})
    save_file(arrays, str(out.with_suffix(".safetensors")), metadata=meta)
    return out.with_suffix(".safetensors")


def prior_hidden(_: Path, out: Path) -> Path:
    from safetensors import safe_open
    from safetensors.numpy import save_file

    from reqiba_sb3.baselines.prior.model import default_prior_weights_path

    with safe_open(str(default_prior_weights_path()), framework="np") as fh:
        meta, arrays = dict(fh.metadata()), {k: fh.get_tensor(k) for k in fh.keys()}
    record = json.loads(meta["reqiba"])
    meta["reqiba"] = json.dumps({**record, "hidden": 10**9})
    save_file(arrays, str(out.with_suffix(".safetensors")), metadata=meta)
    return out.with_suffix(".safetensors")


def _kwargs(info: dict) -> dict:
    return info["policy"]["kwargs"]


CASES: dict[str, tuple[str, Callable[[Path, Path], Path]]] = {
    "bzip2 reqiba.json, 600 MB stream declaring 1 KB": ("model", bzip2_member),
    "deflate tensors, 1 GB stream declaring 1 KB": ("model", deflate_tensors),
    "5000 embedded_files": ("model", many_embedded),
    "net_arch [16000, 16000]": ("model", edit(lambda i: _kwargs(i).update(net_arch=[16000, 16000]))),
    "saved_ipnn hidden_sizes [12000, 12000]": (
        "model",
        edit(lambda i: _kwargs(i)["features_extractor_kwargs"]["saved_ipnn"]["architecture"].update(
            hidden_sizes=[12000, 12000])),
    ),
    "observation Box (20000, 20000)": ("model", edit(lambda i: i["config"].update(n_candidates=20000, n_interferers=20000))),  # noqa: E501
    "config.ipnn_weights /etc/passwd": ("model", edit(lambda i: i["config"].update(ipnn_weights="/etc/passwd"))),
    "200 000-deep reqiba.json": ("model", deep_json),
    "NaN Q-network weights": ("model", tensors(float("nan"))),
    "1e38 Q-network weights": ("model", tensors(1e38)),
    "billion laughs, 0.4 KB (9 levels)": ("settings", laughs(9)),
    "billion laughs, 12 levels": ("settings", laughs(12)),
    "IPNN weights hidden_sizes [12000, 12000]": ("weights", wide_ipnn_weights),
    "prior weights hidden 10**9": ("prior", prior_hidden),
}  # fmt: skip


def run(kind: str, path: Path, repeats: int) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, kind, str(path), str(repeats)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    lines = proc.stdout.strip().splitlines()
    return json.loads(lines[-1]) if lines else {"outcome": f"crashed: {proc.stderr[-300:]}"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="loads of the valid model (median seconds)")
    parser.add_argument("--only", nargs="*", default=None, help="names of the cases to run (substrings)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        valid = valid_model(root)
        size = valid.stat().st_size
        print(json.dumps({"case": "valid model, default scenario", "bytes": size, **run("model", valid, args.repeats)}))
        for name, (kind, craft) in CASES.items():
            if args.only and not any(s in name for s in args.only):
                continue
            folder = root / f"case{len(os.listdir(root))}"
            folder.mkdir()
            path = craft(valid, folder / "crafted.zip")
            print(json.dumps({"case": name, "bytes": path.stat().st_size, **run(kind, path, 1)}), flush=True)


if __name__ == "__main__":
    main()
