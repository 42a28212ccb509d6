"""MkDocs hooks of the documentation site (listed under ``hooks:`` in mkdocs.yml).

- The API reference: one generated page per entry of :data:`API_PAGES` (``::: module`` blocks rendered by
  mkdocstrings from the docstrings), put under the nav's "API reference" section. An entry marked optional is
  left out while its package does not exist.
- Pages written elsewhere (:data:`OPTIONAL_PAGES`): their nav entry is dropped while the file is absent.
- Links from a page to a repository file outside ``docs/`` (``../zoo_configs/dqn.yml``): the file is copied
  into the site under ``repository/`` and the link rewritten to the copy, so it resolves and is checked like
  any other link. A link to a Markdown file outside ``docs/`` (README.md, ...) is refused: link a page.
- ``<!-- reqiba: config-table -->`` in a page is replaced by the table of every ``ReqibaConfig`` field
  (``config_table.py``).
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import posixpath
import re
from pathlib import Path
from typing import Any

from config_table import config_table_markdown
from mkdocs.config.defaults import MkDocsConfig
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files
from mkdocs.structure.pages import Page

log = logging.getLogger("mkdocs.hooks.reqiba")

#: (title, page name, modules, optional). Add a line to add a page; ``optional=True`` leaves the page out
#: while its first module cannot be found (a package another branch is adding). Every module of the package is
#: on a page (listed, or re-exported by a listed package's ``__all__``) or in :data:`NOT_IN_API`
#: (``tests/test_docs_site.py`` checks it).
API_PAGES: list[tuple[str, str, tuple[str, ...], bool]] = [
    (
        "Environment",
        "env",
        ("reqiba_sb3.envs.reqiba_env", "reqiba_sb3.registration", "reqiba_sb3.envs.rendering"),
        False,
    ),
    (
        "Scenario config",
        "config",
        (
            "reqiba_sb3.config",
            "reqiba_sb3.config.field_rules",
            "reqiba_sb3.config.candidate_rule",
            "reqiba_sb3.config.bounds",
            "reqiba_sb3.config.variants",
        ),
        False,
    ),
    (
        "Scenario and channel",
        "scenario",
        (
            "reqiba_sb3.envs.scenario",
            "reqiba_sb3.envs.candidates",
            "reqiba_sb3.envs.channel",
            "reqiba_sb3.envs.buildings",
            "reqiba_sb3.envs.trajectory",
            "reqiba_sb3.envs.observations",
            "reqiba_sb3.envs.fading",
            "reqiba_sb3.envs.limits",
            "reqiba_sb3.envs.ordering",
            "reqiba_sb3.envs.pairwise",
            "reqiba_sb3.envs.block_windows",
        ),
        False,
    ),
    (
        "Policy",
        "policy",
        ("reqiba_sb3.policies.dqn_policy", "reqiba_sb3.policies.frozen_stage", "reqiba_sb3.policies.optimizers"),
        False,
    ),
    ("Extractor and IPNN", "extractor", ("reqiba_sb3.policies.extractors", "reqiba_sb3.ipnn.network"), False),
    ("Q-network", "q_network", ("reqiba_sb3.policies.q_networks",), False),
    (
        "DoubleDQN",
        "double_dqn",
        (
            "reqiba_sb3.algorithms.double_dqn",
            "reqiba_sb3.algorithms.exploration",
            "reqiba_sb3.algorithms.clipping",
            "reqiba_sb3.algorithms.hyperparams",
            "reqiba_sb3.algorithms.episode_stage",
            "reqiba_sb3.algorithms.target_cache",
        ),
        False,
    ),
    ("Replay buffers", "buffers", ("reqiba_sb3.algorithms.buffers",), False),
    (
        "Callbacks",
        "callbacks",
        ("reqiba_sb3.callbacks.metrics", "reqiba_sb3.callbacks.dashboard", "reqiba_sb3.callbacks.evaluation"),
        False,
    ),
    (
        "Baselines",
        "baselines",
        (
            "reqiba_sb3.baselines",
            "reqiba_sb3.baselines.prior.model",
            "reqiba_sb3.baselines.prior.features",
            "reqiba_sb3.baselines.prior.dataset",
            "reqiba_sb3.baselines.prior.train",
        ),
        False,
    ),
    (
        "Look-ahead",
        "lookahead",
        (
            "reqiba_sb3.envs.lookahead",
            "reqiba_sb3.baselines.lookahead_planner",
            "reqiba_sb3.policies.lookahead_features",
        ),
        False,
    ),
    (
        "Evaluation",
        "evaluation",
        (
            "reqiba_sb3.evaluation.runner",
            "reqiba_sb3.envs.metrics",
            "reqiba_sb3.evaluation.statistics",
            "reqiba_sb3.evaluation.bootstrap",
            "reqiba_sb3.evaluation.schemes",
            "reqiba_sb3.evaluation.tables",
            "reqiba_sb3.evaluation.models",
        ),
        False,
    ),
    (
        "Training",
        "training",
        ("reqiba_sb3.training.presets", "reqiba_sb3.training.train", "reqiba_sb3.algorithms.vec_env"),
        False,
    ),
    (
        "Sweeps",
        "sweeps",
        (
            "reqiba_sb3.experiments.sweep.settings",
            "reqiba_sb3.experiments.sweep.runner",
            "reqiba_sb3.experiments.sweep.definitions",
            "reqiba_sb3.experiments.sweep.points",
            "reqiba_sb3.experiments.sweep.store",
            "reqiba_sb3.experiments.sweep.aggregation",
            "reqiba_sb3.experiments.sweep.claim_metrics",
            "reqiba_sb3.experiments.sweep.plots",
            "reqiba_sb3.experiments.sweep.backends",
        ),
        False,
    ),
    (
        "Result tables",
        "result_tables",
        (
            "reqiba_sb3.experiments.paired_table",
            "reqiba_sb3.experiments.sweep.candidate_table",
            "reqiba_sb3.experiments.lookahead_report",
        ),
        False,
    ),
    (
        "Demo and its shipped models",
        "demo",
        ("reqiba_sb3.experiments.demo.run", "reqiba_sb3.experiments.demo.models"),
        False,
    ),
    (
        "Analysis",
        "analysis",
        ("reqiba_sb3.analysis", "reqiba_sb3.analysis.closest_bs", "reqiba_sb3.analysis.env_samples"),
        False,
    ),
    (
        "Appendix report",
        "appendix",
        (
            "reqiba_sb3.experiments.appendix.results",
            "reqiba_sb3.experiments.appendix.compute",
            "reqiba_sb3.experiments.appendix.report",
            "reqiba_sb3.experiments.appendix.text",
            "reqiba_sb3.experiments.appendix.plots",
        ),
        False,
    ),
    (
        "IPNN weights, inference and training",
        "ipnn",
        (
            "reqiba_sb3.ipnn.weights",
            "reqiba_sb3.ipnn.inference",
            "reqiba_sb3.training.ipnn_dataset",
            "reqiba_sb3.training.ipnn",
        ),
        False,
    ),
    (
        "Model files",
        "model_files",
        ("reqiba_sb3.model_files", "reqiba_sb3.model_files.settings", "reqiba_sb3.model_files.size"),
        False,
    ),
    (
        "Errors, checks and files",
        "errors",
        (
            "reqiba_sb3.common.errors",
            "reqiba_sb3.common.checks",
            "reqiba_sb3.common.files",
            "reqiba_sb3.common.file_reading",
            "reqiba_sb3.common.yaml_loader",
            "reqiba_sb3.common.text",
            "reqiba_sb3.common.extras",
        ),
        False,
    ),
    ("Progress bars", "progress", ("reqiba_sb3.common.progress", "reqiba_sb3.callbacks.progress"), False),
    ("Threads and allocator", "process_setup", ("reqiba_sb3.common.process", "reqiba_sb3.envs.blas"), False),
    ("Provenance of result files", "provenance", ("reqiba_sb3.common.provenance",), False),
    (
        "Fleets",
        "fleet",
        (
            "reqiba_sb3.fleet",
            "reqiba_sb3.fleet.config",
            "reqiba_sb3.fleet.formation",
            "reqiba_sb3.fleet.world",
            "reqiba_sb3.fleet.parallel",
            "reqiba_sb3.fleet.sequential",
            "reqiba_sb3.fleet.sharing",
            "reqiba_sb3.fleet.metrics",
            "reqiba_sb3.fleet.joint_dp",
            "reqiba_sb3.fleet.schemes",
            "reqiba_sb3.fleet.evaluation",
            "reqiba_sb3.fleet.extractor",
            "reqiba_sb3.fleet.centralised_policy",
            "reqiba_sb3.fleet.shared_policy",
            "reqiba_sb3.fleet.sweep",
        ),
        False,
    ),
]
#: Modules deliberately on no API page (a name ending in "." stands for the package and every module under it),
#: with the reason.
#: A package's ``__init__`` needs no entry when a module under it is on a page: it only gathers their names.
NOT_IN_API: dict[str, str] = {
    "reqiba_sb3": "the package root re-exports names documented on their modules' pages",
    "reqiba_sb3.cli.": "the command line: `reqiba --help` and the user pages document it; its functions are no API",
    "reqiba_sb3.zoo": "the rl-zoo3 entry point, a command: the rl-zoo3 page documents it",
    "reqiba_sb3.common.lazy": "the packages' lazy-import machinery (PEP 562), nothing to call",
}
API_SECTION = "API reference"
API_DIR = "api"
#: Pages another part of the project writes; their nav entry is dropped while the file does not exist.
OPTIONAL_PAGES = ("model_files.md", "benchmarks.md")
#: Where links to repository files outside docs/ point in the site.
REPOSITORY_DIR = "repository"
CONFIG_TABLE_MARKER = "<!-- reqiba: config-table -->"

_FENCE = re.compile(r"^\s*(```|~~~)")
_LINK = re.compile(r"(\]\()([^)\s#]+)(#[^)\s]*)?(\s+\"[^\"]*\")?\)")


@functools.cache
def _api_pages() -> tuple[tuple[str, str, tuple[str, ...]], ...]:
    """The API pages to build: the optional ones only when their module exists."""
    pages = []
    for title, name, modules, optional in API_PAGES:
        if optional and importlib.util.find_spec(modules[0]) is None:
            log.info("API reference: %s left out (%s does not exist)", title, modules[0])
            continue
        pages.append((title, name, modules))
    return tuple(pages)


def _drop_absent(nav: list[Any], docs_dir: Path) -> list[Any]:
    """The nav without the entries of :data:`OPTIONAL_PAGES` whose file is absent."""
    kept = []
    for item in nav:
        if isinstance(item, dict):
            ((title, value),) = item.items()
            if isinstance(value, list):
                item = {title: _drop_absent(value, docs_dir)}
            elif value in OPTIONAL_PAGES and not (docs_dir / value).is_file():
                log.info("nav: %s (%s) left out: the file does not exist yet", title, value)
                continue
        kept.append(item)
    return kept


def on_config(config: MkDocsConfig) -> MkDocsConfig:
    config.nav = _drop_absent(config.nav, Path(config.docs_dir))
    for item in config.nav:
        if isinstance(item, dict) and API_SECTION in item:
            item[API_SECTION] = [{title: f"{API_DIR}/{name}.md"} for title, name, _ in _api_pages()]
            break
    else:
        raise PluginError(f"mkdocs.yml: the nav has no {API_SECTION!r} section to fill")
    return config


def _api_page_markdown(title: str, modules: tuple[str, ...]) -> str:
    blocks = "\n\n".join(f"::: {module}" for module in modules)
    return f"# {title}\n\nGenerated from the docstrings.\n\n{blocks}\n"


def _outside_prose(markdown: str) -> list[tuple[bool, str]]:
    """``markdown`` cut into (is_prose, text) pieces: fenced code blocks are not prose."""
    pieces: list[tuple[bool, str]] = []
    fence = None
    for line in markdown.splitlines(keepends=True):
        match = _FENCE.match(line)
        if fence is None and match:
            fence = match.group(1)
        elif fence is not None and match and match.group(1) == fence and not line.strip().strip(fence):
            fence = None
            pieces.append((False, line))
            continue
        prose = fence is None
        if pieces and pieces[-1][0] == prose:
            pieces[-1] = (prose, pieces[-1][1] + line)
        else:
            pieces.append((prose, line))
    return pieces


def _repository_target(page_src: str, target: str, docs_dir: Path) -> Path | None:
    """The repository file outside docs/ that a relative link of ``page_src`` points to, else None."""
    if "://" in target or target.startswith(("/", "mailto:")):
        return None
    path = (docs_dir / posixpath.dirname(page_src) / target).resolve()
    root = docs_dir.resolve().parent
    if path.is_relative_to(docs_dir.resolve()) or not path.is_relative_to(root):
        return None
    if not path.is_file():
        raise PluginError(f"{page_src}: the link {target!r} points to {path}, which is not a file")
    if path.suffix == ".md":
        raise PluginError(f"{page_src}: the link {target!r} leaves docs/ for a Markdown file: link a page instead")
    return path


def on_files(files: Files, config: MkDocsConfig) -> Files:
    for title, name, modules in _api_pages():
        files.append(File.generated(config, f"{API_DIR}/{name}.md", content=_api_page_markdown(title, modules)))
    docs_dir = Path(config.docs_dir)
    root = docs_dir.resolve().parent
    copied: set[str] = set()
    for file in list(files.documentation_pages()):
        if file.abs_src_path is None:
            continue
        for prose, text in _outside_prose(Path(file.abs_src_path).read_text(encoding="utf-8")):
            for match in _LINK.finditer(text) if prose else ():
                path = _repository_target(file.src_uri, match.group(2), docs_dir)
                rel = path and path.relative_to(root).as_posix()
                if rel and rel not in copied:
                    copied.add(rel)
                    files.append(File.generated(config, f"{REPOSITORY_DIR}/{rel}", abs_src_path=str(path)))
    return files


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    docs_dir = Path(config.docs_dir)
    root = docs_dir.resolve().parent
    up = "../" * page.file.src_uri.count("/")

    def rewrite(match: re.Match[str]) -> str:
        path = _repository_target(page.file.src_uri, match.group(2), docs_dir)
        if path is None:
            return match.group(0)
        if match.group(3):
            raise PluginError(f"{page.file.src_uri}: {match.group(0)}: an anchor into a file outside docs/")
        new = f"{up}{REPOSITORY_DIR}/{path.relative_to(root).as_posix()}"
        return f"{match.group(1)}{new}{match.group(4) or ''})"

    pieces = [_LINK.sub(rewrite, text) if prose else text for prose, text in _outside_prose(markdown)]
    markdown = "".join(pieces)
    if CONFIG_TABLE_MARKER in markdown:
        markdown = markdown.replace(CONFIG_TABLE_MARKER, config_table_markdown())
    return markdown
