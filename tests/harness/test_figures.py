"""The README's figures: made by one command, listed in its manifest, current with the code."""

import json
import os
import re

import pytest

from headless.commands.figures import DEFAULT_OUT, code_digest
from tests.conftest import REPO
from tests.harness.test_cli import harness

README = os.path.join(REPO, "README.md")


def manifest():
    with open(os.path.join(DEFAULT_OUT, "manifest.json"), encoding="utf-8") as handle:
        return json.load(handle)


def test_readme_shows_every_figure_and_every_figure_exists():
    with open(README, encoding="utf-8") as handle:
        shown = set(re.findall(r"\]\((docs/figures/[\w.-]+\.png)\)", handle.read()))
    made = {f"docs/figures/{name}" for name in manifest()["figures"]}
    assert {"pipeline.png", "layers.png", "deformation.png", "codec_rd.png", "sequence_rd.png"} <= {
        os.path.basename(p) for p in made}
    assert shown == made
    assert all(os.path.getsize(os.path.join(REPO, path)) > 10_000 for path in made)


def test_figures_match_the_current_code():
    recorded = manifest()
    assert recorded["plots_rerun"], "the plots were not regenerated with the pictures"
    assert recorded["code_digest"] == code_digest(), (
        "the README figures are stale for this code: run `make figures` and commit docs/figures")


def test_code_digest_follows_the_sources(tmp_path):
    for source in ("addon/core/a.py", "headless/commands/figures.py", "headless/bench/codec.py",
                   "headless/bench/sequence.py", "headless/bench/pca.py", "headless/bench/gltfpack.py",
                   "headless/bench/data.py"):
        os.makedirs(tmp_path / os.path.dirname(source), exist_ok=True)
        (tmp_path / source).write_text("x = 1\n")
    before = code_digest(str(tmp_path))
    (tmp_path / "addon/core/a.py").write_text("x = 2\n")
    assert code_digest(str(tmp_path)) != before
    (tmp_path / "addon/core/a.py").write_text("x = 1\r\n")  # line endings do not matter
    assert code_digest(str(tmp_path)) == before


def test_render_figures_command_makes_the_pictures(data, tmp_path):
    pytest.importorskip("matplotlib")
    result = harness("render-figures", "--no-plots", "--size", "96", "--out", str(tmp_path),
                     "--data", data(), timeout=900)
    assert result.returncode == 0, result.stderr
    made = json.loads((tmp_path / "manifest.json").read_text())
    assert made["figures"] == ["deformation.png", "layers.png", "pipeline.png"]
    numbers = made["numbers"]
    assert numbers["pipeline"]["flips"] == 0 and [l["label"] for l in numbers["pipeline"]["layers"]] == [
        "2%", "5%", "10%", "20%"]
    assert numbers["deformation"]["rms_over_d"] < 0.01


def test_render_figures_refuses_bad_settings(tmp_path):
    result = harness("render-figures", "--size", "5", "--out", str(tmp_path))
    assert result.returncode == 2 and "--size" in result.stderr and result.stderr.count("\n") == 1
