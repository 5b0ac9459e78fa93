"""Real-time figures of ``gustguard vehicle`` under a MAVLink message flood (moved here from
tests/vehicles/test_mavlink_vehicle.py: they depend on how busy the machine is, so they are printed, not
asserted).

A pymavlink ground station on loopback sends ``--requests`` PARAM_REQUEST_LIST messages (each
asks for the whole parameter list) and, for the following 2 s, records every ATTITUDE. Printed:
the largest gap between ATTITUDE messages (past the first 0.3 s, which is what queued in our own
socket), the vehicle's boot clock against the wall clock over the flood (drift: the physics
falling behind real time), and SYS_STATUS ``errors_count1`` (physics ticks the vehicle skipped
since boot). On an idle machine: gap ≲ 60 ms, drift within a few ms, 0 ticks skipped.

    python bench/bench_mavlink_flood.py [--requests 3000] [--rounds 3] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from tests.support.mavlink_support import Gcs, VehicleProcess, free_udp_port  # noqa: E402


def flood_round(gcs: Gcs, requests: int) -> dict:
    def fresh_attitude():
        gcs.drain()
        m = gcs.wait("ATTITUDE", timeout=5.0)
        return time.monotonic(), m.time_boot_ms / 1000.0
    before = fresh_attitude()
    for _ in range(requests):
        gcs.conn.mav.param_request_list_send(1, 1)
    t_flood = time.monotonic()
    seen: list[float] = []
    gcs.pump(2.0, until=lambda m: m.get_type() == "ATTITUDE" and seen.append(time.monotonic()))
    after = fresh_attitude()
    gaps = [b - a for a, b in zip(seen, seen[1:]) if a > t_flood + 0.3]
    drift = (after[1] - before[1]) - (after[0] - before[0])
    st = gcs.wait("SYS_STATUS", timeout=5.0)
    return {"attitude_msgs": len(seen), "max_gap_ms": max(gaps) * 1000.0 if gaps else None,
            "clock_drift_ms": drift * 1000.0, "ticks_skipped_since_boot": None if st is None else st.errors_count1}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    port = free_udp_port()
    gcs = Gcs(port)
    vehicle = VehicleProcess(port, "--start", "hover", "--quiet").start()
    try:
        if gcs.wait_heartbeat(timeout=30.0) is None:
            print(f"no heartbeat from the vehicle:\n{vehicle.log()}", file=sys.stderr)
            return 1
        gcs.pump(2.0)  # settle
        rounds = [flood_round(gcs, args.requests) for _ in range(args.rounds)]
    finally:
        vehicle.kill()
        gcs.close()
    if args.json:
        print(json.dumps({"requests": args.requests, "rounds": rounds}))
        return 0
    print(f"{args.requests} PARAM_REQUEST_LIST per round")
    print(f"{'round':>5} {'ATTITUDE msgs':>13} {'max gap ms':>10} {'drift ms':>9} {'ticks skipped':>13}")
    for i, r in enumerate(rounds, 1):
        gap = "-" if r["max_gap_ms"] is None else f"{r['max_gap_ms']:.0f}"
        print(f"{i:>5} {r['attitude_msgs']:>13} {gap:>10} {r['clock_drift_ms']:>+9.1f} {r['ticks_skipped_since_boot']!s:>13}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
