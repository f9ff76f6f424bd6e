"""The project's data/ and urdf/ files are found in an installed package (kneeopt/_data, kneeopt/_urdf) and a checkout."""

from __future__ import annotations

import pytest

import kneeopt.paths as paths
from kneeopt.errors import DataError


def test_installed_folders_come_first(tmp_path, monkeypatch):
    pkg = tmp_path / "site-packages" / "kneeopt"
    (pkg / "_data").mkdir(parents=True)
    (pkg / "_urdf").mkdir()
    (pkg / "_data" / "table.csv").write_text("x\n")
    (pkg / "_urdf" / "knee.urdf").write_text("<robot/>\n")
    (tmp_path / "site-packages" / "data").mkdir()
    (tmp_path / "site-packages" / "data" / "table.csv").write_text("another package's\n")
    monkeypatch.setattr(paths, "_PACKAGE", pkg)
    monkeypatch.delenv("KNEEOPT_DATA", raising=False)
    assert paths.project_data_file("table.csv") == pkg / "_data" / "table.csv"
    assert paths.project_urdf_file("knee.urdf") == pkg / "_urdf" / "knee.urdf"


def test_checkout_and_environment(tmp_path, monkeypatch):
    monkeypatch.delenv("KNEEOPT_DATA", raising=False)
    assert paths.project_data_file("arredondo2019_table6_6_insertions.csv").is_file()
    assert paths.project_urdf_file("ciszkiewicz2014_spherical.urdf").is_file()
    (tmp_path / "arredondo2019_table6_6_insertions.csv").write_text("mine\n")
    monkeypatch.setenv("KNEEOPT_DATA", str(tmp_path))
    assert paths.project_data_file("arredondo2019_table6_6_insertions.csv") == \
        tmp_path / "arredondo2019_table6_6_insertions.csv"


def test_missing_file_names_the_folders(tmp_path, monkeypatch):
    monkeypatch.setattr(paths, "_PACKAGE", tmp_path / "kneeopt")
    monkeypatch.delenv("KNEEOPT_DATA", raising=False)
    with pytest.raises(DataError, match=r"'nope.csv' not found \(looked in .*_data, .*data\)"):
        paths.project_data_file("nope.csv")
