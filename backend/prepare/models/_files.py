"""A model version's files: ONNX (the forest on float32 rows, see :mod:`._onnx`), skops
(no pickle), a JSON card.

Written into a temporary folder beside the final one and renamed into place, so a crash
never leaves a half-written model behind.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from prepare.db import json_default
from prepare.ingest import sha256_file as sha256  # one file digest for runs and models
from prepare.models._onnx import to_onnx

FILES = {"onnx": "model.onnx", "skops": "model.skops", "card": "card.json"}


def write(folder: Path, model, card: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Write the three files into ``folder`` (which must not exist); returns their digests."""
    # here, not at the top: keeps skops out of start-up
    import skops.io as sio

    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    n = len(card["spec"]["columns"])
    (tmp / FILES["onnx"]).write_bytes(to_onnx(model, n))
    sio.dump(model, tmp / FILES["skops"])
    files = {fmt: _digest(tmp / FILES[fmt]) for fmt in ("onnx", "skops")}
    card = {**card, "files": files}
    (tmp / FILES["card"]).write_text(json.dumps(card, indent=1, default=json_default))
    files["card"] = _digest(tmp / FILES["card"])
    for f in tmp.iterdir():
        with f.open("rb") as fh:
            os.fsync(fh.fileno())
    shutil.rmtree(folder, ignore_errors=True)  # an orphan of a crash before its row landed
    os.replace(tmp, folder)
    return files


def _digest(path: Path) -> dict[str, Any]:
    return {"name": path.name, "bytes": path.stat().st_size, "sha256": sha256(path)}


def load_skops(path: Path):
    """The scikit-learn model back from skops, trusting only the types it was written with."""
    # here, not at the top: keeps skops out of start-up
    import skops.io as sio

    untrusted = sio.get_untrusted_types(file=path)
    allowed = [t for t in untrusted if t.startswith(("sklearn.", "numpy."))]
    return sio.load(path, trusted=allowed)
