"""Output folders: a failed run never changes a good run's files; every --out problem is one line; strict JSON."""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT

from kneeopt.cli import main
from kneeopt.errors import DataError, OutputError
from kneeopt.files import FAILED, MANIFEST, OutputFolder, atomic_write_json, strict_json_text

PROBLEM = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"
URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
SWEEP = ["sweep", str(URDF), "--driver", "delta", "--start", "50", "--stop", "60", "--step", "5", "--no-figure"]


def checksums(folder: Path, skip=(FAILED,)) -> dict[str, str]:
    """sha256 of every file under ``folder`` (relative paths), leaving out the top-level ``skip`` entries."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if p.is_file() and rel.parts[0] not in skip:
            out[rel.as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def no_staging(folder: Path) -> bool:
    return not [p for p in folder.rglob(".kneeopt-staging-*")]


def failing_problem(tmp_path: Path) -> Path:
    """estimate20 with IPOPT stopped after one iteration: an honest failure ('maximum iterations exceeded')."""
    text = PROBLEM.read_text()
    text = text.replace('"../', f'"{ROOT.as_posix()}/')
    text, n = re.subn(r"max_iter = \d+", "max_iter = 1", text)
    assert n == 1
    path = tmp_path / "estimate20_max_iter_1.toml"
    path.write_text(text)
    return path


def test_failed_solve_keeps_every_file_of_the_good_run(tmp_path, capsys):
    out = tmp_path / "estimate20"
    assert main(["solve", str(PROBLEM), "--out", str(out), "--quiet"]) == 0
    good = checksums(out)
    assert {"fitted.urdf", "motion.csv", "fit.png", "result.json", MANIFEST} <= set(good)
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["command"] == "solve" and manifest["status"] == "ok"
    assert {e["path"]: e["sha256"] for e in manifest["files"]} == {k: v for k, v in good.items() if k != MANIFEST}

    capsys.readouterr()
    assert main(["solve", str(failing_problem(tmp_path)), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "the solve failed: maximum iterations exceeded" in err and "Traceback" not in err
    assert checksums(out) == good  # every file of the good run, byte for byte
    report = json.loads((out / FAILED / "result.json").read_text())
    assert report["status"] == "failed" and report["command"] == "solve"
    assert "maximum iterations exceeded" in report["reason"]
    assert report["run_result"]["status"] == "maximum iterations exceeded"
    assert no_staging(out)

    # the next good run removes the failure report and keeps a file of the user's
    (out / "notes.txt").write_text("my notes")
    assert main(["solve", str(PROBLEM), "--out", str(out), "--quiet"]) == 0
    assert not (out / FAILED).exists()
    assert (out / "notes.txt").read_text() == "my notes"
    assert set(checksums(out)) == set(good) | {"notes.txt"}


def test_api_solve_failure_keeps_the_folder(tmp_path):
    import kneeopt

    out = tmp_path / "r"
    assert kneeopt.solve(PROBLEM, out).success
    good = checksums(out)
    report = kneeopt.solve(failing_problem(tmp_path), out)
    assert not report.success
    assert report.files == [out / FAILED / "result.json"]
    assert checksums(out) == good


def run_err(capsys, argv) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().err


def assert_one_line(err: str, *parts: str):
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for part in parts:
        assert part in err, err


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "result.txt"
    f.write_text("keep")
    rc, err = run_err(capsys, SWEEP + ["--out", str(f)])
    assert rc == 1
    assert_one_line(err, str(f), "is a file, not a folder")
    assert f.read_text() == "keep"


def test_out_under_a_file(tmp_path, capsys):
    f = tmp_path / "result.txt"
    f.write_text("keep")
    rc, err = run_err(capsys, SWEEP + ["--out", str(f / "sub")])
    assert rc == 1
    assert_one_line(err, str(f / "sub"), f"{f} is a file")


def test_out_missing_parents_are_created(tmp_path, capsys):
    out = tmp_path / "a" / "b" / "c"
    assert main(SWEEP + ["--out", str(out)]) == 0
    assert {"sweep.csv", "sweep.json", MANIFEST} == set(checksums(out))


def test_out_empty_string(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, err = run_err(capsys, SWEEP + ["--out", ""])
    assert rc == 1
    assert_one_line(err, "--out is empty")
    assert list(tmp_path.iterdir()) == []  # nothing written into the working folder
    rc, err = run_err(capsys, ["show", str(URDF), "--html", ""])
    assert rc == 1
    assert_one_line(err, "--html is empty")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="as root, a folder without write permission can still be written")
def test_out_unwritable(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        rc, err = run_err(capsys, SWEEP + ["--out", str(ro)])
        assert rc == 1
        assert_one_line(err, str(ro), "not writable")
        rc, err = run_err(capsys, SWEEP + ["--out", str(ro / "new")])
        assert rc == 1
        assert_one_line(err, str(ro), "not writable")
    finally:
        ro.chmod(0o700)


def test_out_unwritable_message(tmp_path, capsys, monkeypatch):
    """The message when the permission check says no (the check itself is os.access, which root passes)."""
    import kneeopt.files as files

    monkeypatch.setattr(files, "_writable_dir", lambda folder: False)
    rc, err = run_err(capsys, SWEEP + ["--out", str(tmp_path)])
    assert rc == 1
    assert_one_line(err, f"--out {tmp_path}: folder is not writable")
    assert list(tmp_path.iterdir()) == []


def test_non_empty_folder_without_manifest_is_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "sweep.csv").write_text("a user's own table\n")
    (out / "data.txt").write_text("x")
    rc, err = run_err(capsys, SWEEP + ["--out", str(out)])
    assert rc == 1
    assert_one_line(err, str(out), "not empty", MANIFEST, "--overwrite")
    assert (out / "sweep.csv").read_text() == "a user's own table\n"
    assert not (out / MANIFEST).exists()

    assert main(SWEEP + ["--out", str(out), "--overwrite"]) == 0
    assert (out / "data.txt").read_text() == "x"  # --overwrite replaces names it writes, removes nothing
    assert "# driver=delta" in (out / "sweep.csv").read_text()  # the name it writes is replaced
    assert (out / MANIFEST).is_file()


def test_rerun_removes_only_what_the_manifest_lists(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(SWEEP[:-1] + ["--out", str(out)]) == 0  # with sweep.png
    assert (out / "sweep.png").is_file()
    (out / "mine.txt").write_text("mine")
    assert main(SWEEP + ["--out", str(out)]) == 0  # --no-figure: the earlier figure must go
    assert not (out / "sweep.png").exists()
    assert set(checksums(out)) == {"sweep.csv", "sweep.json", "mine.txt", MANIFEST}

    # a listed file the user changed since is kept, and said so
    (out / "sweep.json").write_text("{}\n")
    rc, err = run_err(capsys, ["centre", str(out / "sweep.csv"), "--out", str(out), "--no-check"])
    assert rc == 0
    assert "kept" in err and "sweep.json" in err
    assert (out / "sweep.json").read_text() == "{}\n"
    assert not (out / "sweep.csv").exists()  # unchanged since written, listed: removed
    assert {"centre.json", "axes.csv", "mine.txt", "sweep.json"} <= set(checksums(out))


def test_a_file_no_manifest_lists_is_not_replaced(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["centre", str(ROOT / "data" / "ciszkiewicz2014_reference20.csv"), "--out", str(out),
                 "--no-check"]) == 0
    (out / "sweep.csv").write_text("mine\n")
    before = checksums(out)
    rc, err = run_err(capsys, SWEEP + ["--out", str(out)])
    assert rc == 1
    assert_one_line(err, "would replace", "sweep.csv", "--overwrite")
    assert checksums(out) == before
    assert (out / FAILED / "sweep.csv").is_file()  # the run's results are kept for the user
    assert json.loads((out / FAILED / "result.json").read_text())["status"] == "failed"


def test_exception_leaves_files_and_writes_report(tmp_path):
    out = tmp_path / "o"
    with OutputFolder(out, "test") as stage:
        (stage / "motion.csv").write_text("good\n")
    good = checksums(out)
    folder = OutputFolder(out, "test")
    with pytest.raises(DataError, match="no frame tracked"):
        with folder as stage:
            atomic_write_json(stage / "tracking.json", {"tracked": 0})
            raise DataError("no frame tracked")
    assert checksums(out) == good
    report = json.loads((out / FAILED / "result.json").read_text())
    assert report["reason"] == "no frame tracked" and report["kept_files"] == ["tracking.json"]
    assert json.loads((out / FAILED / "tracking.json").read_text()) == {"tracked": 0}
    assert no_staging(out)


def test_keyboard_interrupt_leaves_no_staging_folder(tmp_path):
    out = tmp_path / "o"
    with OutputFolder(out, "test") as stage:
        (stage / "a.txt").write_text("a")
    good = checksums(out)
    with pytest.raises(KeyboardInterrupt):
        with OutputFolder(out, "test") as stage:
            (stage / "a.txt").write_text("half")
            (stage / "b.txt").write_text("b")
            raise KeyboardInterrupt
    assert checksums(out, skip=()) == good
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", MANIFEST]


def test_bad_manifest_is_refused(tmp_path):
    (tmp_path / MANIFEST).write_text("not json")
    with pytest.raises(OutputError, match="not a readable kneeopt manifest"):
        OutputFolder(tmp_path, "test")


def test_manifest_paths_outside_the_folder_are_ignored(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("v")
    out = tmp_path / "o"
    out.mkdir()
    sha = hashlib.sha256(b"v").hexdigest()
    (out / MANIFEST).write_text(json.dumps({"format": "kneeopt-manifest/1", "files": [
        {"path": "../victim.txt", "sha256": sha}, {"path": str(victim), "sha256": sha}]}))
    with OutputFolder(out, "test") as stage:
        (stage / "x.txt").write_text("x")
    assert victim.read_text() == "v"


def test_strict_json(tmp_path):
    obj = {"a": float("nan"), "b": [1.0, float("inf"), -float("inf")], "c": np.array([np.nan, 2.0]),
           "d": np.float32(1.5), "e": np.int64(3), "f": {np.int64(4): np.float64("nan")}, "g": Path("x")}
    path = atomic_write_json(tmp_path / "x.json", obj)
    text = path.read_text()

    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    doc = json.loads(text, parse_constant=refuse)
    assert doc == {"a": None, "b": [1.0, None, None], "c": [None, 2.0], "d": 1.5, "e": 3, "f": {"4": None}, "g": "x"}
    with pytest.raises(TypeError):
        strict_json_text({"x": object()})


def test_progress_bar_ends_before_the_error_line(monkeypatch, capsys):
    from tqdm import tqdm

    import kneeopt.commands.sweep as sweep_cmd

    def run(args):
        bar = tqdm(total=10, desc="sweep", file=sys.stderr)
        bar.update(3)
        raise DataError("something went wrong")

    monkeypatch.setattr(sweep_cmd, "run", run)
    assert main(SWEEP + ["--out", "unused"]) == 1
    err = capsys.readouterr().err
    assert not list(getattr(tqdm, "_instances", []))
    assert err.splitlines()[-1] == "kneeopt sweep: error: something went wrong"


def test_show_host_option():
    from kneeopt.cli import build_parser

    args = build_parser().parse_args(["show", str(URDF)])
    assert args.host == "127.0.0.1"
    assert build_parser().parse_args(["show", str(URDF), "--host", "0.0.0.0"]).host == "0.0.0.0"


def _listening_addresses(port: int) -> set[str]:
    """Local IPv4/IPv6 addresses (hex, as /proc/net shows them) listening on ``port``."""
    found = set()
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            addr, hexport = fields[1].rsplit(":", 1)
            if int(hexport, 16) == port and fields[3] == "0A":  # LISTEN
                found.add(addr)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_served_viewer_listens_on_localhost_only():
    from urllib.parse import urlparse

    from kneeopt.model import load_mechanism
    from kneeopt.viz.viewer import Viewer

    v = Viewer(load_mechanism(URDF))
    try:
        url = v.serve()
        parsed = urlparse(url)
        assert parsed.hostname == "127.0.0.1"
        addrs = _listening_addresses(parsed.port)
        assert addrs == {"0100007F"}, addrs  # 127.0.0.1 only, not 0.0.0.0 or ::
        zmq_port = int(v.visualizer.window.zmq_url.rsplit(":", 1)[1])
        assert _listening_addresses(zmq_port) == {"0100007F"}
    finally:
        proc = v.visualizer.window.server_proc
        proc.kill()
        proc.wait(timeout=10)


def test_write_error_inside_the_run_is_one_line_naming_the_file(tmp_path):
    import errno

    out = tmp_path / "o"
    with OutputFolder(out, "test") as stage:
        (stage / "a.txt").write_text("a")
    good = checksums(out)
    with pytest.raises(OutputError, match=r"cannot write .*o/big\.bin \(No space left on device\)"):
        with OutputFolder(out, "test") as stage:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(stage / "big.bin"))
    assert checksums(out) == good
    assert "No space left" in json.loads((out / FAILED / "result.json").read_text())["reason"]
    assert no_staging(out)


def test_sweep_without_any_solution_keeps_the_folder_and_reports(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(SWEEP + ["--out", str(out)]) == 0
    good = checksums(out)
    rc, err = run_err(capsys, ["sweep", str(URDF), "--driver", "delta", "--start", "100", "--stop", "120",
                               "--step", "10", "--out", str(out)])
    assert rc == 1
    assert_one_line(err, "no real solution")
    assert checksums(out) == good
    assert "no real solution" in json.loads((out / FAILED / "result.json").read_text())["reason"]
