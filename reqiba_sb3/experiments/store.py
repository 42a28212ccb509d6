"""The point files of a sweep (:class:`PointStore`): each finished point is one JSON file under
``<out_dir>/points/<config>/<kind>..._<hash>.json``, written atomically after the files it produced,
so a rerun loads finished points instead of redoing them.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from reqiba_sb3.experiments.points import PointOutput, PointSpec
from reqiba_sb3.files import atomic_write, write_text_atomic


class PointStore:
    """Point files under ``<out_dir>/points``; a point is finished when its file exists.

    :param out_dir: the sweep output directory.
    """

    def __init__(self, out_dir: str | os.PathLike[str]) -> None:
        self.out_dir = Path(out_dir)

    def path(self, spec: PointSpec) -> Path:
        """The point's result file."""
        return self.out_dir / "points" / spec.group / f"{spec.stem}.json"

    def load(self, spec: PointSpec) -> PointOutput | None:
        """The finished point, or None if it has no file yet.

        :raises ValueError: if the file exists but holds another point (a hash collision or an edit).
        """
        path = self.path(spec)
        if not path.is_file():
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("spec") != spec.identity():
            raise ValueError(f"point file {path} does not hold the point it is named after: remove it to recompute")
        return PointOutput(spec, data["records"], {}, float(data.get("seconds", math.nan)))

    def save(self, output: PointOutput) -> Path:
        """Write the point's files, then its result file (each atomically; the result file last, so a
        point counts as finished only once everything it produced is in place)."""
        for rel, blob in output.files.items():
            target = self.out_dir / rel
            atomic_write(target, lambda tmp, b=blob: Path(tmp).write_bytes(b))
        records = ",\n".join("  " + json.dumps(r) for r in output.records)
        text = (
            f'{{\n "spec": {json.dumps(output.spec.identity())},\n "seconds": {output.seconds!r},\n'
            f' "files": {json.dumps(sorted(output.files))},\n "records": [\n{records}\n ]\n}}\n'
        )
        return write_text_atomic(self.path(output.spec), text)
