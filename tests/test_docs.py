"""The documentation holds: links resolve, the tutorials run as printed, results match JSON.

mkdocs' strict build (``./scripts/test``) checks the links between the site's pages; these
tests check what it does not see: README's relative links (README is not a page of the
site), the files the pages name by path, the tutorials' code (run, its printed output
compared with the page's), and the results pages and README tables against the JSON in
``docs/results/`` (``scripts/docs_results.py build --check``).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ROOT / "docs" / "pages"
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"```(\w*)\n(.*?)```", re.S)


def _prose(text: str) -> str:
    """Markdown without its fenced code blocks (links inside code are not links)."""
    return FENCE.sub("", text)


def relative_links(path: Path) -> list[tuple[str, Path]]:
    """The relative links (and images) of a Markdown file, with the files they name."""
    out = []
    for m in LINK.finditer(_prose(path.read_text())):
        target = m.group(1) or m.group(2)
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue  # a URL or an anchor in the same page
        out.append((target, (path.parent / target.split("#", 1)[0]).resolve()))
    return out


MARKDOWN = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted(PAGES.rglob("*.md"))]


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path: Path) -> None:
    missing = [target for target, file in relative_links(path) if not file.exists()]
    assert not missing, f"{path.relative_to(ROOT)} links to missing files: {missing}"


def test_readme_links_reach_the_docs_and_the_top_files() -> None:
    files = {file for _, file in relative_links(ROOT / "README.md")}
    for name in ("LICENSE", "CITATION.cff"):
        assert ROOT / name in files
    assert PAGES / "index.md" in files
    assert any(PAGES / "tutorials" in f.parents for f in files)


def test_readme_python_blocks_are_all_in_the_tested_section() -> None:
    """tests/test_readme.py runs the ``## Use`` section's blocks: no block elsewhere."""
    text = (ROOT / "README.md").read_text()
    use = text.split("## Use", 1)[1].split("\n## ", 1)[0]
    assert len(re.findall(r"```python\n", text)) == len(re.findall(r"```python\n", use)) == 3


def test_readme_stays_a_guide() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    assert "./scripts/demo" in text and "./scripts/test" in text
    commit = r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b"
    assert not re.search(commit, _prose(text)), "a commit hash in README"
    assert not re.search(r"\bissue \d+", text, re.I), "an issue number in README"


def test_paths_named_in_the_pages_exist() -> None:
    """Repository files the pages name in code spans (``scripts/x.py``, ``agents/...``)."""
    named = re.compile(r"`((?:scripts|agents|detectors|uasfault_env|tests|docs)/[\w./-]+)`")
    missing = []
    for path in [ROOT / "README.md", *PAGES.rglob("*.md")]:
        for m in named.finditer(path.read_text()):
            name = m.group(1).rstrip(".")
            placeholder = re.search(r"(^|/)[A-Z][A-Z_-]*(/|\.|$)", name)  # NAME, FILE
            if not placeholder and "*" not in name and not (ROOT / name).exists():
                missing.append(f"{path.relative_to(ROOT)}: {name}")
    assert not missing


def test_citation_names_the_software_and_the_seed_paper() -> None:
    yaml = pytest.importorskip("yaml", reason="PyYAML comes with the docs extra")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["license"] == "MIT"
    paper = cff["references"][0]
    assert paper["title"] == "A UKF-based estimation strategy for actuator fault detection of UASs"
    assert [a["family-names"] for a in paper["authors"]] == [
        "Yang", "Warren", "Arain", "Upcroft", "Gonzalez", "Mejias"]
    assert "the uasfault authors" in (ROOT / "LICENSE").read_text()


def test_results_pages_match_their_json() -> None:
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "docs_results.py"),
                           "build", "--check"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    for name in ("controllers", "detection", "speed"):
        assert (PAGES / "results" / f"{name}.md").exists()


# --- the tutorials run as printed --------------------------------------------------------
def blocks(path: Path) -> tuple[str, str]:
    """A page's python blocks joined, and its text blocks (the printed output) joined."""
    found = FENCE.findall(path.read_text())
    code = "\n".join(body for lang, body in found if lang == "python")
    printed = "".join(body for lang, body in found if lang == "text")
    return code, printed


def run_page(path: Path, where: Path, monkeypatch: pytest.MonkeyPatch,
             capsys: pytest.CaptureFixture[str]) -> str:
    """Run a page's python blocks in one namespace, in ``where``; return what they print."""
    code, _ = blocks(path)
    monkeypatch.chdir(where)
    exec(compile(code, str(path), "exec"), {"__name__": "__docs__"})
    return capsys.readouterr().out


@pytest.mark.slow
def test_first_flight_tutorial_runs_as_printed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    page = PAGES / "tutorials" / "first-flight.md"
    (tmp_path / "agents").symlink_to(ROOT / "agents")  # the policy's path, from the top
    out = run_page(page, tmp_path, monkeypatch, capsys)
    assert out == blocks(page)[1]
    assert (tmp_path / "first-flight.png").stat().st_size > 10_000


@pytest.mark.slow
def test_airframe_tutorial_runs_as_printed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    page = PAGES / "tutorials" / "airframe.md"
    assert run_page(page, tmp_path, monkeypatch, capsys) == blocks(page)[1]


@pytest.mark.slow
def test_fdi_tutorial_campaign_runs_as_printed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    page = PAGES / "tutorials" / "fdi-campaign.md"
    assert run_page(page, tmp_path, monkeypatch, capsys) == blocks(page)[1]


@pytest.mark.slow
def test_training_tutorial_plain_sb3_model_runs(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """The tutorial's plain stable-baselines3 model (no config.json) loads, with the
    warning that its config is inferred, and flies."""
    pytest.importorskip("stable_baselines3")
    found = FENCE.findall((PAGES / "tutorials" / "training.md").read_text())
    (code,) = [body for lang, body in found if lang == "python" and "my_model" in body]
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    with pytest.warns(UserWarning, match="no config.json: flying it as a plain"):
        exec(compile(code, "training.md", "exec"), namespace)
    assert (tmp_path / "runs" / "my_model.zip").is_file()
    assert namespace["terminated"] is False


@pytest.mark.slow
def test_home_page_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                capsys: pytest.CaptureFixture[str]) -> None:
    out = run_page(PAGES / "index.md", tmp_path, monkeypatch, capsys)
    assert re.fullmatch(r"\d+\.\d s, \w[\w ]*\n", out)


def test_sensors_guide_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The guide's examples run, and the channels it names are the suite's."""
    namespace: dict[str, object] = {}
    code, _ = blocks(PAGES / "guide" / "sensors.md")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "sensors.md", "exec"), namespace)
    env = namespace["env"]
    assert env.unwrapped.sensors.gnss_velocity.rate == 10.0  # type: ignore[attr-defined]
    text = (PAGES / "guide" / "sensors.md").read_text()
    from uasfault_env.sensors import PRESETS
    for channel in PRESETS["small-uas-vanes"].channels:
        assert re.search(rf"`[^`]*\b{channel}\b[^`]*`", text), channel
