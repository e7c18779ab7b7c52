"""Ingest benchmark: our MCAP ingest beside the mcap library's readers on the same file.

Writes a 30-minute, 50 Hz ROS 2 JointState MCAP (90,000 messages, zstd chunks),
then times, in one run:

* the raw ``mcap`` StreamReader iterating every record (the ceiling: no decoding),
* the ``mcap_ros2`` decoding path (``iter_decoded_messages``) into arrays,
* our decode (``prepare.ingest.read_log``) into the (N, 36) table,
* our whole ingest (``ingest_file``: hash, decode, align to the model clock, write, insert).

Prints messages/s for each and the ratios; then a CSV with a wide header (12 joints and 5k,
20k or 60k columns no robot uses) read beside the csv module splitting it. Run: ``./dev bench`` or
``.venv/bin/python bench/ingest.py [--minutes M]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def make_log(path: Path, minutes: float) -> int:
    from prepare.ingest.encode import write_joint_state_mcap
    from prepare.robot import JOINTS

    n = int(minutes * 60 * 50)
    rng = np.random.default_rng(0)
    t = (
        1_700_000_000_000_000_000
        + np.arange(n, dtype=np.int64) * 20_000_000
        + rng.integers(0, 500_000, n)
    )
    pos, vel, eff = (rng.normal(size=(n, 12)) for _ in range(3))
    names = [
        f"{leg}_{part}"
        for leg in ("front_left", "front_right", "rear_left", "rear_right")
        for part in ("hip_x", "hip_y", "knee")
    ]
    write_joint_state_mcap(path, t, names, pos, vel, eff)
    assert len(JOINTS) == 12
    return n


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def raw_reader(path: Path) -> int:
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    with path.open("rb") as f:
        return sum(isinstance(r, Message) for r in StreamReader(f).records)


def mcap_ros2(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rows = []
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, msg in reader.iter_decoded_messages(topics=["/joint_states"]):
            rows.append(
                (
                    msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                    msg.position,
                    msg.velocity,
                    msg.effort,
                )
            )
    np.array([r[1] for r in rows])
    return len(rows)


def ours_decode(path: Path) -> int:
    from prepare.ingest import read_log

    return len(read_log(path).stamps_ns)


def ours_ingest(path: Path) -> int:
    from prepare.db import connect
    from prepare.ingest import ingest_file
    from prepare.settings import Settings

    with tempfile.TemporaryDirectory() as d:
        settings = Settings(data_dir=Path(d))
        db = connect(settings, migrate=True)
        n = ingest_file(db, settings, path).run.samples
        db.close()
    return n


def wide_csv(folder: Path) -> None:
    """A CSV of the hardening issue's shape: ``time``, Spot's 12 positions, then ``k`` joint-like
    columns no robot uses, 3 rows. Our read beside the csv module splitting the same rows."""
    import csv

    from prepare.errors import BadSamples
    from prepare.ingest import read_log
    from prepare.robot import JOINTS

    print("\nwide CSV header (3 rows), best of 3:")
    for extra in (5_000, 20_000 - 13, 60_000):
        header = ["time"] + [f"{j}.position" for j in JOINTS] + [f"j{k}.q" for k in range(extra)]
        zeros = ",".join(["0"] * (12 + extra))
        path = folder / f"wide{extra}.csv"
        path.write_text(
            ",".join(header) + "\n" + "\n".join(f"{0.02 * k},{zeros}" for k in range(3))
        )

        def ours(path=path) -> str:
            try:
                read_log(path)
                return "read"
            except BadSamples:
                return "refused (over 20,000 columns)"

        def split(path=path) -> int:
            with path.open(newline="") as f:
                return len(list(csv.reader(f)))

        what = ours()
        t_ours, t_split = best_of(ours, 3), best_of(split, 3)
        print(
            f"  {len(header):>6} columns: ours {t_ours:.3f} s ({what}), csv split alone "
            f"{t_split:.3f} s, {t_ours / t_split:.1f}x"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--wide-only", action="store_true", help="the wide CSV headers only")
    args = ap.parse_args()
    if args.wide_only:
        with tempfile.TemporaryDirectory() as d:
            wide_csv(Path(d))
        return
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bench.mcap"
        n = make_log(path, args.minutes)
        print(
            f"log: {args.minutes:g} min at 50 Hz = {n} JointState messages, "
            f"{path.stat().st_size / 1e6:.1f} MB (zstd chunks)"
        )
        results = {}
        for name, fn, repeat in [
            ("raw mcap StreamReader", raw_reader, args.repeat),
            ("mcap_ros2 decode", mcap_ros2, 1),
            ("ours: decode (read_log)", ours_decode, args.repeat),
            ("ours: whole ingest", ours_ingest, args.repeat),
        ]:
            assert fn(path) == n, name
            results[name] = best_of(lambda fn=fn: fn(path), repeat)
        raw = n / results["raw mcap StreamReader"]
        for name, seconds in results.items():
            rate = n / seconds
            print(f"{name:<26} {seconds:7.3f} s  {rate:>10,.0f} msg/s  {rate / raw:5.2f}x raw")
        decode = n / results["ours: decode (read_log)"]
        whole = n / results["ours: whole ingest"]
        ros2 = n / results["mcap_ros2 decode"]
        print(
            f"ours (whole ingest) vs mcap_ros2: {whole / ros2:.1f}x; "
            f"vs raw reader: {whole / raw:.2f}x (target >= 0.5x and >= 150,000 msg/s)"
        )
        print(f"ours (decode only) vs raw reader: {decode / raw:.2f}x")
        wide_csv(Path(d))


if __name__ == "__main__":
    main()
