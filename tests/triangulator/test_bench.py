"""`kagami bench triangulator` runs and prints its tables (tiny sizes)."""
from kagami.triangulator import bench


def test_speed_table(capsys):
    assert bench.main(["--groups", "20", "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("cv2.triangulatePoints (cam0, cam1)") == 2
    assert "ours batched" in out and "cam2 40 px off" in out


def test_accuracy_table_projected(capsys):
    assert bench.main(["--accuracy", "--source", "projected", "--scenario", "door", "--frames", "60"]) == 0
    out = capsys.readouterr().out
    assert "door       face" in out and "worst RMS" in out
