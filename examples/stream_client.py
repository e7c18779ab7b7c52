"""A robot-side bridge, minimal: stream joint samples to PrePARE and print p_slip and mode.

    python examples/stream_client.py ws://127.0.0.1:8000/api/predict/stream LOG.mcap

It replays a log here; on a robot, send each joint-state sample as it arrives. Messages:
the server first sends ``{"model", "signals", "clock_ns", "history"}``; send ``{"signals":
[...]}`` to have your order checked, then ``{"t_ns": int, "values": [36 floats]}`` per sample
(or a list of them); each answer is ``{"t_ns", "p_slip" (null until the history is full),
"mode" ("normal" or the safe gait), "events": [{"t_ns", "mode", "cause"}]}``.
"""

import asyncio
import json
import sys

import websockets

from prepare.ingest import read_log


async def main(url: str, log: str) -> None:
    data = read_log(log)
    async with websockets.connect(url) as ws:
        hello = json.loads(await ws.recv())
        print(f"model {hello['model']}, {len(hello['signals'])} signals")
        await ws.send(json.dumps({"signals": hello["signals"]}))
        print(json.loads(await ws.recv()))
        for t, x in zip(data.stamps_ns, data.values):
            await ws.send(json.dumps({"t_ns": int(t), "values": [float(v) for v in x]}))
            out = json.loads(await ws.recv())
            for e in out.get("events", []):
                print(f"{e['t_ns']}: {e['mode']} ({e['cause']})")
        print(f"last p_slip {out.get('p_slip')}, mode {out.get('mode')}")


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], sys.argv[2]))
