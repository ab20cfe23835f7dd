"""`kagami record` as a user runs it, beside a live capture: SIGTERM finishes a valid file, SIGKILL
leaves one readable up to its last chunk (and --recover indexes it), a full disk is a clear error."""
from __future__ import annotations

import os
import resource
import signal
import subprocess

import pytest
import yaml
from mcap.reader import NonSeekingReader, make_reader

from kagami.recorder.reader import Recording
from kagami.runtime.testing import kagami_cmd, run_kagami, wait_for

pytestmark = pytest.mark.slow


def _size(path) -> int:
    return path.stat().st_size if path.exists() else 0


def _limit_file_size(limit: int):
    def apply():  # in the child, before exec: a file-size limit, and EFBIG instead of SIGXFSZ
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return apply


def _own_status_port(pipeline, n: int) -> str:
    """The same graph, with recorder number ``n``'s heartbeat on a port of its own (several
    recorders at once)."""
    doc = yaml.safe_load(pipeline.read_text())
    doc["services"]["recorder"]["status_port"] += 10 + n
    path = pipeline.with_name(f"pipeline{n}.yaml")
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


@pytest.mark.timeout(300)
def test_stop_kill_and_full_disk(kagami, pipeline, tmp_path):
    p = str(pipeline)
    kagami("up", "--pipeline", p, "--only", "capture", "--no-table", "--duration", "90", "--scenario", "tea")
    done, killed, full = tmp_path / "done.mcap", tmp_path / "killed.mcap", tmp_path / "full.mcap"
    stopped = kagami("record", "-o", str(done), "--pipeline", p, "--topics", "frames,truth")
    victim = kagami("record", "-o", str(killed), "--pipeline", _own_status_port(pipeline, 1))
    disk = subprocess.Popen(kagami_cmd("record", "-o", str(full), "--pipeline", _own_status_port(pipeline, 2)),
                            stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=_limit_file_size(20_000_000))
    try:
        wait_for(lambda: _size(done) > 4e6 and _size(killed) > 4e6, timeout=90, what="both recordings to grow")

        os.killpg(victim.proc.pid, signal.SIGKILL)
        victim.proc.wait(5)
        stopped.proc.send_signal(signal.SIGTERM)
        code, out = stopped.wait(20)
        assert code == 0, out
        assert "topics" in out and "messages" in out and "MB" in out  # the summary at the end

        finished = Recording(done)
        assert finished.complete and set(finished.counts) == {"frames/cam0", "frames/cam1", "truth"}
        seqs = [r.sequence for r in finished.records(["frames/cam0"])]
        assert seqs == sorted(seqs) and len(set(seqs)) == seqs[-1] - seqs[0] + 1  # no gap: lossless
        with open(done, "rb") as f:  # the official reader finds the summary and the index
            summary = make_reader(f).get_summary()
        assert summary.statistics.message_count == finished.messages and summary.chunk_indexes

        cut = Recording(killed)  # SIGKILL: no summary, but every complete chunk reads
        assert not cut.complete and cut.messages > 3
        n = 0
        with open(killed, "rb") as f:
            try:
                for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                    n += 1
            except Exception:  # noqa: BLE001 - the cut-off record at the end
                pass
        assert n == cut.messages
        code, out = run_kagami("record", "--recover", str(killed), timeout=60)
        assert code == 0, out
        assert f"recovered {n} messages" in out
        assert Recording(killed).complete

        out, _ = disk.communicate(timeout=60)  # the file-size limit ends it, with a clear word
        assert disk.returncode == 2, out
        assert "disk is full (or the file size limit was reached)" in out and "--recover" in out
        kept = Recording(full)
        assert kept.messages > 5 and kept.size <= 20_000_000
    finally:
        if disk.poll() is None:
            os.killpg(disk.pid, signal.SIGKILL)


def test_bad_arguments_are_named(pipeline, tmp_path):
    code, out = run_kagami("record", "-o", str(tmp_path / "x.mcap"), "--topics", "bananas",
                           "--pipeline", str(pipeline), timeout=30)
    assert code == 2 and "unknown topic bananas" in out
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    for verb in (("replay", str(junk), "--pipeline", str(pipeline), "--wait", "0"),
                 ("export", str(junk), "--format", "csv", "-o", str(tmp_path / "x.csv"))):
        code, out = run_kagami(*verb, timeout=30)
        assert code == 2 and "is not an MCAP file" in out, out


def test_bench_record_counts_every_topic(pipeline, tmp_path):
    code, out = run_kagami("bench", "record", "--duration", "3", "--pipeline", str(pipeline),
                           "--without", "renderer,affordance-engine", "-o", str(tmp_path / "b.mcap"), timeout=150)
    assert code == 0, out
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith(("frames/", "skeleton"))}
    assert set(rows) == {"frames/cam0", "frames/cam1", "skeleton"}
    assert all(int(pub) == int(rec) > 0 and int(lost) == 0 for pub, rec, lost in rows.values()), out
    assert "lost: 0 of" in out and "recorder" in out.split("CPU over", 1)[1]
