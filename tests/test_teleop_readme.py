"""host/teleop/README.md lists every file of the package and carries the committed
bench report's tables unchanged (refresh: python -m aharobot.bench.teleop_accuracy --readme)."""

from __future__ import annotations

from aharobot.bench import readme
from aharobot.bench.teleop_accuracy import RESULTS, TELEOP_README


def test_readme_lists_every_module() -> None:
    text = TELEOP_README.read_text()
    for path in TELEOP_README.parent.iterdir():
        if path.suffix in (".py", ".toml") and path.name != "__init__.py":
            assert f"`{path.name}`" in text, path.name


def test_readme_tables_match_the_committed_report() -> None:
    text = TELEOP_README.read_text()
    report = (RESULTS / "report.md").relative_to(readme.REPO_ROOT).as_posix()
    assert readme.sources(text) == [report]
    assert readme.render(text) == text, "stale: python -m aharobot.bench.teleop_accuracy --readme"
