"""The one check of every output path (``kneeopt.files.check_output_file`` and the output folder's check): what it
refuses, that it writes nothing, that "writable" is found out rather than read from the permission bits (so root is
refused where no file can be made), and that every CLI flag that writes goes through it before any work."""

from __future__ import annotations

import errno
import os
import re
import tempfile
from pathlib import Path

import pytest
from helpers import ROOT

import kneeopt.files as files
from kneeopt.cli import build_parser, main
from kneeopt.errors import OutputError
from kneeopt.files import OutputFolder, check_output_file, check_output_files, write_output_files

SPH = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
REF = ROOT / "data" / "ciszkiewicz2014_reference20.csv"
EST20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"


def listing(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def a_file(tmp: Path) -> Path:
    p = tmp / "file.txt"
    p.write_text("mine\n")
    return p


# --------------------------------------------------------------------------- refusals, for any user

REFUSED = {
    "empty": (lambda t: "", "--x is empty"),
    "blank": (lambda t: "   ", "--x is empty"),
    "nul": (lambda t: str(t / "a\x00b.txt"), "NUL character"),
    "existing_folder": (lambda t: str(t), "is a folder; give a file name"),
    "dot": (lambda t: ".", "is a folder"),
    "dot_dot": (lambda t: str(t / ".."), "is a folder"),
    "trailing_slash": (lambda t: str(t / "new") + "/", "ends in '/', so it names a folder"),
    "folder_is_a_file": (lambda t: str(a_file(t) / "out.osim"), "file.txt is a file, not a folder"),
    "under_a_file": (lambda t: str(a_file(t) / "sub" / "out.osim"), "cannot be created, " "{t}/file.txt is a file"),
    "proc_missing_folder": (lambda t: "/proc/kneeopt-none/out.osim", "cannot be created, folder /proc is not writable"),
    "proc_folder": (lambda t: "/proc/out.osim", "folder /proc is not writable"),
    "proc_self": (lambda t: "/proc/self/out.osim", "folder /proc/self is not writable"),
    "sys_folder": (lambda t: "/sys/kernel/out.osim", "folder /sys/kernel is not writable"),
    "name_too_long": (lambda t: str(t / ("n" * 250 + ".osim")), "bytes, more than the"),
    "folder_name_too_long": (lambda t: str(t / ("d" * 256) / "out.osim"), "has 256 bytes, more than the 255"),
    "a_pipe": (lambda t: (os.mkfifo(t / "pipe"), str(t / "pipe"))[1], "not a regular file"),
    "a_broken_link": (lambda t: (os.symlink(t / "nowhere" / "x", t / "link"), str(t / "link"))[1],
                      "not a regular file"),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_refused_with_one_message_naming_the_path(name, tmp_path):
    make, message = REFUSED[name]
    target = make(tmp_path)
    before = listing(tmp_path)
    with pytest.raises(OutputError) as e:
        check_output_file(target, "--x")
    text = str(e.value)
    assert message.format(t=tmp_path) in text
    assert "\n" not in text
    if target.strip() and "\x00" not in target:
        assert text.startswith(f"--x {Path(target)}") or text.startswith("--x folder ") or \
            text.startswith(f"--x {target}")
    assert listing(tmp_path) == before  # nothing made, not even a folder


def test_a_suffix_outside_the_formats_is_refused(tmp_path):
    for name in ("f.xyz", "f", "f.png.bak"):
        with pytest.raises(OutputError, match="is not a format it writes; give a file ending in .pdf, .png, .svg"):
            check_output_file(tmp_path / name, "--figure", {"png", "svg", "pdf"})
    assert check_output_file(tmp_path / "f.SVG", "--figure", {"png", "svg", "pdf"}) == tmp_path / "f.SVG"


# --------------------------------------------------------------------------- accepted, and nothing written


def test_missing_folders_are_accepted_and_not_made_by_the_check(tmp_path):
    target = tmp_path / "a" / "b" / "out.osim"
    assert check_output_file(target, "--osim") == target
    assert listing(tmp_path) == []  # made when the file is written, not by the check
    assert write_output_files([(target, "x", "--osim")]) == [target]
    assert target.read_text() == "x"


def test_an_existing_file_and_a_name_in_the_working_folder(tmp_path, monkeypatch):
    f = a_file(tmp_path)
    assert check_output_file(f, "--write") == f
    monkeypatch.chdir(tmp_path)
    assert check_output_file("k.urdf", "--write") == Path("k.urdf")
    assert listing(tmp_path) == ["file.txt"]  # the probe file is removed again


def test_writable_is_found_out_by_making_a_file(tmp_path, monkeypatch):
    """A folder the permission bits allow but whose file system takes no file (a read-only mount) is refused:
    the check makes a temporary file, as the writer will."""

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    assert os.access(tmp_path, os.W_OK)
    with pytest.raises(OutputError, match=f"folder {tmp_path} is not writable"):
        check_output_file(tmp_path / "k.osim", "--osim")
    with pytest.raises(OutputError, match=f"cannot be created, folder {tmp_path} is not writable"):
        check_output_file(tmp_path / "new" / "k.osim", "--osim")
    with pytest.raises(OutputError, match="folder is not writable"):
        OutputFolder(tmp_path, "test")


# --------------------------------------------------------------------------- a user without write permission


def _chmod_stops_writes(folder: Path) -> bool:
    """Whether a folder of mode 0o500 refuses a new file to this process (not to root, unless it runs without
    the capability to override permissions, e.g. under ``setpriv --inh-caps=-all --bounding-set=-all``)."""
    try:
        (folder / "probe").write_text("")
    except PermissionError:
        return True
    (folder / "probe").unlink()
    return False


def test_read_only_folder_and_file_as_a_normal_user(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "old.osim").write_text("old")
    (tmp_path / "locked.osim").write_text("old")
    (tmp_path / "locked.osim").chmod(0o444)
    ro.chmod(0o500)
    try:
        if not _chmod_stops_writes(ro):
            pytest.skip("this process may write a folder without write permission (root): chmod stops nothing")
        with pytest.raises(OutputError, match=f"folder {ro} is not writable"):
            check_output_file(ro / "k.osim", "--osim")
        with pytest.raises(OutputError, match=f"cannot be created, folder {ro} is not writable"):
            check_output_file(ro / "sub" / "k.osim", "--osim")
        with pytest.raises(OutputError, match="the file exists and is not writable"):
            check_output_file(tmp_path / "locked.osim", "--osim")
        assert main(["zoo", "feikes2003", "--write", str(ro / "k.urdf")]) == 1
        assert sorted(p.name for p in ro.iterdir()) == ["old.osim"]
    finally:
        ro.chmod(0o700)


def test_places_that_refuse_root_too():
    """/proc and /sys take no new file whoever asks: refused by the check, not by a traceback in the writer."""
    for target in ("/proc/k.osim", "/sys/k.osim", "/proc/kneeopt-none/sub/k.osim"):
        with pytest.raises(OutputError, match="is not writable"):
            check_output_file(target, "--osim")
    for folder in ("/proc/kneeopt-none", "/sys/kernel"):
        with pytest.raises(OutputError, match="not writable"):
            OutputFolder(folder, "test")


# --------------------------------------------------------------------------- a command's outputs together


def test_outputs_checked_together(tmp_path):
    osim, fig = tmp_path / "k.osim", tmp_path / "k.png"
    assert check_output_files((osim, "--osim"), (None, "--figure")) == [osim, None]
    with pytest.raises(OutputError, match="--figure .*k.osim: is also the --osim file"):
        check_output_files((osim, "--osim"), (tmp_path / "sub" / ".." / "k.osim", "--figure"))
    old = tmp_path / "old.osim"
    old.write_text("old")
    os.symlink(old, tmp_path / "alias.osim")
    with pytest.raises(OutputError, match="is also the --osim file"):
        check_output_files((old, "--osim"), (tmp_path / "alias.osim", "--figure"))
    with pytest.raises(OutputError, match="--osim .*: is also the input mechanism file"):
        check_output_files((SPH, "--osim"), inputs=[(SPH, "mechanism")])
    # the second output is refused before the first is written
    with pytest.raises(OutputError, match="--figure"):
        check_output_files((osim, "--osim"), (a_file(tmp_path) / "k.png", "--figure"))
    assert not osim.exists() and not fig.exists()


def test_write_output_files_all_or_none(tmp_path, monkeypatch):
    first, second = tmp_path / "k.osim", tmp_path / "sub" / "k.png"
    first.write_text("the earlier model")
    real = files._stage_file

    def disk_full_on_the_second(path, data):
        if path == second:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data)

    monkeypatch.setattr(files, "_stage_file", disk_full_on_the_second)
    with pytest.raises(OutputError, match=r"--figure .*k\.png: cannot write the file \(No space left on device\)"):
        write_output_files([(first, "the new model", "--osim"), (second, b"\x89PNG", "--figure")])
    assert first.read_text() == "the earlier model"  # untouched: nothing was renamed
    assert not second.exists()
    assert [p.name for p in tmp_path.rglob(".*")] == []  # no temporary file left
    monkeypatch.setattr(files, "_stage_file", real)
    write_output_files([(first, "the new model", "--osim"), (second, b"\x89PNG", "--figure")])
    assert first.read_text() == "the new model" and second.read_bytes() == b"\x89PNG"
    mask = os.umask(0)
    os.umask(mask)
    assert first.stat().st_mode & 0o777 == 0o666 & ~mask


# --------------------------------------------------------------------------- every flag that writes


#: every (command, flag) of the CLI that names an output, with an argv that reaches the check: {target} is the path
WRITERS = {
    ("zoo", "--write"): ["zoo", "feikes2003", "--write", "{target}"],
    ("zoo", "--out"): ["zoo", "--compare", "--out", "{target}"],
    ("export", "--osim"): ["export", str(SPH), "--osim", "{target}", "--start", "50", "--stop", "80"],
    ("export", "--figure"): ["export", str(SPH), "--osim", "{tmp}/k.osim", "--figure", "{target}.png", "--start",
                             "50", "--stop", "80"],
    ("import-osim", "--out"): ["import-osim", "{tmp}/m.osim", "--joint", "knee", "--out", "{target}"],
    ("show", "--html"): ["show", str(SPH), "--html", "{target}"],
    ("mirror", "--out"): ["mirror", str(SPH), "--out", "{target}.urdf"],
    ("sweep", "--out"): ["sweep", str(SPH), "--driver", "delta", "--start", "60", "--stop", "60", "--step", "1",
                         "--out", "{target}"],
    ("solve", "--out"): ["solve", str(EST20), "--out", "{target}"],
    ("sensitivity", "--out"): ["sensitivity", str(EST20), "--out", "{target}"],
    ("centre", "--out"): ["centre", str(REF), "--out", "{target}"],
    ("analyze", "--out"): ["analyze", str(REF), "--task", "mt2", "--out", "{target}"],
    ("accuracy", "--out"): ["accuracy", "--out", "{target}"],
    ("calibrate", "--out"): ["calibrate", str(REF), "--board", "9x6", "--square-mm", "25", "--out", "{target}"],
    ("track", "--out"): ["track", str(REF), "--camera", "{tmp}/camera.json", "--thigh", "chess:9x6:25mm",
                         "--shank", "chess:9x6:25mm", "--out", "{target}"],
}
#: argparse destinations of options that name an output
OUTPUT_DESTS = {"out", "write", "osim", "figure", "html"}


def test_every_output_flag_of_the_cli_is_listed_here():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    found = {(name, opt) for name, p in sub.choices.items() for a in p._actions if a.dest in OUTPUT_DESTS
             for opt in a.option_strings}
    assert found == set(WRITERS)


@pytest.mark.parametrize("key", sorted(WRITERS), ids=[f"{c}{f}" for c, f in sorted(WRITERS)])
def test_every_writing_flag_refuses_an_unwritable_place_first(key, tmp_path, capsys):
    """Each flag, given a path under /proc, is refused with one line naming the flag (a file under it for the
    file flags, the folder itself for --out), and none of the command's files is written."""
    command, flag = key
    osim = tmp_path / "m.osim"
    osim.write_text("not read: the output is checked first")
    if command == "track":
        import numpy as np

        from kneeopt.measure.camera import Camera

        Camera(np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]), np.zeros(5), (640, 480)).to_json(
            tmp_path / "camera.json")
    target = "/proc/kneeopt-none/out"
    argv = [a.format(target=target, tmp=tmp_path) for a in WRITERS[key]]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"kneeopt {command}: error: {flag}"), err
    assert "/proc" in err and "is not writable" in err
    assert not (tmp_path / "k.osim").exists()


def test_a_path_that_became_a_folder_after_the_check_is_one_line(tmp_path):
    """Between the check and the write the target became a folder: the rename is refused in one line, and no
    temporary file stays."""
    target = check_output_file(tmp_path / "k.osim", "--osim")
    target.mkdir()
    (target / "inside").write_text("")
    with pytest.raises(OutputError, match=r"--osim .*k\.osim: cannot put the file in place"):
        write_output_files([(target, "x", "--osim")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.osim"]


#: ways of writing a file that bypass the atomic writers of kneeopt.files
NON_ATOMIC = re.compile(r"open\([^)\n]*['\"][wax]\+?b?['\"]|\.write_text\(|\.write_bytes\(|\.savefig\(|savetxt\(|"
                        r"json\.dump\(|shutil\.copy|\.to_csv\(index|pickle\.dump\(")


def test_every_file_kneeopt_writes_goes_through_the_atomic_writers():
    """No module but kneeopt/files.py opens a file for writing, saves a figure or dumps into a file itself."""
    package = ROOT / "kneeopt"
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}" for p in sorted(package.rglob("*.py"))
             if p != package / "files.py"
             for n, line in enumerate(p.read_text().splitlines(), 1) if NON_ATOMIC.search(line)]
    assert found == []
