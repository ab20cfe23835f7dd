"""`kagami bench bus --curve`: kagami over CurveZMQ beside plain TCP, measured in the same run."""
from kagami.runtime.testing import run_kagami


def test_bench_bus_curve_prints_encrypted_beside_plain(tmp_path):
    png = tmp_path / "curve.png"
    code, out = run_kagami("bench", "bus", "--curve", "--quick", "--rounds", "1", "--plot", str(png), timeout=180)
    assert code == 0, out
    assert "curve p50/p99 us" in out and "plain p50/p99 us" in out
    rows = [line for line in out.splitlines() if line.startswith("tcp ")]
    assert len(rows) == 2 and "200 B" in rows[0] and "640x480x3 u8" in rows[1]
    assert float(rows[1].split()[5]) > 0  # ratio p50 of the image: curve / plain
    assert png.stat().st_size > 1000
