# The documentation site: `make docs` builds it into site/ with warnings as errors (mkdocs build --strict).
# How the site is built (the hooks, the generated pages, the code-block convention): docs/contributing_docs.md.
site_name: reqiba-sb3
site_description: REQIBA (Galkin et al., IEEE TVT 2021) for Gymnasium and Stable-Baselines3
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - search.highlight
    - content.code.copy
    - toc.follow

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list
  - md_in_html
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            # reStructuredText in our docstrings (roles, literal blocks, simple tables) -> Markdown
            extensions:
              - docs/_hooks/rst_docstrings.py
            members_order: source
            filters: ["!^_"]
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true

hooks:
  - docs/_hooks/site.py

# With `strict: true` every one of these warnings fails the build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

exclude_docs: |
  _hooks/
not_in_nav: |
  results/predicted_gamma/
  results/shipped/
  results/sinr_cdf_sweeps/
  results/lookahead/

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Tutorials:
      - Evaluate your own policy: tutorials/own_policy.md
      - A new city and a sweep over it: tutorials/new_city.md
      - rl-zoo and TensorBoard: tutorials/rl_zoo_tensorboard.md
      - Reproduce a paper figure: tutorials/reproduce_figure.md
  - User guide:
      - The environment: environment.md
      - The system model, equation by equation: model.md
      - Training and presets: training.md
      - rl-zoo: rl_zoo.md
      - TensorBoard: tensorboard.md
      - Evaluation and baselines: baselines.md
      - The IPNN: ipnn.md
      - Model files and safety: model_files.md
      - Reliability: reliability.md
      - What the tests check: testing.md
  - Sweeps and results:
      - Sweeps: sweeps.md
      - Results: results/index.md
      - Result tables:
          - UAV height (Figs. 3-6): results/height.md
          - UAV height vs the prior solution (Figs. 3-4): results/height_vs_prior_supervised.md
          - BS density (Figs. 7-8): results/bs_density.md
          - Building density (Figs. 9-10): results/building_density.md
          - Beamwidth (Figs. 11-12): results/beamwidth.md
          - Handover penalty (Figs. 13-14): results/handover_penalty.md
          - Turn probability (Fig. 15): results/turn_probability.md
          - Beyond the paper: results/beyond_the_paper.md
          - "Appendix: the SINR CDF": results/sinr_cdf.md
          - "Predicted-SINR candidates: discount 0.5": results/predicted_gamma.md
      - "Look-ahead: planning along the current velocity": lookahead.md
      - "Fleets: several UAVs on a joint mission": fleet.md
      - Benchmarks: benchmarks.md
  - Reproducing the paper:
      - Overview, protocol and summary: reproduction.md
      - "Figs. 3-6: UAV height": reproduction/height.md
      - "Figs. 7-8: BS density": reproduction/bs_density.md
      - "Figs. 9-10: building density": reproduction/building_density.md
      - "Figs. 11-12: beamwidth": reproduction/beamwidth.md
      - "Figs. 13-14: handover penalty": reproduction/handover_penalty.md
      - "Fig. 15: trajectory changes": reproduction/turn_probability.md
      - Claims not tied to a figure: reproduction/other_claims.md
      - Ambiguities in the paper: reproduction/ambiguities.md
      - "The authors' code, point by point": reproduction/authors_code.md
      - "Appendix: the SINR CDF": reproduction/appendix.md
  # Filled by docs/_hooks/site.py from its API_PAGES list (one generated page per entry).
  - API reference: []
  - Changelog: changelog.md
  - Writing the docs: contributing_docs.md
