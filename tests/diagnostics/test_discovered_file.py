"""A discovery never replaces a ``discovered.py`` a parameter file is pinned to: the old file is kept, the
new term goes to the next free ``discovered-N.py``, and the output names the parameter files that pin it."""

from __future__ import annotations

import hashlib

import yaml

import tyrefit.params as tparams
from tyrefit.cli import main
from tyrefit.diagnostics.discovered_file import pinned_by, term_file

from .test_discover import CORNER, K_PATCH, HotPatch, _stint


def _run(args, capsys) -> str:
    try:
        main(args)
    except SystemExit as exc:
        assert exc.code in (0, None), capsys.readouterr().err
    return " ".join(capsys.readouterr().out.split())


def _pinning(path, source: str, digest: str) -> None:
    path.write_text(yaml.safe_dump({"schema": {"name": "tyrefit.params", "version": 1},
                                    "model": {"effects": [{"name": "discovered_FL", "source": source,
                                                           "sha256": digest}]}}))


def test_the_next_free_name_and_the_pinning_files_are_found(tmp_path):
    found = tmp_path / "found"
    found.mkdir()
    assert term_file(found) == (found / "discovered.py", "")
    (found / "discovered.py").write_text("# the first term\n")
    (found / "discovered-2.py").write_text("# the second\n")
    digest = hashlib.sha256(b"# the first term\n").hexdigest()
    _pinning(tmp_path / "ext.yaml", "found/discovered.py:DiscoveredFL", digest)  # the parent folder
    _pinning(found / "here.yml", "discovered.py:DiscoveredFL", digest)  # the folder itself
    _pinning(tmp_path / "stale.yaml", "found/discovered.py:DiscoveredFL", "0" * 64)  # another version
    _pinning(tmp_path / "other.yaml", "found/discovered-2.py:DiscoveredFL", digest)  # another file
    (tmp_path / "broken.yaml").write_text("[unclosed")
    assert pinned_by(found / "discovered.py") == [found / "here.yml", tmp_path / "ext.yaml"]
    path, note = term_file(found)
    assert path == found / "discovered-3.py"
    assert note == (f"kept the existing {found / 'discovered.py'} (parameter files pin it: {found / 'here.yml'}, "
                    f"{tmp_path / 'ext.yaml'}); the new term is written to {found / 'discovered-3.py'}")
    (found / "here.yml").unlink()
    (tmp_path / "ext.yaml").unlink()
    assert term_file(found)[1] == (f"kept the existing {found / 'discovered.py'} (no parameter file in {found} or "
                                   f"its parent pins it); the new term is written to {found / 'discovered-3.py'}")


def test_a_second_discovery_keeps_the_pinned_file_and_says_so(synth_cache, tmp_path, capsys):
    path, _, _ = _stint(synth_cache, [(HotPatch(), {"k_patch_test": K_PATCH})])
    base, ext, found = tmp_path / "base.yaml", tmp_path / "ext.yaml", tmp_path / "found"
    discover = ["diagnose", str(path), "--params", str(base), "--corners", CORNER, "--no-stability",
                "--discover", str(found)]
    _run(["fit", str(path), "--corners", CORNER, "--laps", "1-3", "-o", str(base)], capsys)
    _run(discover, capsys)
    first = (found / "discovered.py").read_bytes()
    _run(["fit", str(path), "--corners", CORNER, "--laps", "1-3", "--add",
          f"{found / 'discovered.py'}:Discovered{CORNER}", "-o", str(ext)], capsys)
    out = _run(discover, capsys)
    assert (found / "discovered.py").read_bytes() == first
    assert f"Discovered{CORNER}" in (found / "discovered-2.py").read_text()
    assert (f"discovery: kept the existing {found / 'discovered.py'} (parameter files pin it: {ext}); the new term "
            f"is written to {found / 'discovered-2.py'}") in out
    assert f"--add {found / 'discovered-2.py'}:Discovered{CORNER}" in out
    assert f"discovered_{CORNER}" in tparams.load(ext, trust_terms=True).model.term_names
