"""`kagami bench bus` runs and prints its figures beside the raw pyzmq baseline (no speed limits:
the machine is shared; the figures are for people)."""
from kagami.runtime.testing import run_kagami


def test_bench_bus_prints_both_sizes_beside_raw_pyzmq(tmp_path):
    png = tmp_path / "bus.png"
    code, out = run_kagami("bench", "bus", "--quick", "--rounds", "1", "--transports", "ipc", "--plot", str(png),
                           timeout=120)
    assert code == 0, out
    lines = [line for line in out.splitlines() if line.startswith("ipc ")]
    assert len(lines) == 2 and "200 B" in lines[0] and "640x480x3 u8" in lines[1]
    ratio_p50 = float(lines[1].split()[5])  # ipc, 640x480x3, u8, kagami, raw, ratio
    assert ratio_p50 > 0
    assert png.stat().st_size > 1000
