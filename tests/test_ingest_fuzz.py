"""Fuzzing the ingest: mutated real MCAP files (and a joint-state log, so the decoders are
reached) never raise anything but a PrepareError, and never hang."""

import signal

import numpy as np
import pytest
from helpers import REALDATA
from hypothesis import HealthCheck, given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from prepare.errors import PrepareError
from prepare.ingest import read_log

SEEDS = sorted((REALDATA / "mcap").rglob("*.mcap"))[:12]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from prepare.simulate import simulate

    log = simulate(minutes=0.1, seed=2, out_dir=tmp_path_factory.mktemp("fz"), jobs=1)
    files = [p.read_bytes() for p in SEEDS] + [log.mcap.read_bytes()] * 4
    assert len(files) >= 10
    return files


def _bounded_read(path, seconds: int = 10):
    def hang(*_):
        raise TimeoutError(f"ingest of a {path.stat().st_size}-byte input took over {seconds} s")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(seconds)
    try:
        return read_log(path)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


mutation = st.tuples(
    st.sampled_from(["truncate", "flip", "length", "splice"]),
    st.floats(0, 1),
    st.integers(0, 2**32 - 1),
)


@hsettings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@pytest.mark.slow
@given(which=st.integers(0, 10_000), mutations=st.lists(mutation, min_size=1, max_size=3))
def test_mutated_logs_fail_cleanly(corpus, tmp_path_factory, which, mutations):
    data = bytearray(corpus[which % len(corpus)])
    rng = np.random.default_rng(which)
    for kind, where, value in mutations:
        at = int(where * (len(data) - 1))
        if kind == "truncate":
            data = data[:at]
        elif kind == "flip" and data:
            data[at] ^= 1 << (value % 8)
        elif kind == "length" and len(data) > at + 8:
            data[at : at + 8] = int(value * 2**24).to_bytes(8, "little")  # a wrong length field
        elif kind == "splice" and data:
            data[at:at] = bytes(rng.integers(0, 256, value % 64, dtype=np.uint8))
    path = tmp_path_factory.mktemp("in") / "x.mcap"
    path.write_bytes(bytes(data))
    try:
        _bounded_read(path)
    except PrepareError:
        pass


def test_the_corpus_holds_logs_the_ingest_reads(corpus, tmp_path):
    """The mutations start from real inputs: the simulated joint-state log reads whole (so
    a mutation of it reaches the decoders), and every seed reads or is refused cleanly."""
    read = 0
    for k, data in enumerate(corpus):
        path = tmp_path / f"seed{k}.mcap"
        path.write_bytes(data)
        try:
            log = _bounded_read(path)
        except PrepareError:
            continue
        read += 1
        assert len(log.stamps_ns) > 0
    assert read >= 4, f"only {read} of {len(corpus)} seeds read as joint-state logs"
